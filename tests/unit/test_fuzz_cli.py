"""Property-based fuzzing of the command line's options (issue 18).

Each input is an argument list for one command (``train``, ``eval``, ``envs``, ``motion list /
info / export / import / retarget / render``, ``render``, ``export``, ``plot``, ``sim mjcf``, ``pose-demo``,
``sweep style-weight``, or none), built from the real option names around a base that would
run, with 0-3 values mutated: wrong types (``--steps many``), negative, zero, huge and
non-finite numbers, unknown options, unknown environment and clip names, missing files,
directories where files go (and files where directories go), ``--set`` overrides with bad
keys and values; sometimes a token dropped, an unknown option, ``--help`` or a stray word.

It runs in-process through :func:`ampkit.cli.main`. The property: the command ends with a
clear message (tyro's usage error, exit code 2; ``--help``, exit 0; or ampkit's own error,
printed as ``ampkit CMD: error: ...`` with return code 2) or it is accepted; never a raw
exception from outside ``ampkit.errors``, never a traceback on stderr, and never a long run:
each command's work (training, rollouts, rendering, the pose demo, the ONNX export, compiling
MuJoCo, plotting, starting torchrun) is replaced by a stub that checks the values that reach it
and stops there (:class:`Started`); the cheap commands (motion export / import / retarget / info) really run, on small
budgets (retarget too). Each input also runs with a CPU-time limit (``INPUT_CPU_S``; a hang fails it) and an
address-space limit (``INPUT_MEMORY``; an option that allocates without bound fails as a raw
MemoryError instead of exhausting the machine), in a scratch working directory.

The default suite runs ``FAST_EXAMPLES`` inputs; the ``slow`` test 10,000. Both are
derandomised, keep no hypothesis database and put hypothesis's files in a temporary directory.
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import io
import math
import os
import resource
import shutil
import signal
import tempfile
import time
import traceback
import typing
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import torch
from fuzz_settings import FAST, SLOW, SLOW_EXAMPLES
from hypothesis import event as _event
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir
from hypothesis.errors import InvalidArgument

from ampkit import cli
from ampkit.errors import ConfigError
from ampkit.train.config import TrainConfig

INPUT_CPU_S = 20.0
INPUT_MEMORY = 6 * 2**30  # bytes of address space an input may add

W = Path(tempfile.mkdtemp(prefix="ampkit-fuzz-cli-"))  # inputs name paths in here
atexit.register(shutil.rmtree, W, True)
set_hypothesis_home_dir(W / "hypothesis")
OUT = W / "out"  # outputs go here (it exists: a directory where a file is expected, too)
TOY_RUN, CHAR_RUN = W / "toy_run", W / "char_run"
WALK_BVH, LAIKAGO_BVH, WALK_NPZ, NOTES = W / "walk.bvh", W / "laikago.bvh", W / "walk.npz", W / "notes.txt"
MAP_TOML = W / "bones.toml"  # a bone map naming the humanoid's own bodies (valid for the walk BVH)
_RUNS: Counter[str] = Counter()


class Started(BaseException):  # noqa: N818 (not an error: the input was accepted)
    """A command reached its work (stubbed here): the options were accepted."""


class InputTooSlow(Exception):
    """An input used more than INPUT_CPU_S seconds of CPU."""


# ---------------------------------------------------------------------------- the stubbed work


def _started(what: str) -> typing.NoReturn:
    raise Started(what)


def _fake_train(self, progress=True):
    from ampkit.train.commands import MAX_NUM_ENVS, MAX_SEED, MAX_THREADS

    c = self.cfg
    assert 1 <= c.num_envs <= MAX_NUM_ENVS and 0 <= c.seed <= MAX_SEED and 1 <= c.threads <= MAX_THREADS, c
    _started("train")


def _fake_evaluate_policy(policy, env, num_steps=None):
    assert num_steps is None or num_steps >= 1, num_steps
    assert 1 <= env.num_envs <= 65_536
    return {"style_distance": 0.0, "fall_rate": 0.0, "task_return": 0.0, "episode_length": 1.0}


def _fake_character_metrics(cfg, policy, ecfg, record=None):
    assert math.isfinite(ecfg.seconds) and ecfg.seconds > 0 and ecfg.phases >= 0 and ecfg.rsi >= 0, ecfg
    _started("character metrics")


def _fake_render_video(character, motion, path, reference=None, fps=30.0, config=None, **kw):
    n = motion.root_pos.shape[0] if hasattr(motion, "root_pos") else len(motion)
    assert math.isfinite(fps) and fps > 0 and n <= 1_000_000, (fps, n)
    assert config is not None and max(config.width, config.height) <= 8192
    _started("render")


def _fake_run_episode(policy, cfg, seconds, clip=0, seed=0):
    from ampkit.train.rollout import character_config

    character_config(cfg)  # the real check: a toy run has nothing to render
    assert math.isfinite(seconds) and 0 < seconds <= 3600, seconds
    _started("rollout")


def _fake_onnx_export(module, args, path, *a, opset_version=None, **kw):
    from ampkit.export import onnx_opsets

    low, high = onnx_opsets()
    assert low <= opset_version <= high, opset_version
    _started("onnx export")


def _fake_subprocess_call(argv, *a, **kw):
    assert "torch.distributed.run" in argv and not any(x.startswith("--nproc=") or x == "--nproc" for x in argv[6:])
    _started("torchrun")


def _fake_load_model(spec, cfg):
    assert math.isfinite(cfg.timestep) and cfg.timestep > 0
    _started("compile")


def _stubs(real_plot: typing.Callable[..., Path]) -> dict[str, object]:
    def fake_plot(run_dir, output=None):
        if (Path(run_dir) / "metrics.jsonl").is_file():
            _started("plot")
        return real_plot(run_dir, output)  # the real "no metrics file" error

    return {
        "ampkit.train.trainer.Trainer.train": _fake_train,
        "ampkit.train.rollout.evaluate_policy": _fake_evaluate_policy,
        "ampkit.train.commands.character_metrics": _fake_character_metrics,
        "ampkit.eval.render.render_video": _fake_render_video,
        "ampkit.train.rollout.run_episode": _fake_run_episode,
        "torch.onnx.export": _fake_onnx_export,
        "ampkit.sim.commands.load_model": _fake_load_model,
        "subprocess.call": _fake_subprocess_call,  # train --nproc K starts torchrun
        "ampkit.structured.commands.run_pose_demo": lambda *a, **k: _started("pose demo"),
        "ampkit.eval.plots.plot_learning_curves": fake_plot,
    }


@pytest.fixture(scope="module")
def stubbed():
    """The files that inputs name, and the work of every command stubbed (for this module only)."""
    from ampkit.eval import plots
    from ampkit.train.recipes import make_config
    from ampkit.train.trainer import Trainer

    OUT.mkdir(parents=True, exist_ok=True)
    NOTES.write_text("not a clip\n")
    names = ("root", "chest", "neck", "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee", "left_ankle",
             "right_shoulder", "right_elbow", "left_shoulder", "left_elbow")  # fmt: skip
    ends = 'right_wrist = "right_elbow_end"\nleft_wrist = "left_elbow_end"\n'
    MAP_TOML.write_text("[bodies]\n" + "".join(f'{n} = "{n}"\n' for n in names) + ends)
    Trainer(make_config("toy-style", num_envs=2), TOY_RUN).save()
    (TOY_RUN / "metrics.jsonl").write_text('{"step": 0}\n')
    Trainer(make_config("quadruped-imitate", num_envs=2, rollout_steps=4), CHAR_RUN).save()
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(["motion", "export", "humanoid3d_walk", "-o", str(WALK_BVH)]) == 0
        assert cli.main(["motion", "export", "laikago_walk", "-o", str(LAIKAGO_BVH), "--up", "z"]) == 0
        assert cli.main(["motion", "export", "humanoid3d_walk", "-o", str(WALK_NPZ)]) == 0
    with pytest.MonkeyPatch.context() as mp:
        for target, fake in _stubs(plots.plot_learning_curves).items():
            mp.setattr(target, fake)
        yield


# ---------------------------------------------------------------------------- running one input


@dataclasses.dataclass
class Outcome:
    kind: str  # "rc", "exit", "started" or "raw"
    code: int | None
    out: str
    err: str
    detail: str = ""


def _address_space() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[0]) * resource.getpagesize()


def run_cli(argv: list[str]) -> Outcome:
    """``ampkit.cli.main(argv)`` in the scratch directory, with its output, under the CPU and memory limits."""
    out, err = io.StringIO(), io.StringIO()
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = _address_space() + INPUT_MEMORY
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)

    def on_timer(signum, frame):
        raise InputTooSlow(f"ampkit {' '.join(argv)} took more than {INPUT_CPU_S} s of CPU (a hang or a long run?)")

    old_handler = signal.signal(signal.SIGPROF, on_timer)
    cwd = os.getcwd()
    os.chdir(OUT)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    signal.setitimer(signal.ITIMER_PROF, INPUT_CPU_S)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = cli.main(argv)
        return Outcome("rc", rc, out.getvalue(), err.getvalue())
    except SystemExit as e:
        return Outcome("exit", e.code if isinstance(e.code, int) else 1, out.getvalue(), err.getvalue(), str(e.code))
    except Started as e:
        return Outcome("started", None, out.getvalue(), err.getvalue(), str(e))
    except InputTooSlow:
        raise
    except Exception as e:
        tb = "".join(traceback.format_exception(e)[-6:])
        return Outcome("raw", None, out.getvalue(), err.getvalue(), f"{type(e).__module__}.{type(e).__name__}: {tb}")
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
        signal.signal(signal.SIGPROF, old_handler)
        os.chdir(cwd)
        torch.set_num_threads(1)


def event(what: str) -> None:
    """hypothesis's event(), where there is a test case to count it in (not in the plain tests)."""
    with contextlib.suppress(InvalidArgument):
        _event(what)


