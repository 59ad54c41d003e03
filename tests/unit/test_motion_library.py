"""MotionLibrary: interpolation, blend factors, looping offsets, velocities, multi-clip sampling."""

import numpy as np
import pytest
import torch

from ampkit import rotations as R
from ampkit.motion.clip import load_clip
from ampkit.motion.library import MotionLibrary


@pytest.fixture(scope="module")
def lib():
    return MotionLibrary(["humanoid3d_walk", "humanoid3d_kick", "humanoid3d_roll"], dtype=torch.float64)


def test_key_frames_are_reproduced_exactly(lib):
    for c, clip in enumerate(lib.clips):
        # A looping clip's time `duration` is the next cycle's start, so its last key frame is
        # checked only for clips that clamp.
        n = clip.num_frames - 1 if clip.loop else clip.num_frames
        t = torch.tensor(clip.frame_times[:n])
        s = lib.sample(torch.full((n,), c), t)
        np.testing.assert_allclose(s.root_pos.numpy(), clip.root_pos[:n], atol=1e-9)
        np.testing.assert_allclose(np.abs((s.root_rot.numpy() * clip.root_rot[:n]).sum(-1)), 1.0, atol=1e-9)
        np.testing.assert_allclose(s.dof_pos.numpy(), clip.dof_pos[:n], atol=1e-6)


def test_blend_factor_at_frame_boundaries_and_inside(lib):
    roll = lib.clip_names.index("humanoid3d_roll")  # mixes frame durations inside the clip
    clip = lib.clips[roll]
    ft = torch.tensor(clip.frame_times)
    ids = torch.full((len(ft),), roll)
    f, blend, _ = lib.frame_blend(ids, ft)
    start = int(lib.clip_start[roll])
    # At frame i's time: frame i with blend 0; the looping clip's end time wraps to frame 0.
    np.testing.assert_array_equal(f[:-1].numpy() - start, np.arange(len(ft) - 1))
    np.testing.assert_allclose(blend[:-1].numpy(), 0.0, atol=1e-9)
    assert int(f[-1]) == start and float(blend[-1]) < 1e-9
    # A clamping clip's end time is its last segment with blend 1.
    kick = lib.clip_names.index("humanoid3d_kick")
    fk, bk, _ = lib.frame_blend(torch.tensor([kick]), torch.tensor([lib.clips[kick].duration]))
    assert int(fk[0]) == int(lib.clip_start[kick]) + lib.clips[kick].num_frames - 2 and abs(float(bk[0]) - 1.0) < 1e-9
    # A quarter of the way into segment i: blend 0.25, whatever that segment's duration.
    mid = ft[:-1] + 0.25 * torch.tensor(clip.frame_dt)
    f2, b2, _ = lib.frame_blend(ids[:-1], mid)
    np.testing.assert_array_equal(f2.numpy() - start, np.arange(len(ft) - 1))
    np.testing.assert_allclose(b2.numpy(), 0.25, atol=1e-9)


def test_blend_always_in_unit_interval(lib):
    ids = torch.randint(0, lib.num_clips, (20000,))
    times = torch.empty(20000, dtype=torch.float64).uniform_(-3.0, 12.0)
    f, blend, _ = lib.frame_blend(ids, times)
    assert blend.min() >= 0.0 and blend.max() <= 1.0
    # The frame pair never leaves the clip.
    assert (f >= lib.clip_start[ids]).all() and (f + 1 < lib.clip_start[ids] + lib.clip_frames[ids]).all()


