"""Style-switch latency: the metric on hand-built label sequences, and ``switch_style`` on the real envs."""

from __future__ import annotations

import math

import pytest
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
    # the end of step 0 (0.1 s after the switch); of step 4 (steps 4, 5, 6; the blip at step 1 is too short)
    assert lat[:2].tolist() == pytest.approx([0.1, 0.5], abs=1e-12)
    assert math.isinf(lat[2])
    assert abs(lat[3] - 0.7) < 1e-12  # steps 6, 7, 8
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
    # every ordered pair, the data-free style's included, counts falls after its switch
    assert len(out["switch_fall_rate"]) == env.num_styles * (env.num_styles - 1)
    assert out["switch_falls"] == pytest.approx(sum(out["switch_fall_rate"].values()) / len(out["switch_fall_rate"]))


class Zero:
    """A policy that always acts 0."""

    def act(self, obs, deterministic=True):
        return torch.zeros(obs.shape[0], 1), None, None


class ScriptedStyles:
    """Four envs, styles 0 and 1 with data (well apart), 2 data-free; env ``e`` falls ``e`` steps after a switch
    into style 2 (env 0 never), and times out at every step after a switch into style 1."""

    num_envs, num_styles, dt = 4, 3, 0.5
    style_names = ("a", "b", "free")

    def __init__(self):
        self.style, self.t = 0, 0

    def sample_reference_amp_obs_styles(self, n):
        g = torch.Generator().manual_seed(0)
        return {s: torch.randn(n, 2, generator=g) * 0.1 + 10.0 * s for s in (0, 1)}

    def force_style(self, s):
        self.style = 0 if s is None else s

    def reset(self):
        return torch.zeros(4, 1)

    def switch_style(self, s, obs):
        self.style, self.t = s, 0
        return obs

    def step(self, actions):
        self.t += 1
        amp = torch.full((4, 2), 10.0 * min(self.style, 1))  # looks like style 0 or 1 at once; free like 0
        falls = torch.tensor([self.style == 2 and e > 0 and self.t == e for e in range(4)])
        time_outs = torch.full((4,), self.style == 1)
        return torch.zeros(4, 1), torch.zeros(4), falls | time_outs, {"amp_obs": amp, "time_outs": time_outs}


def test_switch_falls_count_each_env_once_and_not_its_time_outs():
    out = switch_latencies(Zero(), ScriptedStyles(), before=2, after=2, hold=1, reference_windows=50)
    # into free: envs 1 and 2 fall within 2 steps (env 3 at step 3, env 0 never); into b: time-outs only
    assert out["switch_fall_rate"] == {"a->b": 0.0, "a->free": 0.5, "b->a": 0.0, "b->free": 0.5, "free->a": 0.0,
                                       "free->b": 0.0}  # fmt: skip
    assert out["switch_falls"] == pytest.approx(1 / 6)
    # latencies only into styles with data, out of the data-free one too; recognised at the first window
    assert sorted(out["switch_latency"]) == ["a->b", "b->a", "free->a", "free->b"]
    assert all(v == [0.5] * 4 for v in out["switch_latency"].values())  # the end of the first step, dt = 0.5 s


class FallsThenLooksRight(ScriptedStyles):
    """Three envs, styles a and b with data (references, commands and switches as :class:`ScriptedStyles`).
    After a switch into b: env 0 looks like b at once; env 1 looks like a in its first step, falls in it, and
    its next episode looks like b (as a reset onto b's clip would); env 2 looks like a for two steps, then like
    b, and does not fall."""

    num_envs, num_styles, dt = 3, 2, 0.5
    style_names = ("a", "b")

    def reset(self):
        self.t = 0
        return torch.zeros(3, 1)

    def step(self, actions):
        self.t += 1
        b = self.style == 1
        looks_b = torch.tensor([b, b and self.t > 1, b and self.t > 2])
        amp = 10.0 * looks_b.double()[:, None].expand(3, 2).float()
        falls = torch.tensor([False, b and self.t == 1, False])
        return torch.zeros(3, 1), torch.zeros(3), falls, {"amp_obs": amp, "time_outs": torch.zeros(3, dtype=bool)}


def test_an_env_that_falls_before_it_is_recognised_is_never_recognised():
    out = switch_latencies(Zero(), FallsThenLooksRight(), before=2, after=4, hold=1, reference_windows=50)
    # env 1's windows after its fall are its next episode's: not judged, so it is never recognised
    assert out["switch_latency"]["a->b"] == [0.5, math.inf, 1.5]  # end of step 0; -; end of step 2
    assert out["switch_latency"]["b->a"] == [0.5, 0.5, 0.5]
    assert out["switch_fall_rate"] == {"a->b": pytest.approx(1 / 3), "b->a": 0.0}
    # six latencies [0.5, 0.5, 0.5, 0.5, 1.5, inf] by nearest rank: median the 3rd, 90th percentile the 6th
    assert out["latency_median"] == 0.5 and math.isinf(out["latency_p90"])
    assert out["within_1s"] == pytest.approx(4 / 6)
