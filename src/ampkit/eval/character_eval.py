"""The evaluation of a character policy that cannot be fooled: pose, travel, tempo, plausibility and style.

:func:`motion_report` compares one simulated motion with its reference played over the same
times; :func:`evaluate_character` runs deterministic episodes from several clip phases and
RSI states (:mod:`ampkit.eval.episodes`) and reports each number's mean and spread over them,
per clip for multi-clip runs, the style distance on those deterministic windows beside its
noise floor, a held-out classifier's AUC, mode coverage and plain-words flags.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import torch

from ampkit import rotations as R
from ampkit.characters.spec import CharacterSpec
from ampkit.envs.character_env import CharacterEnv
from ampkit.errors import ConfigError
from ampkit.eval import motion_metrics as M
from ampkit.eval.anchor import facing_yaw
from ampkit.eval.episodes import MIN_FRAMES, Episode, pose_error, run_episodes, start_times
from ampkit.eval.metrics import STD_FLOOR, classifier_auc, style_distance, style_distance_by_group, style_distance_floor
from ampkit.features import amp_feature_groups
from ampkit.rl.policy import ActorCritic
from ampkit.state import BodyState

LOW_TRAVEL = 0.2
"""Clips whose root travels less than this (m/s) are judged by pose error, not by speed ratio."""

MIN_SWING = 0.02
"""A foot whose height varies by less than this (m, 2nd to 98th percentile) does not step."""


#: How an evaluation's heading goals are set (:attr:`EvalConfig.goal`).
GOALS = ("task", "clip")


@dataclass(frozen=True)
class EvalConfig:
    """How a character policy is evaluated."""

    seconds: float = 10.0
    """Length of each deterministic episode (s)."""
    phases: int = 4
    """Evenly spaced clip phases per clip that episodes start from (``k / phases`` of the clip)."""
    rsi: int = 4
    """Further episodes per clip from random clip phases (reference-state initialisation)."""
    seed: int = 12345
    """Seed of the random phases, the reference windows and the classifier."""
    style: bool = True
    """Report the style distance (per feature group) and its noise floor."""
    classifier: bool = True
    """Report a held-out classifier's AUC of policy against reference windows (a short fit)."""
    goal: str = "task"
    """Heading tasks: ``task`` draws goals as training does (random directions and speeds, changing every
    ``task.change_seconds``), so the episodes turn; ``clip`` asks each episode for its clip's own mean
    velocity (its direction of travel, its speed clipped to the task's range) and holds that goal, so a policy
    is compared with its clip while asked to do what the clip does."""

    def __post_init__(self) -> None:
        if self.goal not in GOALS:
            raise ConfigError(f"eval goal {self.goal!r}: use one of {GOALS}")


@dataclass(frozen=True)
class FootGeometry:
    """The lowest-reaching geom of each foot body, in the body's frame (box or sphere)."""

    bodies: tuple[int, ...]
    """Skeleton body index of each foot."""
    pos: np.ndarray
    """``[F, 3]`` geom centre in the body frame."""
    rot: np.ndarray
    """``[F, 3, 3]`` geom rotation in the body frame."""
    half: np.ndarray
    """``[F, 3]`` box half-extents (a sphere of radius r: (r, 0, 0) with ``sphere`` set)."""
    sphere: np.ndarray
    """``[F]`` bool: the geom is a sphere."""

    @staticmethod
    def from_model(model: Any, spec: CharacterSpec) -> FootGeometry:
        """Read the foot geoms of ``spec.foot_bodies`` from a compiled MuJoCo model (first box/sphere geom each).

        Foot bodies with neither (the Laikago's lower legs, meshes allowed to touch the ground) are
        left out: the feet are the bodies that end in a box or a sphere (its toes; the humanoid's ankles).
        """
        skel = spec.skeleton()
        pos, rot, half, sphere, names = [], [], [], [], []
        for name in spec.foot_bodies:
            b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            kinds = (int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_SPHERE))
            own = [g for g in np.flatnonzero(np.asarray(model.geom_bodyid) == b) if int(model.geom_type[g]) in kinds]
            if not own:
                continue
            g = own[0]
            names.append(name)
            is_sphere = int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_SPHERE)
            pos.append(np.array(model.geom_pos[g], dtype=np.float64))
            rot.append(R.quat_to_matrix(torch.as_tensor(np.array(model.geom_quat[g]), dtype=torch.float64)).numpy())
            size = np.array(model.geom_size[g], dtype=np.float64)
            half.append(np.array([size[0], 0.0, 0.0]) if is_sphere else size[:3])
            sphere.append(is_sphere)
        if not names:
            raise ConfigError(f"character {spec.name!r}: no link of foot_bodies {list(spec.foot_bodies)} has a box or "
                              "sphere collision shape, which the foot metrics read: give a foot one")  # fmt: skip
        bodies = tuple(skel.body_index(n) for n in names)
        return FootGeometry(bodies, np.stack(pos), np.stack(rot), np.stack(half), np.array(sphere))

    def lowest_z(self, state: BodyState) -> np.ndarray:
        """``[T, F]`` height of each foot geom's lowest point for ``[T]`` states."""
        bp = state.body_pos.double()[:, list(self.bodies)].numpy()  # [T, F, 3]
        br = R.quat_to_matrix(state.body_rot.double()[:, list(self.bodies)]).numpy()  # [T, F, 3, 3]
        center = bp + np.einsum("tfij,fj->tfi", br, self.pos)
        grot = np.einsum("tfij,fjk->tfik", br, self.rot)
        box = M.box_lowest_z(center, grot, self.half)
        return np.where(self.sphere[None], center[..., 2] - self.half[None, :, 0], box)


