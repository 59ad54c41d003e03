"""The multi-style confusion and distances judge only windows of the policy's own frames, never a reset's refill."""

from __future__ import annotations

import math

import torch

from ampkit.envs.toy_multistyle import ToyMultiStyleConfig, ToyMultiStyleEnv
from ampkit.envs.toy_style import ToyStyleConfig
from ampkit.eval.multistyle import multi_style_metrics


class Still:
    """Acts 0."""

    def __init__(self, action_dim: int) -> None:
        self.action_dim = action_dim

    def act(self, obs, deterministic=True):
        return torch.zeros(obs.shape[0], self.action_dim), None, None


class Recorded:
    """The real toy env, passed through, with each step's ``dones`` kept."""

    def __init__(self, env: ToyMultiStyleEnv) -> None:
        self.env, self.dones = env, []

    def __getattr__(self, name):
        return getattr(self.env, name)

    def step(self, actions):
        out = self.env.step(actions)
        self.dones.append(out[2].clone())
        return out


def judged(dones: list[torch.Tensor], steps: int, history: int) -> list[int]:
    """Per command, the windows of ``history`` policy frames: an episode of ``n`` steps (after the reset that
    refilled the history from a clip) holds ``max(0, n - history + 1)`` of them."""
    counts = []
    for s in range(len(dones) // steps):
        d = torch.stack(dones[s * steps : (s + 1) * steps]).T  # [N, steps]
        total = 0
        for row in d.tolist():
            ends = [t + 1 for t, x in enumerate(row) if x] + ([steps] if not row[-1] else [])
            starts = [0] + [e for e in ends[:-1]]
            total += sum(max(0, e - b - history + 1) for b, e in zip(starts, ends, strict=True))
        counts.append(total)
    return counts


def test_windows_after_a_reset_are_left_out():
    # 4-step episodes (clocks staggered at the reset), windows of 2 frames: a reset refills both frames from a
    # reference clip, so an episode's first window holds a reference frame and reads as the commanded style
    env = Recorded(ToyMultiStyleEnv(8, 0, ToyMultiStyleConfig(base=ToyStyleConfig(max_episode_length=4))))
    out = multi_style_metrics(Still(env.action_dim), env, steps=12, reference_windows=200)
    assert sum(int(d.sum()) for d in env.dones) >= 8 * 2 * 2  # at least two resets per env and command
    assert out["style_windows"] == judged(env.dones, 12, history=2)
    assert all(n < 8 * 12 for n in out["style_windows"])  # fewer than the windows stepped
    one = Recorded(ToyMultiStyleEnv(8, 0, ToyMultiStyleConfig(base=ToyStyleConfig(max_episode_length=4, history=1))))
    assert multi_style_metrics(Still(one.action_dim), one, steps=12, reference_windows=200)["style_windows"] == [96, 96]


def test_a_command_that_leaves_no_window_has_no_distance_and_no_accuracy():
    env = ToyMultiStyleEnv(4, 0, ToyMultiStyleConfig(base=ToyStyleConfig(history=2)))
    out = multi_style_metrics(Still(env.action_dim), env, steps=1, reference_windows=200)  # 1 step: no whole window
    assert out["style_windows"] == [0, 0] and math.isnan(out["style_accuracy"])
    assert all(math.isnan(d) for row in out["style_distance_matrix"] for d in row)
