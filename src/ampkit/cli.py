"""The ``ampkit`` command line.

Each command is a plain function in the module that owns the work, with typed, documented
arguments; tyro turns its signature into flags. ``COMMANDS`` maps a command (or a group and a
command, such as ``motion list``) to ``"module:function"``, imported only when called, so
``ampkit --help`` stays fast and a command's heavy dependencies load only for that command.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Sequence
from typing import Any

COMMANDS: dict[str, str] = {
    "train": "ampkit.train.commands:train",
    "eval": "ampkit.train.commands:eval",
    "envs": "ampkit.train.commands:envs",
    "motion list": "ampkit.motion.commands:motion_list",
    "motion info": "ampkit.motion.commands:motion_info",
    "motion export": "ampkit.motion.commands:motion_export",
    "motion import": "ampkit.motion.commands:motion_import",
    "motion retarget": "ampkit.retarget.commands:motion_retarget",
    "motion render": "ampkit.eval.commands:motion_render",
    "render": "ampkit.eval.commands:render",
    "export": "ampkit.export:export",
    "plot": "ampkit.eval.commands:plot",
    "sim mjcf": "ampkit.sim.commands:sim_mjcf",
    "pose-demo": "ampkit.structured.commands:pose_demo",
    "sweep style-weight": "ampkit.train.sweep:sweep_style_weight",
}


#: The arguments of the command being run (``train --nproc`` passes them on to its ranks).
current_argv: list[str] = []


def _resolve(target: str) -> Callable[..., Any]:
    module, _, name = target.partition(":")
    return getattr(importlib.import_module(module), name)  # type: ignore[no-any-return]


def _usage() -> str:
    lines = ["usage: ampkit COMMAND [ARGS] (ampkit COMMAND --help for its flags)", "", "commands:"]
    for cmd, target in COMMANDS.items():
        doc = (_resolve(target).__doc__ or "").strip().splitlines()
        lines.append(f"  {cmd:<16} {doc[0] if doc else ''}")
    return "\n".join(lines)


REPEATABLE = ("--set",)
"""Flags that may be given more than once (each adds a value); any other flag given twice is an error."""


def repeated_flag(args: Sequence[str]) -> str | None:
    """The first flag (other than :data:`REPEATABLE`) that ``args`` gives more than once, or None.

    Repeated, tyro keeps only the last (``--clip a --clip b`` trained on b alone); values after ``--`` are not flags.
    """
    seen: set[str] = set()
    for a in args:
        if a == "--":
            break
        if a.startswith("--") and len(a) > 2 or len(a) == 2 and a[0] == "-" and a[1].isalpha():  # --clip, -o
            flag = a.partition("=")[0]
            if flag in seen and flag not in REPEATABLE:
                return flag
            seen.add(flag)
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Dispatch ``argv`` to a command; returns the process exit code."""
    import tyro

    args = list(sys.argv[1:] if argv is None else argv)
    current_argv[:] = args
    for n in (2, 1):
        key = " ".join(args[:n])
        if len(args) >= n and key in COMMANDS:
            from ampkit.errors import ConfigError, MotionDataError, NonFiniteError

            again = repeated_flag(args[n:])
            if again is not None:
                print(f"ampkit {key}: error: {again} is given more than once, and only the last would count; give "
                      f"it once (several values after one flag, e.g. --clip a.npz b.npz)", file=sys.stderr)  # fmt: skip
                return 2
            fn = _resolve(COMMANDS[key])
            try:
                result = tyro.cli(fn, args=args[n:], prog=f"ampkit {key}")
            except (MotionDataError, ConfigError, NonFiniteError) as e:
                print(f"ampkit {key}: error: {e}", file=sys.stderr)
                return 2
            except OSError as e:  # a folder that cannot be made, a read-only run directory: one line naming the path
                if e.filename is None:
                    raise
                where = f"{e.filename} -> {e.filename2}" if e.filename2 else f"{e.filename}"
                print(f"ampkit {key}: error: {where}: {e.strerror or e}", file=sys.stderr)
                return 2
            return int(result) if isinstance(result, int) else 0
    if not args or args[0] in ("-h", "--help"):
        print(_usage())
        return 0
    groups = {c.split()[0] for c in COMMANDS if " " in c}
    if args[0] in groups and (len(args) == 1 or args[1].startswith("-")):  # `ampkit motion`
        subs = ", ".join(c for c in COMMANDS if c.startswith(args[0] + " "))
        print(f"ampkit: {args[0]} needs a subcommand: {subs}\n", file=sys.stderr)
    else:
        import difflib

        typed = " ".join(args[:2]) if args[0] in groups else args[0]
        near = difflib.get_close_matches(typed, list(COMMANDS), n=1)
        hint = f" (did you mean '{near[0]}'?)" if near else ""
        print(f"ampkit: unknown command '{typed}'{hint}\n", file=sys.stderr)
    print(_usage(), file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