def strike_rates(height: np.ndarray, dt: float) -> np.ndarray:
    """``[F]`` each foot's strikes per second, counted on its own swing (``height [T, F]`` in m).

    Hysteresis at 0.25 / 0.5 of each foot's height range (:func:`ampkit.eval.motion_metrics.contact_thresholds`);
    a foot that swings under :data:`MIN_SWING` does not step (0).
    """
    land, lift = M.contact_thresholds(height, min_swing=MIN_SWING)  # its own steps, however high
    return M.touchdown_rates(M.foot_contacts(height, land, lift), dt)


def motion_report(
    policy: BodyState, reference: BodyState, spec: CharacterSpec, dt: float, feet: FootGeometry | None = None
) -> dict[str, float]:
    """Pose error, travel, tempo and plausibility of a motion beside its reference over the same times.

    Args:
        policy: ``[T]`` states of the motion to judge.
        reference: ``[T]`` reference states at the same times (the clip played from the same phase).
        spec: the character (heading offset, foot bodies).
        dt: seconds between frames.
        feet: the character's foot geoms: the feet whose strikes, skate and penetration are measured
            (None: every body of ``spec.foot_bodies``, and no penetration).

    Returns:
        ``pose_error_dtw`` (m); ``speed`` and ``ref_speed`` (m/s of net travel, negative where it goes away from
        the way the motion faces: :func:`ampkit.eval.motion_metrics.facing_travel_speed`), ``speed_ratio``
        (negative where one goes backwards and the other forwards; NaN where the clip travels under
        :data:`LOW_TRAVEL`); ``cadence`` and
        ``ref_cadence`` (foot strikes/s), ``cadence_ratio``; ``foot_cadence_ratio_min`` / ``_max`` (each foot's
        strikes over the same foot's in the clip, the lowest and highest); ``foot_clearance`` and ``ref_foot_clearance``
        (m, how high the feet lift), ``clearance_ratio``; ``foot_skate`` and ``ref_foot_skate``
        (m/s); ``penetration`` and ``ref_penetration`` (m); ``jerk`` and ``ref_jerk`` (m/s^3).
    """
    skel = spec.skeleton()
    fi = list(feet.bodies) if feet is not None else [skel.body_index(n) for n in spec.foot_bodies]
    out: dict[str, float] = {"pose_error_dtw": pose_error(policy, reference, spec.heading_offset)}
    p_pos, r_pos = policy.body_pos.double().numpy(), reference.body_pos.double().numpy()
    rates = {}
    for pre, pos, st in (("", p_pos, policy), ("ref_", r_pos, reference)):
        lo, hi = M.foot_swing(pos[:, fi, 2])
        facing = facing_yaw(st.root_rot.double().numpy(), spec.heading_offset)
        out[pre + "speed"] = M.facing_travel_speed(st.root_pos.double().numpy(), facing, dt)
        rates[pre] = strike_rates(pos[:, fi, 2], dt)
        out[pre + "cadence"] = float(rates[pre].sum())
        out[pre + "foot_clearance"] = float((hi - lo).mean())
        # planted: within a tenth of its own swing of its own lowest (mid-stance only, not heel-off and
        # landing); the clip's heights cut a policy whose stance sits 3 cm higher off (no planted frame: NaN)
        plant, _ = M.contact_thresholds(pos[:, fi, 2], low=0.1)
        planted = pos[:, fi, 2] < plant
        out[pre + "foot_skate"] = M.foot_skate(pos[:, fi], planted, dt)
        out[pre + "jerk"] = M.jerk(pos[:, 1:], dt)
    if feet is not None:
        out["penetration"] = M.penetration(feet.lowest_z(policy))
        out["ref_penetration"] = M.penetration(feet.lowest_z(reference))
    # a clip that does not travel has no pace to keep (3 mm of sway made 0.1 m/s of drift a ratio of 349)
    travels = abs(out["ref_speed"]) >= LOW_TRAVEL
    out["speed_ratio"] = out["speed"] / out["ref_speed"] if travels else float("nan")
    out["cadence_ratio"] = out["cadence"] / out["ref_cadence"] if out["ref_cadence"] > 0 else float("nan")
    stepping = rates["ref_"] > 0  # per foot, against the same foot in the clip: a leg that drags shows here
    per_foot = rates[""][stepping] / rates["ref_"][stepping]
    out["foot_cadence_ratio_min"] = float(per_foot.min()) if per_foot.size else float("nan")
    out["foot_cadence_ratio_max"] = float(per_foot.max()) if per_foot.size else float("nan")
    ref_cl = out["ref_foot_clearance"]
    out["clearance_ratio"] = out["foot_clearance"] / ref_cl if ref_cl > 0 else float("nan")
    return out


