"""Exact resume, checkpoints on Ctrl-C, snapshots kept, run info and the humanoid eval/record path."""

import json
import signal
import subprocess

import numpy as np
import pytest
import torch

from ampkit import cli
from ampkit.envs import make_env
from ampkit.motion.clip import load_clip
from ampkit.train.checkpoint import RUN_INFO_NAME, SNAPSHOT_DIR, load_checkpoint
from ampkit.train.recipes import make_config
from ampkit.train.trainer import Trainer


def _params(t):
    out = [p.detach().clone() for p in t.policy.parameters()]
    disc = t.prior.disc(0)
    out += [p.detach().clone() for p in disc.parameters()] + [disc.normalizer.mean.clone()]
    return out + [t.policy.obs_norm.mean.clone()]


def _assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert torch.equal(x, y)


def test_resume_equals_uninterrupted_toy(tmp_path):
    cfg = make_config("toy-style", steps=6 * 64 * 32, seed=3, checkpoint_every=3, keep_checkpoints=2)
    straight = Trainer(cfg)
    straight.train(progress=False)
    first = Trainer(make_config("toy-style", steps=3 * 64 * 32, seed=3, checkpoint_every=3), tmp_path / "run")
    first.train(progress=False)
    resumed = Trainer.resume(tmp_path / "run", total_steps=6 * 64 * 32)
    assert resumed.iteration == 3 and resumed.steps == 3 * 64 * 32
    resumed.train(progress=False)
    assert resumed.iteration == 6
    _assert_same(_params(straight), _params(resumed))
    # the interrupted run would differ if the replay buffer or RNG state were not restored
    assert not torch.equal(_params(first)[0], _params(resumed)[0])


def test_ctrl_c_checkpoints_and_snapshots_are_kept(tmp_path, monkeypatch):
    cfg = make_config("toy-style", steps=10 * 64 * 32, seed=0, checkpoint_every=1, keep_checkpoints=2)
    t = Trainer(cfg, tmp_path / "run")
    iterate = t.iterate

    def interrupted():
        out = iterate()
        if t.iteration == 4:
            signal.raise_signal(signal.SIGINT)  # as if the user pressed Ctrl-C during iteration 4
        return out

    monkeypatch.setattr(t, "iterate", interrupted)
    t.train(progress=False)
    assert t.iteration == 4
    _, state = load_checkpoint(tmp_path / "run")
    assert state["iteration"] == 4 and state["steps"] == 4 * 64 * 32
    snaps = sorted(p.name for p in (tmp_path / "run" / SNAPSHOT_DIR).iterdir())
    assert snaps == [f"step_{3 * 2048:012d}.pt", f"step_{4 * 2048:012d}.pt"]
    lines = (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(x)["step"] for x in lines] == [2048, 4096, 6144, 8192]
    info = json.loads((tmp_path / "run" / RUN_INFO_NAME).read_text())
    head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    assert info["git"]["commit"] == head and info["config"]["env"] == "toy-style"


def test_humanoid_eval_json_and_record_as_reference(tmp_path, capsys):
    from independent_metrics import episode_pose_error

    from ampkit.characters import get_character
    from ampkit.motion.library import MotionLibrary

    run = tmp_path / "h"
    args = ["--env", "humanoid-imitate", "--steps", "256", "--num-envs", "8", "--threads", "1", "--run-dir", str(run),
            "--no-progress"]  # fmt: skip
    assert cli.main(["train", *args]) == 0
    capsys.readouterr()
    rec = tmp_path / "rec.npz"
    # One deterministic episode, from the clip's start: the one --record writes.
    assert cli.main(["eval", str(run), "--json", "--steps", "150", "--num-envs", "4", "--seconds", "1",
                     "--phases", "1", "--rsi", "0", "--record", str(rec)]) == 0  # fmt: skip
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for k in ("pose_error_dtw", "fall_rate", "task_return", "style_distance", "episode_length"):
        assert isinstance(out[k], float)
    assert out["episodes"] == 1 and out["fall_rate"] in (0.0, 1.0) and out["fell_from_clip_start"] == out["fall_rate"]
    clip = load_clip(rec)
    assert clip.num_frames == 31 and clip.character.name == "humanoid" and abs(clip.fps - 30.0) < 1e-9
    # The eval's pose error, recomputed in numpy from the recorded motion against the walk clip over the
    # same 31 frame times (heading frames, DTW): the recording is the episode that was evaluated.
    lib = MotionLibrary(["humanoid3d_walk"])
    ref = lib.sample(torch.zeros(31, dtype=torch.long), torch.arange(31, dtype=torch.float64) * (1.0 / 30.0))
    with np.load(rec) as z:
        assert z["body_pos"].shape == (31, 15, 3)
        policy = {k: z[k] for k in ("body_pos", "root_pos", "root_rot")}
    want = episode_pose_error(policy, ref.as_dict(), get_character("humanoid").heading_offset)
    assert out["pose_error_dtw"] == pytest.approx(want, rel=1e-9)
    env = make_env("humanoid-imitate", 2, 0, clips=(str(rec),), threads=1)  # a recording serves as reference data
    assert env.sample_reference_amp_obs(3).shape == (3, env.amp_obs_dim)