def test_positions_lerp_and_rotations_slerp(lib):
    walk = lib.clips[0]
    i, a = 5, 0.3
    t = walk.frame_times[i] + a * walk.frame_dt[i]
    s = lib.sample(torch.tensor([0]), torch.tensor([t]))
    np.testing.assert_allclose(s.root_pos[0].numpy(), (1 - a) * walk.root_pos[i] + a * walk.root_pos[i + 1], atol=1e-9)
    expected_rot = R.quat_slerp(walk.root_rot[i], walk.root_rot[i + 1], np.array(a))
    assert np.abs(np.abs(np.dot(s.root_rot[0].numpy(), expected_rot)) - 1.0) < 1e-9
    # A ball joint (chest: first 3 DoF) is slerped in quaternion space, not lerped in exp-map space.
    q0, q1 = R.exp_map_to_quat(walk.dof_pos[i, :3]), R.exp_map_to_quat(walk.dof_pos[i + 1, :3])
    np.testing.assert_allclose(
        s.dof_pos[0, :3].numpy(), R.quat_to_exp_map(R.quat_slerp(q0, q1, np.array(a))), atol=1e-9
    )
    # A hinge (right knee) is lerped.
    knee = lib.skeleton.dof_offsets[lib.skeleton.body_index("right_knee")]
    np.testing.assert_allclose(
        s.dof_pos[0, knee].item(), (1 - a) * walk.dof_pos[i, knee] + a * walk.dof_pos[i + 1, knee]
    )


def test_looping_clip_carries_the_root_offset(lib):
    walk = lib.clips[0]
    d = walk.duration
    offset = walk.root_pos[-1] - walk.root_pos[0]
    t = torch.tensor([0.4, 0.4 + d, 0.4 + 3 * d, 0.4 - d], dtype=torch.float64)
    s = lib.sample(torch.zeros(4, dtype=torch.long), t)
    for k, n in ((1, 1), (2, 3), (3, -1)):
        delta = s.root_pos[k].numpy() - s.root_pos[0].numpy()
        np.testing.assert_allclose(delta[:2], n * offset[:2], atol=1e-7)
        assert abs(delta[2]) < 1e-7  # no vertical drift
        np.testing.assert_allclose(s.dof_pos[k].numpy(), s.dof_pos[0].numpy(), atol=1e-9)
        np.testing.assert_allclose(
            s.body_pos[k].numpy() - s.body_pos[0].numpy(), np.broadcast_to(delta, (15, 3)), atol=1e-9
        )
    assert offset[0] > 1.0  # the walk moves forward more than a metre per cycle


def test_non_looping_clip_clamps(lib):
    kick = lib.clip_names.index("humanoid3d_kick")
    d = lib.clips[kick].duration
    s = lib.sample(torch.full((3,), kick), torch.tensor([d, d + 5.0, -2.0]))
    np.testing.assert_allclose(s.root_pos[0].numpy(), s.root_pos[1].numpy(), atol=1e-12)
    np.testing.assert_allclose(s.root_pos[2].numpy(), lib.clips[kick].root_pos[0], atol=1e-12)


def test_velocities_are_finite_differences(lib):
    walk = lib.clips[0]
    i = 7
    s = lib.sample(torch.tensor([0]), torch.tensor([walk.frame_times[i]]))
    dt = walk.frame_dt[i]
    np.testing.assert_allclose(s.root_lin_vel[0].numpy(), (walk.root_pos[i + 1] - walk.root_pos[i]) / dt, atol=1e-9)
    from scipy.spatial.transform import Rotation

    r0 = Rotation.from_quat(walk.root_rot[i][[1, 2, 3, 0]])
    r1 = Rotation.from_quat(walk.root_rot[i + 1][[1, 2, 3, 0]])
    np.testing.assert_allclose(s.root_ang_vel[0].numpy(), (r1 * r0.inv()).as_rotvec() / dt, atol=1e-7)
    c0 = Rotation.from_rotvec(walk.dof_pos[i, :3])
    c1 = Rotation.from_rotvec(walk.dof_pos[i + 1, :3])
    np.testing.assert_allclose(s.dof_vel[0, :3].numpy(), (c0.inv() * c1).as_rotvec() / dt, atol=1e-7)