def motion_flags(report: dict[str, float], fall_rate: float = 0.0) -> list[str]:
    """Plain-words warnings for a (mean) :func:`motion_report`: on the spot, slow, fast, shuffling, falling."""
    flags = []
    travels = abs(report["ref_speed"]) >= LOW_TRAVEL
    if travels:
        s = report["speed_ratio"]
        if s < 0:
            flags.append(f"travels the other way from the clip (speed ratio {s:.2f}): forwards against backwards")
        elif s < 0.25:
            flags.append(f"barely travels (speed ratio {s:.2f}): on the spot or standing")
        elif not 0.9 <= s <= 1.1:
            flags.append(f"travels {'slower' if s < 1 else 'faster'} than the clip (speed ratio {s:.2f})")
    c = report.get("cadence_ratio", float("nan"))
    slow, fast = (0.5, 1.5) if travels else (0.8, 1.25)  # on the spot the cadence is the only tempo check
    if report["ref_cadence"] > 0 and c < slow:
        flags.append(f"few foot strikes (cadence ratio {c:.2f}): standing or stepping slowly")
    elif report["ref_cadence"] > 0 and c > fast:
        flags.append(f"steps faster than the clip (cadence ratio {c:.2f})")
    lo, hi = report.get("foot_cadence_ratio_min", float("nan")), report.get("foot_cadence_ratio_max", float("nan"))
    if hi > 2.0 * lo:  # uneven, not merely slow or fast (the cadence ratio says that)
        flags.append(f"the feet do not step alike: one strikes at {lo:.2f} of its rate in the clip, one at {hi:.2f}")
    cl = report.get("clearance_ratio", float("nan"))
    if report.get("ref_foot_clearance", 0.0) > MIN_SWING and cl < 0.6:
        flags.append(f"feet lift to {cl:.0%} of the clip's height: shuffling")
    if fall_rate > 0:
        flags.append(f"falls in {fall_rate:.0%} of the episodes")
    return flags


def _mean_std(reports: list[dict[str, float]], prefix: str = "") -> dict[str, float]:
    """Each key's mean and sample std (ddof 1; 0 for one) over the episodes where it is finite."""
    out: dict[str, float] = {}
    for k in reports[0]:
        v = np.array([r[k] for r in reports], dtype=np.float64)
        ok = v[np.isfinite(v)]
        out[prefix + k] = float(ok.mean()) if ok.size else float("nan")
        out[prefix + k + "_std"] = float(ok.std(ddof=1)) if ok.size > 1 else (0.0 if ok.size else float("nan"))
    return out


def style_report(episodes: list[Episode], env: CharacterEnv, cfg: EvalConfig) -> dict[str, Any]:
    """Style distance of the episodes' windows (all and per feature group) beside its noise floor, and the AUC."""
    feats = torch.cat([ep.amp_obs for ep in episodes])
    n = feats.shape[0]
    g = torch.Generator().manual_seed(cfg.seed + 1)
    weights = torch.zeros(env.lib.num_clips, dtype=torch.float64)
    for ep in episodes:
        weights[ep.clip_id] += 1.0
    clips = torch.multinomial(weights, 4 * n, replacement=True, generator=g)
    times = env.lib.sample_times(clips, g)
    ref = env.windows(clips, times).reshape(4 * n, -1).double()
    pool, held = ref[: 2 * n], ref[2 * n :]
    out: dict[str, Any] = {
        "style_distance": style_distance(feats, held[:n], floor=STD_FLOOR, scale_from=pool),
        "style_distance_floor": style_distance_floor(pool, n, g, floor=STD_FLOOR, repeats=5),
    }
    groups = amp_feature_groups(env.spec, env.cfg.history)
    out["style_distance_groups"] = style_distance_by_group(feats, held[:n], groups, floor=STD_FLOOR, scale_from=pool)
    out["style_distance_floor_groups"] = {
        k: style_distance_floor(pool[:, idx], n, g, floor=STD_FLOOR, repeats=5) for k, idx in groups.items()
    }
    if cfg.classifier:
        ep_ids = torch.cat([torch.full((ep.amp_obs.shape[0],), i) for i, ep in enumerate(episodes)])
        out["classifier_auc"] = classifier_auc(feats, held, ep_ids, seed=cfg.seed, floor=STD_FLOOR)
    return out


