"""The learning benchmarks' one training loop: a trainer iterated for a budget of training time, with a progress bar."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from ampkit.log_lines import LogLines, bar_is_live
from ampkit.train.config import TrainConfig, config_differences, load_config
from ampkit.train.trainer import Trainer


def train_for_minutes(
    trainer: Trainer,
    minutes: float,
    label: str,
    every_minutes: float | None = None,
    at_every: Callable[[float], None] | None = None,
    log: Path | None = None,
    clock: Callable[[], float] = time.perf_counter,
    steps: int | None = None,
    checkpoint_minutes: float | None = None,
    spent: float = 0.0,
) -> float:
    """Iterate ``trainer`` until ``minutes`` of training time (iterations only) have passed; the seconds spent.

    Args:
        trainer: the trainer, at any iteration.
        minutes: the budget of training time; the loop stops at the first iteration boundary past it.
        label: the progress bar's name.
        every_minutes: call ``at_every(train_seconds)`` each time this much more training time has passed,
            and once at the end (its time is not training time: evaluations and checkpoints go there); a
            resumed run's calls stay on the grid of multiples of it, as if it had never been killed.
        at_every: the periodic callback (None: nothing is called).
        log: append each iteration's statistics (with ``step`` and ``train_s``) to this JSON-lines file.
        clock: the seconds counter that times each iteration.
        steps: a budget of env steps instead of ``minutes`` (which is then ignored): the loop stops at the first
            iteration boundary at or past this many of the trainer's steps, however long it takes. A run on another
            machine or beside other work can so be compared at equal experience (e.g. an ablation's twin).
        checkpoint_minutes: also write the trainer's checkpoint each time this much more training time has
            passed, so that a run killed (a session's end, a preemption) loses at most that much.
        spent: training seconds already spent by a resumed run (:func:`resumed_seconds`): the budget counts them.

    The trainer's own checkpoint is written at the end. Returns all training seconds, ``spent`` included.
    """
    every = 60.0 * every_minutes if every_minutes else None
    due = (math.floor(spent / every) + 1) * every if every else float("inf")  # on the grid a resume left
    save_every = 60.0 * checkpoint_minutes if checkpoint_minutes else float("inf")
    save_due = spent + save_every
    total, unit = (float(steps), "env steps") if steps is not None else (60.0 * minutes, "s of training")

    def done() -> float:  # progress towards the budget, in its own unit
        return float(trainer.steps) if steps is not None else spent

    cols = (TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), TextColumn("{task.fields[info]}"))
    with Progress(*cols) as bar:
        lines = LogLines(label, total, unit, begin=done(), enabled=not bar_is_live(bar.console))  # a line a minute
        task = bar.add_task(label, total=total, completed=done(), info="")
        while done() < total:
            t0 = clock()
            stats: dict[str, Any] = trainer.iterate()
            spent += clock() - t0
            evaluates = every and at_every is not None and spent >= due
            if (done() >= total or evaluates or spent >= save_due) and busy(trainer):
                t0 = clock()
                settle(trainer)  # what an evaluation's or a save's wait would finish, timed as training
                spent += clock() - t0
            info = (f"{trainer.steps:,} steps, ep len {stats.get('episode/length', float('nan')):.1f}, "
                    f"task {stats.get('reward/task', float('nan')):.2f}")  # fmt: skip
            bar.update(task, completed=min(done(), total), info=info)
            lines.update(min(done(), total), info)
            if log is not None:
                with log.open("a") as f:
                    f.write(json.dumps({"step": trainer.steps, "train_s": spent, **stats}, default=float) + "\n")
            if every and at_every is not None and (spent >= due or done() >= total):
                at_every(spent)
                due += every
            if spent >= save_due and done() < total:  # the last one is written below
                trainer.save()
                save_due += save_every
    trainer.save()
    return spent


def busy(trainer: Any) -> bool:
    """Whether the trainer has work running or deferred in the background (see :func:`settle`)."""
    return bool(trainer.prefetching or (trainer.deferred is not None and trainer.deferred.pending))


def settle(trainer: Any) -> None:
    """Finish the trainer's background work, as a save or an evaluation would wait for it.

    That is the rollout collecting beside the updates (``overlap_rollout``) and a deferred discriminator update
    (``overlap_discriminator``).
    """
    trainer.drain()
    if trainer.deferred is not None:
        trainer.deferred.flush()


def resumed_seconds(log: Path, steps: int) -> float:
    """The training seconds of a run resumed at ``steps`` env steps, read from its :func:`train_for_minutes` log.

    Lines past ``steps`` (iterations after the checkpoint, which the resumed run repeats exactly) are dropped
    from ``log``, so that each iteration is logged once; the ``train_s`` of the last line kept is returned
    (0 when the log is missing or has none at or before ``steps``).
    """
    if not log.is_file():
        return 0.0
    kept = [ln for ln in log.read_text().splitlines() if ln.strip() and json.loads(ln)["step"] <= steps]
    log.write_text("".join(ln + "\n" for ln in kept))
    return float(json.loads(kept[-1])["train_s"]) if kept else 0.0


def resumed_trainer(run_dir: Path, cfg: TrainConfig) -> Trainer:
    """The unfinished benchmark run in ``run_dir``, resumed exactly from its checkpoint; ``cfg`` must be its config.

    Raises SystemExit naming the fields that differ when this call's settings are not the run's (another
    ``--set``, ``--seed`` or ``--env``): the run would go on under settings other than those it started with.
    """
    diff = config_differences(load_config(run_dir / "config.json"), cfg)
    if diff:
        shown = ", ".join(f"{k}: {there!r} there, {here!r} here" for k, there, here in diff[:5])
        raise SystemExit(f"{run_dir} holds an unfinished run with other settings ({shown}); give the same "
                         "arguments to resume it, or another --run-dir to start afresh")  # fmt: skip
    trainer = Trainer.resume(run_dir)
    print(f"{run_dir}: resumed its run at {trainer.steps:,} env steps", flush=True)
    return trainer


def start_or_resume(run_dir: Path, cfg: TrainConfig, log: Path) -> tuple[Trainer, float]:
    """The benchmark run in ``run_dir``: resumed from its checkpoint if it has one, else a new one; and its seconds.

    A resumed run (:func:`resumed_trainer`, which refuses other settings) comes with the training seconds it had
    spent, read from ``log`` (:func:`resumed_seconds`); a new one starts at 0 with ``log`` removed, so that the
    log holds this run's curve only.
    """
    if (run_dir / "checkpoint.pt").is_file():
        trainer = resumed_trainer(run_dir, cfg)
        return trainer, resumed_seconds(log, trainer.steps)
    trainer = Trainer(cfg, run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    log.unlink(missing_ok=True)
    return trainer, 0.0
