"""``ampkit sim ...``: inspect the generated MuJoCo models."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import tyro

from ampkit.atomic import atomic_write
from ampkit.characters import get_character
from ampkit.characters.mjcf import MJCFConfig, build_mjcf, load_model
from ampkit.errors import ConfigError


def sim_mjcf(
    character: Annotated[str, tyro.conf.Positional],
    out: Path | None = None,
    ball_actuator: str = "orientation",
    sim_hz: float = 600.0,
) -> None:
    """Write a character's generated MJCF (standing on the floor), e.g. to open it in MuJoCo's viewer.

    Args:
        character: a registered character (`ampkit envs` uses humanoid, laikago and a1), or a robot's .toml file.
        out: file to write; default: print to stdout.
        ball_actuator: ball-joint PD servo: ``orientation`` or ``position3``.
        sim_hz: physics rate (the MJCF timestep is its inverse).
    """
    spec = get_character(character)  # ConfigError naming the known ones
    if not sim_hz > 0:
        raise ConfigError(f"--sim-hz must be > 0, got {sim_hz}")
    if out is not None:  # checked before the compile (ampkit.motion.commands.check_output is a layer above)
        try:
            bad = out.is_dir() or any(p.exists() and not p.is_dir() for p in out.parents)
        except OSError as e:  # a name too long to look up
            raise ConfigError(f"--out {out}: {e.strerror or e}") from None
        if bad:
            raise ConfigError(f"--out {out}: is a directory, or lies under a file; give a file name")
    cfg = MJCFConfig(timestep=1.0 / sim_hz, ball_actuator=ball_actuator)
    model = load_model(spec, cfg)
    text = build_mjcf(spec, cfg, root_height=float(model.qpos0[2]))
    if out is None:
        print(text)
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out, lambda tmp: Path(tmp).write_text(text), then="write it again")  # a failed write keeps the old
    summary = {
        "file": str(out),
        "bodies": int(model.nbody) - 1,
        "nq": int(model.nq),
        "nv": int(model.nv),
        "nu": int(model.nu),
    }
    print(json.dumps(summary))
