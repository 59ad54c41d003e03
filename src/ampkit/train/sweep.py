"""``ampkit sweep style-weight``: the trade-off between style fidelity and the task.

Trains one short run (a *trial*) per style weight ``w`` (with ``w_task = 1 - w``, ``w_style = w``)
and seed, the same budget for all, evaluates each deterministically (character environments: also
the DTW pose error of 10 s episodes from phases 0 and 1/2 of each clip and from two random phases), and
writes a table (``sweep.json``, ``sweep.md``: per weight, the mean and the standard deviation over seeds
of each metric) and a plot (``sweep.png``: style distance and task return against ``w``, with error
bars). Alvarez et al. (2025) report the best compromise near ``w = 0.4-0.5``. For environments with safety rewards
(``CharacterEnvConfig.safety``) the table also has the evaluation's mean of each safety term
(``safety/torque``, ..., ``safety/reward``). ``--set FIELD=VALUE`` (as in ``ampkit train``) changes every
trial's config, e.g. faster target speeds so that the task binds; the evaluation uses the changed
environment too. It uses the environment config's own ranges, not those a curriculum reached (every trial is
judged on the same task); a trial with a curriculum records the level it reached as ``curriculum_level``.

Trials are resumable: a finished trial writes ``trial.json`` (its row) in its directory and is
reused by a re-run into the same ``-o``; an unfinished one continues from its last checkpoint
(:meth:`~ampkit.train.trainer.Trainer.resume`, exact). ``--extend`` with a larger ``--steps`` trains
finished trials on from their last checkpoint to the new budget (exact too: no schedule depends on the
budget, except ``overlap_rollout``'s, see its field); each one's shorter record is kept beside it as
``trial_<steps>.json``. Trials run here one
after another (``--backend local``) or through Ray Tune (``--backend ray``, :mod:`ampkit.train.sweep_ray`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from ampkit.errors import ConfigError

TRIAL_FILE = "trial.json"
"""A finished trial's ``{"trial": its identity, "row": its metrics}``, in its directory."""
DDOF = 1
"""The standard deviation over seeds is the sample one (``numpy.std(ddof=1)``); ``None`` for one seed."""
_NOT_METRICS = ("w_style", "w_task", "seed")  # a trial's identity: not averaged over seeds
SWEPT = ("env", "seed", "total_steps", "amp.w_style", "amp.w_task")
"""Fields that the sweep sets itself, per trial (``--env``, ``--seed(s)``, ``--steps``, ``--values``): not ``--set``."""


class SweepStopped(Exception):
    """A trial stopped before its budget (Ctrl-C or SIGTERM); its checkpoint lets a re-run resume it."""


@dataclass(frozen=True)
class TrialSpec:
    """One trial of a sweep: style weight ``w`` and ``seed``, ``steps`` environment steps, in ``run_dir``."""

    env: str
    w: float
    seed: int
    steps: int | None
    run_dir: Path
    sets: tuple[str, ...] = ()
    """``FIELD=VALUE`` training-config overrides of every trial (``--set``)."""
    extend: bool = False
    """Train a trial finished with a smaller budget on to ``steps`` (``--extend``) instead of refusing it."""


def trial_dir(out_dir: Path, w: float, seed: int, one_seed: bool) -> Path:
    """``out_dir/w0.50_s1``; ``out_dir/w0.50`` when the sweep has one seed (as before seeds were swept)."""
    return out_dir / (f"w{w:.2f}" if one_seed else f"w{w:.2f}_s{seed}")


def plan_trials(
    env: str,
    values: Sequence[float],
    seeds: Sequence[int],
    steps: int | None,
    out_dir: Path,
    sets: Sequence[str] = (),
    extend: bool = False,
) -> list[TrialSpec]:
    """Every (weight, seed) pair, weight by weight; ConfigError if two would share a directory."""
    one = len(seeds) == 1
    specs = [TrialSpec(env, w, s, steps, trial_dir(out_dir, w, s, one), tuple(sets), extend)
             for w in values for s in seeds]  # fmt: skip
    seen: dict[Path, TrialSpec] = {}
    for sp in specs:
        if sp.run_dir in seen:
            o = seen[sp.run_dir]
            if o.w != sp.w:
                what = f"--values {o.w} and {sp.w}"
            else:
                what = (
                    f"--values {sp.w} (given twice)"
                    if list(values).count(sp.w) > 1
                    else f"--seeds {sp.seed} (given twice)"
                )
            raise ConfigError(f"{what}: both would train in {sp.run_dir}; give weights that differ in the first two "
                              "decimals and each seed once")  # fmt: skip
        seen[sp.run_dir] = sp
    return specs


