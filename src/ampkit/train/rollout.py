"""A run directory's policy and environments for evaluation: the glue between a run's config and ``ampkit.eval``.

Used by ``ampkit eval``, by the trainer's periodic evaluation and by ``ampkit render``
(:func:`rollout_states`). The episodes and metrics themselves live in :mod:`ampkit.eval`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ampkit.characters import character_ref
from ampkit.envs import VecEnv, build_env
from ampkit.envs.character_env import CharacterEnv, CharacterEnvConfig
from ampkit.errors import ConfigError
from ampkit.eval.character_eval import EvalConfig, evaluate_character
from ampkit.eval.episodes import Episode, ask_clip_velocity, run_episodes
from ampkit.eval.metrics import style_distance
from ampkit.rl.policy import ActorCritic
from ampkit.state import BodyState
from ampkit.train.config import TrainConfig, resolved


def character_config(cfg: TrainConfig) -> CharacterEnvConfig:
    """The run's saved character-environment config; ConfigError for toy envs."""
    env_cfg = resolved(cfg).env_config
    if not isinstance(env_cfg, CharacterEnvConfig):
        raise ConfigError(f"run env {cfg.env!r} is not a character environment (no clips to compare against)")
    return env_cfg


def character_env_for(cfg: TrainConfig, num_envs: int, seed: int, **overrides: Any) -> CharacterEnv:
    """The run's character environment (its saved config), with env-config ``overrides``; ConfigError for toys."""
    env = build_env(dataclasses.replace(character_config(cfg), **{"threads": 1, **overrides}), num_envs, seed)
    assert isinstance(env, CharacterEnv)
    return env


def num_clips(cfg: TrainConfig) -> int:
    """How many clips the run's character environment holds; ConfigError for toy envs."""
    return len(character_config(cfg).clips)


def eval_env_for(cfg: TrainConfig, num_envs: int, seconds: float, seed: int, goal: str = "task") -> CharacterEnv:
    """The run's character environment for deterministic evaluation episodes of ``seconds``.

    Early termination is off (a fall stays in the motion) and the episode limit lies past
    ``seconds``, so no environment resets during an evaluation. The simulator uses the run's
    physics threads. With ``goal="task"`` every goal is drawn from the task's speeds (no
    ``task.start_goal_spread``), so that an evaluation's target speeds do not depend on the clip it
    starts from. With ``goal="clip"`` (heading tasks) goals do not change during an episode, so that the
    first one, which :func:`ampkit.eval.episodes.run_episodes` sets to the clip's own velocity, holds.
    A multi-style environment's commands do not switch by chance (``switch_prob`` 0): each episode keeps the
    style that owns its clip (or the one forced), so that it is judged against that clip; switches are
    measured apart (:func:`ampkit.eval.multistyle.switch_latencies`, ``env.switch_style``).
    """
    ec = character_config(cfg)
    task = dataclasses.replace(ec.task, start_goal_spread=None)
    if goal == "clip" and ec.task.name == "heading":
        task = dataclasses.replace(task, change_seconds=1e12)
    still = {"switch_prob": 0.0} if hasattr(ec, "switch_prob") else {}
    return character_env_for(
        cfg, num_envs, seed, rsi_prob=0.0, early_termination=(False,) * len(ec.clips),
        max_episode_seconds=seconds + 1.0, threads=ec.threads, task=task, **still,
    )  # fmt: skip


def evaluate_run(
    policy: ActorCritic, cfg: TrainConfig, eval_cfg: EvalConfig | None = None, env: CharacterEnv | None = None
) -> dict[str, Any]:
    """:func:`ampkit.eval.character_eval.evaluate_character` on the run's clips.

    ``env`` reuses an environment from :func:`eval_env_for` with ``num_clips * (phases + rsi)``
    environments and an episode limit past ``seconds`` (the trainer keeps one between evaluations).
    """
    e = eval_cfg or EvalConfig()
    if env is None:
        env = eval_env_for(cfg, num_clips(cfg) * (e.phases + e.rsi), e.seconds, e.seed, e.goal)
    return evaluate_character(policy, env, e)


