"""benchmarks/quadruped_tradeoff.py's reading of a sweep, and machine.stolen_share, on hand numbers."""

import math

import pytest

from bench_modules import benchmark_module

trade = benchmark_module("quadruped_tradeoff")
machine = benchmark_module("machine")

ROWS = [  # one per weight: the task falls and the style distance shrinks as w grows
    {"w_style": 0.1, "task_return": 10.0, "style_distance": 100.0},
    {"w_style": 0.5, "task_return": 8.0, "style_distance": 20.0},
    {"w_style": 0.9, "task_return": 2.0, "style_distance": 10.0},
]


def test_balanced_weight_sums_the_scaled_task_and_fidelity():
    # task scaled (10, 8, 2) -> (1, 0.75, 0); fidelity -(100, 20, 10) -> (0, 8/9, 1); sums 1, 1.639, 1
    assert trade.balanced_weight(ROWS) == 0.5
    # a task that barely moves: fidelity decides
    flat = [{**r, "task_return": 5.0} for r in ROWS]
    assert trade.balanced_weight(flat) == 0.9


def test_cost_trends_are_spearman_rank_correlations():
    trials = [{"w_style": w, "safety/torque": float(t), "fall_rate": 0.0}
              for w, t in zip((0.1, 0.1, 0.5, 0.5, 0.9, 0.9), range(1, 7), strict=True)]  # fmt: skip
    trends = trade.cost_trends(trials)
    # ranks of w (1.5, 1.5, 3.5, 3.5, 5.5, 5.5) against 1..6: 16 / sqrt(16 * 17.5); a constant fall rate is left out
    assert set(trends) == {"safety/torque"}
    assert trends["safety/torque"][0] == pytest.approx(16 / math.sqrt(16 * 17.5), abs=1e-12)
    lines = trade.reading(ROWS, trials)
    assert "balanced (task return + style fidelity, each scaled 0-1 over the weights) at **0.5**" in lines[0]
    assert "Best task return at w_style 0.1; most faithful style (smallest style distance) at 0.9" in lines[0]
    assert lines[1].startswith("- safety/torque rises with the style weight: Spearman rho +0.96 over 6 trials")
    # falls at both ends of the weights only: ranks centred (2, -1, -1, -1, -1, 2) against (-2, -2, 0, 0, 2, 2)
    ends = [{**t, "fall_rate": f} for t, f in zip(trials, (1.0, 0.0, 0.0, 0.0, 0.0, 1.0), strict=True)]
    assert trade.cost_trends(ends)["fall_rate"][0] == pytest.approx(0.0, abs=1e-12)
    said = "- fall_rate does not move with the style weight: Spearman rho +0.00 over 6 trials (p = 1.00)."
    assert said in trade.reading(ROWS, ends)


def _speed_trials(torques):
    speeds = (0.58, 0.62, 0.49, 0.30, 0.25, 0.35, 0.06, 0.15)
    weights = (0.1, 0.1, 0.3, 0.3, 0.5, 0.5, 0.9, 0.9)
    return [{"w_style": w, "task/speed_along": v, "safety/torque": t, "fall_rate": 0.0}
            for w, v, t in zip(weights, speeds, torques, strict=True)]  # fmt: skip


def test_speed_adjusted_trend_recovers_an_exact_plane():
    # torque = 900 + 800 speed - 200 w exactly: at equal speed, -200 per unit weight (-20 per +0.1)
    trials = _speed_trials([900 + 800 * t_v - 200 * t_w for t_w, t_v in
                            zip((0.1, 0.1, 0.3, 0.3, 0.5, 0.5, 0.9, 0.9),
                                (0.58, 0.62, 0.49, 0.30, 0.25, 0.35, 0.06, 0.15), strict=True)])  # fmt: skip
    trends = trade.speed_adjusted_trends(trials)
    assert set(trends) == {"safety/torque"}  # a cost that never varies (fall_rate) is left out
    b, se, _ = trends["safety/torque"]
    assert b == pytest.approx(-200.0, abs=1e-8)
    assert se == pytest.approx(0.0, abs=1e-8)


