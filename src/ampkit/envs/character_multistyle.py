"""Multi-style physics environments (Multi-AMP, Vollenweider et al. 2022) on :class:`CharacterEnv`.

Every style has a name and its own clip set; a style with no clips is a data-free skill (no
reference, no discriminator, zero style reward: it learns from the task reward alone). All
clips of all styles live in one :class:`~ampkit.motion.library.MotionLibrary` (the config's
``clips`` is their union, in style order); a style is a set of clip indices with the library's
weights restricted to it. The policy observation ends with the one-hot style command
(:class:`~ampkit.envs.style_command.StyleCommand`), redrawn at reset and, with probability
``switch_prob`` per control step, mid-episode. ``extras["style_ids"]`` is the command under
which each step's AMP window was produced. With a heading or location task each style's mean speed
towards its goals and mean target speed are in ``extras`` as ``task/<style>/speed_along`` and
``task/<style>/target_speed`` (m/s; 0 in a step where no environment has that command), so a
style that learns to stand still shows in the training log.

Resets start from the commanded style's clips (reference-state initialisation with
``rsi_prob``, otherwise the clip's start). A data-free style starts from a clip drawn by weight
over *all* clips with data (the parent's own draw). Early termination is per clip, and a
clip's switch is its style's (``CharacterStyle.early_termination``; by default as in
CharacterEnv, off for clips whose names contain roll, getup or crawl); a data-free style
terminates like the clip it started from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import torch

from ampkit.envs.character_config import CharacterEnvConfig, falls_end_episodes
from ampkit.envs.character_env import CharacterEnv
from ampkit.envs.randomization import Range
from ampkit.envs.style_command import StyleCommand
from ampkit.envs.tasks import check_goal_angle, to_heading_frame
from ampkit.errors import ConfigError
from ampkit.state import BodyState


def per_style_speeds(
    along: torch.Tensor, target: torch.Tensor, style_ids: torch.Tensor, names: tuple[str, ...]
) -> dict[str, torch.Tensor]:
    """Each style's mean speed towards its goals and mean target speed in one step.

    Args:
        along: ``[N]`` speed towards the goal, m/s.
        target: ``[N]`` target speed, m/s.
        style_ids: ``[N]`` commanded style of each environment.
        names: the ``S`` style names.

    Returns:
        ``{"task/<name>/speed_along": [], "task/<name>/target_speed": []}`` scalar tensors; 0 for a style
        that no environment has.
    """
    out = {}
    for s, name in enumerate(names):
        mask = style_ids == s
        n = mask.sum().clamp(min=1)
        out[f"task/{name}/speed_along"] = (along * mask).sum() / n
        out[f"task/{name}/target_speed"] = (target * mask).sum() / n
    return out


@dataclass(frozen=True)
class CharacterStyle:
    """One commanded style of a multi-style character environment."""

    name: str
    """Style name (shown in evaluations), unique within the environment."""
    clips: tuple[str, ...] = ()
    """Reference clips of this style (shipped names or .txt/.npz paths); empty: a data-free skill."""
    early_termination: bool | None = None
    """End the episode at a fall (a contact the clip itself does not make) while on this style's clips. None: on,
    unless a clip's name contains roll, getup or crawl. Must stay None for a data-free style."""
    speed_range: tuple[float, float] | None = None
    """Target speeds (m/s) of the task while this style is commanded, e.g. around its clip's own speed;
    None: the task's ``speed_range``. A redraw of the command (``switch_prob``) that picks this style redraws
    the target speed at once, also where the style did not change."""
    speed_kernel: float | None = None
    """The heading reward's ``k`` (``exp(-k e^2)``) while this style is commanded, e.g. a sharper one for a
    slow data-free style, which the paper's 0.25 pays 0.8-0.98 for standing still; None: the task's."""
    goal_angle: tuple[float, float] | None = None
    """The direction of each new goal relative to the facing while this style is commanded (radians, as
    ``task.goal_angle``), e.g. a narrow range for a style whose clips go straight; None: the task's."""

    def __post_init__(self) -> None:
        if not self.name:
            raise ConfigError("CharacterStyle.name: give every style a non-empty name")
        if self.speed_range is not None and not 0.0 <= self.speed_range[0] <= self.speed_range[1]:
            raise ConfigError(f"style {self.name!r}: speed_range={self.speed_range}: need 0 <= low <= high")
        if self.speed_kernel is not None and not self.speed_kernel > 0:
            raise ConfigError(f"style {self.name!r}: speed_kernel={self.speed_kernel}: must be positive, or None")
        check_goal_angle(self.goal_angle, f"style {self.name!r}: goal_angle")
        if not self.clips and self.early_termination is not None:
            raise ConfigError(
                f"style {self.name!r}: early_termination is set, but the style has no clips (data-free); "
                "a data-free style terminates like the clip it starts from, so leave it None"
            )

    @property
    def has_data(self) -> bool:
        """Whether the style has reference motion."""
        return bool(self.clips)