#: What the trainer's periodic evaluation logs under ``eval/``.
TRAINING_EVAL_KEYS = (
    "pose_error_dtw", "speed_ratio", "cadence_ratio", "foot_cadence_ratio_min", "foot_cadence_ratio_max",
    "foot_skate", "penetration", "jerk", "fall_rate",
    "fell_from_clip_start", "style_distance", "style_distance_floor",
)  # fmt: skip


#: Held-goal episodes per style (:func:`held_goals`): environments, seconds, seconds left out at the start.
HELD_ENVS, HELD_SECONDS, HELD_SETTLE = 12, 6.0, 2.0


def held_speeds(cfg: TrainConfig, style: int) -> tuple[float, float, float]:
    """A multi-style run's style ``style``: the low end, middle and high end of its target speeds (m/s)."""
    ec: Any = character_config(cfg)
    lo, hi = ec.styles[style].speed_range or ec.task.speed_range
    return lo, (lo + hi) / 2, hi


def held_goals(
    policy: ActorCritic, cfg: TrainConfig, seed: int = 0, deterministic: bool = True
) -> list[dict[str, Any]]:
    """Per style of a multi-style heading run, :func:`ampkit.eval.held_goal.held_goal_speeds` at :func:`held_speeds`.

    :data:`HELD_ENVS` episodes of :data:`HELD_SECONDS` per style in an environment whose goals and commands hold
    (:func:`eval_env_for` with ``goal="clip"``); the data-free styles' counterpart of the clip episodes.
    ``deterministic=False``: the policy's sampled actions, as in training (their draws seeded by ``seed``, torch's
    global generator left as it was).
    """
    from ampkit.eval.held_goal import held_goal_speeds

    env: Any = eval_env_for(cfg, HELD_ENVS, HELD_SECONDS, seed, goal="clip")
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        return [
            held_goal_speeds(policy, env, s, held_speeds(cfg, s), HELD_SECONDS, HELD_SETTLE, deterministic)
            for s in range(env.num_styles)
        ]


def training_eval(policy: ActorCritic, cfg: TrainConfig, env: CharacterEnv | None) -> tuple[dict[str, float], Any]:
    """The trainer's periodic evaluation: ``({eval/...: value}, the environment to reuse next time)``.

    Four episodes (two evenly spaced clip phases and two random ones per clip) of up to 10 s, their
    heading goals as ``cfg.eval_goal`` says; :data:`TRAINING_EVAL_KEYS` and the style distance per
    feature group. The classifier AUC is left out (cost). ``env`` is the environment of the previous
    call, or None to build it (an MJCF compile costs about 0.3 s). Every call draws its starts, goals and
    randomisation from the same seed, so an evaluation does not depend on how many came before it (a
    resumed run's rebuilt environment gives what the uninterrupted run's reused one gave).
    """
    seconds = min(10.0, character_config(cfg).max_episode_seconds)
    ecfg = EvalConfig(seconds=seconds, phases=2, rsi=2, seed=cfg.seed + 1000, classifier=False, goal=cfg.eval_goal)
    if env is None:
        env = eval_env_for(cfg, num_clips(cfg) * (ecfg.phases + ecfg.rsi), seconds, ecfg.seed, ecfg.goal)
    env.reseed(ecfg.seed)
    res = evaluate_run(policy, cfg, ecfg, env)
    out = {f"eval/{k}": float(res[k]) for k in TRAINING_EVAL_KEYS if k in res}
    out.update({f"eval/style_distance/{k}": v for k, v in res.get("style_distance_groups", {}).items()})
    return out, env


def run_episode(policy: ActorCritic, cfg: TrainConfig, seconds: float, clip: int = 0, seed: int = 0) -> Episode:
    """One deterministic episode of ``seconds`` from the start of the run's clip number ``clip``."""
    env = eval_env_for(cfg, 1, seconds, seed)
    if not 0 <= clip < env.lib.num_clips:
        raise ConfigError(f"clip index {clip} out of range: the run has {env.lib.num_clips} clips")
    steps = max(1, round(seconds / env.dt))
    return run_episodes(policy, env, torch.tensor([clip]), torch.zeros(1, dtype=torch.float64), steps)[0]