def test_speed_adjusted_trend_matches_partial_regression_by_scipy_linregress():
    from scipy.stats import linregress
    from scipy.stats import t as t_dist

    torques = [1370.0, 1420.0, 1460.0, 1100.0, 927.0, 1010.0, 913.0, 980.0]
    trials = _speed_trials(torques)
    b, se, p = trade.speed_adjusted_trends(trials)["safety/torque"]
    # Frisch-Waugh-Lovell: the weight's slope is the slope between the residuals of torque and of weight,
    # each regressed on speed; linregress's error uses n - 2 degrees of freedom, the full fit n - 3
    v = [t["task/speed_along"] for t in trials]
    w = [t["w_style"] for t in trials]

    def resid(y):
        f = linregress(v, y)
        return [yi - f.intercept - f.slope * vi for yi, vi in zip(y, v, strict=True)]

    fit = linregress(resid(w), resid(torques))
    assert b == pytest.approx(fit.slope, rel=1e-9)
    assert se == pytest.approx(fit.stderr * math.sqrt(6 / 5), rel=1e-9)
    # two-sided, t with 8 trials - 3 coefficients = 5 degrees of freedom
    assert p == pytest.approx(2 * t_dist.sf(abs(b / se), 5), rel=1e-9)
    lines = trade.speed_adjusted_lines(trials)
    assert lines[0].startswith("- At equal speed along the heading (least squares of each cost on speed and weight "
                               "over 8 trials; speed and weight correlate at Pearson r -0.9")  # fmt: skip
    assert lines[1].startswith(f"  - safety/torque: {b / 10:+.3g} ± {se / 10:.3g} per +0.1 of style weight")


def test_speed_adjusted_trend_needs_every_trials_speed_and_spread():
    trials = _speed_trials([1.0] * 8)
    assert trade.speed_adjusted_trends([{k: v for k, v in t.items() if k != "task/speed_along"} for t in trials]) == {}
    same = [{**t, "task/speed_along": 0.2 + t["w_style"]} for t in trials]  # speed a line in w: not separable
    assert trade.speed_adjusted_trends(same) == {}
    assert trade.speed_adjusted_lines(same) == []


def test_stolen_share_is_the_steal_counter_over_all_time():
    before = [10, 0, 10, 70, 0, 0, 0, 10, 0, 0]
    after = [20, 0, 20, 100, 0, 0, 0, 60, 0, 0]  # 100 ticks in all, 50 of them stolen
    assert machine.stolen_share(before, after) == 0.5
    assert math.isnan(machine.stolen_share([], after))
    assert len(machine.cpu_times()) >= 8  # Linux: user ... steal


def test_machine_line_names_the_model_both_loads_and_the_stolen_share(monkeypatch):
    before = [10, 0, 10, 70, 0, 0, 0, 10, 0, 0]
    monkeypatch.setattr(machine, "cpu_times", lambda: [20, 0, 20, 100, 0, 0, 0, 60, 0, 0])  # 50 of 100 stolen
    monkeypatch.setattr(machine, "uptime", lambda: "22:00:00 up 1:00, load average: 2.00, 1.50, 1.00")
    monkeypatch.setattr(machine, "lscpu_model", lambda: "AMD EPYC")
    monkeypatch.setattr(machine.os, "cpu_count", lambda: 2)
    line = machine.machine_line("21:00:00 up 0:00, load average: 0.10, 0.20, 0.30", before)
    assert line == (
        "Machine: AMD EPYC, 2 cores; `uptime` before: 21:00:00 up 0:00, load average: 0.10, 0.20, 0.30; "
        "after: 22:00:00 up 1:00, load average: 2.00, 1.50, 1.00; the hypervisor took 50.0% of the CPU time "
        "in between  "
    )
    assert "took unknown of" in machine.machine_line("x", [])


def test_command_line_is_the_argv_to_paste_into_a_shell(monkeypatch):
    argv = ["/abs/path/benchmarks/humanoid_multistyle.py", "--minutes", "120", "--label", "2 h budget"]
    monkeypatch.setattr(machine.sys, "argv", argv)
    assert machine.command_line() == (
        ".venv/bin/python benchmarks/humanoid_multistyle.py --minutes 120 --label '2 h budget'"
    )


def test_trials_run_seed_by_seed_in_the_given_order(tmp_path):
    from ampkit.train.sweep import plan_trials

    specs = plan_trials("quadruped-robust", [0.1, 0.9, 0.5], [0, 1], 4096, tmp_path)  # weight by weight
    order = [sp.run_dir.name for sp in trade.seed_major(specs)]
    assert order == ["w0.10_s0", "w0.90_s0", "w0.50_s0", "w0.10_s1", "w0.90_s1", "w0.50_s1"]


