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

import dataclasses
import time
import typing

import pytest
from fuzz_cli_harness import (
    _RUNS,
    CHAR_RUN,
    LAIKAGO_BVH,
    MAP_TOML,
    NOTES,
    OUT,
    TOY_RUN,
    WALK_BVH,
    WALK_NPZ,
    check_cli,
)
from fuzz_settings import FAST, SLOW, SLOW_EXAMPLES
from hypothesis import given
from hypothesis import strategies as st

from ampkit.train.config import TrainConfig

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
         "--classifier": [None], "--record": OUT_FILES, "--goal": ["task", "clip", "straight", ""]},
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
