"""Run logging: TensorBoard scalars, a JSON-lines log, and a rich progress bar."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from types import TracebackType

from rich.console import RenderableType
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskProgressColumn, TextColumn, TimeRemainingColumn
from rich.text import Text

from ampkit.eval.plots import METRICS_NAME
from ampkit.log_lines import LogLines, bar_is_live


def trim_metrics(path: Path, last_step: int) -> int:
    """Make a resumed run's ``metrics.jsonl`` continue from its checkpoint; returns the lines dropped.

    Lines logged after the checkpoint at ``last_step`` (the run repeats those steps) and a last line
    cut short by a kill are dropped; the file is rewritten atomically, so a crash here loses nothing.
    """
    from ampkit.atomic import atomic_write

    if not path.is_file():
        return 0
    lines = path.read_text(errors="replace").splitlines(keepends=True)
    kept = []
    for line in lines:
        try:
            rec = json.loads(line) if line.endswith("\n") else None
        except json.JSONDecodeError:
            rec = None
        if isinstance(rec, dict) and isinstance(rec.get("step"), int) and rec["step"] <= last_step:
            kept.append(line)
    if len(kept) < len(lines):
        atomic_write(path, lambda p: Path(p).write_text("".join(kept)))
    return len(lines) - len(kept)


def summary_line(stats: dict[str, float]) -> str:
    """The short live summary shown beside the progress bar."""

    def g(key: str) -> float:
        if key in stats:
            return stats[key]
        if key.startswith("disc/"):  # multi-style runs log disc/style{i}/...: show the mean over styles
            vals = [v for k, v in stats.items() if k.startswith("disc/style") and k.endswith("/" + key[5:])]
            if vals:
                return sum(vals) / len(vals)
        return float("nan")

    line = (
        f"{g('perf/steps_per_s'):.0f} steps/s | task r {g('reward/task'):+.3f} | style r {g('reward/style'):.3f} | "
        f"disc acc real {g('disc/acc_real'):.2f} fake {g('disc/acc_fake'):.2f} | "
        f"style dist {g('eval/style_distance' if 'eval/style_distance' in stats else 'train/style_distance'):.3f}"
    )
    if "episode/length" in stats:
        line += f" | ep len {g('episode/length'):.0f}"
    if "eval/pose_error_dtw" in stats:
        line += f" | pose err {g('eval/pose_error_dtw'):.3f} m | speed ratio {g('eval/speed_ratio'):.2f}"
    return line


class _SummaryProgress(Progress):
    """A progress bar with a line of live training statistics under it."""

    summary = ""

    def get_renderables(self) -> Iterable[RenderableType]:
        yield self.make_tasks_table(self.tasks)
        yield Text(self.summary, overflow="fold")


class RunLogger:
    """Writes scalars to TensorBoard (``run_dir/tb``) and ``run_dir/metrics.jsonl``, and drives a progress bar."""

    def __init__(
        self, run_dir: str | Path | None, total_steps: int, progress: bool = True, start_step: int = 0
    ) -> None:
        """Open the writers (appending); ``run_dir=None`` logs nowhere but the progress bar.

        A resumed run passes its ``start_step``: the bar starts where it stopped, and what was logged
        after that step (before a kill) is dropped from ``metrics.jsonl`` and TensorBoard. A fresh run
        (``start_step`` 0) in a directory that an earlier run logged to (one killed before its first
        checkpoint, say) starts both logs empty, so they hold one run's curve.
        """
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.writer = None
        self.jsonl = None
        if self.run_dir is not None:
            from torch.utils.tensorboard import SummaryWriter

            self.run_dir.mkdir(parents=True, exist_ok=True)
            trim_metrics(self.run_dir / METRICS_NAME, start_step)
            self.writer = SummaryWriter(str(self.run_dir / "tb"), purge_step=start_step + 1)
            self.jsonl = (self.run_dir / METRICS_NAME).open("a")
        self.progress: _SummaryProgress | None = None
        self._last: dict[str, float] = {}
        self.lines: LogLines | None = None
        if progress:
            self.progress = _SummaryProgress(
                TextColumn("[bold]train"), BarColumn(), TaskProgressColumn(), MofNCompleteColumn(), TextColumn("steps"),
                TimeRemainingColumn(),
            )  # fmt: skip
            # a minute's line in a log file or a batch job's output, where the bar is not live
            live = bar_is_live(self.progress.console)
            self.lines = LogLines("train", total_steps, "steps", begin=start_step, enabled=not live)
            self.task = self.progress.add_task("train", total=total_steps, completed=start_step)

    def __enter__(self) -> RunLogger:
        if self.progress is not None:
            self.progress.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def log(self, step: int, stats: dict[str, float]) -> None:
        """Record ``stats`` at environment step ``step``."""
        if self.writer is not None:
            for k, v in stats.items():
                self.writer.add_scalar(k, v, step)
        if self.jsonl is not None:
            try:
                self.jsonl.write(json.dumps({"step": step, **stats}) + "\n")
                self.jsonl.flush()
            except OSError as e:
                self._write_failed(e)
        if self.progress is not None:
            self._last.update(stats)  # periodic evaluations stay on the live line until the next one
            self.progress.summary = summary_line(self._last)
            self.progress.update(self.task, completed=step)
        if self.lines is not None:
            self.lines.update(step, self.progress.summary if self.progress is not None else "")

    def _write_failed(self, e: OSError) -> None:
        from ampkit.atomic import RunWriteError, write_failure

        assert self.run_dir is not None
        path = self.run_dir / METRICS_NAME
        jsonl, self.jsonl = self.jsonl, None
        try:  # closing retries the buffered line and fails again, but closes the file
            assert jsonl is not None
            jsonl.close()
        except OSError:
            pass
        kept = "the training log holds the lines before this one, and the last checkpoint is intact"
        raise RunWriteError(write_failure(path, e.errno or 0, "append to the training log", kept)) from e

    def close(self) -> None:
        """Flush and close everything."""
        if self.progress is not None:
            self.progress.stop()
            self.progress = None
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        if self.jsonl is not None:
            self.jsonl.close()
            self.jsonl = None
