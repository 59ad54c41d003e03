"""The physics limit of a training run, measured on the states it simulates (issue 12, "the honest limit").

:func:`physics_limit` builds the run's environment with one stepping thread (so the model is the
trainer's, ``CharacterEnv(...).sim.model``) and measures, alternately in short chunks so that the
machine's load falls on both alike (:func:`ampkit.sim.limit.compare_control_rates`):

- ``rsi``: single-thread control steps/s (``substeps`` x ``mujoco.mj_step``, one MjData) from
  reference-state-initialisation states at random phases of the run's clips, PD targets tracking
  the reference, a fresh RSI state every 30 control steps (1 s) or after a fall: the new limit;
- ``standing``: the same from the standing default pose (about 8 foot contacts against about 2),
  restarted every 60 steps: the old method, which understates the limit.

Run as a script, it prints both with their mean contact counts, their ratio, ``uptime`` before and
after, the date and ``lscpu``'s model name, as markdown::

    .venv/bin/python benchmarks/physics_limit.py --seconds 30
    .venv/bin/python benchmarks/physics_limit.py --env humanoid-multistyle --seconds 30
"""

from __future__ import annotations

import argparse
import datetime
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ampkit.envs import get_env, make_env
from ampkit.sim.limit import ControlRate, compare_control_rates
from ampkit.train.config import TrainConfig, resolved


@dataclass(frozen=True)
class PhysicsLimit:
    """Both single-thread rates of one measurement; the limit on ``c`` cores is ``c * rsi.control_steps_per_s``."""

    standing: ControlRate
    rsi: ControlRate

    @property
    def ratio(self) -> float:
        """Standing-pose rate over RSI rate (< 1: the old limit understated the machine)."""
        return self.standing.control_steps_per_s / self.rsi.control_steps_per_s


def env_clips(env: str) -> tuple[str, ...]:
    """The clips registered environment ``env`` trains on by default (a multi-style env: all its styles')."""
    return tuple(get_env(env).env_config.clips)


def run_clips(cfg: TrainConfig) -> tuple[str, ...]:
    """The clips a run trains on: its config's (``--clip``, ``--set`` env_config overrides), else ``env_clips``."""
    return tuple(resolved(cfg).env_config.clips)


def physics_limit(
    clips: Sequence[str] | None = None,
    env: str = "humanoid-imitate",
    seconds: float = 3.0,
    seed: int = 0,
    config: Any = None,
    **env_overrides: Any,
) -> PhysicsLimit:
    """Standing-pose and RSI single-thread control rates of ``env``'s model on ``clips`` (default: its own).

    Args:
        clips: the run's clips (a TrainConfig's ``clips``; for a multi-style env, the union of its styles').
        env: registered environment whose model, rates and early-termination flags are used.
        seconds: ``mj_step`` seconds for each of the two rates (so about twice that in wall time).
        seed: seed of the RSI draws.
        config: the run's whole environment config (``resolved(cfg).env_config``) instead of ``env``'s with
            ``clips`` and ``env_overrides``: a multi-style run whose styles have other clips than the registry's.
        env_overrides: the run's own environment-config fields that change the physics (``sim_hz``, ...):
            a run at 300 Hz has twice the control rate of the registry's 600 Hz.
    """
    if config is not None:
        import dataclasses

        from ampkit.envs.registry import build_env

        e: Any = build_env(dataclasses.replace(config, threads=1), 1, seed)
    else:
        over = {"clips": tuple(clips)} if clips else {}
        e = make_env(env, 1, seed, threads=1, **over, **env_overrides)
    sim, lib = e.sim, e.lib  # type: ignore[attr-defined]
    flags = [bool(f) for f in e.clip_terminates]  # type: ignore[attr-defined]
    margin = e.cfg.ground_margin  # type: ignore[attr-defined]  # falls judged as the run judges them
    standing, rsi = compare_control_rates(sim, lib, seconds, seed=seed, end_on_fall=flags, ground_margin=margin)
    return PhysicsLimit(standing, rsi)


def mean_limit(limits: Sequence[PhysicsLimit]) -> PhysicsLimit:
    """The mean of several measurements' rates and contact counts (e.g. before and after training)."""
    import dataclasses

    import numpy as np

    def avg(rates: list[ControlRate]) -> ControlRate:
        return dataclasses.replace(
            rates[0],
            control_steps_per_s=float(np.mean([r.control_steps_per_s for r in rates])),
            mj_steps_per_s=float(np.mean([r.mj_steps_per_s for r in rates])),
            mean_ncon=float(np.mean([r.mean_ncon for r in rates])),
            control_steps=sum(r.control_steps for r in rates),
            segments=sum(r.segments for r in rates),
            falls=sum(r.falls for r in rates),
            seconds=sum(r.seconds for r in rates),
            cpu_share=float(np.mean([r.cpu_share for r in rates])),
            start_root_height=np.concatenate([r.start_root_height for r in rates]),
        )

    return PhysicsLimit(avg([x.standing for x in limits]), avg([x.rsi for x in limits]))


def limit_line(name: str, lim: PhysicsLimit) -> str:
    """One markdown-ready sentence: both rates, their contact counts and the ratio."""
    s, r = lim.standing, lim.rsi
    return (
        f"{name}: RSI states {r.control_steps_per_s:.0f} control steps/s (mean ncon {r.mean_ncon:.2f}, "
        f"{r.falls}/{r.segments} segments ended by a fall), standing pose {s.control_steps_per_s:.0f}/s "
        f"(ncon {s.mean_ncon:.2f}); standing/RSI {lim.ratio:.3f}; CPU share {r.cpu_share:.2f} / {s.cpu_share:.2f}"
    )


def _sh(*cmd: str) -> str:
    return subprocess.run(cmd, capture_output=True, text=True).stdout.strip()


def main() -> None:
    """Measure once and print a markdown table with the command, date, CPU model and load."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="humanoid-imitate")
    ap.add_argument("--clips", nargs="*", default=None, help="the run's clips (default: the env's own)")
    ap.add_argument("--seconds", type=float, default=30.0, help="mj_step seconds for each of the two rates")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    load0 = _sh("uptime")
    start = datetime.datetime.now(datetime.UTC)
    lim = physics_limit(args.clips, args.env, args.seconds, args.seed)
    load1 = _sh("uptime")
    model = next((ln.split(":", 1)[1].strip() for ln in _sh("lscpu").splitlines() if ln.startswith("Model name")), "?")
    clips = args.clips or list(env_clips(args.env))
    cmd = f".venv/bin/python benchmarks/physics_limit.py --env {args.env} --seconds {args.seconds:g}" + (
        f" --clips {' '.join(args.clips)}" if args.clips else ""
    )
    rows = [
        f"Command: `{cmd}` — {start:%Y-%m-%d %H:%M} UTC; CPU `{model}`; clips {clips}.  ",
        f"`uptime` before: {load0}  ",
        f"`uptime` after: {load1}\n",
        "| states | control steps/s (1 thread) | mj_step/s | mean ncon | control steps | segments | falls | "
        "CPU share |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in (lim.standing, lim.rsi):
        rows.append(
            f"| {r.states} | {r.control_steps_per_s:.0f} | {r.mj_steps_per_s:.0f} | {r.mean_ncon:.2f} | "
            f"{r.control_steps} | {r.segments} | {r.falls} | {r.cpu_share:.2f} |"
        )
    rows.append(f"\nstanding / RSI rate: **{lim.ratio:.3f}**")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
