"""The bugs that the command-line fuzzer found (issue 18), kept as regressions: each ends in a clear message."""

from __future__ import annotations

import fuzz_cli_harness
import numpy as np
import pytest
from fuzz_cli_harness import (
    CHAR_RUN,
    NOTES,
    OUT,
    TOY_RUN,
    WALK_BVH,
    InputTooSlow,
    check_cli,
    run_cli,
)

from ampkit.errors import ConfigError


def ampkit_error(stubbed, argv: list[str]) -> str:
    """The one-line message of the ampkit error that ``ampkit argv`` ends in (return code 2)."""
    o = check_cli(argv)
    assert o.kind == "rc" and o.code == 2, (argv, o)
    return o.err.strip().splitlines()[-1]


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        # motion export/import/render: a huge or infinite --fps (or --seconds) reached int(floor(inf)): a raw
        # OverflowError ("cannot convert float infinity to integer"), "int too big to convert", numpy's "Maximum
        # allowed size exceeded", or a 20 s hang at --fps 1e7.
        (["motion", "export", "humanoid3d_walk", "-o", "{OUT}/a.npz", "--fps", "inf"],
         "--fps inf: clip humanoid3d_walk lasts 1.2666"),
        (["motion", "export", "humanoid3d_walk", "-o", "{OUT}/a.npz", "--fps", "1e7"], "1.27e+07 frames at that rate"),
        (["motion", "import", "{WALK}", "-o", "{OUT}/a.npz", "--fps", "1e300"], "1.27e+300 frames at that rate"),
        (["motion", "render", "humanoid3d_walk", "-o", "{OUT}/a.mp4", "--seconds", "inf"],
         "--fps 30: the video of humanoid3d_walk lasts inf s, inf frames at that rate"),
        # ... and a small one wrote a 1-frame .npz that ampkit's own reader then refused.
        (["motion", "export", "humanoid3d_walk", "-o", "{OUT}/a.npz", "--fps", "0.5"],
         "s, 1 frame(s) at that rate; it needs at least 2 (raise --fps to at least 0.79)"),
        # motion import --scale inf: a warning, then an .npz of NaN written (rc 0); --scale 1e300 values past 1e6.
        (["motion", "import", "{WALK}", "-o", "{OUT}/a.npz", "--scale", "inf"],
         "--scale must be a finite number > 0 of metres per file unit, got inf"),
        # motion export --scale 1e-300: a BVH of 1e300 centimetres, which the reader refuses.
        (["motion", "export", "humanoid3d_walk", "-o", "{OUT}/a.bvh", "--scale", "1e-300"],
         "--scale 1e-300: the file would hold lengths of"),
        # A directory, or a path under a file, as the output: raw IsADirectoryError / FileExistsError /
        # NotADirectoryError (after the work, for eval --record, render, sim mjcf --out, plot, pose-demo).
        (["motion", "export", "humanoid3d_walk", "-o", "{OUT}"], "-o/--output {OUT}: is a directory; give a file name"),
        (["motion", "import", "{WALK}", "-o", "/dev/null/a.npz"], "-o/--output /dev/null/a.npz: /dev/null is a file"),
        (["sim", "mjcf", "humanoid", "--out", "{OUT}"], "--out {OUT}: is a directory"),
        (["export", "{R}", "-o", "/dev/null/p.onnx"], "/dev/null is a file, not a directory"),
        (["plot", "{R}", "-o", "/dev/null/c.png"], "/dev/null is a file, not a directory"),
        (["eval", "{C}", "--record", "{OUT}"], "--record {OUT}: is a directory"),
        (["train", "--env", "toy-style", "--run-dir", "{NOTES}"], "--run-dir {NOTES}: is a file; give a directory"),
        (["pose-demo", "--quick", "--plot", "{OUT}"], "--plot {OUT}: is a directory"),
        # plot -o x.txt: matplotlib's raw ValueError "Format 'txt' is not supported".
        (["plot", "{R}", "-o", "{OUT}/c.txt"], "-o {OUT}/c.txt: matplotlib cannot write '.txt' files; use .png"),
        # A seed past 64 bits: torch's raw "Overflow when unpacking long long" (train, eval, sweep).
        (["train", "--env", "toy-style", "--seed", "1" + "0" * 23], "--seed 1" + "0" * 23 + ": a seed must be"),
        (["train", "--env", "toy-style", "--set", "seed=-1"], "--set seed -1: a seed must be a whole number from 0"),
        # --set seed=N (and --set env=E): make_config() got the field twice, a raw TypeError ("got multiple values
        # for argument 'seed'"); now --set, applied last, wins.
        (["train", "--env", "toy-style", "--set", "env=nope"], "--env 'nope' is not registered"),
        (["eval", "{R}", "--seed", "1" + "0" * 23], "a seed must be a whole number from 0 to 4294967295"),
        (["sweep", "style-weight", "--seed", "1" + "0" * 23], "a seed must be a whole number from 0 to 4294967295"),
        # --num-envs 1e11 (and --set amp.hidden / rollout_steps): torch's raw "can't allocate memory" RuntimeError.
        (["train", "--env", "toy-style", "--num-envs", "100000000000"],
         "--num-envs 100000000000: must be from 1 to 65,536 environments"),
        (["train", "--env", "toy-style", "--num-envs", "2", "--set", "rollout_steps=100000000000"],
         "not enough memory for num_envs=2 x rollout_steps=100000000000 with networks"),
        (["train", "--env", "toy-style", "--num-envs", "2", "--set", "amp.hidden=100000000000"],
         "amp.hidden=(100000000000,) and --set amp.hidden=100000000000; lower them"),
        # ... and a size past 64 bits: torch's raw TypeError "Overflow when unpacking long long" (slow fuzz run), or
        # RuntimeError "Storage size calculation overflowed" for one that fits but whose product does not.
        (["train", "--env", "toy-style", "--num-envs", "2", "--set", "amp.replay_capacity=9223372036854775808"],
         "amp.replay_capacity: 9223372036854775808 does not fit in a 64-bit integer"),
        (["train", "--env", "toy-style", "--num-envs", "2", "--set", "env_config.history=4611686018427387904"],
         "(RuntimeError: Storage size calculation overflowed"),
        # (issue 19's --nproc, which lands with this work: checked before torchrun starts)
        (["train", "--env", "toy-style", "--nproc", "0"], "--nproc 0: must be from 1 to 256 processes"),
        # --threads 100000: libgomp aborted the whole process ("Out of memory allocating ...").
        (["train", "--env", "toy-style", "--threads", "100000"], "--threads 100000: must be from 1 to"),
        (["pose-demo", "--threads", "100000"], "--threads 100000: must be from 1 to"),
        # eval --steps -1: a raw "torch.cat(): expected a non-empty list"; --num-envs -3: raw RuntimeError.
        (["eval", "{R}", "--steps", "-1"], "--steps -1: must be at least 1 control step"),
        (["eval", "{R}", "--num-envs", "-3"], "--num-envs -3: must be from 1 to 65,536 environments"),
        # eval --seconds 0 / nan / inf: raw "jerk needs at least 4 frames" ValueError, ValueError, OverflowError.
        (["eval", "{C}", "--seconds", "0"], "--seconds 0.0: must be > 0 and at most 3600"),
        (["eval", "{C}", "--seconds", "nan"], "--seconds nan: must be > 0 and at most 3600"),
        (["eval", "{C}", "--seconds", "0.05"],
         "--seconds 0.05: an episode needs at least 3 control steps (0.1 s at 30 Hz)"),
        # eval --rsi 1e11: mujoco's raw TypeError ("incompatible constructor arguments").
        (["eval", "{C}", "--rsi", "100000000000"], "must be from 1 to 65,536 environments"),
        # render --seconds inf: a raw OverflowError in the rollout.
        (["render", "{C}", "-o", "{OUT}/r.mp4", "--seconds", "inf"],
         "--seconds must be > 0 and at most 3600 (an hour)"),
        (["render", "{C}", "-o", "{OUT}/r.mp4", "--width", "100000000"],
         "--width 100000000 --height 360: each must be"),
        # export --opset 0 / 99 / 1e20: torch's raw RuntimeError ("Unsupported onnx_opset_version") or TypeError.
        (["export", "{R}", "-o", "{OUT}/p.onnx", "--opset", "99"], "--opset 99: torch"),
    ],
)  # fmt: skip
def test_bugs_found_by_the_fuzzer(stubbed, argv, expected):
    names = dict(OUT=OUT, WALK=WALK_BVH, NOTES=NOTES, R=TOY_RUN, C=CHAR_RUN)
    msg = ampkit_error(stubbed, [a.format(**names) for a in argv])
    assert expected.format(**names) in msg, msg


