"""The harness of the command-line fuzzer (issue 18): stubbed work, one input run under limits, the property.

Used by ``test_fuzz_cli.py`` (the fuzzing) and ``test_fuzz_cli_regressions.py`` (the bugs it found); see the
former for what is fuzzed and why.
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
import traceback
import typing
from collections import Counter
from pathlib import Path

import pytest
import torch
from hypothesis import event as _event
from hypothesis.configuration import set_hypothesis_home_dir
from hypothesis.errors import InvalidArgument

from ampkit import cli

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


def stubbed_work() -> typing.Iterator[None]:
    """The files that inputs name, and the work of every command stubbed (until the generator ends)."""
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
            assert o.err.startswith("ampkit: ") and "usage: ampkit COMMAND" in o.err, o.err[:300]  # no such command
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
