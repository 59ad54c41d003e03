"""Style-switch latency: the metric on hand-built label sequences, and ``switch_style`` on the real envs."""

from __future__ import annotations

import math

import torch

from ampkit.envs import make_env
from ampkit.eval.multistyle import switch_latencies, switch_latency


def test_latency_of_hand_built_sequences():
    # columns: recognised at once; a one-step blip then the run from step 4; never for 3 steps in a row; late
    seq = torch.tensor(
        [
            [1, 0, 1, 0],
            [1, 1, 0, 0],
            [1, 0, 1, 0],
            [1, 0, 0, 0],
            [1, 1, 1, 0],
            [1, 1, 0, 0],
            [1, 1, 1, 1],
            [1, 1, 0, 1],
            [1, 0, 1, 1],
        ]
    )
    lat = switch_latency(seq, new_style=1, dt=0.1, hold=3)
    assert lat[:2].tolist() == [0.0, 0.4]  # step 0; steps 4, 5, 6 (the blip at step 1 is too short)
    assert math.isinf(lat[2])
    assert abs(lat[3] - 0.6) < 1e-12
    assert math.isinf(switch_latency(seq[:2], 1, 0.1, hold=3)[0])  # fewer steps than the hold


def test_switch_style_commands_the_new_style_and_its_speed_at_once():
    env = make_env("humanoid-multistyle", 8, 0, threads=1)
    obs = env.reset()
    names = list(env.style_names)
    run = names.index("run")
    new = env.switch_style(run, obs)
    s = env.num_styles
    assert (new[:, -s:].argmax(1) == run).all()
    assert torch.equal(new[:, : env.frame_dim], obs[:, : env.frame_dim])  # the character's own part unchanged
    lo, hi = env.style_speeds[run].tolist()
    assert (lo, hi) == (2.5, 4.5)  # the run clip's range (humanoid-multistyle)
    assert ((env.task.target_speed >= lo) & (env.task.target_speed <= hi)).all()
    assert torch.equal(new[:, env.frame_dim + 2], env.task.target_speed)  # heading: the speed is in the obs
    obs2, _, _, extras = env.step(torch.zeros(8, env.action_dim))
    assert (extras["style_ids"] == run).all() and (obs2[:, -s:].argmax(1) == run).all()


def test_switch_latencies_run_every_ordered_pair_on_the_toy():
    env = make_env("toy-multistyle", 16, 0)

    class Still:  # a fixed policy: the toy's motion then follows the physics alone
        def act(self, obs, deterministic=True):
            a = torch.zeros(obs.shape[0], env.action_dim)
            return a, None, None

    out = switch_latencies(Still(), env, before=5, after=20, hold=3, reference_windows=500)
    pairs = sorted(out["switch_latency"])
    styles = [s for s in range(env.num_styles) if env.has_data[s]]
    assert len(pairs) == len(styles) * (len(styles) - 1)
    assert all(len(v) == 16 for v in out["switch_latency"].values())
    every = torch.tensor([x for v in out["switch_latency"].values() for x in v])
    assert out["within_1s"] == float((every <= 1.0).double().mean())
