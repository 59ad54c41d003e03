"""``ampkit sweep style-weight --seeds ... --backend ray``: seeds with error bars, resumable trials, Ray Tune.

One sweep per backend (2 weights x 2 seeds of ``toy-style``, 2 PPO iterations each) into its own
directory, each with one trial killed after its first iteration beforehand; the tests read them.
"""

import contextlib
import io
import json
import re
import sys

import numpy as np
import pytest

from ampkit.cli import main
from ampkit.train.config import with_overrides
from ampkit.train.sweep import TrialSpec, run_trial, trial_config
from ampkit.train.trainer import Trainer

pytest.importorskip("ray.tune")

STEPS = 4096  # two PPO iterations of toy-style (64 environments x 32 steps each)
ARGS = ["sweep", "style-weight", "--env", "toy-style", "--values", "0.2,0.8", "--seeds", "0,1", "--steps", str(STEPS)]
TRIALS = ["w0.20_s0", "w0.20_s1", "w0.80_s0", "w0.80_s1"]
KILLED = {"ray": "w0.80_s1", "local": "w0.20_s0"}  # the trial each sweep finds half-trained


def killed_trial(out, name):
    """What a trial killed after its first iteration leaves: its own config, trained 2048 steps and saved."""
    w, seed = float(name[1:5]), int(name.split("_s")[1])
    cfg = trial_config(TrialSpec("toy-style", w, seed, STEPS, out / name))
    Trainer(with_overrides(cfg, {"total_steps": STEPS // 2}), out / name).train(progress=False)


def sweep(argv):
    """``ampkit`` in-process, without a Ray cluster address; (return code, stdout)."""
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(io.StringIO()) as out:
        mp.delenv("RAY_ADDRESS", raising=False)
        rc = main(argv)
    return rc, out.getvalue()


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    base = tmp_path_factory.mktemp("sweeps")
    runs = {}
    for backend in ("ray", "local"):
        out = base / backend
        killed_trial(out, KILLED[backend])
        rc, text = sweep([*ARGS, "-o", str(out), "--no-progress", "--backend", backend])
        assert rc == 0, text
        data = json.loads((out / "sweep.json").read_text())
        trials = dict(zip(TRIALS, data["trials"], strict=True))
        runs[backend] = {"out": out, "text": text, "data": data, "trials": trials}
    return runs


def test_ray_runs_every_trial_and_tables_mean_and_std(sweeps):
    run = sweeps["ray"]
    data, trials = run["data"], run["data"]["trials"]
    expected = [(w, s, STEPS) for w in (0.2, 0.8) for s in (0, 1)]
    assert [(t["w_style"], t["seed"], t["steps"]) for t in trials] == expected
    assert all((run["out"] / name / "trial.json").is_file() for name in TRIALS)
    assert any((run["out"] / "ray").iterdir())  # Tune's own files
    assert data["ddof"] == 1 and [r["w_style"] for r in data["rows"]] == [0.2, 0.8]
    md = (run["out"] / "sweep.md").read_text().splitlines()
    assert md[0].startswith("| w_style | seeds | style_distance | task_return |")
    for row, line in zip(data["rows"], md[2:], strict=True):
        assert row["seeds"] == [0, 1]
        for k in ("style_distance", "task_return", "task_reward_per_step", "episode_length"):
            values = np.array([t[k] for t in trials if t["w_style"] == row["w_style"]])
            assert row[k] == pytest.approx(values.mean(), abs=1e-12)
            assert row[f"{k}_std"] == pytest.approx(values.std(ddof=1), abs=1e-12)
        sd, sd_std = row["style_distance"], row["style_distance_std"]
        assert sd_std > 0.0  # the seeds differ: a spread to show
        assert f"| {row['w_style']:.3g} | 2 | {sd:.3g} ± {sd_std:.2g} |" in line
    # The weights act even at 4096 steps: measured style distance 10.4 and 15.3 at w 0.2 (seeds 0, 1),
    # 3.9 and 5.6 at w 0.8, so each seed's run at 0.8 is the more faithful by more than 2.5x.
    by = run["trials"]
    assert by["w0.80_s0"]["style_distance"] < 0.6 * by["w0.20_s0"]["style_distance"]
    assert by["w0.80_s1"]["style_distance"] < 0.6 * by["w0.20_s1"]["style_distance"]
    assert (run["out"] / "sweep.png").stat().st_size > 10_000


def test_both_backends_give_the_same_numbers(sweeps):
    ray_trials, local_trials = sweeps["ray"]["trials"], sweeps["local"]["trials"]
    # Neither side resumed these: one process (Ray's worker) against another (this one), the same seed,
    # weight and budget give bit-identical rows (measured: every number equal, not only to a tolerance).
    for name in ("w0.20_s1", "w0.80_s0"):
        assert ray_trials[name] == local_trials[name]
        assert np.isfinite(ray_trials[name]["style_distance"]) and ray_trials[name]["episodes"] > 0


@pytest.mark.parametrize("backend, other", [("ray", "local"), ("local", "ray")])
def test_a_killed_trial_resumes_exactly(sweeps, backend, other):
    name = KILLED[backend]
    run = sweeps[backend]
    assert re.search(rf"resumed \S*{name} at step {STEPS // 2}\b", run["text"]), run["text"]
    assert run["text"].count("resumed") == 1
    # Its row is that of the same trial run without interruption by the other backend, number for number.
    resumed, whole = run["trials"][name], sweeps[other]["trials"][name]
    assert resumed["steps"] == STEPS and resumed == whole


@pytest.mark.parametrize("backend", ["ray", "local"])
def test_a_rerun_reuses_finished_trials(sweeps, backend, capsys):
    out = sweeps[backend]["out"]
    mtimes = {n: (out / n / "trial.json").stat().st_mtime_ns for n in TRIALS}
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("RAY_ADDRESS", raising=False)
        assert main([*ARGS, "-o", str(out), "--no-progress", "--backend", backend]) == 0
    text = capsys.readouterr().out
    assert [n for n in TRIALS if f"reusing finished trial {n} " in text] == TRIALS and "resumed" not in text
    assert {n: (out / n / "trial.json").stat().st_mtime_ns for n in TRIALS} == mtimes
    assert json.loads((out / "sweep.json").read_text()) == sweeps[backend]["data"]
    # The trial function itself (what a Ray worker runs) reuses a finished trial the same way.
    lines = []
    row = run_trial(TrialSpec("toy-style", 0.2, 0, STEPS, out / "w0.20_s0"), progress=False, say=lines.append)
    assert row == sweeps[backend]["trials"]["w0.20_s0"] and lines == [f"reusing finished trial {out / 'w0.20_s0'} "
                                                                       "(trial.json)"]  # fmt: skip


def test_a_rerun_with_another_budget_is_refused(sweeps, capsys):
    out = sweeps["local"]["out"]
    argv = [*ARGS, "-o", str(out), "--no-progress"]
    argv[argv.index("--steps") + 1] = "2048"
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "-o/--out" in err and "total_steps 4096 (now 2048)" in err and "give another -o" in err


def test_a_bad_backend_is_a_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main([*ARGS, "-o", str(tmp_path), "--backend", "spark"])
    assert e.value.code == 2 and "--backend" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["sweep", "style-weight", "--help"])
    out = capsys.readouterr().out
    assert e.value.code == 0 and "--backend" in out and "local,ray" in out and "--seeds" in out


def test_without_ray_the_ray_backend_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    assert main([*ARGS, "-o", str(tmp_path), "--no-progress", "--backend", "ray"]) == 2
    err = capsys.readouterr().err
    assert "--backend ray" in err and "pip install 'ampkit[ray]'" in err
    assert not any(tmp_path.iterdir())  # nothing trained


@pytest.mark.parametrize(
    "flag, msg",
    [("0,x", "--seeds '0,x': expected comma-separated whole numbers"), ("0,0", "--seeds 0 (given twice)"),
     ("-1", "--seeds -1: a seed must be a whole number from 0")],
)  # fmt: skip
def test_bad_seeds_are_refused(tmp_path, capsys, flag, msg):
    argv = [*ARGS, "-o", str(tmp_path), "--no-progress"]
    argv[argv.index("--seeds") + 1] = flag
    assert main(argv) == 2 and msg in capsys.readouterr().err


def test_a_weight_given_twice_is_named_as_the_weight(tmp_path, capsys):
    from ampkit.errors import ConfigError
    from ampkit.train.sweep import plan_trials

    with pytest.raises(ConfigError, match=r"^--values 0.5 \(given twice\): both would train in"):
        plan_trials("toy-style", [0.5, 0.5], [0], 4096, tmp_path)
    with pytest.raises(ConfigError, match=r"^--seeds 1 \(given twice\)"):
        plan_trials("toy-style", [0.5], [1, 1], 4096, tmp_path)


def test_extend_trains_finished_trials_on_under_either_backend(sweeps, tmp_path):
    import shutil

    # The local sweep's finished w0.20_s0 (4096 steps), copied twice as a one-seed trial (-o/w0.20), is
    # trained on by one iteration under each backend.
    record = json.loads((sweeps["local"]["out"] / "w0.20_s0" / "trial.json").read_text())
    rows = {}
    for backend in ("ray", "local"):
        out = tmp_path / backend
        shutil.copytree(sweeps["local"]["out"] / "w0.20_s0", out / "w0.20")
        argv = [*ARGS, "-o", str(out), "--no-progress", "--backend", backend, "--extend"]
        argv[argv.index("--values") + 1], argv[argv.index("--seeds") + 1] = "0.2", "0"
        argv[argv.index("--steps") + 1] = str(STEPS + 2048)
        rc, text = sweep(argv)
        assert rc == 0, text
        assert re.search(rf"extending \S*w0.20 to {STEPS + 2048} steps", text), text
        assert re.search(rf"resumed \S*w0.20 at step {STEPS}\b", text), text
        assert json.loads((out / "w0.20" / "trial_4096.json").read_text()) == record
        rows[backend] = json.loads((out / "w0.20" / "trial.json").read_text())["row"]
    assert rows["ray"]["steps"] == STEPS + 2048 and rows["ray"] == rows["local"]
