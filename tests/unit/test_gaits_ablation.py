"""benchmarks/gaits_ablation.py: a multi-style run against its --without twin, on hand-written evaluations."""

import json

import pytest

from bench_modules import benchmark_module

abl = benchmark_module("gaits_ablation")
NAN = float("nan")


def _style(pose, speed, fall, fpm, task_speed, ret):
    return {"pose_error_dtw": pose, "speed_ratio": speed, "fall_rate": fall, "falls_per_minute": fpm,
            "task_speed_ratio": task_speed, "rsi": {"task_reward_per_step": ret, "task_return": NAN}}  # fmt: skip


FULL = {
    "style_names": ["pace", "trot", "free"],
    "style_confusion": [[0.9, 0.1, 0.0], [0.2, 0.8, 0.0], [0.3, 0.7, 0.0]],
    "style_distance_matrix": [[40.0, 90.0, None], [80.0, 20.0, None], [70.0, 60.0, None]],
    "per_style": [
        _style(0.2, 0.5, 0.25, 1.0, 0.4, 80.0),
        _style(0.3, 0.9, 0.0, 0.0, 0.6, 90.0),
        _style(NAN, NAN, NAN, 2.5, 0.7, 120.0),
    ],  # fmt: skip
}
CUT = {
    "style_names": ["pace", "trot"],
    "style_confusion": [[0.95, 0.05], [0.2, 0.8]],
    "style_distance_matrix": [[50.0, 90.0], [80.0, 10.0]],
    "per_style": [_style(0.1, 0.4, 0.5, 1.0, 0.5, 70.0), _style(0.4, 0.9, 0.25, 3.0, 0.5, 95.0)],
}


def _rows(lines):
    return {tuple(c.strip() for c in ln.strip("|").split("|"))[:2]: [c.strip() for c in ln.strip("|").split("|")][2:]
            for ln in lines if ln.startswith("| ")}  # fmt: skip


def test_each_shared_style_says_where_the_full_run_does_better():
    lines = abl.ablation_lines(FULL, CUT, (1000, 1000))
    assert lines[0].endswith("(equal).")
    r = _rows(lines)
    assert r[("pace", "recognised as commanded")] == ["0.9", "0.95", "no"]  # higher is better: 0.9 < 0.95
    assert r[("pace", "style distance to its reference")] == ["40", "50", "yes"]  # lower is better
    assert r[("pace", "DTW pose error (m)")] == ["0.2", "0.1", "no"]
    assert r[("pace", "speed ratio")] == ["0.5", "0.4", "yes"]
    assert r[("pace", "fall rate (clip episodes)")] == ["0.25", "0.5", "yes"]
    assert r[("pace", "RSI falls per minute")] == ["1", "1", "same"]
    assert r[("pace", "task reward per step")] == ["80", "70", "yes"]
    assert r[("trot", "recognised as commanded")] == ["0.8", "0.8", "same"]
    assert r[("trot", "style distance to its reference")] == ["20", "10", "no"]
    assert r[("trot", "RSI falls per minute")] == ["0", "3", "yes"]
    assert r[("trot", "speed along heading / target")] == ["0.6", "0.5", "yes"]
    # the data-free style: its falls and task only, and the gait it looks most like (0.7 trot)
    assert r[("free", "RSI falls per minute")] == ["2.5"] and r[("free", "task reward per step")] == ["120"]
    assert r[("free", "looks most like (reference classifier)")] == ["trot (70%)"]
    assert ("free", "DTW pose error (m)") not in r