def _style_flags(styles: tuple[CharacterStyle, ...]) -> dict[str, bool]:
    """``{clip: early-termination switch}`` from each clip's style (ConfigError if two styles disagree)."""
    flags: dict[str, bool] = {}
    for s in styles:
        for c in s.clips:
            f = s.early_termination
            f = falls_end_episodes(c) if f is None else f
            if flags.setdefault(c, f) != f:
                raise ConfigError(f"clip {c!r} is in two styles with different early_termination; make them agree")
    return flags


def _default_styles() -> tuple[CharacterStyle, ...]:
    return (CharacterStyle("walk", ("humanoid3d_walk",)), CharacterStyle("run", ("humanoid3d_run",)))


@dataclass(frozen=True)
class CharacterMultiStyleConfig(CharacterEnvConfig):
    """A character with several commanded styles; every CharacterEnvConfig field keeps its meaning."""

    DERIVED_FIELDS: ClassVar[tuple[str, ...]] = ("clips",)
    """Fields derived from the others when left empty: a copy with other fields overridden
    (:func:`ampkit.train.config.with_overrides`) derives them again."""
    clips: tuple[str, ...] = ()
    """Derived: the union of the styles' clips, in style order (leave empty; it cannot replace the styles' clips)."""
    styles: tuple[CharacterStyle, ...] = _default_styles()
    """The styles, in command order (one-hot index = position here)."""
    switch_prob: float = 0.0
    """Per control step, the probability that an environment's command is redrawn (uniformly over all
    styles, so it may land on the same one) mid-episode; 0: commands change only at reset."""

    def __post_init__(self) -> None:
        if not self.styles:
            raise ConfigError("CharacterMultiStyleConfig.styles: give at least one CharacterStyle")
        names = [s.name for s in self.styles]
        if len(set(names)) != len(names):
            raise ConfigError(f"CharacterMultiStyleConfig.styles: style names must be unique, got {names}")
        union = tuple(dict.fromkeys(c for s in self.styles for c in s.clips))
        if not union:
            raise ConfigError("CharacterMultiStyleConfig.styles: at least one style needs reference clips")
        if not self.clips:
            object.__setattr__(self, "clips", union)  # derived field of a frozen config
        elif tuple(self.clips) != union:
            raise ConfigError(
                f"clips={list(self.clips)}: a multi-style environment takes its clips from its styles "
                f"(union {list(union)}); set CharacterStyle.clips instead (--clip cannot replace them)"
            )
        if not 0.0 <= self.switch_prob <= 1.0:
            raise ConfigError(f"switch_prob={self.switch_prob}: must be a probability in [0, 1]")
        _style_flags(self.styles)  # validates that shared clips agree
        super().__post_init__()

    def termination_flags(self) -> tuple[bool, ...]:
        """Per clip of ``clips``: early termination from the explicit ``early_termination``, else its style's."""
        if self.early_termination is not None:
            return self.early_termination
        flags = _style_flags(self.styles)
        return tuple(flags[c] for c in self.clips)


