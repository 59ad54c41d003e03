"""Multi-style evaluation: per commanded style, how close the motion is to each style's reference.

The verdict comes from discriminator-free measures only: the Fréchet style distance to every
style's reference, and a classifier trained on the reference clips alone
(:mod:`ampkit.eval.style_classifier`), whose row-normalised confusion matrix says which style
an independent judge recognises under each command.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import torch

from ampkit.eval.metrics import STD_FLOOR, style_distance, style_distance_by_group
from ampkit.eval.style_classifier import confusion_matrix, fit_style_classifier
from ampkit.features import amp_feature_groups


def multi_style_metrics(
    policy: Any, env: Any, steps: int = 100, reference_windows: int = 2000, floor: float | None = None
) -> dict[str, Any]:
    """Roll the deterministic policy out under each style command in turn.

    Args:
        policy: an actor-critic with ``act(obs, deterministic=True)``.
        env: a multi-style environment (``force_style``, ``num_styles``,
            ``sample_reference_amp_obs_styles``, optionally ``style_names``; the toy or the
            character one); its command is left free again afterwards.
        steps: control steps per commanded style.
        reference_windows: reference windows per style, for the classifier and the distances.
        floor: the distances' smallest standard deviation (:func:`ampkit.eval.metrics.standardizer`); ``None``:
            :data:`~ampkit.eval.metrics.STD_FLOOR` for a character (an env with a ``spec``, whose features
            have physical units, as in :mod:`ampkit.eval.character_eval`), 0 otherwise.

    Returns:
        ``style_names`` (``[S]``, the env's names or the indices), ``style_confusion``
        (``[S][S]`` fractions, rows commanded, columns recognised), ``style_distance_matrix``
        (``[S][S]``: distance of command ``i``'s motion to style ``j``'s reference; ``None``
        for data-free ``j``), ``style_distance_std_floor`` (the floor used), for a character
        ``style_distance_groups_by_command`` (``[S]``: per feature group, the distance of command ``i``'s
        motion to its own style's reference; ``None`` for a data-free style), and
        ``style_accuracy`` (mean of the confusion diagonal over styles with data and windows; distances are nan
        for a command that left fewer than 2 windows), ``style_windows`` (``[S]``
        windows judged per command: those of ``history`` policy frames; a reset refills the history from the
        reference, and a window holding such a frame would read as the commanded style).
    """
    spec = getattr(env, "spec", None)
    floor = (STD_FLOOR if spec is not None else 0.0) if floor is None else floor
    groups = amp_feature_groups(spec, env.cfg.history) if spec is not None else None
    refs: dict[int, torch.Tensor] = env.sample_reference_amp_obs_styles(reference_windows)
    clf = fit_style_classifier(refs) if len(refs) >= 2 else None
    history = int(getattr(env.cfg, "history", 1))
    commanded: list[torch.Tensor] = []
    recognised: list[torch.Tensor] = []
    dist: list[list[float | None]] = []
    by_group: list[dict[str, float] | None] = []
    counts: list[int] = []
    for s in range(env.num_styles):
        env.force_style(s)
        obs = env.reset()
        windows = []
        fresh = torch.zeros(env.num_envs, dtype=torch.int64)  # steps of the policy's own since the history was refilled
        for _ in range(steps):
            with torch.no_grad():
                actions, _, _ = policy.act(obs, deterministic=True)
            obs, _, dones, extras = env.step(actions)
            fresh += 1
            windows.append(extras["amp_obs"][fresh >= history])  # no reference frame of a reset's refill in it
            fresh[dones.bool()] = 0
        w = torch.cat(windows)
        counts.append(int(w.shape[0]))
        if w.shape[0] < 2:  # every episode ended within a window's length: nothing to fit a distance to
            dist.append([math.nan if j in refs else None for j in range(env.num_styles)])
            by_group.append(None)
            continue
        dist.append([style_distance(w, refs[j], floor=floor) if j in refs else None for j in range(env.num_styles)])
        if groups is not None:
            by_group.append(style_distance_by_group(w, refs[s], groups, floor=floor) if s in refs else None)
        if clf is not None:
            commanded.append(torch.full((w.shape[0],), s))
            recognised.append(clf.predict(w))
    env.force_style(None)
    names = getattr(env, "style_names", None)
    out: dict[str, Any] = {"style_names": list(names) if names else [str(s) for s in range(env.num_styles)]}
    out["style_distance_matrix"], out["style_distance_std_floor"] = dist, floor
    out["style_windows"] = counts
    if groups is not None:
        out["style_distance_groups_by_command"] = by_group
    if clf is not None:
        none = torch.zeros(0, dtype=torch.int64)  # no command left a window: every row is empty (zeros)
        m = confusion_matrix(torch.cat([none, *commanded]), torch.cat([none, *recognised]), env.num_styles)
        out["style_confusion"] = m.tolist()
        judged = [s for s in refs if counts[s] >= 2]  # a command with (almost) no windows has no row to read
        out["style_accuracy"] = float(torch.stack([m[s, s] for s in judged]).mean()) if judged else math.nan
    return out


def nearest_rank(values: Sequence[float] | torch.Tensor, q: float) -> float:
    """The ``q`` quantile by nearest rank: the smallest value with at least a share ``q`` of ``values`` at or below it.

    ``sorted(values)[ceil(q * n) - 1]`` for ``n`` values (``0 < q <= 1``; ``inf`` sorts last), so a 90th
    percentile of at most 1 s says that at least 90% of the values are at most 1 s, where an interpolated
    quantile can read finite with a tenth of the values ``inf`` and a median of two is their lower one.
    NaN for no values.
    """
    v = sorted(float(x) for x in (values.tolist() if isinstance(values, torch.Tensor) else values))
    return v[max(math.ceil(q * len(v) - 1e-9), 1) - 1] if v else math.nan


def switch_latency(recognised: torch.Tensor, new_style: int, dt: float, hold: int = 5) -> torch.Tensor:
    """Seconds from a style switch until the classifier recognises the new style and keeps recognising it.

    Args:
        recognised: ``[T, N]`` the classifier's style per step after the switch (step 0: the window that
            ends with the first step under the new command, ``dt`` after the switch) for ``N`` environments;
            any other value (e.g. -1) where no window of that episode is to be judged.
        new_style: the style switched to.
        dt: seconds per step.
        hold: consecutive steps of ``new_style`` that count as recognised (a run shorter than that is noise).

    Returns:
        ``[N]`` latency ``(k + 1) * dt``, the end of step ``k``, the first step of the first run of ``hold``
        steps of ``new_style``; ``inf`` where there is none within ``T`` steps.
    """
    hit = (recognised == new_style).to(torch.int64)  # [T, N]
    t = hit.shape[0]
    if t < hold:
        return torch.full((hit.shape[1],), float("inf"))
    # runs[k] = number of hits in steps k .. k + hold - 1
    c = torch.cat((torch.zeros(1, hit.shape[1], dtype=torch.int64), hit.cumsum(0)))
    runs = c[hold:] - c[:-hold]  # [T - hold + 1, N]
    full = runs == hold
    first = torch.where(full.any(0), (full.to(torch.int64).argmax(0) + 1).to(torch.float64) * dt, float("inf"))
    return first


def switch_latencies(
    policy: Any, env: Any, before: int = 60, after: int = 90, hold: int = 5, reference_windows: int = 2000
) -> dict[str, Any]:
    """Latency of every switch into a style with data, and falls across every switch, under the deterministic policy.

    For each ordered pair ``a -> b`` of styles (data-free ones included): all environments reset under
    ``a``, run ``before`` steps, switch to ``b`` (``env.switch_style``), and run ``after`` steps. Where
    ``b`` has data, the reference-trained classifier (:mod:`ampkit.eval.style_classifier`) labels each
    window and :func:`switch_latency` gives each environment's latency; windows after an environment's
    episode ended are not judged (its new episode starts on a clip of ``b``, which would read as a quick
    switch), so a policy that falls before it is recognised scores ``inf``. Every pair counts the
    environments that fall (an episode end that is not a time-out) within the ``after`` steps.

    Returns:
        ``switch_latency`` ``{"a->b": [N] seconds}`` (pairs into a style with data; names from
        ``env.style_names`` where present; ``inf``: not recognised within ``after`` steps), over all of
        them ``latency_median``, ``latency_p90`` (:func:`nearest_rank`) and ``within_1s`` (the fraction
        recognised within a second), ``switch_fall_rate`` ``{"a->b": fraction of the N environments that
        fell}`` for every pair and ``switch_falls`` (their mean).
    """
    refs: dict[int, torch.Tensor] = env.sample_reference_amp_obs_styles(reference_windows)
    if len(refs) < 2:
        raise ValueError("switch latencies need at least two styles with reference data")
    clf = fit_style_classifier(refs)
    names = list(getattr(env, "style_names", None) or [str(s) for s in range(env.num_styles)])
    dt = float(getattr(env, "dt", 1.0 / 30.0))
    out: dict[str, list[float]] = {}
    falls: dict[str, float] = {}
    for a in range(env.num_styles):
        for b in range(env.num_styles):
            if a == b:
                continue
            env.force_style(a)
            obs = env.reset()
            for _ in range(before):
                with torch.no_grad():
                    obs = env.step(policy.act(obs, deterministic=True)[0])[0]
            obs = env.switch_style(b, obs)
            labels, fell = [], torch.zeros(env.num_envs, dtype=torch.bool)
            ended = torch.zeros(env.num_envs, dtype=torch.bool)  # the episode under the switch is over
            for _ in range(after):
                with torch.no_grad():
                    obs, _, dones, extras = env.step(policy.act(obs, deterministic=True)[0])
                fell |= dones & ~extras["time_outs"]
                if b in refs:  # a done step's window is the ended episode's last; later ones are not its
                    labels.append(torch.where(ended, -1, clf.predict(extras["amp_obs"])))
                ended |= dones
            pair = f"{names[a]}->{names[b]}"
            falls[pair] = float(fell.double().mean())
            if b in refs:
                out[pair] = switch_latency(torch.stack(labels), b, dt, hold).tolist()
    env.force_style(None)
    every = torch.tensor([x for v in out.values() for x in v], dtype=torch.float64)
    return {
        "switch_latency": out,
        "latency_median": nearest_rank(every, 0.5),
        "latency_p90": nearest_rank(every, 0.9),
        "within_1s": float((every <= 1.0).double().mean()),
        "switch_fall_rate": falls,
        "switch_falls": sum(falls.values()) / len(falls),
    }
