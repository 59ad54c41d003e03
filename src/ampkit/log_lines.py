"""Progress as plain lines where no terminal shows a live bar (a log file, a batch job, ``nohup``).

A rich progress bar redraws in place on a terminal (or in Jupyter); written to a file it shows nothing
until the job ends. :class:`LogLines` prints one line every ``interval`` seconds instead, exactly where
rich's bar is not live, so a job's log shows how far it is while it runs.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

from rich.console import Console


def bar_is_live(console: Console) -> bool:
    """Whether a rich bar on ``console`` redraws while it runs.

    rich's own rule: in Jupyter, or on a terminal that is not dumb; elsewhere (a file, a pipe) it prints
    only when it stops.
    """
    return console.is_jupyter or (console.is_terminal and not console.is_dumb_terminal)


def _clock_text(seconds: float) -> str:
    s = int(max(seconds, 0.0))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class LogLines:
    """One progress line per ``interval`` seconds on a non-terminal stream (nothing on a terminal)."""

    def __init__(
        self,
        label: str,
        total: float,
        unit: str = "",
        begin: float = 0.0,
        interval: float = 60.0,
        stream: TextIO | None = None,
        enabled: bool | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Start the clock.

        ``label`` names the job, ``total`` is the amount at 100% (in ``unit``), ``begin`` the amount
        already done when it starts (a resumed run: the rate counts from there); ``enabled`` None: on
        exactly when a rich bar on ``stream`` (default stdout) would not be live (a caller with a bar
        passes ``not bar_is_live(bar.console)``); ``clock`` gives seconds.
        """
        self.label, self.total, self.unit, self.begin, self.interval = label, total, unit, begin, interval
        self.stream = stream if stream is not None else sys.stdout
        self.enabled = not bar_is_live(Console(file=self.stream)) if enabled is None else enabled
        self.clock = clock
        self.start = clock()
        self.last = self.start

    def line(self, done: float, info: str = "") -> str:
        """The text of the line at ``done`` (of ``total``): share, amounts, elapsed and remaining time."""
        elapsed = self.clock() - self.start
        frac = done / self.total if self.total > 0 else 0.0
        rate = (done - self.begin) / elapsed if elapsed > 0 else 0.0
        eta = _clock_text((self.total - done) / rate) if rate > 0 else "?"
        unit = f" {self.unit}" if self.unit else ""
        text = (f"{self.label}: {100.0 * frac:5.1f}% ({done:,.0f}/{self.total:,.0f}{unit}), "
                f"{_clock_text(elapsed)} elapsed, {eta} left")  # fmt: skip
        return f"{text} | {info}" if info else text

    def update(self, done: float, info: str = "", force: bool = False) -> bool:
        """Print a line if ``interval`` seconds passed since the last one (or ``force``); True if printed."""
        if not self.enabled:
            return False
        now = self.clock()
        if not force and now - self.last < self.interval:
            return False
        self.last = now
        self.stream.write(self.line(done, info) + "\n")
        self.stream.flush()
        return True


class Stages:
    """Progress through a job's named stages on stderr: a rich bar on a terminal, else one line per stage.

    ``with Stages("eval", 4) as s: s.begin("clip episodes"); ...`` (stdout stays free for ``--json``).
    """

    def __init__(self, label: str, total: int, enabled: bool = True, stream: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:  # fmt: skip
        """``total`` stages; nothing is shown unless ``enabled``; ``stream`` default stderr; ``clock`` gives seconds."""
        self.label, self.total, self.enabled, self.clock = label, total, enabled, clock
        self.stream = stream if stream is not None else sys.stderr
        self.started = 0
        """Stages begun so far (all but the last of them are done)."""
        self.start = clock()
        self.bar: Any = None

    def __enter__(self) -> Stages:
        console = Console(file=self.stream)
        if self.enabled and bar_is_live(console):
            from rich.progress import Progress

            self.bar = Progress(console=console, transient=True)
            self.bar.start()
            self.bar.add_task(self.label, total=self.total)
        return self

    def begin(self, name: str) -> None:
        """Start stage ``name``; the one before it counts as done."""
        self.started += 1
        text = f"{self.label}: {self.started}/{self.total} {name}"
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(self.bar.task_ids[0], completed=self.started - 1, description=text)
        else:
            print(f"{text} ({_clock_text(self.clock() - self.start)} elapsed)", file=self.stream, flush=True)

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.stop()
