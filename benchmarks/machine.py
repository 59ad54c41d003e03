"""What every benchmark records about the machine it ran on: the CPU model, the load and the stolen CPU time."""

from __future__ import annotations

import math
import os
import shlex
import subprocess
import sys
from pathlib import Path


def lscpu_model() -> str:
    """The CPU model name from ``lscpu`` (``?`` if it has none)."""
    out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    return next((ln.split(":", 1)[1].strip() for ln in out.splitlines() if ln.startswith("Model name")), "?")


def uptime() -> str:
    """``uptime``'s line: the time and the 1, 5 and 15-minute load averages."""
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def command_line() -> str:
    """How this benchmark was started, to paste into a shell: ``.venv/bin/python benchmarks/NAME.py ARGS``."""
    return shlex.join([".venv/bin/python", f"benchmarks/{Path(sys.argv[0]).name}", *sys.argv[1:]])


def cpu_times() -> list[int]:
    """The machine's CPU time counters in clock ticks; ``[]`` where there is no ``/proc/stat``.

    ``/proc/stat``'s first line: user, nice, system, idle, iowait, irq, softirq, steal, ...
    """
    try:
        with open("/proc/stat") as f:
            return [int(v) for v in f.readline().split()[1:]]
    except OSError:
        return []


def stolen_share(before: list[int], after: list[int]) -> float:
    """The share of CPU time that the hypervisor took (``steal``, the 8th counter) between two :func:`cpu_times`.

    A virtual machine's cores are shared with other guests: at 30% steal a benchmark gets about 70% of the
    cores it would get alone, whatever this machine's own load. NaN when the counters are missing.
    """
    if len(before) < 8 or len(after) < 8:
        return float("nan")
    total = sum(after[:8]) - sum(before[:8])
    return (after[7] - before[7]) / total if total > 0 else float("nan")


def append_section(lines: list[str], out: str | None) -> str:
    """Print the markdown ``lines`` and append them to the results file ``out`` (None: print only); the text."""
    text = "\n".join(lines) + "\n"
    print(text)
    if out is not None:
        with open(out, "a") as f:
            f.write(text)
    return text


def machine_line(uptime_before: str, ticks_before: list[int]) -> str:
    """The results line on the machine: CPU model and cores, ``uptime`` before and now, the hypervisor's share.

    Args:
        uptime_before: :func:`uptime` when the benchmark started.
        ticks_before: :func:`cpu_times` when the benchmark started.
    """
    stolen = stolen_share(ticks_before, cpu_times())
    steal = "unknown" if math.isnan(stolen) else f"{100 * stolen:.1f}%"
    return (
        f"Machine: {lscpu_model()}, {os.cpu_count()} cores; `uptime` before: {uptime_before}; after: {uptime()}; "
        f"the hypervisor took {steal} of the CPU time in between  "
    )