@torch.no_grad()
def style_episode(
    policy: ActorCritic,
    cfg: TrainConfig,
    seconds: float,
    style: str,
    switch_to: str | None = None,
    switch_at: float = 5.0,
    seed: int = 0,
) -> tuple[BodyState, list[int], float]:
    """A multi-style run's deterministic episode under a commanded style, switching once if asked.

    The episode starts at the start of ``style``'s first clip with that style commanded; with
    ``switch_to``, that style is commanded from ``switch_at`` seconds on (``env.switch_style``). A heading
    task asks for the clip's own mean velocity and holds its direction (the ``clip`` goal of the
    evaluation), so the video shows the gait rather than turns; a switch draws a speed of the new style.

    Returns:
        ``(states [T], commanded style index per frame [T], frames per second)``, ``T = round(seconds * fps) + 1``.
    """
    env: Any = eval_env_for(cfg, 1, seconds, seed, "clip")
    names = list(getattr(env, "style_names", ()))
    for label, name in (("--style", style), ("--switch-to", switch_to)):
        if name is not None and name not in names:
            known = f"its styles are {names}" if names else f"{cfg.env!r} is not a multi-style environment"
            raise ConfigError(f"{label} {name!r}: {known}")
    a = names.index(style)
    clips = [i for i in range(env.lib.num_clips) if int(env.clip_style[i]) == a]
    if not clips:
        raise ConfigError(f"--style {style!r} has no clips (a data-free style): start from a style with data")
    steps = max(1, round(seconds / env.dt))
    at = round(switch_at / env.dt) if switch_to is not None else steps + 1
    if switch_to is not None and not 0 < at < steps:
        raise ConfigError(f"--switch-at {switch_at}: must lie inside the episode (0 to {seconds} s)")
    env.force_style(a)
    start, t0 = torch.tensor([clips[0]]), torch.zeros(1, dtype=torch.float64)
    obs = ask_clip_velocity(env, start, t0, env.reset_at(start, t0), steps)
    states, commanded = [env.state.index(slice(0, 1))], [a]
    for k in range(steps):
        if k == at and switch_to is not None:
            obs = env.switch_style(names.index(switch_to), obs)
        obs = env.step(policy.act(obs, deterministic=True)[0])[0]
        states.append(env.state.index(slice(0, 1)))
        commanded.append(int(env.command.ids[0]))
    stacked = {n: torch.cat([s.as_dict()[n] for s in states]) for n in states[0].as_dict()}
    return BodyState(**stacked), commanded, 1.0 / env.dt


def load_run_policy(run_dir: str | Path) -> tuple[TrainConfig, ActorCritic, dict[str, Any]]:
    """``(config, policy with trained weights, checkpoint state)`` of a run directory: the one loader.

    The sizes come from the config and from the saved weights themselves (``ampkit eval``,
    ``render`` and ``export`` all load a run through here).

    Raises:
        ConfigError: ``run_dir`` holds no checkpoint, or one without a policy.
    """
    from ampkit.train.checkpoint import CHECKPOINT_NAME, load_checkpoint

    cfg, state = load_checkpoint(run_dir)
    sd = state.get("policy")
    if not isinstance(sd, dict) or not all(isinstance(sd.get(k), torch.Tensor) for k in ("obs_norm.mean", "log_std")):
        raise ConfigError(f"{Path(run_dir) / CHECKPOINT_NAME}: no 'policy' state with a normaliser and log_std")
    try:
        policy = ActorCritic.from_config(cfg.ppo, int(sd["obs_norm.mean"].shape[0]), int(sd["log_std"].shape[0]))
        policy.load_state_dict(sd)
    except (IndexError, KeyError, RuntimeError, ValueError) as e:
        raise ConfigError(
            f"{Path(run_dir) / CHECKPOINT_NAME}: its 'policy' state does not fit the policy its config describes "
            f"({type(e).__name__}: {str(e).splitlines()[0][:160]}); was it written by another version or program?"
        ) from None
    policy.eval()
    return cfg, policy, state


def rollout_states(run_dir: str | Path, seconds: float = 5.0) -> Episode:
    """A run's deterministic episode from its first clip's start, ``T = round(seconds * fps) + 1`` frames."""
    cfg, policy, _ = load_run_policy(run_dir)
    return run_episode(policy, cfg, seconds)