def check_cli(argv: list[str]) -> Outcome:
    """The property: a clear message (usage or ampkit's own error) or an accepted input; nothing raw."""
    _RUNS["inputs"] += 1
    o = run_cli(argv)
    label = f"ampkit {' '.join(argv)}"[:300]
    assert o.kind != "raw", f"{label}\nraised {o.detail}\nstderr: {o.err[-1500:]}"
    assert "Traceback" not in o.err + o.out, f"{label}\n{o.err[-2000:]}"
    if o.kind == "exit":  # tyro: usage errors exit 2 with a message, --help exits 0
        assert o.code in (0, 2), f"{label}: exit {o.detail}\n{o.err[-1500:]}"
        assert o.code == 0 or o.err.strip(), f"{label}: exit 2 without a message"
        event(f"tyro exit {o.code}")
    elif o.kind == "rc":
        assert o.code in (0, 2), f"{label}: returned {o.code}\n{o.err[-1500:]}"
        if o.code == 2 and argv and " ".join(argv[:2]) not in cli.COMMANDS and argv[0] not in cli.COMMANDS:
            assert o.err.startswith("usage: ampkit COMMAND"), o.err[:300]  # no such command
        elif o.code == 2:
            lines = [ln for ln in o.err.splitlines() if ": error: " in ln]
            assert lines and lines[-1].split(": error: ", 1)[1].strip(), f"{label}: no message\n{o.err[-1500:]}"
            event(f"ampkit error: {lines[-1].split(': error: ', 1)[1][:25]}")
        else:
            event("ran")
    else:
        event(f"accepted ({o.detail})")
    _RUNS[o.kind] += 1
    return o


