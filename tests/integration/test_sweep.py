"""``ampkit sweep style-weight`` trains one run per weight and shows the trade-off."""

import json

import pytest

from ampkit.cli import main


def test_sweep_extremes_show_the_trade_off(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert (
        main(["sweep", "style-weight", "--values", "0.0,1.0", "--steps", "40000", "-o", str(out), "--no-progress"]) == 0
    )
    rows = json.loads((out / "sweep.json").read_text())["rows"]  # one per weight (here one seed each)
    assert [r["w_style"] for r in rows] == [0.0, 1.0] and [r["w_task"] for r in rows] == [1.0, 0.0]
    task_only, style_only = rows
    # All style: most faithful, but the goals are ignored; all task: the reverse. Measured (seeds 0-3):
    # style distance style-only / task-only 0.015, 0.010, 0.003, 0.004; the task-only policy earns the
    # full task return of 100 (100 steps at the capped reward 1), style-only -20 to 26.
    assert style_only["style_distance"] < 0.05 * task_only["style_distance"]
    assert task_only["task_return"] == pytest.approx(100.0, abs=1.0)
    assert style_only["task_return"] < 0.4 * task_only["task_return"]
    assert (out / "sweep.png").stat().st_size > 10_000 and "| w_style |" in (out / "sweep.md").read_text()
    assert (out / "w0.00" / "checkpoint.pt").is_file() and (out / "w1.00" / "checkpoint.pt").is_file()
    assert "sweep.png" in capsys.readouterr().out


@pytest.mark.parametrize("values, msg", [("0.5,x", "comma-separated numbers"), ("1.5", r"must lie in \[0, 1\]")])
def test_sweep_rejects_bad_values(tmp_path, capsys, values, msg):
    import re

    assert main(["sweep", "style-weight", "--values", values, "-o", str(tmp_path), "--no-progress"]) == 2
    assert re.search(msg, capsys.readouterr().err)


def test_sweep_on_a_robot_reports_pose_error_and_safety_terms(tmp_path, monkeypatch):
    from independent_metrics import episode_pose_error

    from ampkit.characters import get_character
    from ampkit.envs import get_env
    from ampkit.eval import character_eval
    from ampkit.train.sweep import run_sweep, write_sweep

    episodes = []  # the evaluation's deterministic episodes, kept to recompute its pose error
    run_episodes = character_eval.run_episodes

    def kept(*args):
        episodes.extend(out := run_episodes(*args))
        return out

    monkeypatch.setattr(character_eval, "run_episodes", kept)
    rows = run_sweep("quadruped-robust", [0.45], steps=4096, seed=0, out_dir=tmp_path, progress=False)
    (row,) = rows
    # 2 phases + 2 RSI starts of the one clip, 10 s each: the row's pose error is their mean, recomputed
    # here from the episodes' body positions by plain numpy (heading frames, DTW).
    assert len(episodes) == 4 and [len(ep.policy.root_pos) for ep in episodes] == [301] * 4
    offset = get_character(episodes[0].character).heading_offset
    errors = [episode_pose_error(ep.policy.as_dict(), ep.reference.as_dict(), offset) for ep in episodes]
    assert row["pose_error_dtw"] == pytest.approx(sum(errors) / 4, rel=1e-9)
    # The safety reward is minus the weighted sum of its terms, step by step, so also in the means.
    w = get_env("quadruped-robust").env_config.safety
    terms = ("torque", "action_rate", "foot_impact", "stumble", "foot_clearance")
    assert row["safety/torque"] > 0.0
    assert row["safety/reward"] == pytest.approx(-sum(getattr(w, k) * row[f"safety/{k}"] for k in terms), rel=1e-5)
    write_sweep(rows, tmp_path)
    head = (tmp_path / "sweep.md").read_text().splitlines()[0]
    assert "pose_error_dtw" in head and "safety/torque" in head and "safety/foot_impact" in head


def test_sweep_set_changes_every_trial_and_its_evaluation(tmp_path, capsys):
    out = tmp_path / "sweep"
    base = ["sweep", "style-weight", "--values", "0.0", "--steps", "2048", "-o", str(out), "--no-progress"]
    # A 40-step time limit (the toy's own is 100) and goals that can never be strayed from: every
    # evaluation episode lasts exactly 40 steps, if the evaluation uses the changed environment.
    sets = ["env_config.max_episode_length=40", "env_config.max_goal_distance=1000"]
    assert main([*base, *(a for s in sets for a in ("--set", s))]) == 0
    (row,) = json.loads((out / "sweep.json").read_text())["trials"]
    assert row["episode_length"] == 40.0 and row["fall_rate"] == 0.0 and row["set"] == sets
    assert (
        "`--set env_config.max_episode_length=40` `--set env_config.max_goal_distance=1000`"
        in (out / "sweep.md").read_text()
    )
    capsys.readouterr()
    # Another --set into the same -o: neither the finished trial nor (once its trial.json is gone)
    # its checkpoint is taken for the new one.
    other = ["--set", "env_config.max_episode_length=50", "--set", sets[1]]
    assert main([*base, *other]) == 2
    assert "holds a trial finished with set" in capsys.readouterr().err
    (out / "w0.00" / "trial.json").unlink()
    assert main([*base, *other]) == 2
    assert "env_config.max_episode_length 40 (now 50)" in capsys.readouterr().err
    # Nor with no --set at all: the checkpoint's config differs from the recipe's in what its --set changed.
    assert main(base) == 2
    err = capsys.readouterr().err
    assert "env_config.max_episode_length 40 (now 100)" in err and "env_config.max_goal_distance 1000.0" in err


def test_sweep_set_may_not_name_what_the_sweep_sets(tmp_path, capsys):
    args = ["sweep", "style-weight", "--values", "0.5", "-o", str(tmp_path), "--no-progress"]
    args += ["--set", "amp.w_style=0.3"]
    assert main(args) == 2
    assert "the sweep sets amp.w_style per trial" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # nothing trained


def test_extend_trains_a_finished_trial_on_exactly(tmp_path, capsys):
    short, whole = tmp_path / "short", tmp_path / "whole"
    base = ["sweep", "style-weight", "--values", "0.5", "--no-progress"]
    # toy-style: 64 envs x 32 steps = 2048 steps an iteration; one iteration, then on to two.
    assert main([*base, "--steps", "2048", "-o", str(short)]) == 0
    first = json.loads((short / "w0.50" / "trial.json").read_text())
    assert first["trial"]["total_steps"] == 2048
    assert main([*base, "--steps", "4096", "-o", str(short)]) == 2  # a bigger budget without --extend
    assert "total_steps 2048 (now 4096) (--extend trains it on" in capsys.readouterr().err
    assert main([*base, "--steps", "4096", "-o", str(short), "--extend"]) == 0
    said = capsys.readouterr().out
    assert f"extending {(short / 'w0.50').absolute()} to 4096 steps" in said and "is now trial_2048.json" in said
    assert "resumed" in said and "at step 2048" in said  # from its checkpoint, not from scratch
    assert json.loads((short / "w0.50" / "trial_2048.json").read_text()) == first  # the shorter record kept
    assert main([*base, "--steps", "4096", "-o", str(whole)]) == 0  # the same trial trained 4096 at once
    extended, direct = (json.loads((d / "w0.50" / "trial.json").read_text()) for d in (short, whole))
    assert extended["row"]["steps"] == 4096 and extended == direct  # number for number
    # A kept 2048-step record in a fresh checkout (no checkpoint): extended from step 0, to the same numbers.
    fresh = tmp_path / "fresh" / "w0.50"
    fresh.mkdir(parents=True)
    (fresh / "trial.json").write_text(json.dumps(first))
    assert main([*base, "--steps", "4096", "-o", str(fresh.parent), "--extend"]) == 0
    said = capsys.readouterr().out
    assert "has no checkpoint.pt: training it from step 0" in said and "resumed" not in said
    assert json.loads((fresh / "trial.json").read_text()) == direct
    # --extend never shortens: a smaller budget than the record's is refused as before.
    assert main([*base, "--steps", "2048", "-o", str(short), "--extend"]) == 2
    assert "total_steps 4096 (now 2048); give another -o" in capsys.readouterr().err
