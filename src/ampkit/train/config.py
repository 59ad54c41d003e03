"""Frozen, validated training configs. Defaults follow DESIGN.md section 4; environments override them."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ampkit.adversarial.config import AMPConfig
from ampkit.envs.curriculum import CurriculumConfig
from ampkit.envs.registry import ENV_CONFIG_TYPES, EnvConfig, env_config_with
from ampkit.errors import ConfigError, require
from ampkit.eval.character_eval import GOALS
from ampkit.rl.config import PPOConfig


@dataclass(frozen=True)
class TrainConfig:
    """One training run."""

    env: str = "toy-style"
    """Registered environment name (see ``ampkit envs``)."""
    total_steps: int = 200_000
    """Environment steps (summed over all environments) to train for."""
    seed: int = 0
    """Seed of networks, sampling and the environment."""
    num_envs: int = 64
    """Environments stepped together."""
    rollout_steps: int = 32
    """Steps per environment per PPO iteration."""
    log_every: int = 1
    """Iterations between log lines."""
    checkpoint_every: int = 50
    """Iterations between checkpoints (one is always written at the end, and one on Ctrl-C)."""
    keep_checkpoints: int = 3
    """Snapshots ``checkpoints/step_*.pt`` kept besides the latest ``checkpoint.pt`` (oldest deleted first)."""
    eval_every: int = 0
    """Iterations between in-training evaluations of character envs (DTW pose error, fall); 0: never."""
    eval_goal: str = "clip"
    """Heading tasks: the goals of the in-training evaluation's episodes. ``clip`` asks each episode for its
    clip's own mean velocity and holds it, so that pose error, speed and cadence are measured against a
    clip the policy was asked to follow; ``task`` draws and changes goals as training does (the episodes
    turn and go at speeds the clip does not). Other tasks: no effect. See ``ampkit eval --goal``."""
    style_distance_every: int = 10
    """Iterations between ``train/style_distance`` (policy vs reference windows of the training batch, a
    cheap trend beside the periodic evaluation); 0: never. It draws from its own random source, so it
    changes nothing in training."""
    overlap_updates: bool = False
    """Update the discriminator in a second thread while PPO updates the policy (each on half of
    ``update_threads``, at least one: the cores the physics leaves idle then). The style rewards then come
    from the discriminator before this iteration's update (one iteration older), and the discriminator
    draws from its own random source. One process only (not with several torch.distributed ranks)."""
    overlap_discriminator: bool = False
    """Update the discriminator on the last rollout's windows in a second thread while the next rollout
    simulates (1.03-1.04x on 2 cores, whose physics threads leave little idle), instead of before this rollout's rewards
    (:mod:`ampkit.train.deferred_disc`). The policy stays on-policy; the style rewards come from the
    discriminator trained through the previous rollout (one iteration older, as where rewards are computed
    during the rollout), and the discriminator draws from its own random source. Checkpoints resume
    exactly. One process only; not with ``overlap_updates`` or ``overlap_rollout``."""
    overlap_rollout: bool = False
    """Collect the next rollout in a background thread while the discriminator and PPO update on this one,
    acting with a copy of the policy from before the update: one iteration of policy lag (PPO's ratios are
    taken against the copy that acted, its values bootstrap the returns) and a curriculum level applies one
    rollout later. Actions draw from their own random source. No rollout overlaps the update before a
    scheduled checkpoint, and a checkpoint taken at an interrupt saves the rollout that ran in the
    background, so checkpoints resume exactly. Nor does one overlap the update before the budget's end: a run
    trained on past its budget (``--resume --steps``, ``sweep --extend``) repeats a longer uninterrupted
    run exactly only where the first budget's iterations are a multiple of ``checkpoint_every``. One
    process only."""
    max_skipped_iterations: int = 3
    """Iterations in a row whose every PPO step had a NaN or inf loss or gradient (each skipped) before the
    run stops with :class:`ampkit.errors.NonFiniteError` (see :mod:`ampkit.train.health`)."""
    clips: tuple[str, ...] = ()
    """Reference clips (names or paths) replacing the environment's own; empty: the environment's default."""
    threads: int = 1
    """torch CPU threads (while the environments step: MuJoCo's own threads need the other cores)."""
    device: str = "cpu"
    """Where the networks and their updates run: ``cpu``, ``cuda`` (this rank's GPU, ``LOCAL_RANK``
    modulo the GPUs) or ``cuda:N``. The simulation, the rollout storage and the replay buffers stay on
    the CPU; minibatches, discriminator batches and the acting policy's inputs move to the device."""
    update_threads: int | None = None
    """torch CPU threads for the discriminator and PPO updates while no rollout simulates beside them (the
    physics threads are idle then); None: ``threads``. With ``overlap_rollout`` the updates that a
    background rollout runs beside keep ``threads``; with ``overlap_updates`` the two updates side by side
    take half of them each (at least one)."""
    bf16_updates: bool = False
    """Run the discriminator's and PPO's updates under bfloat16 autocast (``torch.autocast``): their matrix
    products in bfloat16, parameters, optimisers, losses and log-probabilities in float32. Faster only where
    the processor has bfloat16 instructions (AVX512-BF16 or AMX on x86, a recent GPU); elsewhere slower.
    It changes the arithmetic: see ``benchmarks/update_kernels.py`` for how far it moves the gradients."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """Policy optimisation."""
    amp: AMPConfig = field(default_factory=AMPConfig)
    """Adversarial motion prior."""
    curriculum: CurriculumConfig | None = None
    """Widen an environment range (task speed, a randomisation range) as a logged statistic passes a
    threshold; None: the environment's own ranges throughout."""
    env_config: EnvConfig | None = None
    """The environment's whole resolved config, saved with the run so that its directory rebuilds the
    environment from itself; None: the registry's config for ``env`` with ``clips`` (see :func:`resolved`)."""

    def __post_init__(self) -> None:
        require(self.total_steps > 0, "total_steps", "must be positive")
        require(self.num_envs >= 1, "num_envs", "must be at least 1")
        require(self.rollout_steps >= 1, "rollout_steps", "must be at least 1")
        require(self.log_every >= 1 and self.checkpoint_every >= 1, "log_every/checkpoint_every", "must be >= 1")
        require(self.threads >= 1, "threads", "must be at least 1")
        require(re.fullmatch(r"cpu|cuda(:\d+)?", self.device) is not None, "device", "must be cpu, cuda or cuda:N")
        require(self.update_threads is None or self.update_threads >= 1, "update_threads", "must be at least 1")
        require(self.keep_checkpoints >= 0, "keep_checkpoints", "must be >= 0 (0 keeps only checkpoint.pt)")
        require(self.eval_every >= 0, "eval_every", "must be >= 0 (0: never)")
        require(self.eval_goal in GOALS, "eval_goal", f"must be one of {GOALS}")
        require(self.max_skipped_iterations >= 1, "max_skipped_iterations", "must be >= 1")
        others = [n for n in ("overlap_updates", "overlap_rollout") if getattr(self, n)]
        require(not (self.overlap_discriminator and others), "overlap_discriminator",
                f"cannot be combined with {others}; choose one")  # fmt: skip
        require(self.style_distance_every >= 0, "style_distance_every", "must be >= 0 (0: never)")
        require(  # a minibatch of one sample has no spread to normalise its advantage by (NaN)
            (self.num_envs * self.rollout_steps) // self.ppo.minibatches >= 2,
            "ppo.minibatches",
            f"must be at most half of num_envs * rollout_steps = {self.num_envs * self.rollout_steps}",
        )

    @property
    def steps_per_iteration(self) -> int:
        """Environment steps collected per PPO iteration."""
        return self.num_envs * self.rollout_steps

    @property
    def iterations(self) -> int:
        """PPO iterations needed to reach ``total_steps`` (at least one)."""
        return max(1, -(-self.total_steps // self.steps_per_iteration))


PRESETS: dict[str, dict[str, Any]] = {
    # The AMP paper's networks and discriminator (Peng et al. 2021; IsaacGym's HumanoidAMP config):
    # [1024, 512] everywhere, LSGAN with +1/-1 targets, the paper's w_gp = 10 (its w_gp / 2: 5 here, IsaacGym's
    # disc_grad_penalty; 10 until 2026-12-25), policy step 2e-5. The paper's 4096 envs are not in it: --num-envs.
    "paper": {
        "ppo.actor_hidden": (1024, 512),
        "ppo.critic_hidden": (1024, 512),
        "ppo.learning_rate": 2e-5,
        "ppo.init_log_std": -2.9,
        "ppo.learn_std": False,
        "amp.hidden": (1024, 512),
        "amp.loss": "lsgan",
        "amp.reward_kind": "lsgan",
        "amp.grad_penalty": 5.0,
        "amp.learning_rate": 1e-5,
        "amp.replay_capacity": 200_000,
    },
}
"""Named groups of overrides, applied on top of an environment's defaults (``ampkit train --preset NAME``)."""


def with_overrides(cfg: Any, overrides: dict[str, Any], prefix: str = "") -> Any:
    """A copy of a (nested) frozen config with dotted fields replaced, e.g. ``{"ppo.gamma": 0.95}``.

    ``prefix``: the dotted path of ``cfg`` itself (``env_config.``), for the errors of nested sections.
    """
    direct: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    names = {f.name for f in dataclasses.fields(cfg)}
    for key, value in overrides.items():
        head, _, rest = key.partition(".")
        if head not in names:
            where = _envs_with(head) if prefix == "env_config." else ""
            raise ConfigError(f"{type(cfg).__name__} has no field {head!r} (from override {prefix + key!r}); its "
                              f"fields are {sorted(names)}{where}")  # fmt: skip
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            direct[head] = value
    for head, sub in nested.items():
        base = direct.get(head, getattr(cfg, head))
        if base is None:  # an optional section that is off: built from its defaults and the fields given
            direct[head] = _built(_section_type(type(cfg), head), sub, prefix + head)
            continue
        direct[head] = (_named_overrides(base, sub, prefix + head) if isinstance(base, tuple)
                        else with_overrides(base, sub, f"{prefix}{head}."))  # fmt: skip
    for name in getattr(cfg, "DERIVED_FIELDS", ()):  # e.g. a multi-style env's clips: derived again
        direct.setdefault(name, ())
    return dataclasses.replace(cfg, **direct)


def _envs_with(name: str) -> str:
    """``"; environments whose env_config has it: [...] (--env NAME)"``, or empty where none has ``name``."""
    from ampkit.envs.registry import list_envs

    have = sorted(e.name for e in list_envs() if name in {f.name for f in dataclasses.fields(e.env_config)})
    return f"; environments whose env_config has it: {have} (--env NAME)" if have else ""


def _built(tp: Any, overrides: dict[str, Any], head: str) -> Any:
    """A new ``tp`` from dotted ``overrides`` (e.g. ``{"start.low": 0.5}``) on top of its fields' defaults.

    A field without a default must be given, whole or field by field (``start.low`` and ``start.high``);
    ConfigError naming the missing ones otherwise. The other fields go through :func:`with_overrides`.
    """
    hints = typing.get_type_hints(tp)
    required = [f.name for f in dataclasses.fields(tp) if _required(f)]
    kwargs: dict[str, Any] = {}
    for name in required:
        sub = {k.partition(".")[2]: v for k, v in overrides.items() if k.startswith(name + ".")}
        if name in overrides:
            kwargs[name] = overrides[name]
        elif sub:
            section = hints[name] if dataclasses.is_dataclass(hints[name]) else _section_type(tp, name)
            kwargs[name] = _built(section, sub, f"{head}.{name}")
    missing = [n for n in required if n not in kwargs]
    if missing:
        first = f"{head}.{missing[0]}"
        raise ConfigError(f"{head} is not set; to build it field by field, give its fields {missing} too (e.g. "
                          f"--set {first}=..., or a section's fields as {first}.FIELD=...)")  # fmt: skip
    rest = {k: v for k, v in overrides.items() if k.partition(".")[0] not in required}
    return with_overrides(tp(**kwargs), rest, f"{head}.")


def _named_overrides(items: tuple[Any, ...], overrides: dict[str, Any], head: str) -> tuple[Any, ...]:
    """``items`` (named configs, e.g. a multi-style env's ``styles``) with ``{"walk.speed_kernel": 4.0}`` applied.

    Each key starts with the ``name`` of the element it changes; ConfigError naming the names if none has it.
    """
    names = [getattr(x, "name", None) for x in items]
    per: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        name, _, rest = key.partition(".")
        if name not in names or not rest:
            raise ConfigError(f"override {head}.{key}: {head} has no element named {name!r} (write "
                              f"{head}.NAME.FIELD=VALUE with NAME one of {names})")  # fmt: skip
        per.setdefault(name, {})[rest] = value
    return tuple(with_overrides(x, per[x.name], f"{head}.{x.name}.") if x.name in per else x for x in items)


def _sections(tp: Any) -> list[Any]:
    """The dataclass types that a field of type hint ``tp`` (``A | None``, ``A | B``) may hold."""
    return [a for a in typing.get_args(tp) if dataclasses.is_dataclass(a)]


def _section_type(cls: type[Any], head: str) -> Any:
    """The one dataclass type that optional field ``head`` of ``cls`` may hold; ConfigError if there is none."""
    sections = _sections(typing.get_type_hints(cls)[head])
    if len(sections) != 1:
        raise ConfigError(f"{cls.__name__}.{head} is None: give the whole section, not some of its fields")
    return sections[0]


def _field_type(cls: type[Any], key: str, full: str | None = None) -> Any:
    """The type hint of dotted field ``key`` of dataclass ``cls``; ConfigError naming the valid fields.

    ``full`` is the whole dotted key that the user wrote (for the messages of nested sections).
    """
    full = full or key
    head, _, rest = key.partition(".")
    hints = typing.get_type_hints(cls)
    if head not in hints:
        raise ConfigError(f"--set {full}: {cls.__name__} has no field {head!r}; its fields are {sorted(hints)}")
    tp = hints[head]
    if not rest:
        return tp
    if dataclasses.is_dataclass(tp):
        return _field_type(tp, rest, full)  # type: ignore[arg-type]
    args = typing.get_args(tp)
    if typing.get_origin(tp) is tuple and args and isinstance(args[0], type) and dataclasses.is_dataclass(args[0]):
        item: type[Any] = args[0]  # a tuple of named configs: NAME.FIELD
        field = rest.partition(".")[2]
        if not field:
            raise ConfigError(f"--set {full}: name a field of that {item.__name__}, e.g. {full}.FIELD=VALUE")
        return _field_type(item, field, full)
    sections = _sections(tp)
    if not sections:
        raise ConfigError(f"--set {full}: {cls.__name__}.{head} is not a config section")
    fields = set()
    for section in sections:  # env_config: the first environment config type with the field
        names = {f.name for f in dataclasses.fields(section)}
        if rest.partition(".")[0] in names:
            return _field_type(section, rest, full)
        fields |= names
    raise ConfigError(f"--set {full}: no {head} section has a field {rest!r}; they have {sorted(fields)}")


def _required(f: dataclasses.Field[Any]) -> bool:
    """Whether a dataclass field has no default."""
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


def _parse_value(tp: Any, text: str, key: str, optional: bool = False) -> Any:
    """``text`` as a value of type ``tp`` (bool, int, float, str, None-able, tuples as ``a,b,c``).

    ``optional``: the field takes None too (named in a section's error). A fixed-length tuple takes exactly
    its count of values; a float is refused as NaN (no field means "not a number").
    """
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if text.lower() in ("none", "null") and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return _parse_value(inner[0], text, key, optional=type(None) in args)
        if any(isinstance(a, type) and dataclasses.is_dataclass(a) for a in inner):  # env_config: a union of sections
            raise ConfigError(f"--set {key}={text}: {key} is one of several config sections; set its fields, e.g. "
                              f"--set {key}.task.speed_range=0.5,1.5")  # fmt: skip
        return text
    if origin is tuple:
        parts = [p.strip() for p in text.strip("()[] ").split(",") if p.strip()]
        fixed = len(args) != 2 or args[1] is not Ellipsis  # tuple[float, float] takes exactly 2; tuple[int, ...] any
        if fixed and args and len(parts) != len(args):
            raise ConfigError(f"--set {key}={text}: {key} takes {len(args)} values separated by commas, got "
                              f"{len(parts)}, e.g. --set {key}={','.join(['1'] * len(args))}")  # fmt: skip
        return tuple(_parse_value(args[i] if fixed and args else (args[0] if args else str), p, key)
                     for i, p in enumerate(parts))  # fmt: skip
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        required = [f.name for f in dataclasses.fields(tp) if _required(f)]
        if text.lower() == "default" and not required:
            return tp()
        first = dataclasses.fields(tp)[0].name
        ways = [f"{key}=default for its defaults"] if not required else []
        ways += [f"{key}=none to turn it off"] if optional else []
        need = f" (it has no defaults for {', '.join(required)}: give each)" if required else ""
        raise ConfigError(
            f"--set {key}={text}: {key} is a config section ({_type_name(tp)}){need}; write "
            + ", ".join(ways + [f"or set its fields, e.g. --set {key}.{first}=..."])
        )
    try:
        if tp is bool:
            if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError(text)
            return text.lower() in ("true", "1", "yes")
        if tp in (int, float, str):
            value = tp(text)
    except ValueError:
        raise ConfigError(f"--set {key}={text}: expected {tp.__name__}, got {text!r}") from None
    if tp in (int, float, str):
        if tp is float and math.isnan(value):
            raise ConfigError(f"--set {key}={text}: {key} takes a number, not NaN")
        return value
    return text


def parse_set(cls: type[Any], items: typing.Sequence[str]) -> dict[str, Any]:
    """``["ppo.gamma=0.95", "amp.hidden=512,256"]`` as typed dotted overrides of config class ``cls``.

    Each value is converted to its field's type (tuples from comma-separated values, ``none``
    for optional fields); the config's own validation then checks the value itself.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, eq, text = item.partition("=")
        if not eq or not key:
            raise ConfigError(f"--set {item!r}: write FIELD=VALUE, e.g. --set ppo.gamma=0.95")
        out[key.strip()] = _parse_value(_field_type(cls, key.strip()), text.strip(), key.strip())
    return out


def resolved(cfg: TrainConfig) -> TrainConfig:
    """``cfg`` with its ``env_config`` filled in (the registry's, with ``clips``) if it has none: the one merge."""
    if cfg.env_config is not None:
        return cfg
    env_cfg = env_config_with(cfg.env, **({"clips": cfg.clips} if cfg.clips else {}))
    return dataclasses.replace(cfg, env_config=env_cfg)


def to_dict(cfg: Any) -> dict[str, Any]:
    """A dict of a config (tuples stay tuples, JSON writes lists); an env config is tagged with its ``type``."""
    out = dataclasses.asdict(cfg)
    if isinstance(cfg, TrainConfig) and cfg.env_config is not None:
        out["env_config"] = {"type": type(cfg.env_config).__name__, **dataclasses.asdict(cfg.env_config)}
    return out


def flat_dict(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested config dict (:func:`to_dict`) as ``{"dotted.path": value}``."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        out |= flat_dict(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v}
    return out


def config_differences(old: TrainConfig, new: TrainConfig, ignore: tuple[str, ...] = ()) -> list[tuple[str, Any, Any]]:
    """``(dotted field, old value, new value)`` for every field but ``ignore`` where two resolved configs differ."""
    a, b = (flat_dict(to_dict(resolved(c))) for c in (old, new))
    return [(k, a.get(k), b.get(k)) for k in sorted({*a, *b}) if k not in ignore and a.get(k) != b.get(k)]


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _coerce(tp: Any, value: Any, name: str) -> Any:
    """``value`` (from JSON) as a value of type hint ``tp``; ConfigError naming field ``name`` if it is not one."""
    if tp is Any:
        return value
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{name}: expected a section (a JSON object), got {value!r:.80}")
        return from_dict(tp, value, name)  # type: ignore[arg-type]
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None:
            if type(None) in args:
                return None
            raise ConfigError(f"{name}: must not be null")
        if isinstance(value, dict) and "type" in value:  # a tagged environment config
            kind = value["type"]
            if not isinstance(kind, str) or kind not in ENV_CONFIG_TYPES:
                raise ConfigError(f"{name}.type {kind!r:.80} is unknown; use one of {sorted(ENV_CONFIG_TYPES)}")
            return from_dict(ENV_CONFIG_TYPES[kind], {k: v for k, v in value.items() if k != "type"}, name)
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return _coerce(inner[0], value, name)
        for arg in inner:  # the first member of the union that accepts it
            try:
                return _coerce(arg, value, name)
            except ConfigError:
                continue
        raise ConfigError(f"{name}: expected {_type_name(tp)}, got {value!r:.80}")
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{name}: expected a list, got {value!r:.80}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, f"{name}[{i}]") for i, v in enumerate(value))
        if args and len(args) != len(value):
            raise ConfigError(f"{name}: expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(a, v, f"{name}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{name}: expected true or false, got {value!r:.80}")
        return value
    if tp is int:
        if isinstance(value, float) and value.is_integer():
            return int(value)  # 1e5 written by hand
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{name}: expected an integer, got {value!r:.80}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{name}: expected a number, got {value!r:.80}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{name}: expected a string, got {value!r:.80}")
        return value
    return value


def from_dict(cls: type[Any], data: dict[str, Any], name: str = "") -> Any:
    """Rebuild a config from :func:`to_dict` output; ConfigError naming the field for unknown keys or wrong types."""
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}
    extra = set(data) - known
    where = name or cls.__name__
    if extra:
        raise ConfigError(f"{where}: unknown config fields {sorted(extra)}; {cls.__name__} has {sorted(known)}")
    values = {k: _coerce(hints[k], v, f"{name}.{k}" if name else k) for k, v in data.items()}
    try:
        return cls(**values)
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}" if name else str(e)) from None
    except (TypeError, ValueError, ArithmeticError) as e:
        raise ConfigError(f"{where}: {e}") from None


def save_config(cfg: TrainConfig, path: str | Path) -> None:
    """Write ``cfg`` as JSON to ``path``."""
    Path(path).write_text(json.dumps(to_dict(cfg), indent=2) + "\n")


def load_config(path: str | Path) -> TrainConfig:
    """Read a :class:`TrainConfig` written by :func:`save_config`."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as e:
        raise ConfigError(f"{p}: no config file here; pass a run directory written by `ampkit train`") from e
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as e:
        raise ConfigError(f"{p}: not valid JSON ({str(e)[:200]})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a JSON object of config fields, got {type(data).__name__}")
    try:
        return from_dict(TrainConfig, data)  # type: ignore[no-any-return]
    except ConfigError as e:
        raise ConfigError(f"{p}: {e}; fix the field or write the run again with `ampkit train`") from None