# ---------------------------------------------------------------------------- inputs

INTS = ["-1", "0", "1", "2", "3", "-5", "2147483648", "4294967296", "9223372036854775808", "1" + "0" * 30,
        "many", "1.5", "1e3", "", "0x10", "nan", "inf", "\u0663", "-9223372036854775809"]  # fmt: skip
FLOATS = ["-1", "0", "-0", "0.5", "1", "2.5", "30", "1e-300", "5e-324", "1e7", "1e300", "1e400", "inf", "-inf",
          "nan", "many", "", "1/30", "30fps", "0x1p3"]  # fmt: skip
SIZES = INTS + ["16", "64", "48", "640", "8192", "8194", "17"]
OUT_FILES = [str(OUT / n) for n in ("a.npz", "a.bvh", "a.txt", "a.mp4", "a.gif", "a.onnx", "a.png", "a.svg", "a.xml")]
OUT_FILES += [str(OUT / "new" / "deeper" / "a.npz"), str(OUT), str(NOTES / "a.npz"), "/dev/null/a.npz", "", ".",
              "x" * 300, str(OUT / ("y" * 300) / "a.npz")]  # fmt: skip
OUT_DIRS = [str(OUT / "run"), str(OUT / "new" / "run"), str(OUT), str(NOTES), str(NOTES / "run"), "/dev/null/run",
            "", "x" * 300]  # fmt: skip