def test_unequal_budgets_are_named_and_a_non_twin_refused(tmp_path):
    assert abl.ablation_lines(FULL, CUT, (1000, 800))[0].endswith("(not equal: 0.80 of the full run's).")
    with pytest.raises(SystemExit, match="not a strict subset"):
        abl.ablation_lines(CUT, FULL, (1, 1))
    with pytest.raises(SystemExit, match="bench_metrics.jsonl: no training log"):
        abl.trained_steps(tmp_path)
    with pytest.raises(SystemExit, match="bench_eval.json: missing"):
        abl.load_eval(tmp_path)
    # distances standardised with different spread floors do not compare; the same floor is named
    with pytest.raises(SystemExit, match="spread to 0.05, the twin's to 0.0: not comparable"):
        abl.ablation_lines(FULL | {"style_distance_std_floor": 0.05}, CUT, (1, 1))
    assert abl.ablation_lines(FULL, CUT, (1, 1))[1].endswith("at least 0 (not raised: evaluated before 2026-12-23).")
    floored = abl.ablation_lines(FULL | {"style_distance_std_floor": 0.05}, CUT | {"style_distance_std_floor": 0.05},
                                 (1, 1))  # fmt: skip
    assert floored[1].endswith("raised to at least 0.05 (rad, m, m/s, rad/s).")
    # clip episodes under the clip's own goal against ones under the training goals (before 2026-12-24) do not either
    with pytest.raises(SystemExit, match="had 'clip' goals, the twin's 'task': not comparable"):
        abl.ablation_lines(FULL | {"eval_goal": "clip"}, CUT, (1, 1))
    assert abl.ablation_lines(FULL | {"eval_goal": "clip"}, CUT | {"eval_goal": "clip"}, (1, 1))[0].endswith("(equal).")
    (tmp_path / "bench_metrics.jsonl").write_text(json.dumps({"step": 4096}) + "\n" + json.dumps({"step": 8192}) + "\n")
    assert abl.trained_steps(tmp_path) == 8192


def test_kept_copies_stand_in_for_the_runs(tmp_path, monkeypatch):
    """main() copies both evaluations with their env steps under --keep; a second call on the copies alone
    (no training logs, as in a fresh checkout) writes the same table."""
    for name, ev, steps in (("full", FULL, 12288), ("cut", CUT, 12288)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "bench_eval.json").write_text(json.dumps(ev))
        rows = json.dumps({"step": 4096}) + "\n" + json.dumps({"step": steps})
        (tmp_path / name / "bench_metrics.jsonl").write_text(rows)
    keep, out = tmp_path / "kept", tmp_path / "out.md"
    args = ["--full", str(tmp_path / "full"), "--without", str(tmp_path / "cut"), "--keep", str(keep)]
    monkeypatch.setattr("sys.argv", ["gaits_ablation.py", *args, "--out", str(out)])
    abl.main()
    assert json.loads((keep / "full" / "bench_eval.json").read_text())["trained_steps"] == 12288
    assert abl.trained_steps(keep / "cut") == 12288
    monkeypatch.setattr("sys.argv", ["gaits_ablation.py", "--full", str(keep / "full"), "--without", str(keep / "cut"),
                                     "--keep", str(keep), "--out", str(out)])  # fmt: skip
    abl.main()
    first, second = out.read_text().split("\n## ")[1:]
    table = [ln for ln in first.splitlines() if ln.startswith("| ")]
    assert table == [ln for ln in second.splitlines() if ln.startswith("| ")] and len(table) == 1 + 2 * 8 + 1 + 4
    assert "Full run: 12,288 env steps" in first and "(equal)." in second


def test_the_figure_draws_each_metric_with_and_without():
    fig = abl.ablation_figure(FULL, CUT, "t")
    axes = fig.axes
    assert len(axes) == 8 and axes[0].get_title().startswith("recognised as commanded (higher")
    heights = [p.get_height() for p in axes[2].patches]  # DTW pose error: pace, trot with; pace, trot without
    assert heights == [0.2, 0.3, 0.1, 0.4]
    assert [p.get_height() for p in axes[0].patches] == [0.9, 0.8, 0.95, 0.8]  # the confusion diagonals
    assert [t.get_text() for t in axes[0].get_xticklabels()] == ["pace", "trot"]
