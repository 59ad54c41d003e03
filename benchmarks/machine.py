"""What every benchmark records about the machine it ran on: the CPU model and the load."""

from __future__ import annotations

import subprocess


def lscpu_model() -> str:
    """The CPU model name from ``lscpu`` (``?`` if it has none)."""
    out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    return next((ln.split(":", 1)[1].strip() for ln in out.splitlines() if ln.startswith("Model name")), "?")


def uptime() -> str:
    """``uptime``'s line: the time and the 1, 5 and 15-minute load averages."""
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def append_section(lines: list[str], out: str) -> str:
    """Print the markdown ``lines`` and append them to the results file ``out``; returns the text."""
    text = "\n".join(lines) + "\n"
    print(text)
    with open(out, "a") as f:
        f.write(text)
    return text
