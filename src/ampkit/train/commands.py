"""``ampkit train``, ``ampkit eval`` and ``ampkit envs``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated, Any

import torch
import tyro

from ampkit.envs import get_env, list_envs
from ampkit.envs.vec_env import StyledEnv
from ampkit.train.config import TrainConfig, parse_set
from ampkit.train.recipes import make_config


def train(
    env: str = "humanoid-imitate",
    steps: int | None = None,
    run_dir: Path | None = None,
    seed: int = 0,
    num_envs: int | None = None,
    clip: tuple[str, ...] = (),
    preset: str | None = None,
    resume: Path | None = None,
    threads: int | None = None,
    task_only: bool = False,
    set_: Annotated[tuple[str, ...], tyro.conf.arg(name="set"), tyro.conf.UseAppendAction] = (),
    progress: bool = True,
) -> int:
    """Train a policy with AMP (default: the humanoid imitating humanoid3d_walk), with checkpoints and logs.

    Args:
        env: registered environment (see `ampkit envs`).
        steps: environment steps to train for (default: the environment's own budget); with
            --resume, the new total.
        run_dir: where checkpoint.pt, config.json, run_info.json, metrics.jsonl and tb/ go (default runs/ENV).
        seed: random seed; the same seed gives the same parameters.
        num_envs: environments stepped together (default: the environment's own).
        clip: reference clips (shipped names or .txt/.npz paths) replacing the environment's own.
        preset: a named group of settings, e.g. `paper` (the AMP paper's network sizes).
        resume: continue the run in this directory exactly where its last checkpoint stopped.
        threads: torch threads (default: the environment's own).
        task_only: train without the discriminator (task reward only), as a baseline.
        set_: any training-config field as FIELD=VALUE, repeatable, e.g. --set amp.w_style=0.3 --set
            ppo.gamma=0.95 (tuples as 512,256); applied last, validated by the field's own check.
        progress: show the progress bar.
    """
    from ampkit.train.trainer import Trainer

    if resume is not None:
        if set_:
            from ampkit.errors import ConfigError

            raise ConfigError(f"--set {' '.join(set_)}: a resumed run keeps its own config (--resume {resume})")
        trainer = Trainer.resume(resume, total_steps=steps)
        out = resume
        env = trainer.cfg.env
    else:
        extra: dict[str, Any] = {"amp.enabled": not task_only}
        if num_envs is not None:
            extra["num_envs"] = num_envs
        if threads is not None:
            extra["threads"] = threads
        if clip:
            extra["clips"] = tuple(clip)
        extra.update(parse_set(TrainConfig, set_))
        cfg = make_config(env, steps, seed, preset, **extra)
        out = run_dir if run_dir is not None else Path("runs") / env
        trainer = Trainer(cfg, out)
    if trainer.masked_features:
        n = trainer.masked_features
        print(f"discriminator: {n} features that the reference never varies are left out (amp.mask_constant_features)")
    stats = trainer.train(progress=progress)
    line = f"trained {trainer.steps} steps on {env}: style distance {stats.get('eval/style_distance', math.nan):.3f}"
    if "episode/length" in stats:
        line += f", episode length {stats['episode/length']:.0f}"
    if "eval/pose_error_dtw" in stats:
        line += f", DTW pose error {stats['eval/pose_error_dtw']:.3f} m"
    print(f"{line}; checkpoint in {out} (resume with --resume {out})")
    return 0


def eval(
    run_dir: Annotated[Path, tyro.conf.Positional],
    json_out: Annotated[bool, tyro.conf.arg(name="json")] = False,
    steps: int | None = None,
    num_envs: int | None = None,
    seed: int = 12345,
    seconds: float = 10.0,
    phases: int = 4,
    rsi: int = 4,
    classifier: bool = True,
    record: Path | None = None,
) -> int:
    """Evaluate a trained run's deterministic policy.

    Character environments: deterministic episodes of --seconds from --phases evenly spaced clip
    phases and --rsi random ones per clip, early termination off; their pose error (DTW), speed
    ratio, cadence ratio, foot skate, penetration, jerk (each beside the clip's own value and with
    its spread over episodes), fall rate, the style distance on their windows beside its noise
    floor, per feature group, and a held-out classifier's AUC. Every environment: the task return
    and episode length of deterministic episodes from the environment's own resets.

    Args:
        run_dir: a directory written by `ampkit train`.
        json_out: print one JSON object instead of a table.
        steps: control steps per environment of the reset-based evaluation (default: two episode lengths).
        num_envs: environments of the reset-based evaluation (default 64; 16 for character environments).
        seed: seed of the evaluation environments, phases and reference samples.
        seconds: length of each deterministic phase episode (character envs).
        phases: evenly spaced clip phases per clip (character envs).
        rsi: random clip phases per clip (character envs).
        classifier: also fit the held-out policy-vs-reference classifier (its AUC; a few seconds).
        record: write the episode from the first clip's start to this .npz (ampkit's clip format).
    """
    from ampkit.errors import ConfigError
    from ampkit.eval.character_eval import EvalConfig
    from ampkit.train.rollout import load_run_policy
    from ampkit.train.trainer import evaluate_policy, make_eval_env

    cfg, policy, state = load_run_policy(run_dir)
    torch.set_num_threads(cfg.threads)
    character = get_env(cfg.env).is_character
    if record is not None and not character:
        raise ConfigError(f"--record: run env {cfg.env!r} is not a character environment; nothing to record")
    env = make_eval_env(cfg, num_envs or (16 if character else 64), seed)
    result: dict[str, Any] = {"env": cfg.env, "steps_trained": int(state["steps"]), "amp": cfg.amp.enabled}
    result.update(evaluate_policy(policy, env, steps))
    if character:
        result["reset_fall_rate"] = result.pop("fall_rate")
        result["reset_style_distance"] = result.pop("style_distance")
        ecfg = EvalConfig(seconds=seconds, phases=phases, rsi=rsi, seed=seed, classifier=classifier)
        result.update(character_metrics(cfg, policy, ecfg, record))
    if isinstance(env, StyledEnv):  # multi-style: per-command fidelity and an independent classifier
        from ampkit.eval.multistyle import multi_style_metrics

        result.update(multi_style_metrics(policy, env))
    if json_out:
        print(json.dumps(result))
    else:
        print_eval_table(run_dir, result)
    return 0


def print_eval_table(run_dir: Path, result: dict[str, Any]) -> None:
    """The evaluation as a rich table: headline numbers beside the clip's, then the rest and the flags."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"eval {run_dir}")
    for col in ("metric", "policy", "spread", "clip"):
        table.add_column(col, justify="left" if col == "metric" else "right")

    def f(v: Any) -> str:
        return f"{v:.4f}" if isinstance(v, float) else str(v)

    for k, v in result.items():
        if k.endswith("_std") or k.startswith("ref_") or isinstance(v, dict) or k == "flags":
            continue
        ref = result.get(f"ref_{k}", "")
        table.add_row(k, f(v), f(result.get(f"{k}_std", "")), f(ref))
    for k, v in result.items():
        if isinstance(v, dict):
            table.add_row(k, ", ".join(f"{a}: {f(b)}" for a, b in v.items() if not isinstance(b, dict)), "", "")
    console = Console()
    console.print(table)
    for flag in result.get("flags", []):
        console.print(f"[bold yellow]flag:[/] {flag}")


def character_metrics(cfg: TrainConfig, policy: Any, ecfg: Any, record: Path | None = None) -> dict[str, Any]:
    """:func:`ampkit.train.rollout.evaluate_run`; ``record`` saves the first clip's episode from t = 0 as a clip."""
    from ampkit.characters import get_character
    from ampkit.motion.formats.npz import save_npz
    from ampkit.train.rollout import episode_arrays, evaluate_run, run_episode

    out = evaluate_run(policy, cfg, ecfg)
    if record is not None:
        ep = run_episode(policy, cfg, ecfg.seconds, clip=0, seed=ecfg.seed)
        skel = get_character(ep.character).skeleton()
        save_npz(record, **episode_arrays(ep, list(skel.dof_joint_names), list(skel.body_names)))
        out["record"] = str(record)
    return out


def envs() -> int:
    """List the registered environments: name, character, task, description."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title="environments")
    for col in ("name", "character", "task", "description"):
        table.add_column(col)
    for e in list_envs():
        table.add_row(e.name, e.character, e.task, e.description)
    Console().print(table)
    return 0
