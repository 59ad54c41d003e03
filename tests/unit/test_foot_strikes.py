"""benchmarks/foot_strikes.py: per-foot strikes of the walk clip against itself and a dragged foot, and the table."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from ampkit.motion.clip import load_clip
from ampkit.motion.library import MotionLibrary
from ampkit.state import BodyState
from bench_modules import benchmark_module

fs = benchmark_module("foot_strikes")
DT = 1.0 / 30.0


def test_the_walk_strikes_once_per_foot_per_loop_and_a_held_foot_never():
    clip = load_clip("humanoid3d_walk")
    lib = MotionLibrary([clip], dtype=torch.float64)
    t = torch.arange(301, dtype=torch.float64) * DT
    ref = lib.sample(torch.zeros(len(t), dtype=torch.long), t)
    skel = clip.character.skeleton()
    feet = (skel.body_index("right_ankle"), skel.body_index("left_ankle"))
    held = BodyState(**{k: v.clone() for k, v in ref.as_dict().items()})
    held.body_pos[:, feet[1], 2] = held.body_pos[:, feet[1], 2].min()
    r = fs.foot_rows([SimpleNamespace(policy=held, reference=ref, fps=30.0)], feet, DT)
    # 10 s of a 1.2666 s loop: about 7.9 strikes per foot, counted whole (7 or 8 in 10 s)
    assert r["clip"] == pytest.approx([1 / 1.2666, 1 / 1.2666], abs=0.11)
    assert r["policy"][0] == r["clip"][0] and r["policy"][1] == 0.0
    assert r["policy_swing"][1] == 0.0 and r["clip_swing"][0] == pytest.approx(0.205, abs=0.01)  # the ankles' 0.2 m
    assert abs(float(r["turn"])) < 5.0  # the walk goes straight along x
    # the joints move with the loop: a 1.2666 s period; 10 s resolve 0.1 Hz (the first or the second harmonic)
    assert min(abs(float(r["clip_hz"]) - k / 1.2666) for k in (1, 2)) < 0.11


def test_table_rows():
    rows = {"dog_pace": {"policy": np.array([3.2, 0.0]), "clip": np.array([1.6, 0.0]),
                         "policy_swing": np.array([0.083, 0.0]), "clip_swing": np.array([0.059, 0.01]),
                         "turn": np.asarray(412.4), "policy_hz": np.asarray(6.0),
                         "clip_hz": np.asarray(1.6)}}  # fmt: skip
    lines = fs.table(rows, ["toeFR", "toeRL"])
    assert lines[2] == "| dog_pace | toeFR | 3.20 | 1.60 | 2.00 | 8.3 / 5.9 |"
    assert lines[3] == "| dog_pace | toeRL | 0.00 | 0.00 | nan | 0.0 / 1.0 |"  # a foot the clip does not step with
    assert lines[4].endswith("(degrees, mean of |net turn|): dog_pace 412.")
    assert (
        lines[5]
        == "Dominant frequency of the joint angles (Hz, median over joints; policy / clip): dog_pace 6.00 / 1.60."
    )


def test_dominant_frequency_of_hand_sines():
    t = np.arange(300) / 30.0  # 10 s at 30 Hz: bins of 0.1 Hz
    x = np.stack((np.sin(2 * np.pi * 6.0 * t), 3 + np.sin(2 * np.pi * 1.6 * t) + 0.2 * np.sin(2 * np.pi * 6 * t)), -1)
    np.testing.assert_allclose(fs.dominant_hz(x, 1 / 30), [6.0, 1.6], atol=1e-9)


def test_travel_turn_counts_whole_circles_and_their_sense():
    t = np.linspace(0.0, 1.0, 301)
    circle = np.stack((np.cos(4 * np.pi * t), np.sin(4 * np.pi * t), 0 * t), -1)  # twice round, counter-clockwise
    # displacement over 10 of 300 frames: its direction turns with the tangent, 720 degrees less the 10 frames' 24
    assert fs.travel_turn(circle, 10) == pytest.approx(720 * 290 / 300, abs=0.5)
    assert fs.travel_turn(circle[::-1], 10) == pytest.approx(-720 * 290 / 300, abs=0.5)  # clockwise
    line = np.stack((t, 0.5 * t, 0 * t), -1)
    assert fs.travel_turn(line, 10) == pytest.approx(0.0, abs=1e-9)
