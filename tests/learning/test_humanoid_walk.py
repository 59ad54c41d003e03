"""End to end: a few minutes of AMP on humanoid-imitate (walk) make the humanoid stay up longer.

Slow (about 3.5 minutes on 2 cores): ``pytest -m slow tests/learning/test_humanoid_walk.py``.
"""

import time

import pytest
import torch

from ampkit.train.commands import make_config
from ampkit.train.trainer import Trainer

SECONDS = 180.0


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="measured (issue 6 follow-up): with the 256-env defaults (~2.1k env-steps/s on 2 idle cores) 180 s "
    "(~90 iterations, ~370k env steps) lengthen episodes only from ~21 (first iterations) to ~26 steps (< 1.3x), "
    "and the style reward falls (0.68 -> 0.32) as the discriminator learns; the humanoid does not yet learn to "
    "stay up in this budget",
)
def test_humanoid_walk_learns_to_stay_up():
    cfg = make_config("humanoid-imitate", seed=0)
    torch.set_num_threads(cfg.threads)  # one: the simulator steps on both cores
    trainer = Trainer(cfg)
    history = []
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < SECONDS:
        history.append(trainer.iterate())
    assert len(history) >= 20, f"only {len(history)} iterations in {SECONDS} s"

    def mean(key, rows):
        vals = [r[key] for r in rows if key in r]
        return sum(vals) / len(vals)

    start_len = mean("episode/length", history[:5])
    end_len = mean("episode/length", history[-5:])
    # the style reward right after the discriminator's first updates (iteration 0 scores an untrained one)
    start_style = mean("reward/style", history[1:6])
    end_style = mean("reward/style", history[-5:])
    print(f"episode length {start_len:.1f} -> {end_len:.1f}; style reward {start_style:.3f} -> {end_style:.3f}")
    assert end_len > 1.3 * start_len
    assert end_style > start_style