def episode_arrays(ep: Episode, joint_names: list[str], body_names: list[str]) -> dict[str, np.ndarray]:
    """The policy's motion in the npz interchange layout of :func:`ampkit.motion.commands.export_arrays`."""
    arrays: dict[str, np.ndarray] = {k: v.double().numpy() for k, v in ep.policy.as_dict().items()}
    arrays.update(
        fps=np.asarray(ep.fps, dtype=np.float64),
        character=np.asarray(character_ref(ep.character)),  # a robot from a TOML file: its path
        loop=np.asarray(False),
        body_names=np.array(body_names),
        joint_names=np.array(joint_names),
    )
    return arrays


def add_step_means(sums: dict[str, float], extras: dict[str, Any]) -> None:
    """Add one step's ``safety/*`` and ``task/*`` means from an env's ``extras`` into ``sums`` (in place)."""
    for k, v in extras.items():
        if k.startswith(("safety/", "task/")):
            sums[k] = sums.get(k, 0.0) + float(v)


@torch.no_grad()
def evaluate_policy(policy: ActorCritic, env: VecEnv, num_steps: int | None = None) -> dict[str, float]:
    """Run the deterministic policy from ``env.reset()``; episode metrics over the episodes that began early enough.

    An episode counts where it began inside the evaluation (at the reset, or after an earlier episode's
    end) and at least ``env.max_episode_length`` steps before its end, so that it ends inside it whatever
    it does: which episodes count then depends on when they began, never on how they went. (Counting every
    episode that ended inside the evaluation would favour short ones, falls.) An env whose reset starts
    its episode clocks staggered (``env.steps [N]``, steps already run, as toy-style does) has begun those
    episodes before the evaluation: they do not count. Until 2026-12-25 no episode the reset began counted,
    a character env's included, and the later ones counted whenever they ended in time.

    Returns ``style_distance`` (policy vs reference feature windows), ``task_return`` and
    ``episode_length`` (means over the counted episodes), ``fall_rate`` (the fraction of those that
    ended by termination, a fall, rather than the time limit), ``terminations_per_step`` (terminations,
    in any episode, per env step: defined where no episode ends inside the evaluation),
    ``task_reward_per_step``, ``episodes`` and the env's ``safety/*`` and ``task/*`` per-step means
    (e.g. ``task/speed_along``).
    """
    n = env.num_envs
    num_steps = num_steps or 2 * env.max_episode_length
    obs = env.reset()
    clock = getattr(env, "steps", None)  # the episode clocks the reset left (a character env: all 0)
    began = -clock.long() if isinstance(clock, torch.Tensor) else torch.zeros(n, dtype=torch.long)
    last_start = num_steps - env.max_episode_length  # episodes begun by then end inside the evaluation
    ep_r, ep_l = torch.zeros(n), torch.zeros(n)
    returns: list[torch.Tensor] = []
    lengths: list[torch.Tensor] = []
    ended_early: list[torch.Tensor] = []
    amp: list[torch.Tensor] = []
    step_means: dict[str, float] = {}  # safety/* and task/* per-step means, summed
    total_r, terminations = 0.0, 0
    for t in range(num_steps):
        actions, _, _ = policy.act(obs, deterministic=True)
        obs, r, dones, extras = env.step(actions)
        amp.append(extras["amp_obs"])
        add_step_means(step_means, extras)
        total_r += float(r.sum())
        ep_r += r
        ep_l += 1
        counted = dones & (began >= 0) & (began <= last_start)  # began in it, early enough to end in it
        returns.append(ep_r[counted])
        lengths.append(ep_l[counted])
        ended_early.append((~extras["time_outs"])[counted])
        terminations += int((dones & ~extras["time_outs"]).sum())
        began[dones] = t + 1
        ep_r[dones] = 0.0
        ep_l[dones] = 0.0
    feats = torch.cat(amp)
    ret, ln = torch.cat(returns), torch.cat(lengths)
    return {
        "style_distance": style_distance(feats, env.sample_reference_amp_obs(feats.shape[0])),
        "task_return": float(ret.mean()) if ret.numel() else float("nan"),
        "episode_length": float(ln.mean()) if ln.numel() else float("nan"),
        "fall_rate": float(torch.cat(ended_early).float().mean()) if ln.numel() else float("nan"),
        "task_reward_per_step": total_r / (num_steps * n),
        "terminations_per_step": terminations / (num_steps * n),
        "episodes": int(ret.numel()),
        **{k: v / num_steps for k, v in step_means.items()},
    }
