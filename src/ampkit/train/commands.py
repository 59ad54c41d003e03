"""``ampkit train``, ``ampkit eval`` and ``ampkit envs``."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import torch
import tyro

from ampkit.characters.spec_file import file_path, is_character_file
from ampkit.envs import get_env, list_envs
from ampkit.envs.vec_env import StyledEnv
from ampkit.errors import ConfigError
from ampkit.log_lines import Stages
from ampkit.train.config import TrainConfig, load_config, parse_set, resolved
from ampkit.train.recipes import make_config

#: Seeds are whole numbers in [0, MAX_SEED] (numpy's range; torch takes them, and derived seeds stay in 64 bits).
MAX_SEED = 2**32 - 1
#: Most torch threads a command sets: more only exhaust the machine's thread and memory limits.
MAX_THREADS = max(256, os.cpu_count() or 1)
#: Most environments stepped together (train, eval): past it the buffers alone outgrow a machine's memory.
MAX_NUM_ENVS = 65_536

_T = TypeVar("_T")


def termination_note(cfg: TrainConfig) -> str | None:
    """The line that names the run's clips trained without early termination by the per-clip default, or None.

    Clips that lie on the ground (rolls, get-ups, crawls) train without it unless the run sets
    ``env_config.early_termination`` itself (:meth:`CharacterEnvConfig.termination_flags`).
    """
    from ampkit.envs.character_env import CharacterEnvConfig

    ec = resolved(cfg).env_config
    if not isinstance(ec, CharacterEnvConfig) or ec.early_termination is not None:
        return None
    off = [c for c, on in zip(ec.clips, ec.termination_flags(), strict=True) if not on]
    if not off:
        return None
    return (
        f"early termination off for {', '.join(map(str, off))}: the per-clip default for rolls, get-ups and crawls, "
        "which lie on the ground (set it with --set env_config.early_termination=true,...; one value per clip)"
    )


def check_seed(seed: int, option: str = "--seed") -> None:
    """ConfigError naming ``option`` unless ``seed`` is a whole number in [0, MAX_SEED]."""
    if not 0 <= seed <= MAX_SEED:
        raise ConfigError(f"{option} {seed}: a seed must be a whole number from 0 to {MAX_SEED}")


def check_threads(threads: int, option: str = "--threads") -> None:
    """ConfigError naming ``option`` unless ``threads`` is in [1, MAX_THREADS]."""
    if not 1 <= threads <= MAX_THREADS:
        raise ConfigError(
            f"{option} {threads}: must be from 1 to {MAX_THREADS} torch threads (this machine has "
            f"{os.cpu_count()} cores)"
        )


def check_num_envs(num_envs: int, option: str = "--num-envs") -> None:
    """ConfigError naming ``option`` unless ``num_envs`` is in [1, MAX_NUM_ENVS]."""
    if not 1 <= num_envs <= MAX_NUM_ENVS:
        raise ConfigError(f"{option} {num_envs}: must be from 1 to {MAX_NUM_ENVS:,} environments")


#: torch's words for a size that it cannot allocate, or not even represent in 64 bits.
_TOO_BIG = ("can't allocate memory", "Storage size calculation overflowed", "Overflow when unpacking")


def within_memory(build: Callable[[], _T], sizes: str) -> _T:
    """``build()``; an allocation that the machine refuses, or whose size overflows: a ConfigError naming ``sizes``."""
    try:
        return build()
    except (MemoryError, RuntimeError, TypeError, ValueError) as e:
        if not isinstance(e, MemoryError) and not any(w in str(e) for w in _TOO_BIG):
            raise
        why = f"{type(e).__name__}: {str(e).splitlines()[0][:100]}" if str(e) else type(e).__name__
        raise ConfigError(f"not enough memory for {sizes}; lower them ({why})") from None


def check_int64(cfg: Any, name: str = "") -> None:
    """ConfigError naming the first whole-number field of config ``cfg`` (nested too) that 64 bits cannot hold."""
    import dataclasses

    for f in dataclasses.fields(cfg):
        v, field = getattr(cfg, f.name), f"{name}{f.name}"
        if dataclasses.is_dataclass(v):
            check_int64(v, f"{field}.")
        for x in v if isinstance(v, tuple) else (v,):
            if isinstance(x, int) and not -(2**63) <= x < 2**63:
                raise ConfigError(f"{field}: {x} does not fit in a 64-bit integer; use a smaller value")


def train(
    env: str = "humanoid-imitate",
    steps: int | None = None,
    run_dir: Path | None = None,
    seed: int = 0,
    num_envs: int | None = None,
    clip: tuple[str, ...] | None = None,
    preset: str | None = None,
    resume: Path | None = None,
    threads: int | None = None,
    task_only: bool = False,
    set_: Annotated[tuple[str, ...], tyro.conf.arg(name="set"), tyro.conf.UseAppendAction] = (),
    progress: bool = True,
    nproc: int = 1,
    device: str | None = None,
) -> int:
    """Train a policy with AMP (default: the humanoid imitating humanoid3d_walk), with checkpoints and logs.

    Under `torchrun --nproc-per-node K -m ampkit train ...` it trains on K ranks (each with
    num_envs environments; rank 0 logs and writes); --nproc K starts that torchrun itself.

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
        nproc: trainer processes on this machine (torch.distributed ranks, gloo on CPU), started through torchrun.
        device: where the networks and updates run: cpu, cuda (each rank its own GPU) or cuda:N; the
            simulation stays on the CPU (default: the environment's own, cpu).
    """
    from ampkit.motion.commands import check_output
    from ampkit.train import distributed
    from ampkit.train.checkpoint import CHECKPOINT_NAME, CONFIG_NAME
    from ampkit.train.trainer import Trainer

    if clip is not None and not clip:  # `--clip` and nothing after it (an empty shell variable): no default
        raise ConfigError("--clip: give at least one clip (a shipped name or a .txt/.npz path), or leave --clip out")
    if steps is not None and steps < 1:
        raise ConfigError(f"--steps {steps}: give a positive number of environment steps")
    if clip and resume is None and not get_env(env).is_character:
        raise ConfigError(f"--clip: --env {env!r} is not a character environment and has no clips; give a character "
                          "env (see `ampkit envs`) or leave --clip out")  # fmt: skip
    if nproc != 1:
        return launch_ranks(nproc)
    if resume is not None:
        if set_:
            raise ConfigError(f"--set {' '.join(set_)}: a resumed run keeps its own config (--resume {resume})")
        given = [flag for flag, on in (("--num-envs", num_envs is not None), ("--threads", threads is not None),
                                       ("--device", device is not None), ("--clip", clip is not None),
                                       ("--preset", preset is not None), ("--task-only", task_only),
                                       ("--run-dir", run_dir is not None)) if on]  # fmt: skip
        if given:
            raise ConfigError(f"{', '.join(given)}: a resumed run keeps its own config and directory (--resume "
                              f"{resume}); only --steps changes, as the new total")  # fmt: skip
        saved = Path(resume) / CONFIG_NAME
        device = load_config(saved).device if saved.is_file() else None  # the ranks' backend from the run's device
    ranks = distributed.init(device or "cpu")  # nccl for CUDA ranks with a GPU each, else gloo
    finished = False  # a resumed run that has met its budget: Trainer.train trains and rewrites nothing; say so
    if resume is not None:
        trainer = Trainer.resume(resume, total_steps=steps, ranks=ranks)
        finished = trainer.iteration >= trainer.iterations
        out = resume
        env = trainer.cfg.env
    else:
        extra: dict[str, Any] = {"amp.enabled": not task_only}
        if num_envs is not None:
            extra["num_envs"] = num_envs
        if threads is not None:
            extra["threads"] = threads
        if device is not None:
            extra["device"] = device
        if clip:
            extra["clips"] = tuple(clip)
        extra.update(parse_set(TrainConfig, set_))
        extra = absolute_paths(extra)
        env, seed = extra.pop("env", env), extra.pop("seed", seed)  # --set env / seed: make_config's own arguments
        cfg = make_config(env, steps, seed, preset, **extra)
        keys = set_keys(set_)
        check_seed(cfg.seed, "--set seed" if "seed" in keys else "--seed")
        check_threads(cfg.threads, "--set threads" if "threads" in keys else "--threads")
        check_num_envs(cfg.num_envs, "--set num_envs" if "num_envs" in keys else "--num-envs")
        check_int64(resolved(cfg))
        out = run_dir if run_dir is not None else Path("runs") / env
        check_output(out, "--run-dir", "dir")
        if (out / CHECKPOINT_NAME).is_file():  # a new run here would overwrite it and mix their logs
            raise ConfigError(f"--run-dir {out}: holds a run already ({CHECKPOINT_NAME}); `ampkit train --resume "
                              f"{out}` goes on with it; give another --run-dir, or delete {out} to start "
                              "again")  # fmt: skip
        sizes = (
            f"num_envs={cfg.num_envs} x rollout_steps={cfg.rollout_steps} with networks ppo.actor_hidden="
            f"{cfg.ppo.actor_hidden}, ppo.critic_hidden={cfg.ppo.critic_hidden} and amp.hidden={cfg.amp.hidden}"
        ) + (f" and --set {' '.join(set_)}" if set_ else "")
        trainer = within_memory(lambda: Trainer(cfg, out, ranks=ranks), sizes)
    talk = ranks.main and not finished
    note = termination_note(trainer.cfg)
    if note is not None and talk:
        print(note)
    if trainer.masked_features and talk:
        n = trainer.masked_features
        print(f"discriminator: {n} features that the reference never varies are left out (amp.mask_constant_features)")
    try:
        stats = trainer.train(progress=progress and ranks.main)
    except torch.distributed.DistError as e:  # another rank died or hung: say so, and how to go on
        raise ConfigError(
            f"rank {ranks.rank} of {ranks.world} lost the other ranks ({type(e).__name__}: "
            f"{str(e).splitlines()[0][:160]}); the last checkpoint in {out} is intact: continue with "
            f"torchrun --nproc-per-node {ranks.world} -m ampkit train --resume {out}"
        ) from None
    distributed.shutdown()  # every rank finished: leave the group before the interpreter tears gloo down
    if ranks.main and finished:
        print(
            f"{out}: already trained {trainer.steps:,} env steps, which meets the budget of "
            f"{trainer.cfg.total_steps:,}; nothing to do (give --steps N above {trainer.steps:,} for a new total)"
        )
    elif ranks.main:
        line = (
            f"trained {trainer.steps} steps on {env}: style distance {stats.get('eval/style_distance', math.nan):.3f}"
        )
        if "episode/length" in stats:
            line += f", episode length {stats['episode/length']:.0f}"
        if "eval/pose_error_dtw" in stats:
            line += f", DTW pose error {stats['eval/pose_error_dtw']:.3f} m"
        print(f"{line}; checkpoint in {out} (resume with --resume {out})")
    if ranks.world > 1:
        distributed.exit_rank(0)  # a finished rank skips the interpreter's teardown (see exit_rank)
    return 0


#: Most ranks ``--nproc`` starts on one machine.
MAX_NPROC = 256


def launch_ranks(nproc: int) -> int:
    """Run this same ``ampkit train`` command line (without --nproc) on ``nproc`` ranks through torchrun."""
    import subprocess
    import sys

    if not 1 <= nproc <= MAX_NPROC:
        raise ConfigError(f"--nproc {nproc}: must be from 1 to {MAX_NPROC} processes")
    if "WORLD_SIZE" in os.environ:
        raise ConfigError("--nproc: already running under torchrun; give the ranks to torchrun (--nproc-per-node)")
    from ampkit import cli

    args, skip = [], False
    for a in cli.current_argv or sys.argv[1:]:
        if skip:
            skip = False
        elif a == "--nproc":
            skip = True
        elif not a.startswith("--nproc="):
            args.append(a)
    argv = [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc-per-node={nproc}",
            "-m", "ampkit", *args]  # fmt: skip
    print(f"starting {nproc} ranks: {' '.join(argv)}", flush=True)
    return subprocess.call(argv)


#: Longest deterministic evaluation episode (``ampkit eval --seconds``), an hour.
EVAL_MAX_SECONDS = 3600.0


def absolute_paths(extra: dict[str, Any]) -> dict[str, Any]:
    """Config overrides with a robot's TOML file and clip files (not shipped names) as absolute paths.

    A run keeps its config, and ``ampkit eval`` or ``--resume`` may start from another folder.
    """
    out = dict(extra)
    robot = out.get("env_config.character")
    if isinstance(robot, str) and is_character_file(robot):
        out["env_config.character"] = file_path(robot)
    for key, value in extra.items():  # clips, env_config.clips, env_config.styles.NAME.clips
        if (key == "clips" or key.endswith(".clips")) and isinstance(value, tuple):
            out[key] = tuple(file_path(c) if isinstance(c, str) and os.path.isfile(c) else c for c in value)
    return out


def set_keys(items: tuple[str, ...]) -> set[str]:
    """The field names of ``--set FIELD=VALUE`` items."""
    return {item.partition("=")[0].strip() for item in items}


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
    goal: Literal["task", "clip"] = "clip",
    progress: bool = True,
) -> int:
    """Evaluate a trained run's deterministic policy.

    Character environments: deterministic episodes of --seconds from --phases evenly spaced clip
    phases and --rsi random ones per clip, early termination off; their pose error (DTW), speed
    ratio, cadence ratio, foot skate, penetration, jerk (each beside the clip's own value and with
    its spread over episodes), fall rate, the style distance on their windows beside its noise
    floor, per feature group, and a held-out classifier's AUC. Every environment: the task return
    and episode length of deterministic episodes from the environment's own resets. Multi-style runs: per
    command the style distances to every style and an independent classifier's confusion matrix; with a heading
    task also each style's speed along goals held straight ahead (`held_goals`: the data-free styles' counterpart
    of the clip episodes, at the ends and middle of the style's target speeds).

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
        goal: heading tasks: `clip` (the default, as in the trainer's periodic evaluation) holds one goal per
            phase episode, the clip's own mean velocity, so the policy is compared with its clip while asked for
            the clip's own motion; `task` draws their goals as training does (they change and the character
            turns). The task return always comes from episodes with the training goals.
        progress: name each stage as it starts on stderr (a bar on a terminal, else a line per stage).
    """
    from ampkit.eval.character_eval import EvalConfig
    from ampkit.motion.commands import check_output
    from ampkit.train.builders import make_eval_env
    from ampkit.train.rollout import character_config, evaluate_policy, load_run_policy, num_clips

    if steps is not None and steps < 1:
        raise ConfigError(f"--steps {steps}: must be at least 1 control step (leave it out for two episode lengths)")
    if num_envs is not None:
        check_num_envs(num_envs)
    check_seed(seed)
    if not 0 < seconds <= EVAL_MAX_SECONDS:
        raise ConfigError(f"--seconds {seconds}: must be > 0 and at most {EVAL_MAX_SECONDS:g}")
    if phases < 0 or rsi < 0 or phases + rsi < 1:
        raise ConfigError(f"--phases {phases} --rsi {rsi}: both must be >= 0, with at least one episode per clip")
    if record is not None:
        check_output(record, "--record", suffix=".npz")
    cfg, policy, state = load_run_policy(run_dir)
    torch.set_num_threads(cfg.threads)
    character = get_env(cfg.env).is_character
    if record is not None and not character:
        raise ConfigError(f"--record: run env {cfg.env!r} is not a character environment; nothing to record")
    if character:
        hz = character_config(cfg).control_hz
        if round(seconds * hz) < 3:  # motion metrics (jerk) need 4 frames
            raise ConfigError(f"--seconds {seconds}: an episode needs at least 3 control steps ({3 / hz:.3g} s at "
                              f"{hz:g} Hz)")  # fmt: skip
        check_num_envs(num_clips(cfg) * (phases + rsi), f"--phases {phases} --rsi {rsi} (x {num_clips(cfg)} clips)")
    env = make_eval_env(cfg, num_envs or (16 if character else 64), seed)
    result: dict[str, Any] = {"env": cfg.env, "steps_trained": int(state["steps"]), "amp": cfg.amp.enabled}
    styled = isinstance(env, StyledEnv)
    held = character and styled and character_config(cfg).task.name == "heading"
    with Stages(f"eval {run_dir}", 1 + character + styled + held, enabled=progress) as stage:
        stage.begin(f"{env.num_envs} environments from their resets, {steps or 'two episode lengths of'} steps each")
        result.update(evaluate_policy(policy, env, steps))
        if character:
            result["reset_fall_rate"] = result.pop("fall_rate")
            result["reset_style_distance"] = result.pop("style_distance")
            ecfg = EvalConfig(seconds=seconds, phases=phases, rsi=rsi, seed=seed, classifier=classifier, goal=goal)
            stage.begin(f"{phases + rsi} episodes of {seconds:g} s per clip ({num_clips(cfg)} clips)")
            result.update(character_metrics(cfg, policy, ecfg, record))
            result["eval_goal"] = goal
        if styled:  # multi-style: per-command fidelity and an independent classifier
            from ampkit.eval.multistyle import multi_style_metrics

            stage.begin("each command's style distances and classifier")
            result.update(multi_style_metrics(policy, env))
        if held:  # a data-free style's counterpart of clip episodes
            from ampkit.train.rollout import held_goals

            stage.begin("goals held straight ahead, per style")
            goals = dict(zip(result["style_names"], held_goals(policy, cfg, seed), strict=True))
            result["held_goals"] = goals
            result["held_speed_ratio"] = {name: h["held_speed_ratio"] for name, h in goals.items()}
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
        shown = [f"{a}: {f(b)}" for a, b in v.items() if not isinstance(b, dict)] if isinstance(v, dict) else []
        if shown:
            table.add_row(k, ", ".join(shown), "", "")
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