class CharacterMultiStyleEnv(CharacterEnv):
    """``N`` characters, each with a style command; the VecEnv contract plus the multi-style one.

    The multi-style contract (as :class:`ampkit.envs.toy_multistyle.ToyMultiStyleEnv`): ``has_data``,
    ``num_styles``, ``sample_reference_amp_obs_styles(n)``, ``force_style(style | None)`` and
    ``extras["style_ids"]``.
    """

    def __init__(self, num_envs: int, seed: int = 0, cfg: CharacterMultiStyleConfig | None = None) -> None:
        """Build the simulator and the pooled library, the per-style clip weights and the commands."""
        cfg = cfg or CharacterMultiStyleConfig()
        if not isinstance(cfg, CharacterMultiStyleConfig):
            raise ConfigError(f"CharacterMultiStyleEnv needs a CharacterMultiStyleConfig, got {type(cfg).__name__}")
        super().__init__(num_envs, seed, cfg)
        self.mcfg = cfg
        self.num_styles = len(cfg.styles)
        self.style_names = tuple(s.name for s in cfg.styles)
        index = {c: i for i, c in enumerate(cfg.clips)}  # the library holds cfg.clips in this order
        pooled = self.lib.clip_weights
        rows = []
        for s in cfg.styles:
            mask = torch.zeros_like(pooled)
            mask[[index[c] for c in s.clips]] = 1.0
            w = pooled * mask if s.has_data else pooled  # data-free: starts drawn over all clips
            if w.sum() <= 0:
                raise ConfigError(f"style {s.name!r}: all its clips have clip_weights 0; give one a positive weight")
            rows.append(w / w.sum())
        self.style_weights = torch.stack(rows)  # [S, C] float64
        """``[S, C]`` probability of starting (and sampling references) from each clip under each style."""
        self.clip_style = torch.tensor([next(i for i, s in enumerate(cfg.styles) if c in s.clips) for c in cfg.clips])
        """``[C]`` the first style owning each clip (the command given by :meth:`reset_at`)."""
        own = self.style_weights > 0  # [S, C]; every clip for a data-free style
        self.style_ground_ok = torch.stack([self.ground_ok[o].any(dim=0) for o in own])
        """``[S, nbody]`` bodies any of a style's clips may touch the floor with (its rules after a switch)."""
        self.style_terminates = torch.stack([self.clip_terminates[o].all() for o in own])
        """``[S]`` a fall ends the episode under a style only if it does for every one of its clips."""
        self.obs_dim = self.obs_dim + self.num_styles
        self.command = StyleCommand(self.num_envs, self.num_styles, cfg.switch_prob, self.gen)
        self.style_speeds: torch.Tensor | None = None
        """``[S, 2]`` each style's target-speed range, or None when no style sets its own."""
        if any(s.speed_range is not None for s in cfg.styles):
            self.style_speeds = torch.tensor([s.speed_range or cfg.task.speed_range for s in cfg.styles])
        self.style_kernels: torch.Tensor | None = None
        """``[S]`` each style's heading kernel, or None when no style sets its own."""
        if any(s.speed_kernel is not None for s in cfg.styles):
            self.style_kernels = torch.tensor([s.speed_kernel or cfg.task.speed_kernel for s in cfg.styles])
        self.style_angles: torch.Tensor | None = None
        """``[S, 2]`` each style's goal-angle range (nan: uniform over the circle), or None when no style sets one."""
        if any(s.goal_angle is not None for s in cfg.styles):
            nan = (math.nan, math.nan)
            self.style_angles = torch.tensor([s.goal_angle or cfg.task.goal_angle or nan for s in cfg.styles])

    # --- the multi-style contract ----------------------------------------------------------
    @property
    def has_data(self) -> tuple[bool, ...]:
        """Per style, whether it has reference motion."""
        return tuple(s.has_data for s in self.mcfg.styles)

    def force_style(self, style: int | None) -> None:
        """Command every environment to ``style`` from now on (None: random commands again), for evaluation."""
        self.command.force(style)

    def sample_reference_amp_obs_styles(
        self, n: int, generator: torch.Generator | None = None
    ) -> dict[int, torch.Tensor]:
        """``{style: [n, K * F]}`` reference windows of every style with data, at uniform clip times."""
        g = self.gen if generator is None else generator
        styles = [s for s, h in enumerate(self.has_data) if h]
        clips = torch.multinomial(self.style_weights[styles], n, replacement=True, generator=g).reshape(-1)
        times = self.lib.sample_times(clips, g)
        w = self.windows(clips, times).reshape(len(styles), n, -1)
        return {s: w[i] for i, s in enumerate(styles)}

    # --- episodes --------------------------------------------------------------------------
    def _reset_ids(self, ids: torch.Tensor) -> None:
        """New commands, then a start on a clip of each environment's commanded style."""
        if ids.numel() == 0:
            return
        self.command.reset(ids)
        self._style_task(ids)  # before the task's reset draws the new goals
        super()._reset_ids(ids)  # randomisation, action delay, and a start drawn by weight over all clips
        # Keep the parent's draw where its clip belongs to the commanded style (given that, it has the
        # style's distribution, RSI included); redraw the others from the style's own clips.
        styles = self.command.ids[ids]
        wrong = self.style_weights[styles, self.clip_ids[ids]] == 0
        if wrong.any():
            sub = ids[wrong]
            clips = torch.multinomial(self.style_weights[styles[wrong]], 1, generator=self.gen).squeeze(-1)
            # as the parent draws (adaptive starts included: until 2026-12-25 these took uniform times)
            times = (
                self.lib.sample_times(clips, self.gen)
                if self.starts is None
                else self.starts.sample_times(clips, self.gen)
            )
            rsi = torch.rand(sub.numel(), generator=self.gen) < self.cfg.rsi_prob
            self.reset_to(sub, clips, torch.where(rsi, times, torch.zeros_like(times)))

    def set_curriculum_range(self, target: str, value: Range) -> None:
        """As :meth:`CharacterEnv.set_curriculum_range`; refused for the task's speed range where styles set theirs.

        With any style's ``speed_range`` set, every style draws its target speeds from its own range (the
        others from a copy of the task's range taken at construction), so a curriculum on
        ``task.speed_range`` would reach none of them. The same holds for ``goal_angle`` and ``task.goal_angle``.
        """
        if target == "task.speed_range" and self.style_speeds is not None:
            raise ConfigError(
                f"curriculum target task.speed_range: this multi-style environment's styles draw their own target "
                f"speeds (env_config.styles.<name>.speed_range: {[s.speed_range for s in self.mcfg.styles]}), so "
                "the task's range reaches none of them; set the styles' speed_range to None to use one, or widen "
                "the styles' ranges instead"
            )
        if target == "task.goal_angle" and self.style_angles is not None:
            raise ConfigError(
                f"curriculum target task.goal_angle: this multi-style environment's styles draw their own goal "
                f"angles (env_config.styles.<name>.goal_angle: {[s.goal_angle for s in self.mcfg.styles]}), so "
                "the task's range reaches none of them; set the styles' goal_angle to None to use one"
            )
        super().set_curriculum_range(target, value)

    def reset_at(self, clips: torch.Tensor, times: torch.Tensor) -> torch.Tensor:
        """As :meth:`CharacterEnv.reset_at`; each env is commanded the style that owns its clip (unless forced)."""
        if self.command.forced is None:
            self.command.ids[:] = self.clip_style[clips.long()]
        self._style_task(torch.arange(self.num_envs))  # the commanded styles' speeds for the goals drawn next
        return super().reset_at(clips, times)

    def _obs(self, state: BodyState, frame: torch.Tensor) -> torch.Tensor:
        """``[N, obs_dim]``: the parent's observation of the full batch, then the one-hot command."""
        return torch.cat((super()._obs(state, frame), self.command.one_hot()), dim=-1)

    def step(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, dict[str, torch.Tensor]]:
        """Step as CharacterEnv; ``extras["style_ids"]`` is the command each window was made under.

        Mid-episode switches happen after the step, so the returned observation carries the new command,
        and so does ``extras["terminal_obs"]`` where the episode goes on (the contract: it equals ``obs``
        there, and the last step of a rollout bootstraps from it).
        """
        style_ids = self.command.ids.clone()
        obs, reward, dones, extras = super().step(actions)
        extras["style_ids"] = style_ids
        if "speed_along" in extras:
            extras.update(per_style_speeds(extras["speed_along"], extras["target_speed"], style_ids, self.style_names))
        switched = self.command.step()
        if switched.any():
            obs = self._after_switch(switched, obs)
            extras["terminal_obs"] = torch.where(dones.unsqueeze(-1), extras["terminal_obs"], obs)
        return obs, reward, dones, extras

    def fall_rules(self) -> tuple[torch.Tensor, torch.Tensor]:
        """As :meth:`CharacterEnv.fall_rules`, but per style after a switch.

        An env commanded a style that its start clip is not one of takes that style's rules
        (:attr:`style_ground_ok`, :attr:`style_terminates`) instead of its start clip's.
        """
        may_touch, ends = super().fall_rules()
        cmd = self.command.ids
        switched = self.style_weights[cmd, self.clip_ids] == 0
        if bool(switched.any()):
            may_touch = torch.where(switched[:, None], self.style_ground_ok[cmd], may_touch)
            ends = torch.where(switched, self.style_terminates[cmd], ends)
        return may_touch, ends

    def _after_switch(self, switched: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """``obs [N, D]`` with the new commands of the ``switched [N]`` envs and, per style, their new target speed."""
        obs[:, -self.num_styles :] = self.command.one_hot()
        ids = torch.nonzero(switched).squeeze(-1)
        self._style_task(ids, redraw=True)
        if self.style_speeds is not None and self.cfg.task.name == "heading":  # the new target speed in the obs
            obs[ids, self.frame_dim + 2] = self.task.target_speed[ids]
        if self.style_angles is not None and self.cfg.task.name == "heading":
            # into a style with an angle range (its own goal_angle, or the task's where some style sets its own; a
            # redraw that lands on the same style too): a heading within that range now, not the last style's goal
            assert self.task.angle_ranged is not None
            sub = ids[self.task.angle_ranged[ids]]
            facing = self.heading(self.state)[sub]
            self.task.redraw_headings(sub, facing)
            obs[sub, self.frame_dim : self.frame_dim + 2] = to_heading_frame(self.task.target_dir[sub], facing)
        return obs

    def _style_task(self, ids: torch.Tensor, redraw: bool = False) -> None:
        """The task's speed range, heading kernel and goal angles of environments ``ids [n]`` from their styles.

        ``redraw``: their target speeds are drawn anew at once (a switch).
        """
        styles = self.command.ids[ids]
        if self.style_speeds is not None:
            self.task.set_speed_bounds(ids, self.style_speeds[styles], redraw=redraw)
        if self.style_kernels is not None:
            self.task.set_kernels(ids, self.style_kernels[styles])
        if self.style_angles is not None:
            self.task.set_angle_bounds(ids, self.style_angles[styles])

    def switch_style(self, style: int, obs: torch.Tensor) -> torch.Tensor:
        """Command every environment to ``style`` now, mid-episode, and hold it from then on.

        As a random switch does, the target speeds are redrawn from the new style's range. Returns the
        last observation ``obs [N, D]`` with the new command.
        """
        self.command.force(style)
        return self._after_switch(torch.ones(self.num_envs, dtype=torch.bool), obs.clone())

    # --- exact resume ----------------------------------------------------------------------
    def state_dict(self) -> dict[str, torch.Tensor]:
        """CharacterEnv's state plus the commands (their generator is the parent's ``gen``)."""
        return {**super().state_dict(), **{f"command_{k}": v for k, v in self.command.state_dict().items()}}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore :meth:`state_dict` output into an environment built with the same config and size."""
        if "command_ids" not in state:
            raise ConfigError("env state has no style commands: it was not written by a multi-style environment")
        super().load_state_dict(state)
        self.command.load_state_dict({k[8:]: v for k, v in state.items() if k.startswith("command_")})