def test_velocities_are_continuous_across_a_loops_wrap(lib):
    # just before the wrap a looping clip blends into its next cycle's first frame, whose velocity is the first
    # segment's forward difference; just after, it is at that frame. A clamping clip keeps its last segment's.
    run = MotionLibrary(["humanoid3d_walk", "humanoid3d_run"], dtype=torch.float64)
    for c, clip in enumerate(run.clips):
        d = float(run.clip_duration[c])
        s = run.sample(torch.full((2,), c), torch.tensor([d - 1e-9, d + 1e-9], dtype=torch.float64))
        first = (clip.root_pos[1] - clip.root_pos[0]) / clip.frame_dt[0]
        for v in (s.root_lin_vel, s.root_ang_vel, s.dof_vel):
            np.testing.assert_allclose(v[0].numpy(), v[1].numpy(), atol=1e-5)
        np.testing.assert_allclose(s.root_lin_vel[0].numpy(), first, atol=1e-5)
    kick = lib.clip_names.index("humanoid3d_kick")
    k, d = lib.clips[kick], float(lib.clip_duration[kick])
    last = (k.root_pos[-1] - k.root_pos[-2]) / k.frame_dt[-1]
    s = lib.sample(torch.tensor([kick]), torch.tensor([d - 1e-9], dtype=torch.float64))
    np.testing.assert_allclose(s.root_lin_vel[0].numpy(), last, atol=1e-6)


def test_velocity_matches_numerical_derivative_of_sampled_positions(lib):
    # Mid-segment, the lerped velocity is close to the derivative of the interpolated trajectory.
    t = torch.tensor([0.50, 0.50 + 1e-4])
    s = lib.sample(torch.zeros(2, dtype=torch.long), t)
    numeric = (s.root_pos[1] - s.root_pos[0]) / 1e-4
    assert torch.linalg.norm(numeric - s.root_lin_vel[0]) < 0.15 * torch.linalg.norm(numeric)


def test_multi_clip_sampling_by_weight():
    lib = MotionLibrary(["humanoid3d_walk", "humanoid3d_run"], weights=[3.0, 1.0])
    g = torch.Generator().manual_seed(0)
    ids = lib.sample_clips(40000, generator=g)
    frac = (ids == 0).double().mean().item()
    assert abs(frac - 0.75) < 0.01
    times = lib.sample_times(ids, generator=g)
    assert (times >= 0).all() and (times < lib.clip_duration[ids]).all()
    s = lib.sample(ids, times)
    assert s.body_pos.shape == (40000, 15, 3) and torch.isfinite(s.body_pos).all()
    run = load_clip("humanoid3d_run")
    s_run = lib.sample(torch.tensor([1]), torch.tensor([0.0]))
    np.testing.assert_allclose(s_run.root_pos[0].numpy(), run.root_pos[0], atol=1e-6)


def test_library_rejects_mixed_characters_and_bad_weights():
    from ampkit.errors import MotionDataError

    with pytest.raises(MotionDataError, match="different characters"):
        MotionLibrary(["humanoid3d_walk", "laikago_walk"])
    with pytest.raises(MotionDataError, match="weights"):
        MotionLibrary(["humanoid3d_walk"], weights=[-1.0])


def test_library_names_a_string_for_a_list_and_bad_queries(lib):
    from ampkit.errors import MotionDataError

    with pytest.raises(MotionDataError, match=r"give a list of clips, e.g. MotionLibrary\(\['humanoid3d_walk'\]\)"):
        MotionLibrary("humanoid3d_walk")
    with pytest.raises(MotionDataError, match=r"clip ids \[3, -1\] are out of range; this library holds 3 clips "
                       r"\(ids 0-2: humanoid3d_walk, humanoid3d_kick, humanoid3d_roll\)"):  # fmt: skip
        lib.sample(torch.tensor([0, 3, -1]), torch.zeros(3))
    with pytest.raises(MotionDataError, match="2 of 3 query times are not finite"):
        lib.sample(torch.tensor([0, 1, 2]), torch.tensor([0.1, float("nan"), float("inf")]))
    with pytest.raises(MotionDataError, match=r"\(2,\) clip ids for \(3,\) times"):
        lib.sample(torch.tensor([0, 1]), torch.zeros(3))