def trial_config(spec: TrialSpec) -> Any:
    """The trial's :class:`~ampkit.train.config.TrainConfig`: the environment's recipe, ``--set``, the seed and weights.

    ConfigError if a ``--set`` names a field that the sweep sets per trial (:data:`SWEPT`).
    """
    from ampkit.train.config import TrainConfig, parse_set
    from ampkit.train.recipes import make_config

    extra = parse_set(TrainConfig, spec.sets)
    clash = [k for k in extra if k in SWEPT]
    if clash:
        raise ConfigError(f"--set {clash[0]}=...: the sweep sets {clash[0]} per trial (--values, --seeds, --steps, "
                          "--env); leave it out of --set")  # fmt: skip
    weights: dict[str, Any] = {"amp.w_style": spec.w, "amp.w_task": 1.0 - spec.w}
    return make_config(spec.env, steps=spec.steps, seed=spec.seed, **extra, **weights)


def _identity(spec: TrialSpec, total_steps: int) -> dict[str, Any]:
    out: dict[str, Any] = {"env": spec.env, "w_style": spec.w, "seed": spec.seed, "total_steps": total_steps}
    if spec.sets:  # absent without --set, so that trials finished before --set existed are still reused
        out["set"] = list(spec.sets)
    return out


def _record(path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(identity, row)`` of a ``trial.json``; ConfigError if it cannot be read."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return dict(data["trial"]), dict(data["row"])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ConfigError(f"{path}: not a readable trial record ({e}); delete it to run the trial again") from None


def _shorter(found: dict[str, Any], want: dict[str, Any]) -> bool:
    """Whether record ``found`` is trial ``want`` finished with a smaller budget."""
    same = [k for k in {*found, *want} if k != "total_steps" and found.get(k) != want.get(k)]
    return not same and int(found.get("total_steps", 0)) < int(want["total_steps"])


def finished_row(spec: TrialSpec) -> dict[str, Any] | None:
    """The row of ``spec``'s ``trial.json`` if the trial finished; ConfigError if another trial wrote it.

    None too where ``spec.extend`` and the record is this trial with a smaller budget: it trains on.
    """
    path = spec.run_dir / TRIAL_FILE
    if not path.is_file():
        return None
    found, row = _record(path)
    want = _identity(spec, trial_config(spec).total_steps)
    if found != want:
        shorter = _shorter(found, want)
        if spec.extend and shorter:
            return None
        diff = ", ".join(f"{k} {found.get(k)!r} (now {v!r})" for k, v in want.items() if found.get(k) != v)
        hint = " (--extend trains it on to the new budget)" if shorter else ""
        raise ConfigError(f"-o/--out: {spec.run_dir} holds a trial finished with {diff}{hint}; give another -o, or "
                          f"delete {spec.run_dir} to train it again")  # fmt: skip
    return row


def record_steps(record: Path) -> int:
    """The budget (``total_steps``) a trial record (a ``trial.json``) was finished with."""
    return int(_record(record)[0]["total_steps"])


def set_aside(record: Path) -> Path:
    """Rename a trial record to ``trial_<its total_steps>.json`` beside it (an extended trial's shorter budget).

    Returns the new path.
    """
    kept = record.with_name(f"trial_{record_steps(record)}.json")
    os.replace(record, kept)
    return kept


def run_trial(spec: TrialSpec, progress: bool = True, say: Callable[[str], Any] = print) -> dict[str, Any]:
    """Train and evaluate trial ``spec`` in its ``run_dir``; returns its row of metrics (also in ``trial.json``).

    A finished trial (``trial.json``) is reused as it is; an unfinished one (``checkpoint.pt``) resumes
    from its checkpoint, exactly: its row is the one an uninterrupted trial would have given. The
    evaluation (seed ``spec.seed + 999``) uses the environment as ``spec.sets`` changed it; ``run_dir``
    is absolute under Ray, whose workers run elsewhere.

    Args:
        spec: the trial.
        progress: show the trainer's progress bar.
        say: where the "reusing" and "resumed" lines go.
    """
    from ampkit.atomic import atomic_write
    from ampkit.envs import get_env
    from ampkit.eval.character_eval import EvalConfig
    from ampkit.train.builders import make_eval_env
    from ampkit.train.checkpoint import CHECKPOINT_NAME
    from ampkit.train.config import config_differences  # the whole config: a --set since dropped counts too
    from ampkit.train.rollout import evaluate_policy, evaluate_run
    from ampkit.train.trainer import Trainer

    env, w, seed = spec.env, spec.w, spec.seed
    done = finished_row(spec)
    if done is not None:
        say(f"reusing finished trial {spec.run_dir} ({TRIAL_FILE})")
        return done
    cfg = trial_config(spec)
    checkpointed = (spec.run_dir / CHECKPOINT_NAME).is_file()
    if (spec.run_dir / TRIAL_FILE).is_file():  # finished_row let a record through: a shorter budget, to extend
        kept = set_aside(spec.run_dir / TRIAL_FILE)
        say(f"extending {spec.run_dir} to {cfg.total_steps} steps (the shorter trial's record is now {kept.name})")
        if not checkpointed:  # a kept record in a fresh checkout: no checkpoint
            say(f"{spec.run_dir} has no {CHECKPOINT_NAME}: training it from step 0 (the same numbers, more time)")
    if checkpointed:
        trainer = Trainer.resume(spec.run_dir, total_steps=cfg.total_steps)
        differ = [f"{k} {o!r} (now {n!r})" for k, o, n in config_differences(trainer.cfg, cfg, ("total_steps",))]
        if differ or trainer.iteration > trainer.iterations:
            diff = ", ".join(differ[:4]) + (f" and {len(differ) - 4} more" if len(differ) > 4 else "")
            raise ConfigError(f"-o/--out: {spec.run_dir} holds a checkpoint at step {trainer.steps} of another trial ("
                              f"{diff or f'past the {cfg.total_steps} steps asked for'}); give another -o, or delete "
                              f"{spec.run_dir}")  # fmt: skip
        say(f"resumed {spec.run_dir} at step {trainer.steps}")
    else:
        trainer = Trainer(cfg, spec.run_dir)
    trainer.train(progress=progress)
    if trainer.iteration < trainer.iterations:
        raise SweepStopped(f"{spec.run_dir}: stopped at step {trainer.steps} (checkpointed); run the same sweep "
                           "again to resume it")  # fmt: skip
    ev = evaluate_policy(trainer.policy, make_eval_env(cfg, min(cfg.num_envs, 64), seed + 999))
    if get_env(env).is_character:  # characters: the deterministic phase episodes' numbers, under the goals
        ev["reset_fall_rate"] = ev.pop("fall_rate")  # of the task that the style weight trades against
        ev.update(evaluate_run(trainer.policy, cfg, EvalConfig(phases=2, rsi=2, seed=seed + 999, goal="task")))
    row: dict[str, Any] = {"w_style": w, "w_task": 1.0 - w, "seed": seed, "steps": trainer.steps, **ev}
    if trainer.curriculum is not None:
        row["curriculum_level"] = trainer.curriculum.level
    if spec.sets:
        row["set"] = list(spec.sets)
    text = json.dumps({"trial": _identity(spec, cfg.total_steps), "row": row}, indent=2)
    atomic_write(spec.run_dir / TRIAL_FILE, lambda p: Path(p).write_text(text))
    return row


def run_sweep(
    env: str,
    values: Sequence[float],
    steps: int | None,
    seed: int,
    out_dir: Path,
    progress: bool = True,
    seeds: Sequence[int] | None = None,
    backend: Literal["local", "ray"] = "local",
    sets: Sequence[str] = (),
    extend: bool = False,
) -> list[dict[str, Any]]:
    """Run every trial (each weight with each of ``seeds``, default ``[seed]``); returns their rows in order.

    Finished trials are reused here, before any backend starts; the others run one after another in this
    process (``local``) or as Ray Tune trials (``ray``).
    """
    bad = [w for w in values if not 0.0 <= w <= 1.0]
    if bad:  # before any run trains, not after the good weights before it
        raise ConfigError(f"--values: style weight {bad[0]} must lie in [0, 1] (w_task = 1 - w_style)")
    specs = plan_trials(env, values, list(seeds) if seeds else [seed], steps, out_dir.absolute(), sets, extend)
    trial_config(specs[0])  # a bad --set fails here, before any trial trains
    rows: dict[Path, dict[str, Any]] = {}
    for sp in specs:
        done = finished_row(sp)
        if done is not None:
            print(f"reusing finished trial {sp.run_dir.name} ({sp.run_dir / TRIAL_FILE})")
            rows[sp.run_dir] = done
    todo = [sp for sp in specs if sp.run_dir not in rows]
    if todo and backend == "ray":
        from ampkit.train.sweep_ray import run_trials_ray

        rows.update(zip([sp.run_dir for sp in todo], run_trials_ray(todo, progress), strict=True))
    elif todo:
        for i, sp in enumerate(todo, 1):
            print(f"[{i}/{len(todo)}] trial {sp.run_dir.name}: w_style {sp.w}, seed {sp.seed}")
            rows[sp.run_dir] = run_trial(sp, progress)
    return [rows[sp.run_dir] for sp in specs]


def aggregate(trials: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per style weight: ``seeds``, each metric's mean (``k``) and std over seeds (``k_std``, :data:`DDOF`).

    A trial's own spread of a metric over its evaluation episodes (``k_std`` beside ``k`` in a character
    env's row) is not carried: ``k_std`` here is always the spread over seeds (None for one seed).
    """
    import numpy as np

    groups: dict[float, list[dict[str, Any]]] = {}
    for r in trials:
        groups.setdefault(r["w_style"], []).append(r)
    rows = []
    for w, group in groups.items():
        row: dict[str, Any] = {"w_style": w, "w_task": 1.0 - w, "seeds": [r.get("seed") for r in group]}
        for k in group[0]:
            episode_spread = k.endswith("_std") and k[: -len("_std")] in group[0]
            if k in _NOT_METRICS or episode_spread or not all(isinstance(r.get(k), (int, float)) for r in group):
                continue
            vals = np.array([float(r[k]) for r in group])
            row[k] = float(vals.mean())
            row[f"{k}_std"] = float(vals.std(ddof=DDOF)) if len(vals) > DDOF else None
        rows.append(row)
    return rows


def _cell(row: dict[str, Any], k: str) -> str:
    std = row.get(f"{k}_std")
    return f"{row[k]:.3g}" if std is None else f"{row[k]:.3g} ± {std:.2g}"


def write_sweep(rows: list[dict[str, Any]], out_dir: Path) -> Path:
    """Write ``sweep.json``, ``sweep.md`` and ``sweep.png`` from the trials' ``rows``; returns the plot's path.

    ``sweep.json``: ``{"ddof": 1, "rows": one per weight (:func:`aggregate`), "trials": rows}``;
    ``sweep.md``: per weight, "mean ± std" over seeds (the mean alone for one seed); ``sweep.png``: each
    metric against the weight (:mod:`ampkit.train.sweep_plot`).
    """
    from ampkit.train.sweep_plot import save_sweep_figure

    agg = aggregate(rows)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "sweep.json").write_text(json.dumps({"ddof": DDOF, "rows": agg, "trials": rows}, indent=2))
    cols = ["pose_error_dtw", "speed_ratio", "cadence_ratio", "style_distance", "style_distance_floor",
            "task_return", "task/speed_along", "episode_length", "fall_rate", "reset_fall_rate"]  # fmt: skip
    cols += sorted({k for r in rows for k in r if k.startswith("safety/")})  # envs with safety rewards
    cols = [c for c in cols if all(c in r for r in agg)]
    lines = ["| w_style | seeds | " + " | ".join(cols) + " |", "|" + "---|" * (len(cols) + 2)]
    lines += [f"| {r['w_style']:.3g} | {len(r['seeds'])} | " + " | ".join(_cell(r, c) for c in cols) + " |"
              for r in agg]  # fmt: skip
    sets = rows[0].get("set") if rows else None
    if sets:
        lines += ["", "Every trial with " + " ".join(f"`--set {s}`" for s in sets) + "."]
    (out_dir / "sweep.md").write_text("\n".join(lines) + "\n")
    return save_sweep_figure(agg, out_dir / "sweep.png")


def _parse_numbers(text: str, option: str, kind: type, example: str) -> list[Any]:
    try:
        out = [kind(v) for v in text.split(",") if v.strip()]
    except ValueError:
        what = "numbers" if kind is float else "whole numbers"
        raise ConfigError(f"{option} {text!r}: expected comma-separated {what}, e.g. {example}") from None
    if not out:
        raise ConfigError(f"{option} is empty: give at least one value, e.g. {example}")
    return out


def sweep_style_weight(
    values: str = "0.1,0.3,0.5,0.7,0.9",
    env: str = "toy-style",
    steps: int | None = None,
    seed: int = 0,
    seeds: str | None = None,
    out: Annotated[Path, tyro.conf.arg(aliases=["-o"])] = Path("runs/sweep-style-weight"),
    backend: Literal["local", "ray"] = "local",
    set_: Annotated[tuple[str, ...], tyro.conf.arg(name="set"), tyro.conf.UseAppendAction] = (),
    extend: bool = False,
    progress: bool = True,
) -> int:
    """Train short runs at several style weights; write a table and a plot of style fidelity against the task.

    Args:
        values: comma-separated style weights in [0, 1] (w_task = 1 - w_style).
        env: registered environment (see `ampkit envs`).
        steps: environment steps per run (default: the environment's own budget).
        seed: the seed of every run (when --seeds is not given).
        seeds: comma-separated seeds, e.g. 0,1,2: one run per weight and seed; the table and the plot's
            error bars give the mean and the sample standard deviation over them.
        out: directory for the runs, sweep.json, sweep.md and sweep.png; re-running into it reuses
            finished runs and resumes unfinished ones from their checkpoints.
        backend: where the runs train: local (one after another in this process) or ray (Ray Tune
            trials; connects to the cluster at RAY_ADDRESS if set; needs pip install 'ampkit[ray]').
        set_: a training-config field of every trial as FIELD=VALUE, repeatable, as in `ampkit train`, e.g.
            --set curriculum=none --set env_config.task.speed_range=1.0,1.6 (target speeds that make the
            task bind); the evaluation uses the changed environment too.
        extend: train trials that -o holds finished with fewer --steps on to the new --steps, from their
            last checkpoints (for runs that had not converged); each shorter record stays beside its
            trial as trial_<steps>.json. Without it such a trial is refused.
        progress: show each run's progress (with ray: Tune's progress reporter and the trials' output).
    """
    ws = _parse_numbers(values, "--values", float, "0.1,0.5,0.9")  # in [0, 1]: run_sweep checks, before any run
    seed_list = _parse_numbers(seeds, "--seeds", int, "0,1,2") if seeds is not None else [seed]
    opt = "--seeds" if seeds is not None else "--seed"
    for s in seed_list:
        if not 0 <= s <= 2**32 - 1:  # ampkit.train.commands.MAX_SEED (a layer above this module)
            raise ConfigError(f"{opt} {s}: a seed must be a whole number from 0 to {2**32 - 1}")
    try:
        blocked = any(p.exists() and not p.is_dir() for p in (out, *out.parents))
    except OSError as e:  # a name too long to look up
        raise ConfigError(f"-o/--out {out}: {e.strerror or e}") from None
    if blocked:
        raise ConfigError(f"-o/--out {out}: a file stands in its path; give a directory (created if missing)")
    try:
        rows = run_sweep(env, ws, steps, seed, out, progress, seed_list, backend, set_, extend)
    except SweepStopped as e:
        print(f"ampkit sweep style-weight: {e}")
        return 130
    plot = write_sweep(rows, out)
    print((out / "sweep.md").read_text())
    print(f"wrote {out / 'sweep.json'}, {out / 'sweep.md'} and {plot}")
    return 0
