"""The character evaluation on real clips: motions it must flag, and the reference it must pass (issue 12)."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest
import torch

from ampkit import rotations as R
from ampkit.eval.character_eval import FootGeometry, motion_flags, motion_report
from ampkit.eval.episodes import heading_local_positions, pose_error
from ampkit.eval.metrics import STD_FLOOR, classifier_auc, style_distance, style_distance_floor
from ampkit.features import amp_feature_dim, amp_feature_groups, amp_features, library_windows
from ampkit.motion.clip import load_clip
from ampkit.motion.library import MotionLibrary
from ampkit.sim.batch_sim import BatchSim
from ampkit.state import BodyState

DT = 1.0 / 30.0


@pytest.fixture(scope="module")
def walk():
    return load_clip("humanoid3d_walk")


def played(clip, speed=1.0, seconds=10.0):
    """``[T]`` states of ``clip`` played at ``speed`` (its frame times stretched by 1/speed), sampled at 30 Hz."""
    if speed != 1.0:
        clip = dataclasses.replace(clip, frame_dt=clip.frame_dt / speed, root_lin_vel=None, root_ang_vel=None,
                                   dof_vel=None)  # fmt: skip
    lib = MotionLibrary([clip], dtype=torch.float64)
    t = torch.arange(round(seconds / DT) + 1, dtype=torch.float64) * DT
    return lib.sample(torch.zeros(len(t), dtype=torch.long), t)


def on_the_spot(s: BodyState) -> BodyState:
    """The same motion with the root held in place: every body keeps its offset from the root."""
    d = s.root_pos[:, None, :2] - s.root_pos[:1, None, :2]
    out = BodyState(**{k: v.clone() for k, v in s.as_dict().items()})
    out.body_pos[..., :2] -= d
    out.root_pos[:, :2] -= d[:, 0]
    out.root_lin_vel[:, :2] = 0.0
    return out


@pytest.fixture(scope="module")
def feet(walk):
    return FootGeometry.from_model(BatchSim("humanoid", 1, 30, 600, 1).model, walk.character)


def test_reference_through_the_pipeline_passes(walk, feet):
    ref = played(walk)
    r = motion_report(ref, ref, walk.character, DT, feet)
    assert r["pose_error_dtw"] < 0.005
    assert r["speed_ratio"] == pytest.approx(1.0, abs=0.02) and r["cadence_ratio"] == pytest.approx(1.0, abs=0.02)
    assert r["foot_skate"] == r["ref_foot_skate"] and r["penetration"] == r["ref_penetration"]
    # the clip walks at 1.2386 m per 1.2666 s loop (its own looped travel) and strikes twice per loop
    assert r["ref_speed"] == pytest.approx(1.2386 / 1.2666, rel=0.01)
    assert r["ref_cadence"] == pytest.approx(2 / 1.2666, rel=0.05)
    assert motion_flags(r) == []


def test_walk_on_the_spot_is_flagged_though_its_pose_error_is_zero(walk, feet):
    ref = played(walk)
    r = motion_report(on_the_spot(ref), ref, walk.character, DT, feet)
    assert r["pose_error_dtw"] < 1e-9  # the AMP pose error is blind to travel ...
    assert r["speed_ratio"] < 1e-9  # ... the speed ratio is not
    assert r["foot_skate"] > 3 * r["ref_foot_skate"]  # planted feet slide back under a held root
    assert any("barely travels" in f for f in motion_flags(r))


def test_skate_is_judged_on_the_motions_own_stance_height(walk, feet):
    # the same walk with every body 3 cm higher and the whole body sliding 0.5 m/s faster along +x: its
    # planted feet slide at about 0.5 m/s more than the clip's; below the clip's stance heights it had no
    # planted frame at all (NaN, left out of the means)
    ref = played(walk)
    t = torch.arange(ref.batch_size, dtype=torch.float64) * DT
    up = BodyState(**{k: v.clone() for k, v in ref.as_dict().items()})
    up.body_pos[..., 2] += 0.03
    up.body_pos[..., 0] += 0.5 * t[:, None]
    up.root_pos[:, 2] += 0.03
    up.root_pos[:, 0] += 0.5 * t
    r = motion_report(up, ref, walk.character, DT, feet)
    assert r["foot_skate"] == pytest.approx(r["ref_foot_skate"] + 0.5, abs=0.05)


def test_a_clip_played_backwards_travels_the_other_way(walk, feet):
    # the same poses in reverse order: the root goes -x facing +x; a speed of net travel alone read 1.00
    ref = played(walk)
    back = BodyState(**{k: v.flip(0) for k, v in ref.as_dict().items()})
    r = motion_report(back, ref, walk.character, DT, feet)
    assert r["speed"] == pytest.approx(-r["ref_speed"], rel=1e-6) and r["speed_ratio"] == pytest.approx(-1.0, rel=1e-6)
    assert any("travels the other way" in f for f in motion_flags(r))


def test_a_clip_on_the_spot_has_no_speed_ratio_and_a_tighter_cadence_check():
    # 3 mm of sway in the clip and 0.1 m/s of drift gave a speed ratio of 349; 0.7 of the cadence passed
    report = {"ref_speed": 2.9e-4, "speed_ratio": float("nan"), "ref_cadence": 1.6, "cadence_ratio": 0.7}
    assert motion_flags(report) == ["few foot strikes (cadence ratio 0.70): standing or stepping slowly"]
    assert motion_flags({**report, "cadence_ratio": 0.85}) == []
    assert motion_flags({**report, "ref_speed": 1.0, "speed_ratio": 1.0}) == []  # travelling: 0.5-1.5 as before


@pytest.mark.parametrize("speed", [0.5, 0.75])
def test_slowed_clip_gives_its_speed_and_cadence_ratio(walk, feet, speed):
    ref = played(walk)
    r = motion_report(played(walk, speed), ref, walk.character, DT, feet)
    assert r["speed_ratio"] == pytest.approx(speed, abs=0.05)
    assert r["cadence_ratio"] == pytest.approx(speed, abs=0.1)
    assert r["pose_error_dtw"] < 0.046  # lenient on tempo (below the 0.046 m once called "walks"): why the ratios exist
    assert any("slower" in f for f in motion_flags(r))


def test_standing_pose_is_flagged(walk, feet):
    ref = played(walk)
    stand = played(walk).index(torch.zeros(len(ref.root_pos), dtype=torch.long))  # frame 0 held for 10 s
    r = motion_report(stand, ref, walk.character, DT, feet)
    assert r["speed_ratio"] == 0.0 and r["cadence_ratio"] == 0.0
    flags = motion_flags(r)
    assert any("barely travels" in f for f in flags) and any("few foot strikes" in f for f in flags)


def test_shuffle_counts_its_steps_and_is_flagged_by_clearance(walk, feet):
    """The clip with its feet lifted to 40% of their height: same steps, a shuffle by clearance."""
    ref = played(walk)
    spec = walk.character
    shuffle = BodyState(**{k: v.clone() for k, v in ref.as_dict().items()})
    for name in spec.foot_bodies:
        i = spec.skeleton().body_index(name)
        z = shuffle.body_pos[:, i, 2]
        shuffle.body_pos[:, i, 2] = z.min() + 0.4 * (z - z.min())
    r = motion_report(shuffle, ref, spec, DT, feet)
    assert r["cadence_ratio"] == pytest.approx(1.0, abs=0.1)  # it still steps at the clip's tempo
    assert r["clearance_ratio"] == pytest.approx(0.4, abs=0.03) and r["speed_ratio"] == pytest.approx(1.0, abs=0.02)
    assert any("shuffling" in f for f in motion_flags(r))
    assert r["ref_foot_clearance"] == pytest.approx(0.205, abs=0.01)  # the walk's ankles swing about 0.2 m


def test_a_dragged_foot_shows_in_the_per_foot_cadence(walk, feet):
    """The clip with its left ankle held at its lowest: the right foot steps as in the clip, the left never."""
    ref = played(walk)
    spec = walk.character
    drag = BodyState(**{k: v.clone() for k, v in ref.as_dict().items()})
    i = spec.skeleton().body_index("left_ankle")
    drag.body_pos[:, i, 2] = drag.body_pos[:, i, 2].min()
    r = motion_report(drag, ref, spec, DT, feet)
    assert r["foot_cadence_ratio_min"] == 0.0 and r["foot_cadence_ratio_max"] == 1.0
    assert r["cadence_ratio"] == pytest.approx(0.5, abs=0.05)  # half the strikes: the mean alone reads "slow"
    assert any("the feet do not step alike: one strikes at 0.00" in f for f in motion_flags(r))
    same = motion_report(ref, ref, spec, DT, feet)
    assert same["foot_cadence_ratio_min"] == same["foot_cadence_ratio_max"] == 1.0


def test_yaw_rotated_walk_has_zero_pose_error(walk):
    ref = played(walk, seconds=3.0)
    z = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    q = R.quat_from_axis_angle(z, torch.tensor(1.1, dtype=torch.float64))
    rot = BodyState(
        root_pos=R.quat_rotate(q.expand(len(ref.root_pos), 4), ref.root_pos),
        root_rot=R.quat_mul(q.expand(len(ref.root_pos), 4), ref.root_rot),
        root_lin_vel=ref.root_lin_vel, root_ang_vel=ref.root_ang_vel, dof_pos=ref.dof_pos, dof_vel=ref.dof_vel,
        body_pos=R.quat_rotate(q.expand(*ref.body_pos.shape[:-1], 4), ref.body_pos),
        body_rot=R.quat_mul(q.expand(*ref.body_rot.shape[:-1], 4), ref.body_rot),
    )  # fmt: skip
    assert pose_error(rot, ref, walk.character.heading_offset) < 1e-9


def test_heading_local_positions_by_hand():
    # root at (1, 2, 0.9) facing +y (yaw 90 deg), one body 1 m ahead (+y) and 0.5 m up: locally (1, 0, 0.5)
    half = math.sqrt(0.5)
    s = BodyState(
        root_pos=torch.tensor([[1.0, 2.0, 0.9]]), root_rot=torch.tensor([[half, 0.0, 0.0, half]]),
        root_lin_vel=torch.zeros(1, 3), root_ang_vel=torch.zeros(1, 3), dof_pos=torch.zeros(1, 0),
        dof_vel=torch.zeros(1, 0), body_pos=torch.tensor([[[1.0, 2.0, 0.9], [1.0, 3.0, 1.4], [0.0, 2.0, 0.9]]]),
        body_rot=torch.tensor([[[1.0, 0, 0, 0]] * 3]),
    )  # fmt: skip
    local = heading_local_positions(s, (1.0, 0.0, 0.0, 0.0))
    np.testing.assert_allclose(local[0], [[0, 0, 0], [1, 0, 0.5], [0, 1, 0]], atol=1e-6)  # -x world is +y local (left)


def test_foot_lowest_point_matches_mujoco_geometry(walk, feet):
    sim = BatchSim("humanoid", 1, 30, 600, 1)
    s = played(walk, seconds=1.0).index(slice(17, 18))
    sim.set_state(s.to(dtype=torch.float32))
    m, d = sim.model, mujoco.MjData(sim.model)
    d.qpos[:] = sim.qpos()[0]
    mujoco.mj_kinematics(m, d)
    want = []
    for name in walk.character.foot_bodies:
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        g = int(np.flatnonzero(m.geom_bodyid == b)[0])
        corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) * m.geom_size[g]
        want.append((d.geom_xpos[g] + corners @ d.geom_xmat[g].reshape(3, 3).T)[:, 2].min())
    np.testing.assert_allclose(feet.lowest_z(s)[0], want, atol=1e-5)


def windows(lib, spec, times, edit=None):
    """``[n, 2F]`` windows ``[f(t), f(t - dt)]`` of states at ``times``, each state passed through ``edit``."""
    frames = []
    for t in (times, times - DT):
        s = lib.sample(torch.zeros(len(t), dtype=torch.long), t)  # a looping clip wraps t < 0
        frames.append(amp_features(edit(s) if edit else s, spec))
    return torch.cat(frames, dim=-1)


def test_style_distance_against_its_noise_floor(walk):
    spec = walk.character
    g = torch.Generator().manual_seed(0)
    n = 2048
    lib = MotionLibrary([walk], dtype=torch.float64)
    pool = windows(lib, spec, torch.rand(2 * n, generator=g, dtype=torch.float64) * walk.duration)
    times = torch.rand(n, generator=g, dtype=torch.float64) * walk.duration
    floor = style_distance_floor(pool, n, g, floor=STD_FLOOR, repeats=5)

    def dist(x):
        return style_distance(x, pool[:n], floor=STD_FLOOR, scale_from=pool)

    neck = spec.skeleton().dof_offsets[spec.skeleton().joint_names.index("neck")]

    def neck_noise(s):
        s.dof_vel[:, neck : neck + 3] += 0.1 * torch.randn(len(s.dof_vel), 3, generator=g, dtype=torch.float64)
        return s

    def spot(s):
        s.root_lin_vel[:, :2] = 0.0
        return s

    half = MotionLibrary([dataclasses.replace(walk, frame_dt=walk.frame_dt * 2, root_lin_vel=None,
                                              root_ang_vel=None, dof_vel=None)], dtype=torch.float64)  # fmt: skip
    run_clip = load_clip("humanoid3d_run")
    run = windows(MotionLibrary([run_clip], dtype=torch.float64), spec,
                  torch.rand(n, generator=g, dtype=torch.float64) * run_clip.duration)  # fmt: skip
    d_noise = dist(windows(lib, spec, times, neck_noise))
    d_fresh = dist(windows(lib, spec, times))
    d_spot = dist(windows(lib, spec, times, spot))
    d_half = dist(windows(half, spec, times * 2))
    d_run = dist(run)
    print(f"floor {floor:.3f} fresh {d_fresh:.3f} neck noise {d_noise:.3f} half {d_half:.1f} spot {d_spot:.1f} "
          f"run {d_run:.1f}")  # fmt: skip
    assert 0 < floor and d_fresh < 2 * floor and d_noise < 2 * floor
    assert min(d_half, d_spot, d_run) > 20 * floor
    assert d_half < d_spot < d_run  # half the speed, no speed, a different gait


def test_classifier_auc_of_the_reference_against_itself(walk):
    spec = walk.character
    g = torch.Generator().manual_seed(1)
    lib = MotionLibrary([walk], dtype=torch.float64)
    a = windows(lib, spec, torch.rand(2000, generator=g, dtype=torch.float64) * walk.duration)
    b = windows(lib, spec, torch.rand(2000, generator=g, dtype=torch.float64) * walk.duration)
    assert classifier_auc(a, b, seed=0, floor=STD_FLOOR) == pytest.approx(0.5, abs=0.05)
    half = MotionLibrary([dataclasses.replace(walk, frame_dt=walk.frame_dt * 2, root_lin_vel=None,
                                              root_ang_vel=None, dof_vel=None)], dtype=torch.float64)  # fmt: skip
    slow = windows(half, spec, torch.rand(2000, generator=g, dtype=torch.float64) * 2 * walk.duration)
    assert classifier_auc(slow, b, seed=0, floor=STD_FLOOR) > 0.95


def test_feature_groups_partition_the_window(walk):
    spec = walk.character
    f = amp_feature_dim(spec)
    groups = amp_feature_groups(spec, 2)
    idx = torch.cat(list(groups.values()))
    assert sorted(idx.tolist()) == list(range(2 * f))
    assert groups["root"][:13].tolist() == list(range(13)) and groups["root"][13:].tolist() == list(range(f, f + 13))
    skel = spec.skeleton()
    assert len(groups["joint_vel"]) == 2 * skel.num_dof and len(groups["end_effectors"]) == 2 * 3 * len(spec.key_bodies)
    lib = MotionLibrary([walk], dtype=torch.float64)
    w = library_windows(lib, spec, torch.zeros(4, dtype=torch.long), torch.full((4,), 0.5, dtype=torch.float64), 2, DT)
    s = lib.sample(torch.zeros(1, dtype=torch.long), torch.tensor([0.5], dtype=torch.float64))
    torch.testing.assert_close(w.reshape(4, -1)[0, groups["joint_vel"][: skel.num_dof]], s.dof_vel[0])


def test_ampkit_eval_json_reports_the_new_numbers(tmp_path, capsys):
    """`ampkit eval --json` on a barely trained humanoid: top-level numbers with spreads; it falls and is flagged."""
    import json

    from ampkit import cli
    from ampkit.train.recipes import make_config
    from ampkit.train.trainer import Trainer

    run = tmp_path / "run"
    Trainer(make_config("humanoid-imitate", steps=2 * 64 * 16, seed=0, num_envs=64), run).train(progress=False)
    capsys.readouterr()
    assert cli.main(["eval", str(run), "--json", "--num-envs", "2", "--steps", "10", "--seconds", "2",
                     "--phases", "2", "--rsi", "1"]) == 0  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    for k in ("pose_error_dtw", "speed_ratio", "cadence_ratio", "foot_skate", "style_distance",
              "style_distance_floor", "fall_rate", "classifier_auc", "penetration", "jerk"):  # fmt: skip
        assert isinstance(out[k], float), k
    for k in ("pose_error_dtw", "speed_ratio", "cadence_ratio", "foot_skate"):
        assert out[k + "_std"] >= 0.0
    assert out["episodes"] == 3 and out["eval_seconds"] == 2.0
    assert out["ref_speed"] == pytest.approx(1.2386 / 1.2666, rel=0.05)
    assert set(out["style_distance_groups"]) == {"root", "joint_rot", "joint_vel", "end_effectors"}
    assert out["fall_rate"] == 1.0 and out["classifier_auc"] > 0.9  # an untrained policy falls within 2 s
    assert any("falls in 100%" in f for f in out["flags"])


def test_mode_coverage_shares_the_policy_time_among_clips():
    """Windows from walk only: a classifier trained on walk and run gives walk about all of the time."""
    from ampkit.envs.character_env import CharacterEnv, CharacterEnvConfig
    from ampkit.eval.character_eval import mode_coverage
    from ampkit.eval.episodes import Episode

    env = CharacterEnv(1, 0, CharacterEnvConfig(clips=("humanoid3d_walk", "humanoid3d_run"), threads=1))
    g = torch.Generator().manual_seed(3)

    def episode(clip: int, n: int) -> Episode:
        ids = torch.full((n,), clip, dtype=torch.long)
        w = library_windows(env.lib, env.spec, ids, env.lib.sample_times(ids, g), 2, env.dt).reshape(n, -1)
        ref = env.lib.sample(ids[:2], torch.zeros(2, dtype=torch.float64))
        return Episode(policy=ref, reference=ref, fallen=torch.zeros(2, dtype=torch.bool), task_rewards=torch.zeros(1),
                       amp_obs=w, task_speed=torch.zeros(1), target_speed=torch.zeros(1), fps=30.0,
                       character="humanoid", clip=env.lib.clip_names[clip], clip_id=clip, start_time=0.0,
                       clip_period=None)  # fmt: skip

    only_walk = mode_coverage([episode(0, 300), episode(0, 300)], env)
    assert only_walk["humanoid3d_walk"] > 0.95 and only_walk["humanoid3d_run"] < 0.05
    mixed = mode_coverage([episode(0, 300), episode(1, 100)], env)
    assert mixed["humanoid3d_run"] == pytest.approx(0.25, abs=0.05)  # 100 of 400 windows are run's