def test_kept_trials_go_back_into_a_fresh_out_dir_and_are_not_overwritten(tmp_path):
    from ampkit.train.sweep import TRIAL_FILE, plan_trials

    out, keep = tmp_path / "runs", tmp_path / "keep"
    a, b = plan_trials("quadruped-robust", [0.1, 0.9], [0, 1], 4096, out)[:2]  # w0.10_s0, w0.10_s1
    a.run_dir.mkdir(parents=True)
    (a.run_dir / TRIAL_FILE).write_text('{"row": "a"}')
    assert trade.keep_trial(a, keep) == keep / "w0.10_s0" / TRIAL_FILE
    (b.run_dir).mkdir()
    (b.run_dir / TRIAL_FILE).write_text('{"row": "b, run here"}')
    (keep / "w0.10_s1").mkdir()
    (keep / "w0.10_s1" / TRIAL_FILE).write_text('{"row": "b, kept"}')
    (a.run_dir / TRIAL_FILE).unlink()  # a fresh checkout: the run is gone, the kept copy is not
    assert trade.restore_kept([a, b], keep) == ["w0.10_s0"]
    assert (a.run_dir / TRIAL_FILE).read_text() == '{"row": "a"}'
    assert (b.run_dir / TRIAL_FILE).read_text() == '{"row": "b, run here"}'  # the run dir's own record wins
    # an extension interrupted mid-way: its 4M record set aside, no trial.json yet; the kept 4M copy stays out
    (a.run_dir / TRIAL_FILE).rename(a.run_dir / "trial_4096.json")
    assert trade.restore_kept([a, b], keep) == [] and not (a.run_dir / TRIAL_FILE).exists()


def test_an_extended_trial_keeps_its_shorter_records_under_their_budget(tmp_path):
    import json

    from ampkit.train.sweep import TRIAL_FILE, plan_trials

    keep = tmp_path / "keep"
    (sp,) = plan_trials("quadruped-robust", [0.1], [0, 1], 8192, tmp_path / "runs", extend=True)[:1]
    d = keep / sp.run_dir.name
    d.mkdir(parents=True)
    (d / TRIAL_FILE).write_text(json.dumps({"trial": {"total_steps": 4096}, "row": {"is": "short"}}))
    (d / "curve.json").write_text('"short curve"')
    assert trade.keep_shorter(sp, keep) == [d / "trial_4096.json", d / "curve_4096.json"]
    assert sorted(p.name for p in d.iterdir()) == ["curve_4096.json", "trial_4096.json"]
    assert json.loads((d / "trial_4096.json").read_text())["row"] == {"is": "short"}
    # A record of the same budget (or a larger one) is the trial's own: left where it is.
    (d / TRIAL_FILE).write_text(json.dumps({"trial": {"total_steps": 8192}, "row": {"is": "long"}}))
    assert trade.keep_shorter(sp, keep) == [] and (d / TRIAL_FILE).is_file()


def test_budget_lines_table_an_extended_trial_at_each_budget(tmp_path):
    import json

    from ampkit.train.sweep import TRIAL_FILE

    def record(path, steps, speed, ret):
        row = {"task/speed_along": speed, "task_return": ret, "style_distance": 1234.5, "safety/torque": 800.0}
        path.write_text(json.dumps({"trial": {"total_steps": steps}, "row": row}))

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    record(tmp_path / "a" / "trial_4000000.json", 4_000_000, 0.0644, 50.2)
    record(tmp_path / "a" / "trial_12000.json", 12_000, 0.01, 1.0)  # sorted by budget, not by name
    record(tmp_path / "a" / TRIAL_FILE, 8_000_000, 0.1, 61.0)
    record(tmp_path / "b" / TRIAL_FILE, 4_000_000, 0.5, 190.0)  # never extended: not in the table
    lines = trade.budget_lines(tmp_path, ["a", "b"])
    head = "| trial | env steps | task/speed_along | task_return | style_distance | safety/torque | reset_fall_rate |"
    assert lines[3] == head and lines[4] == "|---|---:|---:|---:|---:|---:|---:|"
    assert lines[5:8] == ["| a | 12,000 | 0.01 | 1 | 1.23e+03 | 800 | - |",
                          "| a | 4,000,000 | 0.0644 | 50.2 | 1.23e+03 | 800 | - |",
                          "| a | 8,000,000 | 0.1 | 61 | 1.23e+03 | 800 | - |"]  # fmt: skip
    assert len(lines) == 9 and trade.budget_lines(tmp_path, ["b"]) == []


def test_curve_summary_means_each_window_of_the_training_log(tmp_path):
    import json

    log = tmp_path / "metrics.jsonl"  # 10 iterations: reward/task = i, torque only on even ones
    rows = [{"step": i, "reward/task": float(i), "perf/steps_per_s": 100.0 * (i + 1),
             **({"safety/torque": 2.0 * i} if i % 2 == 0 else {})} for i in range(10)]  # fmt: skip
    log.write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    got = trade.curve_summary(log, windows=((0.0, 0.5), (0.5, 0.8), (0.8, 1.0)))
    assert got["iterations"] == 10
    assert got["means"]["reward/task"] == [2.0, 6.0, 8.5]  # mean(0..4), mean(5..7), mean(8, 9)
    assert got["means"]["safety/torque"] == [4.0, 12.0, 16.0]  # mean(0, 4, 8), mean(12), mean(16)
    assert math.isnan(got["means"]["reward/style"][0])
    assert got["steps_per_s"] == 550.0
    assert trade.keep_curve(tmp_path / "no_run", tmp_path / "keep") is None


