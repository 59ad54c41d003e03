"""The task table's returns against what standing still and obeying the command score (issue 15).

Reads the per-band rows that ``benchmarks/humanoid_tasks.py`` wrote (``benchmarks/figures/tasks_*.json``,
or the files given) and puts beside each band's normalised task return the returns of the two scripted
point movers of :mod:`ampkit.eval.task_bounds` on the same task and band, and the share of the way from
standing to obeying that the policy covers (:meth:`~ampkit.eval.task_bounds.TaskBounds.progress`): 0 is
no better than standing still, 1 is as good as a mover that turns at once and keeps the commanded speed.
The tasks are the default :class:`~ampkit.envs.tasks.TaskConfig` at each band's speeds (as the variants'
are, but for ``start_goal_spread``, which only moves each episode's first goal). Usage::

    .venv/bin/python benchmarks/task_bounds_table.py                     # every tasks_*.json
    .venv/bin/python benchmarks/task_bounds_table.py benchmarks/figures/tasks_heading-walk_s0.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ampkit.envs.tasks import TaskConfig
from ampkit.eval.task_bounds import task_bounds

FIGURES = Path(__file__).resolve().parent / "figures"


def task_name(path: Path) -> str:
    """``heading`` or ``location``, from a ``tasks_<variant>_s<seed>.json`` file name."""
    variant = path.name.removeprefix("tasks_")
    for name in ("heading", "location"):
        if variant.startswith(name):
            return name
    raise ValueError(f"{path}: the file name names no task (expected tasks_heading-... or tasks_location-...)")


def rows_for(path: Path, num_envs: int) -> list[str]:
    """The markdown rows of one file's bands."""
    name, out = task_name(path), []
    for r in json.loads(path.read_text()):
        lo, hi = r["band"]
        b = task_bounds(TaskConfig(name=name, speed_range=(lo, hi)), num_envs=num_envs)
        label = path.stem.removeprefix("tasks_")
        out.append(f"| {label} | {lo:g}-{hi:g} | {r['task_return']:.3f} | {b.standing:.3f} | {b.obeying:.3f} | "
                   f"{b.progress(r['task_return']):+.2f} |")  # fmt: skip
    return out


def main() -> None:
    """Print the table of every given (or found) file."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*", type=Path)
    ap.add_argument("--num-envs", type=int, default=4096, help="scripted episodes per band (10 s each)")
    args = ap.parse_args()
    files = args.files or sorted(FIGURES.glob("tasks_*.json"))
    print("| run | target speed m/s | task return | standing still | obeying | from standing to obeying |")
    print("|---|---|---:|---:|---:|---:|")
    for f in files:
        print("\n".join(rows_for(f, args.num_envs)))


if __name__ == "__main__":
    main()