RUNS = [str(TOY_RUN), str(CHAR_RUN), str(OUT / "missing"), str(OUT), str(NOTES), str(WALK_BVH), "", "/dev/null"]
CLIPS = ["humanoid3d_walk", "laikago_walk", "nope", str(WALK_NPZ), str(WALK_BVH), str(NOTES), str(OUT), "",
         "x" * 300, "humanoid3d_walk.txt"]  # fmt: skip
BVH_FILES = [str(WALK_BVH), str(LAIKAGO_BVH), str(WALK_NPZ), str(NOTES), str(OUT), str(OUT / "missing.bvh"), ""]
MAPS = [str(MAP_TOML), str(NOTES), str(OUT / "missing.toml"), str(OUT), ""]
ENVS = ["toy-style"] * 6 + ["toy-multistyle", "quadruped-imitate", "nope", "", "TOY-STYLE", "toy style"]


def _config_keys() -> list[str]:
    """Every dotted field of TrainConfig (and of the toy environment's config)."""
    from ampkit.envs.toy_style import ToyStyleConfig

    def walk(cls: type, prefix: str) -> list[str]:
        hints = typing.get_type_hints(cls)
        keys = []
        for f in dataclasses.fields(cls):
            t = hints[f.name]
            keys += walk(t, f"{prefix}{f.name}.") if dataclasses.is_dataclass(t) else [f"{prefix}{f.name}"]
        return keys

    return walk(TrainConfig, "") + walk(ToyStyleConfig, "env_config.")


SET_KEYS = _config_keys() + ["lr", "env_config.nope", "ppo.nope", "amp..w_style", ".", "", "ppo", "amp",
                             "env_config", "ppo.gamma.x", " seed", "SEED"]  # fmt: skip
SET_VALUES = INTS + FLOATS + ["abc", "none", "None", "true", "false", "1,2", "512,256", "[1]", "{}", "0,", ",",
                              "-1,2", "4294967296,2", "lsgan", "wrap"]  # fmt: skip


@st.composite
def set_item(draw: st.DrawFn) -> str:
    key, value = draw(st.sampled_from(SET_KEYS)), draw(st.sampled_from(SET_VALUES))
    return draw(st.sampled_from([f"{key}={value}", f"{key}={value}", key, f"{key}=={value}", f"={value}"]))


