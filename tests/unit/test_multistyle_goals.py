"""benchmarks/multistyle_goals.py: issue 16's per-style goals on a hand-written evaluation."""

import pytest

from bench_modules import benchmark_module

goals = benchmark_module("multistyle_goals")
INF, NAN = float("inf"), float("nan")


def _style(pose, speed, fall, fpm, task_speed):
    return {"pose_error_dtw": pose, "speed_ratio": speed, "fall_rate": fall, "falls_per_minute": fpm,
            "task_speed_ratio": task_speed}  # fmt: skip


EV = {
    "style_names": ["pace", "trot", "free"],
    "style_confusion": [[0.95, 0.05, 0.0], [0.11, 0.89, 0.0], [0.5, 0.5, 0.0]],
    "per_style": [
        _style(0.1, 1.10, 0.0, 0.0, 0.5),
        _style(0.2, 0.80, 0.25, 0.0, 0.9),
        _style(NAN, NAN, NAN, 0.0, 0.86),
    ],
    # into pace: 10 latencies 0.1..1.0 s (p90 by nearest rank: the 9th, ceil(0.9 * 10), 0.9 s); into trot: one
    # of five never recognised
    "switch_latency": {
        "trot->pace": [0.1, 0.2, 0.3, 0.4, 0.5],
        "free->pace": [0.6, 0.7, 0.8, 0.9, 1.0],
        "pace->trot": [0.1, 0.1, 0.1, INF],
        "free->trot": [0.2],
    },  # fmt: skip
}


def test_a_style_meeting_every_goal_and_one_missing_two():
    pace = goals.style_goals(EV, 0)
    assert pace == {"clip_falls": (0.0, True), "rsi_falls": (0.0, True), "recognised": (0.95, True),
                    "speed": (1.10, True), "switch_p90": (0.9, True)}  # fmt: skip
    trot = goals.style_goals(EV, 1)
    assert trot["clip_falls"] == (0.25, False) and trot["recognised"] == (0.89, False)  # 0.89 < 0.9
    assert trot["speed"] == (0.80, False)  # 20% slow, beyond 15%
    # sorted [0.1, 0.1, 0.1, 0.2, inf]: the 5th, ceil(0.9 * 5); a fifth never recognised is not 90% within 1 s
    assert trot["switch_p90"] == (INF, False)


def test_a_data_free_style_is_judged_on_its_task_and_falls_only():
    free = goals.style_goals(EV, 2)
    assert free["clip_falls"] == (None, True) and free["recognised"] == (None, True)
    assert free["switch_p90"] == (None, True)  # no timed switch into a data-free style
    assert free["speed"] == (0.86, True) and free["rsi_falls"] == (0.0, True)  # 0.86 is within 15% of 1
    lines = goals.goal_lines(EV)
    assert "| pace | 0 met | 0 met | 0.95 met | 1.1 met | 0.9 met | 5 of 5 |" in lines
    assert "| free | - | 0 met | - | 0.86 met | - | 2 of 2 |" in lines
    assert lines[-1] == "\n8 of 12 goals met.\n"  # pace 5, trot 1 (RSI falls), free 2


def test_a_data_free_style_held_goal_speed_replaces_its_speed_under_turning_goals():
    free = EV["per_style"][2] | {"held_speed_ratio": 0.84, "held_fall_rate": 0.25}
    held = {**EV, "per_style": [*EV["per_style"][:2], free]}
    assert goals.style_goals(held, 2)["speed"] == (0.84, False)  # 16% slow along a held goal; 0.86 under turning
    assert goals.style_goals(held, 2)["clip_falls"] == (0.25, False)  # its held-goal episodes fell: a goal of its own
    lines = goals.goal_lines(held)
    assert "target, goals held straight ahead), no falls" in lines[0] and "held straight" not in goals.goal_lines(EV)[0]
    assert "| free | 0.25 **not met** | 0 met | - | 0.84 **not met** | - | 1 of 3 |" in lines
    assert lines[-1] == "\n7 of 13 goals met.\n"


def test_the_switch_percentile_is_over_every_switch_into_the_style():
    assert goals.into_p90({"a->b": [3.0], "c->b": [1.0, 2.0], "b->a": [9.0]}, "b") == 3.0  # [1, 2, 3]: the 3rd
    # nine of ten within 0.2 s and one never: 90% are within the 9th value, so it stays finite
    assert goals.into_p90({"a->b": [0.2] * 9, "c->b": [INF]}, "b") == 0.2
    assert goals.into_p90({"a->b": [0.2] * 8, "c->b": [INF, INF]}, "b") == INF  # only 80% ever recognised


def test_a_speed_ratio_on_either_edge_of_15_percent_is_within_it():
    row = _style(0.1, 0.85, 0.0, 0.0, 0.5)
    assert goals.style_goals({**EV, "per_style": [row, *EV["per_style"][1:]]}, 0)["speed"] == (0.85, True)
    row = _style(0.1, 1.15, 0.0, 0.0, 0.5)
    assert goals.style_goals({**EV, "per_style": [row, *EV["per_style"][1:]]}, 0)["speed"] == (1.15, True)
    row = _style(0.1, 0.849, 0.0, 0.0, 0.5)
    assert goals.style_goals({**EV, "per_style": [row, *EV["per_style"][1:]]}, 0)["speed"] == (0.849, False)
    assert goals.into_p90({"a->b": [3.0]}, "free") is None


def test_runs_compared_goal_by_goal_with_their_counts():
    free = EV["per_style"][2] | {"held_speed_ratio": 0.84, "held_fall_rate": 0.25}
    held = {**EV, "per_style": [*EV["per_style"][:2], free]}
    lines = goals.compare_lines([("seed 0", EV), ("seed 1", held)])
    assert lines[0] == "| style | goal | seed 0 | seed 1 |"
    assert "| trot | recognised | 0.89 **not met** | 0.89 **not met** |" in lines
    # the data-free style has a fall goal in the run with held goals only, and never a recognition goal
    assert "| free | clip (data-free: held-goal) fall rate | - | 0.25 **not met** |" in lines
    assert "| free | speed | 0.86 met | 0.84 **not met** |" in lines
    assert not [ln for ln in lines if ln.startswith("| free | recognised") or ln.startswith("| free | switch")]
    assert lines[-1] == "| all | goals met | 8 of 12 | 7 of 13 |"  # free: 2 of 2, then 1 of 3; trot misses switch-in
    assert len(lines) == 2 + 5 + 5 + 3 + 1  # header, pace's five goals, trot's five, free's three, the counts
    other = {**EV, "style_names": ["walk", "run", "free"]}
    with pytest.raises(ValueError, match="the runs command different styles"):
        goals.compare_lines([("a", EV), ("b", other)])