def test_the_cli_catches_only_ampkit_errors(stubbed, monkeypatch):
    """The fuzzer's own check: a raw exception from a command is reported as one, not as a clean error."""
    monkeypatch.setattr("ampkit.train.commands.list_envs", lambda: [][1])
    o = run_cli(["envs"])
    assert o.kind == "raw" and "IndexError" in o.detail
    monkeypatch.setattr("ampkit.train.commands.list_envs", lambda: (_ for _ in ()).throw(ConfigError("x: y")))
    assert run_cli(["envs"]).err.strip() == "ampkit envs: error: x: y"


def test_a_runaway_input_is_stopped(stubbed, monkeypatch):
    """The CPU limit ends an input that never returns (here a loop standing in for a training run)."""
    monkeypatch.setattr(fuzz_cli_harness, "INPUT_CPU_S", 0.5)

    def spin():
        while True:
            np.zeros(10).sum()

    monkeypatch.setattr("ampkit.train.commands.list_envs", spin)
    with pytest.raises(InputTooSlow):
        run_cli(["envs"])


def test_set_seed_is_applied(stubbed, monkeypatch):
    """--set seed=7 used to crash make_config (the seed twice); --set is applied last, over --seed."""
    seen = {}

    def train(self, progress=True):
        seen.update(seed=self.cfg.seed)
        return {}

    monkeypatch.setattr("ampkit.train.trainer.Trainer.train", train)
    o = check_cli(["train", "--env", "toy-style", "--steps", "64", "--num-envs", "2", "--seed", "3", "--set", "seed=7",
                   "--run-dir", str(OUT / "seeded"), "--no-progress"])  # fmt: skip
    assert (o.kind, o.code, seen) == ("rc", 0, {"seed": 7}), o