#: Per command: (positional values, base options, {option: values}). A value None is a flag without value.
SPECS: dict[str, tuple[list[list[str]], dict[str, str | None], dict[str, list[str | None]]]] = {
    "train": (
        [],
        {"--env": "toy-style", "--steps": "64", "--num-envs": "2", "--run-dir": str(OUT / "run"),
         "--no-progress": None},
        {"--env": ENVS, "--steps": INTS, "--num-envs": INTS, "--seed": INTS, "--threads": INTS, "--clip": CLIPS,
         "--preset": ["paper", "nope", ""], "--resume": RUNS, "--task-only": [None], "--run-dir": OUT_DIRS,
         "--set": ["SET"], "--progress": [None], "--nproc": INTS},
    ),
    "eval": (
        [RUNS],
        {"--json": None, "--steps": "2", "--num-envs": "2", "--no-classifier": None},
        {"--steps": INTS, "--num-envs": INTS, "--seed": INTS, "--seconds": FLOATS, "--phases": INTS, "--rsi": INTS,
         "--classifier": [None], "--record": OUT_FILES},
    ),
    "envs": ([], {}, {}),
    "motion list": ([], {}, {}),
    "motion info": ([CLIPS], {}, {"--json": [None]}),
    "motion export": (
        [CLIPS],
        {"-o": str(OUT / "a.npz")},
        {"-o": OUT_FILES, "--output": OUT_FILES, "--fps": FLOATS, "--format": ["npz", "bvh", "txt", "", "BVH"],
         "--scale": FLOATS, "--up": ["y", "z", "x", "", "Y"]},
    ),
    "motion import": (
        [BVH_FILES],
        {"-o": str(OUT / "i.npz")},
        {"-o": OUT_FILES, "--character": ["humanoid", "laikago", "a1", "nope", ""], "--fps": FLOATS,
         "--up": ["y", "z", "x", ""], "--scale": FLOATS, "--map": MAPS},
    ),
    "motion retarget": (
        [CLIPS],
        {"-o": str(OUT / "rt.npz"), "--character": "humanoid", "--fps": "10"},
        {"-o": OUT_FILES, "--character": ["humanoid", "laikago", "a1", "nope", ""], "--fps": FLOATS,
         "--map": MAPS, "--no-cleanup": [None], "--report": OUT_FILES},
    ),
    "motion render": (
        [CLIPS],
        {"-o": str(OUT / "v.mp4"), "--seconds": "0.2", "--no-progress": None},
        {"-o": OUT_FILES, "--fps": FLOATS, "--width": SIZES, "--height": SIZES, "--seconds": FLOATS,
         "--png-dir": OUT_DIRS, "--num-png": INTS},
    ),
    "render": (
        [[str(CHAR_RUN), *RUNS]],
        {"-o": str(OUT / "r.mp4"), "--seconds": "0.2", "--no-progress": None},
        {"-o": OUT_FILES, "--seconds": FLOATS, "--width": SIZES, "--height": SIZES,
         "--layout": ["overlay", "split", "grid", ""], "--anchor": ["loop", "continuous", "none", "sometimes"],
         "--num-png": INTS},
    ),
    "export": ([RUNS], {"-o": str(OUT / "p.onnx")}, {"-o": OUT_FILES, "--opset": INTS + ["7", "17", "20", "21", "6"]}),
    "plot": ([RUNS], {"-o": str(OUT / "c.png")}, {"-o": OUT_FILES}),
    "sim mjcf": (
        [["humanoid", "laikago", "nope", ""]],
        {"--out": str(OUT / "h.xml")},
        {"--out": OUT_FILES, "--ball-actuator": ["orientation", "position3", "nope"], "--sim-hz": FLOATS},
    ),
    "pose-demo": (
        [],
        {"--quick": None, "--json": None, "--plot": str(OUT / "p.png")},
        {"--plot": OUT_FILES, "--seed": INTS, "--threads": INTS},
    ),
    "sweep style-weight": (
        [],
        {"--values": "0.5", "--env": "toy-style", "--steps": "64", "-o": str(OUT / "sw"), "--no-progress": None},
        {"--values": ["0.5", "0.1,0.9", "x", "", ",", "2", "-0.1", "nan", "inf", "0.5,,0.7", "1e-300", "0.5;0.6"],
         "--env": ENVS, "--steps": INTS, "--seed": INTS, "-o": OUT_DIRS,
         "--seeds": ["0", "0,1", "x", "", "0,0", "-1", "4294967296", "1,,2"],
         "--backend": ["local", "spark", "", "LOCAL"]},
    ),
}  # fmt: skip
#: Options that keep a run short: never dropped (a mutation may still give them a bad value).
KEEP = {"--steps", "--num-envs", "--run-dir", "--seconds", "-o", "--out", "--plot", "--quick"}
#: Commands to draw from: those with options three times as often as those without (only junk to vary there).
_WEIGHTED = [cmd for cmd in sorted(SPECS) for _ in range(3 if SPECS[cmd][0] or SPECS[cmd][2] else 1)]
JUNK = [["--nope"], ["--nope", "3"], ["-x"], ["extra"], ["--"], ["--help"], ["-h"], ["--json", "--json"]]


