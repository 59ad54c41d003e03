"""A trainer killed (SIGKILL) at any moment leaves a run directory that resumes exactly (issue 18, reliability).

Each trial starts ``ampkit train`` in a child process (a fresh run, or ``--resume`` of the directory
the previous kill left), kills it with SIGKILL after a seeded random delay or right after a
checkpoint's temporary file appears (a kill inside the write), and then checks the directory:

(a) it holds a checkpoint that :func:`load_checkpoint` reads whole, or, killed before the first
    checkpoint, none, and neither ``load_checkpoint`` nor ``Trainer.resume`` mistakes a left-over
    ``.checkpoint.pt.*.tmp`` for one (a clear ConfigError), and the checkpoint never goes back;
(b) the temporary files a kill leaves are ignored (no snapshot, no checkpoint is read from them),
    and the next trainer in the directory deletes them;
(c) a copy of it, resumed with ``ampkit train --resume`` (or trained afresh when no checkpoint was
    written yet), runs to the end and exits 0, with every step once in its metrics log;
(d) that run's final checkpoint equals, tensor for tensor (policy, discriminators, optimisers,
    replay buffer, observation normalisers, RNG and environment states), the final checkpoint of an
    uninterrupted run of the same seed and config.

(d) is exact: resume restores every random generator and buffer, so where the run was killed
must not matter, and one uninterrupted reference run serves every kill.

The children are forked from one helper process (``python -c``) that has imported torch and
ampkit once; each child runs ``ampkit.cli.main([...])``, the ``ampkit`` console script's entry
point, as a separate process that the test SIGKILLs (the way torch's DataLoader forks workers).
That keeps a kill at ~0.3 s of start-up instead of ~8 s of imports; the slow test also kills a few
cold ``python -m ampkit.cli`` processes. The copies resumed to the end skip the learning-curve plot
drawn after the last checkpoint (~2 s each), but for one in four in the slow test.

Each test prints what its kills hit, counted from the temporary files they left: a kill inside a
checkpoint (or snapshot) write leaves its ``.checkpoint.pt.*.tmp`` (``.step_*.pt.*.tmp``) behind.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
import torch

from ampkit.errors import ConfigError
from ampkit.eval.plots import METRICS_NAME, read_metrics
from ampkit.train.checkpoint import CHECKPOINT_NAME, SNAPSHOT_DIR, load_checkpoint
from ampkit.train.trainer import Trainer

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork, /proc and SIGKILL: Linux")

ITERATIONS = 6
PER_ITERATION = 16 * 16  # 16 envs x 16 rollout steps
STEPS = ITERATIONS * PER_ITERATION
KEEP = 2
RUN_ARGS = [
    "--env", "toy-style", "--steps", str(STEPS), "--seed", "7", "--num-envs", "16",
    "--set", "rollout_steps=16", "--set", "checkpoint_every=1", "--set", f"keep_checkpoints={KEEP}",
    "--set", "ppo.epochs=2", "--set", "ppo.minibatches=2", "--no-progress",
]  # fmt: skip
CHILD_TIMEOUT = 180.0
KILL_MODES = ("delay", "write checkpoint.pt", "delay", "write snapshot", "write any", "write checkpoint.pt, begun")
WRITE_TARGETS = {  # mode -> (the temporaries that trigger the kill, whether it waits for their first bytes)
    "write checkpoint.pt": ((f".{CHECKPOINT_NAME}.",), False),
    "write checkpoint.pt, begun": ((f".{CHECKPOINT_NAME}.",), True),
    "write snapshot": ((".step_",), False),
    "write any": ((".",), False),
}

# The helper: imports everything a training run needs once, then forks one child per request.
_FORKER = r"""
import json, os, sys, traceback
import torch
torch.set_num_threads(1)
import torch._dynamo  # imported by the first torch.optim.Adam: ~3 s
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot
from torch.utils.tensorboard import SummaryWriter
import ampkit.eval.plots, ampkit.train.commands, ampkit.train.trainer
from ampkit import cli
print("ready", flush=True)
for line in sys.stdin:
    cmd = json.loads(line)
    if cmd["op"] == "run":
        pid = os.fork()
        if pid == 0:
            rc = 1
            try:
                fd = os.open(cmd["log"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
                os.dup2(fd, 1)
                os.dup2(fd, 2)
                sys.argv = ["ampkit", *cmd["argv"]]
                if not cmd["plot"]:  # the learning-curve plot after the last checkpoint: ~2 s of matplotlib
                    ampkit.eval.plots.plot_logged_curves = lambda run_dir: None
                rc = cli.main(cmd["argv"])
            except BaseException:
                traceback.print_exc()
            finally:
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(rc)
        print(pid, flush=True)
    elif cmd["op"] == "wait":
        _, status = os.waitpid(cmd["pid"], 0)
        print(os.waitstatus_to_exitcode(status), flush=True)
"""


def _exited(pid: int) -> bool:
    """Whether process ``pid`` has ended (a zombie, or gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return True
    return stat.rpartition(")")[2].split()[0] in ("Z", "X")


class Forker:
    """The helper process: ``run(argv, log)`` starts ``ampkit <argv>`` as a child and returns its pid."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _FORKER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1
        )
        assert self._read() == "ready"

    def _read(self) -> str:
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline().strip()
        assert line, f"the helper process died (exit {self.proc.poll()})"
        return line

    def _send(self, **cmd: Any) -> str:
        assert self.proc.stdin is not None
        self.proc.stdin.write(json.dumps(cmd) + "\n")
        self.proc.stdin.flush()
        return self._read()

    def run(self, argv: list[str], log: Path, plot: bool = True) -> int:
        return int(self._send(op="run", argv=argv, log=str(log), plot=plot))

    def wait(self, pid: int, timeout: float = CHILD_TIMEOUT) -> int:
        """The child's exit code (-9: killed), killing it if it runs past ``timeout``."""
        deadline = time.monotonic() + timeout
        while not _exited(pid):
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                self._send(op="wait", pid=pid)
                pytest.fail(f"child {pid} ran past {timeout} s")
            time.sleep(0.01)
        return int(self._send(op="wait", pid=pid))

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


@pytest.fixture(scope="module")
def forker():
    f = Forker()
    yield f
    f.close()


@pytest.fixture(scope="module")
def reference(forker, tmp_path_factory):
    """An uninterrupted run: ``(run_dir, its final config and state, its wall time in s)``."""
    d = tmp_path_factory.mktemp("reference")
    t0 = time.monotonic()
    pid = forker.run(["train", *RUN_ARGS, "--run-dir", str(d)], d.parent / "reference.log", plot=False)
    rc = forker.wait(pid)
    seconds = time.monotonic() - t0
    assert rc == 0, (d.parent / "reference.log").read_text()
    cfg, state = load_checkpoint(d)
    assert state["iteration"] == ITERATIONS and state["steps"] == STEPS
    return d, cfg, state, seconds


def _temporaries(d: Path) -> list[Path]:
    """The temporary files of atomic writes (``.NAME.XXXX.tmp``) in a run directory and its snapshots."""
    return sorted(p for sub in (d, d / SNAPSHOT_DIR) if sub.is_dir() for p in sub.iterdir() if p.suffix == ".tmp")


def _size(p: Path) -> int:
    try:
        return p.stat().st_size
    except FileNotFoundError:  # renamed or removed in between
        return 0


def _assert_equal(a: Any, b: Any, where: str = "state") -> None:
    """Exact equality of two checkpoint states (nested dicts, lists, tensors, numbers)."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype and a.shape == b.shape, where
        assert torch.equal(a, b), f"{where} differs"
    elif isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{where}: keys {sorted(a)} vs {sorted(b)}"
        for k in a:
            _assert_equal(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list | tuple):
        assert isinstance(b, list | tuple) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_equal(x, y, f"{where}[{i}]")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def _loadable_whole(p: Path) -> bool:
    try:
        torch.load(p, map_location="cpu", weights_only=True)
    except Exception:
        return False
    return True


class KillStats:
    """What the kills hit: counted from the temporary files each one left behind."""

    def __init__(self) -> None:
        self.kills = 0
        self.in_checkpoint_write = 0  # a .checkpoint.pt.*.tmp or checkpoints/.step_*.tmp was left
        self.left: Counter[str] = Counter()  # temporary files left, by the file they were to become
        self.tmp_state: Counter[str] = Counter()  # of checkpoint temporaries: empty, partial, whole
        self.no_checkpoint_yet = 0
        self.modes: Counter[str] = Counter()
        self.cold = 0
        self.resumed_to_end = 0

    def summary(self) -> str:
        return (
            f"{self.kills} kills ({dict(self.modes)}, {self.cold} of cold `python -m ampkit.cli` processes): "
            f"{self.in_checkpoint_write} inside a checkpoint or snapshot write (temporary left: "
            f"{dict(self.tmp_state)}), temporaries left by target {dict(self.left)}, "
            f"{self.no_checkpoint_yet} before the first checkpoint; {self.resumed_to_end} copies resumed to the end"
        )


def _kill_after(pid: int, d: Path, rng: random.Random, mode: str, horizon: float, kill: Any) -> bool:
    """Kill ``pid`` (``kill()``) in ``mode``; False if it ended before the kill."""
    t0 = time.monotonic()
    if mode == "delay":
        deadline = t0 + rng.uniform(0.0, horizon)
        while time.monotonic() < deadline:
            if _exited(pid):
                return False
            time.sleep(0.005)
    else:  # "write": after a random lead-in, as soon as a temporary of the target is seen (plus 0, 0-2 or 0-10 ms)
        deadline = t0 + rng.uniform(0.0, 0.8 * horizon)
        extra = rng.choice([0.0, rng.uniform(0.0, 0.002), rng.uniform(0.0, 0.01)])
        prefixes, begun = WRITE_TARGETS[mode]
        n = 0
        while time.monotonic() < deadline:
            if _exited(pid):
                return False
            time.sleep(0.005)
        while not any(p.name.startswith(prefixes) and (not begun or _size(p)) for p in _temporaries(d)):
            n += 1  # polled as fast as it goes: a write takes milliseconds
            if n % 64 == 0 and _exited(pid):
                return False
        if extra:
            time.sleep(extra)
    kill()
    return True


def _check_killed_dir(d: Path, stats: KillStats, last_iteration: int) -> int:
    """(a) and (b) on a directory just left by a kill; returns its checkpoint's iteration (0: none)."""
    stats.kills += 1
    left = _temporaries(d)
    for p in left:
        target = p.name[1:].split(".tmp")[0].rsplit(".", 1)[0]  # .checkpoint.pt.ab12cd.tmp -> checkpoint.pt
        stats.left["step_*.pt" if target.startswith("step_") else target] += 1
        if target == CHECKPOINT_NAME or target.startswith("step_"):
            size = p.stat().st_size
            stats.tmp_state["empty" if size == 0 else "whole" if _loadable_whole(p) else "partial"] += 1
    if any(p.name.startswith((f".{CHECKPOINT_NAME}.", ".step_")) for p in left):
        stats.in_checkpoint_write += 1
    # (b) no temporary file is taken for a snapshot
    snaps = sorted((d / SNAPSHOT_DIR).glob("step_*.pt")) if (d / SNAPSHOT_DIR).is_dir() else []
    assert all(p.suffix == ".pt" and not p.name.startswith(".") for p in snaps)
    assert len(snaps) <= KEEP + 1  # a kill between a snapshot's rename and the pruning leaves one more
    for p in snaps:
        state = torch.load(p, map_location="cpu", weights_only=True)  # renamed into place only when whole
        assert int(state["steps"]) == int(p.stem.removeprefix("step_"))
    if not (d / CHECKPOINT_NAME).exists():
        # (a) killed before the first checkpoint: none, and a partial temporary is not mistaken for one
        assert last_iteration == 0, "a checkpoint disappeared"
        stats.no_checkpoint_yet += 1
        with pytest.raises(ConfigError, match="no checkpoint"):
            load_checkpoint(d)
        with pytest.raises(ConfigError, match="no checkpoint"):
            Trainer.resume(d)
        return 0
    # (a) a checkpoint, read whole, of this run, never older than the one before the kill
    cfg, state = load_checkpoint(d)
    assert cfg.seed == 7 and cfg.total_steps == STEPS and cfg.checkpoint_every == 1
    it = int(state["iteration"])
    assert last_iteration <= it <= ITERATIONS and int(state["steps"]) == it * PER_ITERATION
    return it


def _resume_copy_to_end(forker: Forker, d: Path, copy: Path, reference: Any, stats: KillStats, plot: bool) -> None:
    """(c) and (d): a copy of the killed directory runs to the end and ends where the reference did."""
    if d.exists():
        shutil.copytree(d, copy)
    else:  # killed before it made its directory
        copy.mkdir()
    resumable = (copy / CHECKPOINT_NAME).exists()
    if resumable:
        argv = ["train", "--resume", str(copy), "--no-progress"]
    else:  # killed before the first checkpoint: the same command again, into the directory the kill left
        argv = ["train", *RUN_ARGS, "--run-dir", str(copy)]
    log = copy.parent / f"{copy.name}.log"
    rc = forker.wait(forker.run(argv, log, plot=plot))
    assert rc == 0, f"resuming {copy} failed (exit {rc}):\n{log.read_text()[-3000:]}"
    _, ref_cfg, ref_state, _ = reference
    cfg, state = load_checkpoint(copy)
    assert cfg == ref_cfg
    assert state["iteration"] == ITERATIONS
    _assert_equal(ref_state, state)
    snaps = sorted(p.name for p in (copy / SNAPSHOT_DIR).glob("step_*.pt"))
    assert snaps == [f"step_{s * PER_ITERATION:012d}.pt" for s in range(ITERATIONS - KEEP + 1, ITERATIONS + 1)]
    assert not (copy / "train.lock").exists()
    # the kill's temporaries were removed by the resumed trainer (a lock's, from a kill while taking it over, may stay)
    assert [p.name for p in _temporaries(copy) if not p.name.startswith(".train.lock.")] == []
    # the metrics log holds every iteration once: rows logged after the checkpoint, before the kill, were replaced
    assert read_metrics(copy / METRICS_NAME)["step"].tolist() == [
        float(PER_ITERATION * i) for i in range(1, ITERATIONS + 1)
    ]
    if plot:
        assert (copy / "learning_curves.png").stat().st_size > 0
    stats.resumed_to_end += 1


def _kill_campaign(
    forker: Forker, reference: Any, root: Path, kills: int, seed: int, cold_every: int = 0, plot_every: int = 0
) -> KillStats:
    """``kills`` SIGKILLs, each followed by the checks (a)-(d); chains of runs resumed from the killed directory."""
    rng = random.Random(seed)
    stats = KillStats()
    horizon = reference[3]  # an uninterrupted run's wall time
    chain, d, last_it, attempts = 0, root / "chain0", 0, 0
    while stats.kills < kills:
        attempts += 1
        assert attempts < 4 * kills, f"only {stats.kills} kills in {attempts} attempts"
        if (d / CHECKPOINT_NAME).exists():
            argv = ["train", "--resume", str(d), "--no-progress"]
        else:
            argv = ["train", *RUN_ARGS, "--run-dir", str(d)]
        mode = KILL_MODES[attempts % len(KILL_MODES)]  # in turn; the moments are random
        log = root / f"run{attempts}.log"
        if cold_every and attempts % cold_every == 0:  # a cold process: the console script's own start-up
            with log.open("w") as out:
                proc = subprocess.Popen([sys.executable, "-m", "ampkit.cli", *argv], stdout=out, stderr=out)
            _kill_after(proc.pid, d, rng, mode, horizon + 15.0, proc.kill)
            rc = proc.wait(timeout=CHILD_TIMEOUT)
            stats.cold += rc == -signal.SIGKILL
        else:
            pid = forker.run(argv, log)
            _kill_after(pid, d, rng, mode, horizon, lambda pid=pid: os.kill(pid, signal.SIGKILL))
            rc = forker.wait(pid)
        if rc != -signal.SIGKILL:  # it finished first: this chain is done, start another
            assert rc == 0, log.read_text()[-3000:]
            chain, last_it = chain + 1, 0
            d = root / f"chain{chain}"
            continue
        stats.modes[mode] += 1
        last_it = _check_killed_dir(d, stats, last_it)
        plot = bool(plot_every) and stats.kills % plot_every == 0  # the plot costs ~2 s: only some copies draw it
        _resume_copy_to_end(forker, d, root / f"resumed{stats.kills}", reference, stats, plot)
    return stats


def test_sigkill_at_random_moments_resumes_exactly(forker, reference, tmp_path):
    t0 = time.monotonic()
    stats = _kill_campaign(forker, reference, tmp_path, kills=8, seed=18)
    print(f"\nkill test (default): {stats.summary()}; {time.monotonic() - t0:.1f} s")
    assert stats.kills == 8 and stats.resumed_to_end == 8
    assert stats.in_checkpoint_write >= 1  # at least one kill inside a checkpoint write


@pytest.mark.slow
@pytest.mark.timeout(1200)  # ~6 min on the busy 2-core machine
def test_sigkill_many_times_resumes_exactly(forker, reference, tmp_path):
    t0 = time.monotonic()
    stats = _kill_campaign(forker, reference, tmp_path, kills=44, seed=1918, cold_every=10, plot_every=4)
    print(f"\nkill test (slow): {stats.summary()}; {time.monotonic() - t0:.1f} s")
    assert stats.kills == 44 and stats.resumed_to_end == 44
    assert stats.in_checkpoint_write >= 5 and stats.cold >= 1
