"""End to end: a few minutes of AMP on humanoid-imitate (walk) make the humanoid stay up longer.

Slow (120 iterations, ~490k env steps, about 3 minutes on 2 idle cores):
``pytest -m slow tests/learning/test_humanoid_walk.py -s``. The budget is in iterations, not
seconds, so that a loaded machine makes the test slower, not different.

Measured (seed 0, 2026-12-15, after the armature fix): episode length 30.8 over iterations
0-9 -> 55.1 over iterations 110-119; style reward 0.442 over iterations 20-39 (after the
discriminator's warm-up) -> 0.505 over the last 10. Before the fix (feet chattering) the same
test measured 21.9 -> 25.7 steps.
"""

import pytest
import torch
from iteration_stats import mean_of

from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer

ITERATIONS = 120


@pytest.mark.slow
def test_humanoid_walk_learns_to_stay_up():
    cfg = make_config("humanoid-imitate", seed=0)
    torch.set_num_threads(cfg.threads)  # one: the simulator steps on both cores
    trainer = Trainer(cfg)
    history = [trainer.iterate() for _ in range(ITERATIONS)]
    start_len, end_len = mean_of("episode/length", history[:10]), mean_of("episode/length", history[-10:])
    # The style reward's start is taken after the discriminator's warm-up (iterations 20-39): before
    # that it scores an untrained discriminator, whose reward says nothing about the motion.
    start_style, end_style = mean_of("reward/style", history[20:40]), mean_of("reward/style", history[-10:])
    print(f"\nepisode length {start_len:.2f} -> {end_len:.2f}; style reward {start_style:.3f} -> {end_style:.3f}")
    # Noise: a mean over 10 iterations of ~150 finished episodes each moves by ~0.2 steps.
    assert end_len >= start_len + 10.0
    assert end_style >= start_style + 0.02