@st.composite
def cli_args(draw: st.DrawFn) -> list[str]:
    """One command's arguments: its base, 0-3 options given odd values or dropped, sometimes junk."""
    if draw(st.integers(0, 39)) == 0:  # no command, or a group alone, or an unknown one
        return draw(st.sampled_from([[], ["--help"], ["nope"], ["motion"], ["motion", "nope"], ["sweep"], ["sim"]]))
    cmd = draw(st.sampled_from(_WEIGHTED))
    positionals, base, options = SPECS[cmd]
    args: dict[str, list[str | None]] = {k: [v] for k, v in base.items()}
    pos = [draw(st.sampled_from(p[:1] if draw(st.booleans()) else p)) for p in positionals]
    for _ in range(draw(st.integers(0, 3))):
        what = draw(st.sampled_from(["option"] * 4 + ["positional", "drop"]))
        if what == "option" and options:
            opt = draw(st.sampled_from(sorted(options)))
            value = draw(st.sampled_from(options[opt]))
            if value == "SET":
                args.setdefault(opt, []).append(draw(set_item()))
            else:
                args[opt] = [value]
        elif what == "positional" and len(pos) == len(positionals) and positionals:  # (not after a drop)
            k = draw(st.integers(0, len(positionals) - 1))
            pos[k] = draw(st.sampled_from(positionals[k]))
        elif what == "drop":
            droppable = [k for k in args if k not in KEEP]
            if droppable:
                del args[draw(st.sampled_from(droppable))]
            elif pos and draw(st.booleans()):
                pos.pop()
    argv = [*cmd.split(), *pos]
    for opt, values in args.items():
        for v in values:
            if v is None:
                argv.append(opt)
            elif opt != "-o" and draw(st.integers(0, 9)) == 0:
                argv.append(f"{opt}={v}")
            else:
                argv += [opt, v]
    if draw(st.integers(0, 9)) == 0:
        junk = draw(st.sampled_from(JUNK))
        at = draw(st.integers(len(cmd.split()), len(argv)))
        argv[at:at] = junk
    return argv


def _fuzz(argv: list[str]) -> None:
    check_cli(argv)


@pytest.mark.timeout(600)
@FAST
@given(cli_args())
def test_fuzz_cli(stubbed, argv):
    _fuzz(argv)


@pytest.mark.slow
@pytest.mark.timeout(7200)
def test_fuzz_cli_10k(stubbed):
    _RUNS.clear()
    t0 = time.perf_counter()
    SLOW(given(cli_args())(_fuzz))()
    print(f"cli: {_RUNS['inputs']} inputs in {time.perf_counter() - t0:.0f} s: {dict(_RUNS)}")
    assert _RUNS["inputs"] >= SLOW_EXAMPLES


def test_every_base_is_accepted(stubbed):
    """The unmutated base of every command runs or reaches its (stubbed) work: mutations start from valid inputs."""
    for cmd, (positionals, base, _) in SPECS.items():
        argv = [*cmd.split(), *(p[0] for p in positionals)]
        for opt, v in base.items():
            argv += [opt] if v is None else [opt, v]
        o = check_cli(argv)
        assert o.kind == "started" or (o.kind == "rc" and o.code == 0), (argv, o)


# ---------------------------------------------------------------------------- the bugs it found (regressions)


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
    monkeypatch.setattr(f"{__name__}.INPUT_CPU_S", 0.5)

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
