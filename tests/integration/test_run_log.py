"""The training log across kills and full disks (issue 18): it resumes without repeated or cut lines."""

import json
import os
import sys

import pytest

from ampkit.atomic import RunWriteError
from ampkit.train.logging import RunLogger, trim_metrics
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer

PER_IT = 16 * 16
SMALL = {"num_envs": 16, "rollout_steps": 16, "ppo.epochs": 1, "ppo.minibatches": 2}


def _steps(path):
    return [json.loads(line)["step"] for line in path.read_text().splitlines()]


def test_trim_keeps_whole_lines_up_to_the_checkpoint_step(tmp_path):
    p = tmp_path / "metrics.jsonl"
    p.write_text('{"step": 256, "a": 1}\n{"step": 512, "a": 2}\nnot json\n{"step": 768, "a": 3}\n{"step": 1024, "a"')
    assert trim_metrics(p, 512) == 3  # the garbled line, the line after the checkpoint and the cut last line
    assert p.read_text() == '{"step": 256, "a": 1}\n{"step": 512, "a": 2}\n'
    assert trim_metrics(p, 512) == 0 and trim_metrics(tmp_path / "absent.jsonl", 5) == 0


def test_a_resumed_run_logs_each_step_once_after_a_kill_between_checkpoints(tmp_path):
    run = tmp_path / "run"
    Trainer(make_config("toy-style", steps=4 * PER_IT, seed=1, checkpoint_every=2, **SMALL), run).train(progress=False)
    # what a kill after iteration 5's log line and midway through iteration 6's would leave behind
    with (run / "metrics.jsonl").open("a") as f:
        f.write(json.dumps({"step": 5 * PER_IT, "reward/task": 0.0}) + "\n" + '{"step": 1536, "rew')
    trainer = Trainer.resume(run, total_steps=8 * PER_IT)
    assert trainer.steps == 4 * PER_IT
    trainer.train(progress=False)
    assert _steps(run / "metrics.jsonl") == [PER_IT * k for k in range(1, 9)]
    info = json.loads((run / "run_info.json").read_text())  # the first start's record, and this one beside it
    assert [r["step"] for r in info["resumed"]] == [4 * PER_IT] and info["config"]["total_steps"] == 8 * PER_IT


def test_a_fresh_run_where_an_earlier_one_logged_keeps_only_its_own_lines_and_snapshots(tmp_path):
    # an earlier run killed before its first checkpoint, or one whose checkpoint was deleted by hand
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "metrics.jsonl").write_text('{"step": 256, "old": 1}\n{"step": 512, "old": 2}\n')
    old = [run / "checkpoints" / f"step_{s:012d}.pt" for s in (900_000, 950_000, 1_000_000)]
    for p in old:
        p.write_bytes(b"an earlier run's snapshot")
    cfg = make_config("toy-style", steps=2 * PER_IT, seed=1, checkpoint_every=1, keep_checkpoints=3, **SMALL)
    Trainer(cfg, run).train(progress=False)
    lines = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in lines] == [PER_IT, 2 * PER_IT] and not any("old" in r for r in lines)
    # the earlier run's later-numbered snapshots would have outranked (and deleted) this run's
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["step_000000000256.pt", "step_000000000512.pt"]


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (Linux)")
def test_a_full_disk_while_logging_is_a_clear_error(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.jsonl").symlink_to("/dev/full")  # every write to it fails with ENOSPC, as on a full disk
    with RunLogger(run, 100, progress=False) as log, pytest.raises(RunWriteError) as e:
        log.log(1, {"reward/task": 0.5})
    msg = str(e.value)
    assert msg.startswith(f"{run / 'metrics.jsonl'}: could not append to the training log (ENOSPC")
    assert "the disk is full" in msg and "ampkit train --resume" in msg


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/dev/full")
def test_the_trainer_reports_a_full_disk_in_its_log_without_a_traceback(tmp_path, capsys):
    from ampkit import cli

    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.jsonl").symlink_to("/dev/full")
    args = ["--env", "toy-style", "--steps", str(2 * PER_IT), "--run-dir", str(run), "--no-progress"]
    assert cli.main(["train", *args, "--set", "num_envs=16", "--set", "rollout_steps=16"]) == 2
    err = capsys.readouterr().err
    assert "could not append to the training log (ENOSPC" in err and "Traceback" not in err