def test_plateau_lines_name_the_trials_still_moving(tmp_path):
    import json

    def curve(name, task, more=None):
        (tmp_path / name).mkdir()
        # the style reward (the discriminator's judgement, +100% here) does not judge convergence
        means = {"reward/task": task, "episode/length": [100.0, 200.0, 201.0], "reward/style": [0.1, 0.2, 0.4]}
        means.update(more or {})
        (tmp_path / name / trade.CURVE_FILE).write_text(json.dumps({"means": means}))

    curve("w0.10_s0", [0.1, 0.50, 0.52])  # +4%: flat
    curve("w0.90_s0", [0.1, 0.40, 0.30])  # -25%: still moving
    # +12% of a speed that all but stands still (0.002 m/s, within the 0.02 m/s floor): flat; the
    # largest relative change is still named. +12% of a walking speed (0.06 m/s): moving.
    curve("w0.70_s0", [0.1, 0.50, 0.51], {"task/speed_along": [0.01, 0.017, 0.019]})
    curve("w0.30_s0", [0.1, 0.50, 0.51], {"task/speed_along": [0.3, 0.5, 0.56]})
    lines = trade.plateau_lines(tmp_path, ["w0.10_s0", "w0.90_s0", "w0.70_s0", "w0.30_s0", "w0.50_s0"])
    assert lines[0].endswith("largest change named): w0.10_s0 (reward/task +4%), w0.70_s0 (task/speed_along +12%).")
    assert "within 5% or within 0.02 (task/speed_along)" in lines[0]
    assert lines[1] == "- Still moving: w0.90_s0 (reward/task -25%), w0.30_s0 (task/speed_along +12%)."
    assert lines[2] == "- No kept training curve: w0.50_s0."
    # a log of 5 iterations: its 80-90% and 90-100% tenths are both the 5th row, so +0% says nothing
    (tmp_path / "w0.20_s0").mkdir()
    short = {"iterations": 5, "means": {"reward/task": [0.1, 0.5, 0.5], "episode/length": [1.0, 2.0, 2.0]}}
    (tmp_path / "w0.20_s0" / trade.CURVE_FILE).write_text(json.dumps(short))
    lines = trade.plateau_lines(tmp_path, ["w0.10_s0", "w0.20_s0"])
    assert "w0.20_s0" not in lines[0]
    assert lines[-1] == "- Too short a log to judge (under 20 iterations): w0.20_s0."


def test_partial_reports_the_kept_trials_without_training(tmp_path, monkeypatch):
    import datetime
    import json
    import sys

    sets = ["curriculum=none", "env_config.task.speed_range=0.5,1.0"]
    keep, results = tmp_path / "keep", tmp_path / "RESULTS.md"
    for w, task, dist, torque in ((0.1, 200.0, 3000.0, 1400.0), (0.9, 20.0, 60.0, 900.0)):
        trial = {"env": "quadruped-robust", "w_style": w, "seed": 0, "total_steps": 4096, "set": sets}
        row = {"w_style": w, "w_task": 1 - w, "seed": 0, "steps": 4096, "task_return": task, "style_distance": dist,
               "safety/torque": torque, "fall_rate": 0.0, "set": sets}  # fmt: skip
        (keep / f"w{w:.2f}_s0").mkdir(parents=True)
        (keep / f"w{w:.2f}_s0" / "trial.json").write_text(json.dumps({"trial": trial, "row": row}))
    argv = ["quadruped_tradeoff.py", "--values", "0.1,0.9,0.5", "--seeds", "0,1", "--steps", "4096", "--partial",
            "--out", str(tmp_path / "runs"), "--keep", str(keep), "--results", str(results)]  # fmt: skip
    monkeypatch.setattr(sys, "argv", argv)
    monkeypatch.chdir(tmp_path)
    trade.main()
    text = results.read_text()
    assert "partial: 2 of 6 trials" in text
    assert "Best task return at w_style 0.1; most faithful style (smallest style distance) at 0.9" in text
    assert "safety/torque falls with the style weight: Spearman rho -1.00 over 2 trials" in text
    assert not list((tmp_path / "runs").glob("*/checkpoint.pt"))
    plots = [p.name for p in (tmp_path / "figures").iterdir()]
    assert plots == [f"quadruped_tradeoff_{datetime.date.today()}_partial_2.png"]  # the trial count in the name
    monkeypatch.setattr(sys, "argv", [*argv[:-6], "--out", str(tmp_path / "empty"), "--keep", str(tmp_path / "none"),
                                      "--results", str(results)])  # fmt: skip
    with pytest.raises(SystemExit, match="no finished trial"):
        trade.main()
