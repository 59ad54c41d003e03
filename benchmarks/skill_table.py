"""The AMP paper's skill table (its Table 3) on 2 CPU cores: ``humanoid-imitate`` on each clip for a wall-clock budget.

For each clip (bare names: ``walk``, ``run``, ``spinkick`` ... = pybullet's ``humanoid3d_<name>``) the
environment's default config (the clip's own contacts decide what counts as a fall, and rolls, get-ups
and crawls train without early termination: :class:`ampkit.envs.character_env.CharacterEnvConfig`)
trains for ``--minutes`` of training time, evaluated every ``--eval-minutes`` with the full evaluation
(8 deterministic 10 s episodes from 4 even and 4 random clip phases, early termination off: DTW pose
error, speed ratio, fall rate). Each clip's row goes into the "Skill table" section of ``--out``
(replacing an older row of the same clip and seed), beside the paper's AMP and tracking pose errors;
the evaluation curve goes to ``benchmarks/figures/skill_<clip>_s<seed>.json`` and a contact sheet (one
frame a second of the episode from the clip's start, policy orange, reference blue) to
``benchmarks/figures/skill_<clip>_s<seed>_sheet.png``. Usage::

    .venv/bin/python benchmarks/skill_table.py --clips run jump --minutes 60
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ampkit.characters import get_character
from ampkit.eval.contact_sheet import contact_sheet
from ampkit.eval.render import RenderError
from ampkit.train.recipes import make_config
from ampkit.train.rollout import run_episode
from ampkit.train.trainer import Trainer

sys.path.insert(0, str(Path(__file__).resolve().parent))
from humanoid_walk import evaluate  # noqa: E402
from machine import lscpu_model  # noqa: E402
from timed import train_for_minutes  # noqa: E402

#: The paper's Table 3: pose error (m, after DTW), AMP / motion tracking.
PAPER = {
    "backflip": (0.150, 0.076), "cartwheel": (0.067, 0.039), "crawl": (0.049, 0.044), "dance_a": (0.055, 0.038),
    "jump": (0.083, 0.033), "roll": (0.088, 0.072), "run": (0.075, 0.028), "spin": (0.047, 0.063),
    "spinkick": (0.058, 0.042), "walk": (0.030, 0.018),
}  # fmt: skip
SECTION = "## Skill table (issue 15)"
#: What every imitation section's rows measure (after the env's name), and what each row names.
EVALUATION = (
    "trained on one clip for a wall-clock budget on 2 CPU cores, then the full evaluation: 8 deterministic 10 s "
    "episodes (clip phases 0, 1/4, 1/2, 3/4 and 4 random), early termination off. Pose error: mean ± spread (std) "
    "over those episodes, after DTW"
)
ROW_NAMES = (
    "Each row names its command, date, machine load and contact sheet "
    "(`benchmarks/figures/skill_<clip>_s<seed>_sheet.png`, one frame a second)."
)
TABLE = [
    "| clip | seed | pose error (m) | fall rate | speed ratio | env steps | train min | paper AMP / tracking | "
    "date, load | command |",
    "|---|---:|---:|---:|---:|---:|---:|---|---|---|",
]
HEADER = [
    SECTION,
    "",
    f"`humanoid-imitate` {EVALUATION}, as the paper measures it. Fall rate: "
    "share of episodes in which a body touched the ground that the clip keeps off it (the feet, and every "
    "body that some clip frame brings within 3 cm of the floor, may touch it: a cartwheel's wrists, a roll's back; "
    "the run's shins too, at 0-2 cm in its clip; the run row was measured when every non-foot contact counted). "
    f"Paper: AMP / motion tracking pose error from its Table 3 (100-300M samples). {ROW_NAMES}",
    "",
    *TABLE,
]


def clip_name(bare: str, env: str = "humanoid-imitate") -> str:
    """The shipped clip of a bare skill-table label (``run`` -> ``humanoid3d_run``; other envs' names as given)."""
    if env != "humanoid-imitate" or bare.startswith("humanoid3d_"):
        return bare
    return f"humanoid3d_{bare}"


def section(env: str) -> tuple[str, list[str]]:
    """The RESULTS section title and header of ``env``'s rows (the skill table for the humanoid)."""
    if env == "humanoid-imitate":
        return SECTION, HEADER
    title = f"## Imitation on {env} (issue 17: a character brought in by retargeting)"
    text = (
        f"`{env}` {EVALUATION}. Fall rate: share of episodes in which a body that the clip keeps off the ground "
        f"touched it (the feet always may). The paper has no numbers for this character (nan). {ROW_NAMES}"
    )
    return title, [title, "", text, "", *TABLE]


def train_clip(
    bare: str, minutes: float, eval_minutes: float, seed: int, run_dir: Path, env: str = "humanoid-imitate"
) -> dict[str, Any]:
    """Train one clip for ``minutes`` of training time; the evaluation curve and the final trainer."""
    cfg = make_config(env, seed=seed, clips=(clip_name(bare, env),))
    torch.set_num_threads(cfg.threads)
    trainer = Trainer(cfg, run_dir)
    curve = [{"minutes": 0.0, "steps": 0, **evaluate(trainer)}]

    def at_eval(train_s: float) -> None:
        curve.append({"minutes": train_s / 60, "steps": trainer.steps, **evaluate(trainer)})
        last = curve[-1]
        print(f"{bare} {train_s / 60:.0f} min: pose error {last['pose_error_dtw']:.3f} m, fall rate "
              f"{last['fall_rate']:.2f}, speed ratio {last['speed_ratio']:.2f}", flush=True)  # fmt: skip
        trainer.save()

    train_time = train_for_minutes(trainer, minutes, bare, eval_minutes, at_eval)
    return {"trainer": trainer, "curve": curve, "train_s": train_time}


def write_sheet(trainer: Trainer, path: Path) -> str:
    """The contact sheet of a 10 s deterministic episode from the clip's start; its path or why there is none."""
    ep = run_episode(trainer.policy, trainer.cfg, 10.0)
    try:
        contact_sheet(get_character(ep.character), ep.policy, path, reference=ep.reference, fps=ep.fps,
                      period=ep.clip_period, cols=6)  # fmt: skip
    except RenderError as e:
        return f"none ({e})"
    return f"`{path.relative_to(Path(__file__).resolve().parent.parent)}`"


def upsert_rows(text: str, rows: dict[str, str], env: str = "humanoid-imitate") -> str:
    """``text`` with the env's section holding ``rows`` (key ``clip|seed``), older rows of those keys replaced."""
    lines = text.splitlines()
    title, header = section(env)
    if title not in lines:
        lines += ["", *header]
    start = lines.index(title)
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    body = lines[start:end]
    key = re.compile(r"^\| (\S+) \| (\d+) \|")
    kept = [ln for ln in body if not ((m := key.match(ln)) and f"{m[1]}|{m[2]}" in rows)]
    # after the last row of the table under the section's own header (notes and other tables may follow it)
    head = kept.index(TABLE[0]) if TABLE[0] in kept else None
    if head is None:
        kept += ["", *TABLE]
        head = len(kept) - 2
    last_row = head + 1
    while last_row + 1 < len(kept) and kept[last_row + 1].startswith("|"):
        last_row += 1
    kept[last_row + 1 : last_row + 1] = list(rows.values())
    return "\n".join([*lines[:start], *kept, *lines[end:]]) + "\n"


def main() -> None:
    """Train and evaluate each clip, one after the other; write rows, curves and contact sheets."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", nargs="+", default=["walk", "run", "jump", "spinkick", "cartwheel", "backflip", "roll"])
    ap.add_argument("--minutes", type=float, default=60.0, help="training-time budget per clip")
    ap.add_argument("--eval-minutes", type=float, default=10.0, help="minutes between evaluations")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--env", default="humanoid-imitate", help="an imitation env (a1-imitate: the A1's own table)")
    ap.add_argument("--run-root", default="runs/skill_table")
    ap.add_argument("--out", default="benchmarks/RESULTS.md")
    args = ap.parse_args()
    figs = Path(__file__).resolve().parent / "figures"
    for bare in args.clips:
        run_dir = Path(args.run_root) / f"{args.env}_{bare}_s{args.seed}"
        load_start = os.getloadavg()[0]
        res = train_clip(bare, args.minutes, args.eval_minutes, args.seed, run_dir, args.env)
        trainer, final = res["trainer"], res["curve"][-1]
        stem = f"skill_{bare}_s{args.seed}"
        (figs / f"{stem}.json").write_text(json.dumps(res["curve"], indent=1, default=str))
        sheet = write_sheet(trainer, figs / f"{stem}_sheet.png")
        load = os.getloadavg()
        paper = args.env == "humanoid-imitate"
        amp, track = PAPER.get(bare, (np.nan, np.nan)) if paper else (np.nan, np.nan)
        env_arg = "" if paper else f" --env {args.env}"
        row = (
            f"| {bare} | {args.seed} | {final['pose_error_dtw']:.3f} ± {final['pose_error_dtw_std']:.3f} | "
            f"{final['fall_rate']:.2f} | {final['speed_ratio']:.2f} ± {final['speed_ratio_std']:.2f} | "
            f"{trainer.steps:,} | {res['train_s'] / 60:.1f} | {amp:.3f} / {track:.3f} | "
            f"{datetime.date.today()}, load {load_start:.2f} before, {load[0]:.2f} after ({lscpu_model()}) | "
            f"`benchmarks/skill_table.py{env_arg} --clips {bare} --minutes {args.minutes:g} --seed {args.seed}`; "
            f"sheet {sheet} |"
        )
        print(row)
        out = Path(args.out)
        out.write_text(upsert_rows(out.read_text() if out.exists() else "", {f"{bare}|{args.seed}": row}, args.env))
        flags = "; ".join(final.get("flags", [])) or "-"
        subprocess.run(["uptime"], check=False)
        print(f"{bare}: flags {flags}")


if __name__ == "__main__":
    main()