def mode_coverage(episodes: list[Episode], env: CharacterEnv, seed: int = 0) -> dict[str, float]:
    """Fraction of the policy's windows that a classifier trained on each clip's reference assigns to it."""
    from ampkit.eval.style_classifier import fit_style_classifier

    g = torch.Generator().manual_seed(seed)
    refs = {}
    for c in range(env.lib.num_clips):
        ids = torch.full((1024,), c, dtype=torch.long)
        refs[c] = env.windows(ids, env.lib.sample_times(ids, g))
        refs[c] = refs[c].reshape(1024, -1)
    clf = fit_style_classifier(refs, seed=seed)
    pred = clf.predict(torch.cat([ep.amp_obs for ep in episodes]).float())
    counts = torch.bincount(pred, minlength=env.lib.num_clips).double() / pred.numel()
    return {name: float(counts[c]) for c, name in enumerate(env.lib.clip_names)}


def evaluate_character(policy: ActorCritic, env: CharacterEnv, cfg: EvalConfig | None = None) -> dict[str, Any]:
    """Deterministic episodes from several phases of every clip, and every number that judges them.

    Args:
        policy: the actor-critic.
        env: a character environment with one environment per episode
            (``num_clips * (phases + rsi)``), early termination off and an episode limit above
            ``seconds`` (see :func:`ampkit.train.rollout.eval_env_for`).
        cfg: the evaluation settings.

    Returns:
        Means over episodes of :func:`motion_report`'s numbers (where a clip does not loop, over the frames up to
        its end: :attr:`~ampkit.eval.episodes.Episode.clip_frames`) with ``*_std`` spreads beside them,
        ``task_speed_ratio`` (task envs: mean speed along the commanded direction over the mean
        target speed), ``fall_rate`` (fraction of episodes with a fall), ``fell_from_clip_start``, ``episodes``,
        ``per_clip`` (the same per clip, multi-clip runs), the style numbers of :func:`style_report`,
        ``mode_coverage`` (multi-clip runs) and ``flags``.
    """
    cfg = cfg or EvalConfig()
    g = torch.Generator().manual_seed(cfg.seed)
    clips, times = start_times(env.lib.clip_duration, cfg.phases, cfg.rsi, g)
    steps = max(1, round(cfg.seconds / env.dt))
    episodes = run_episodes(policy, env, clips, times, steps, cfg.goal)
    feet = FootGeometry.from_model(env.sim.model, env.spec)
    reports = []
    for ep in episodes:  # over each clip's span; a start in the last frames of a clip that does not loop: nan
        r = motion_report(*ep.within_clip(), env.spec, env.dt, feet)
        reports.append(r if ep.clip_frames >= MIN_FRAMES else dict.fromkeys(r, float("nan")))
    fell = [float(ep.fell) for ep in episodes]
    out: dict[str, Any] = _mean_std(reports)
    out["fall_rate"] = float(np.mean(fell))
    starts = [f for f, ep in zip(fell, episodes, strict=True) if ep.start_time == 0.0]
    out["fell_from_clip_start"] = float(np.mean(starts)) if starts else float("nan")
    if env.task.cfg.name != "imitate":  # the speed along the commanded direction against the target
        ratios = [float(ep.task_speed.mean() / ep.target_speed.mean().clamp_min(1e-6)) for ep in episodes]
        out["task_speed_ratio"], out["task_speed_ratio_std"] = float(np.mean(ratios)), float(np.std(ratios))
    out["episodes"] = len(episodes)
    out["eval_seconds"] = cfg.seconds
    if env.lib.num_clips > 1:
        out["per_clip"] = {}
        for c, name in enumerate(env.lib.clip_names):
            sel = [i for i, ep in enumerate(episodes) if ep.clip_id == c]
            out["per_clip"][name] = {**_mean_std([reports[i] for i in sel]),
                                     "fall_rate": float(np.mean([fell[i] for i in sel]))}  # fmt: skip
        out["mode_coverage"] = mode_coverage(episodes, env, cfg.seed)
    if cfg.style:
        out.update(style_report(episodes, env, cfg))
    out["flags"] = motion_flags(out, out["fall_rate"])
    return out