def _quadratic_clip(loop: bool):
    from dataclasses import replace

    walk = load_clip("humanoid3d_walk")
    n, dt = 6, 0.1
    t = np.arange(n) * dt
    pos = np.tile(walk.root_pos[:1], (n, 1))
    pos[:, 0] = t**2  # x = t^2: velocity 2t, a forward difference reads 2t + dt
    hinge = walk.character.skeleton().dof_offsets[walk.character.skeleton().joint_names.index("right_knee")]
    dof = np.tile(walk.dof_pos[:1], (n, 1))
    dof[:, hinge] = -3.0 * t  # a constant rate: both differences read -3
    rot = np.tile(walk.root_rot[:1], (n, 1))
    return replace(walk, loop=loop, frame_dt=np.full(n - 1, dt), root_pos=pos, root_rot=rot, dof_pos=dof), hinge


def test_central_velocities_are_centred_on_their_frame():
    clip, hinge = _quadratic_clip(loop=False)
    t = torch.tensor([0.1, 0.2, 0.3], dtype=torch.float64)
    fwd = MotionLibrary([clip], dtype=torch.float64).sample(torch.zeros(3, dtype=torch.long), t)
    cen = MotionLibrary([clip], dtype=torch.float64, velocity="central").sample(torch.zeros(3, dtype=torch.long), t)
    np.testing.assert_allclose(fwd.root_lin_vel[:, 0].numpy(), [0.3, 0.5, 0.7], atol=1e-12)  # 2t + dt
    np.testing.assert_allclose(cen.root_lin_vel[:, 0].numpy(), [0.2, 0.4, 0.6], atol=1e-12)  # 2t exactly
    np.testing.assert_allclose(cen.dof_vel[:, hinge].numpy(), [-3.0] * 3, atol=1e-12)
    # ends of a clip that does not loop keep their one segment: frame 0 reads (0.01 - 0) / 0.1, the last 2*0.45
    ends = MotionLibrary([clip], dtype=torch.float64, velocity="central").sample(
        torch.zeros(2, dtype=torch.long), torch.tensor([0.0, 0.5], dtype=torch.float64)
    )
    np.testing.assert_allclose(ends.root_lin_vel[:, 0].numpy(), [0.1, 0.9], atol=1e-12)
    with pytest.raises(Exception, match="'forward' or 'central'"):
        MotionLibrary([clip], velocity="backward")


def test_central_velocities_of_a_loop_take_the_wraps_two_segments():
    clip, _ = _quadratic_clip(loop=True)
    lib = MotionLibrary([clip], dtype=torch.float64, velocity="central")
    s = lib.sample(torch.zeros(2, dtype=torch.long), torch.tensor([0.0, 0.5], dtype=torch.float64))
    # frame 0 (= the last frame, one loop on): the mean of the last segment (0.25 - 0.16) / 0.1 = 0.9 and the first, 0.1
    np.testing.assert_allclose(s.root_lin_vel[:, 0].numpy(), [0.5, 0.5], atol=1e-12)


def test_the_environment_takes_its_reference_velocities_as_configured():
    from ampkit.envs.character_config import CharacterEnvConfig
    from ampkit.envs.character_env import CharacterEnv
    from ampkit.errors import ConfigError

    walk = load_clip("humanoid3d_walk")
    env = CharacterEnv(1, 0, CharacterEnvConfig(reference_velocity="central", threads=1))
    i = 7
    fwd = (walk.root_pos[i + 1] - walk.root_pos[i]) / walk.frame_dt[i]
    back = (walk.root_pos[i] - walk.root_pos[i - 1]) / walk.frame_dt[i - 1]
    s = env.lib.sample(torch.tensor([0]), torch.tensor([walk.frame_times[i]], dtype=torch.float64))
    np.testing.assert_allclose(s.root_lin_vel[0].numpy(), 0.5 * (fwd + back), atol=1e-5)
    with pytest.raises(ConfigError, match="reference_velocity='mid': use forward or central"):
        CharacterEnvConfig(reference_velocity="mid")
