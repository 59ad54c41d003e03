import math

import pytest
import torch

from ampkit import rotations as R
from ampkit.characters import HUMANOID
from ampkit.features import FeatureHistory, amp_feature_dim, amp_features, library_windows
from ampkit.motion.library import MotionLibrary
from ampkit.state import BodyState


@pytest.fixture(scope="module")
def lib():
    return MotionLibrary(["humanoid3d_walk", "humanoid3d_run", "humanoid3d_cartwheel"])


@pytest.fixture(scope="module")
def states(lib):
    g = torch.Generator().manual_seed(0)
    ids = lib.sample_clips(32, generator=g)
    return lib.sample(ids, lib.sample_times(ids, generator=g))


def _yaw_translate(s: BodyState, yaw: float, shift) -> BodyState:
    b = s.batch_size
    q = R.quat_from_axis_angle(torch.tensor([[0.0, 0.0, 1.0]]).expand(b, 3), torch.full((b,), yaw))
    t = torch.tensor(shift, dtype=s.root_pos.dtype)
    nb = s.body_pos.shape[1]
    qb = q[:, None].expand(b, nb, 4)
    return BodyState(
        root_pos=R.quat_rotate(q, s.root_pos) + t,
        root_rot=R.quat_mul(q, s.root_rot),
        root_lin_vel=R.quat_rotate(q, s.root_lin_vel),
        root_ang_vel=R.quat_rotate(q, s.root_ang_vel),
        dof_pos=s.dof_pos,
        dof_vel=s.dof_vel,
        body_pos=R.quat_rotate(qb, s.body_pos) + t,
        body_rot=R.quat_mul(qb, s.body_rot),
    )


def test_dimension_matches_hand_count(states):
    # height 1 + root 6D 6 + lin vel 3 + ang vel 3 + 8 ball joints x 6 + 4 hinges + 28 dof vel + 5 key bodies x 3
    want = 1 + 6 + 3 + 3 + 48 + 4 + 28 + 15
    assert amp_feature_dim(HUMANOID) == want == 108
    assert amp_features(states, HUMANOID).shape == (32, want)
    assert amp_features(states, HUMANOID, global_obs=True).shape == (32, want)


def test_local_features_invariant_to_yaw_and_translation(states):
    moved = _yaw_translate(states, 1.234, [3.0, -2.0, 0.0])
    a, b = amp_features(states, HUMANOID), amp_features(moved, HUMANOID)
    assert torch.allclose(a, b, atol=2e-5)
    ga, gb = amp_features(states, HUMANOID, global_obs=True), amp_features(moved, HUMANOID, global_obs=True)
    assert (ga - gb).abs().max() > 0.1  # global features do see the yaw
    assert torch.allclose(ga[:, 0], gb[:, 0])  # but the height is the same


def test_feature_blocks_by_hand(states):
    f = amp_features(states, HUMANOID)
    assert torch.allclose(f[:, 0], states.root_pos[:, 2])
    # heading removed: the canonical forward axis has no sideways (y) component in the heading frame
    assert f[:, 2].abs().max() < 1e-5
    # root velocity in the heading frame keeps its norm and its vertical part
    assert torch.allclose(f[:, 7:10].norm(dim=-1), states.root_lin_vel.norm(dim=-1), atol=1e-5)
    assert torch.allclose(f[:, 9], states.root_lin_vel[:, 2], atol=1e-5)
    # first ball joint (chest, dofs 0:3) as 6D tangent-normal
    skel = HUMANOID.skeleton()
    chest = skel.dof_offsets[skel.body_index("chest")]
    tn = R.quat_to_tan_norm(R.exp_map_to_quat(states.dof_pos[:, chest : chest + 3]))
    assert torch.allclose(f[:, 13:19], tn, atol=1e-6)
    # hinges: the right knee angle is among the 4 hinge features, joint velocities follow
    knee = skel.dof_offsets[skel.body_index("right_knee")]
    assert torch.allclose(f[:, 13 + 48], states.dof_pos[:, knee])
    assert torch.allclose(f[:, 65:93], states.dof_vel)
    # key bodies: distances to the root are preserved by the heading rotation
    keys = [skel.body_index(n) for n in HUMANOID.key_bodies]
    rel = states.body_pos[:, keys] - states.root_pos[:, None]
    assert torch.allclose(f[:, 93:].reshape(32, 5, 3).norm(dim=-1), rel.norm(dim=-1), atol=1e-5)


def test_heading_frame_for_a_hand_built_state():
    # A character standing at its canonical pose facing +y (yaw 90 deg) moving forward at 1 m/s.
    skel = HUMANOID.skeleton()
    yaw = R.quat_from_axis_angle(torch.tensor([[0.0, 0.0, 1.0]]), torch.tensor([math.pi / 2]))
    root_rot = R.quat_mul(yaw, R.quat_conj(torch.tensor([HUMANOID.heading_offset])))
    root_pos = torch.tensor([[1.0, 2.0, 0.9]])
    dof = torch.zeros(1, skel.num_dof)
    body_pos, body_rot = skel.forward_kinematics(root_pos, root_rot, dof)
    s = BodyState(
        root_pos,
        root_rot,
        torch.tensor([[0.0, 1.0, 0.0]]),
        torch.tensor([[0.0, 0.0, 0.5]]),
        dof,
        torch.zeros(1, skel.num_dof),
        body_pos,
        body_rot,
    )
    f = amp_features(s, HUMANOID)[0]
    assert torch.allclose(f[1:7], torch.tensor([1.0, 0, 0, 0, 0, 1.0]), atol=1e-6)  # upright, facing +x
    assert torch.allclose(f[7:10], torch.tensor([1.0, 0.0, 0.0]), atol=1e-6)  # forward in heading frame
    assert torch.allclose(f[10:13], torch.tensor([0.0, 0.0, 0.5]), atol=1e-6)
    g = amp_features(s, HUMANOID, global_obs=True)[0]
    assert torch.allclose(g[7:10], torch.tensor([0.0, 1.0, 0.0]), atol=1e-6)


def test_library_windows_are_frames_at_earlier_times(lib):
    ids = torch.tensor([0, 1, 2])
    times = torch.tensor([0.5, 0.4, 1.0])
    w = library_windows(lib, HUMANOID, ids, times, num_frames=3, dt=1 / 30)
    assert w.shape == (3, 3, 108)
    for k in range(3):
        want = amp_features(lib.sample(ids, times - k / 30), HUMANOID)
        assert torch.allclose(w[:, k], want, atol=1e-6)


def test_feature_history_push_refill_window():
    h = FeatureHistory(num_envs=2, num_frames=3, frame_dim=2)
    for t in range(1, 4):
        h.push(torch.full((2, 2), float(t)))
    assert torch.equal(h.window()[0], torch.tensor([3.0, 3, 2, 2, 1, 1]))  # newest first
    h.refill(torch.tensor([1]), torch.tensor([[[9.0, 9], [8, 8], [7, 7]]]))
    w = h.window()
    assert torch.equal(w[1], torch.tensor([9.0, 9, 8, 8, 7, 7]))
    assert torch.equal(w[0], torch.tensor([3.0, 3, 2, 2, 1, 1]))
    h.push(torch.zeros(2, 2))
    assert torch.equal(h.window()[1], torch.tensor([0.0, 0, 9, 9, 8, 8]))


def test_simulator_and_library_give_the_same_features(lib, states):
    # one function for both sources: a MuJoCo state set from library states reads back to the same features
    from ampkit.sim.batch_sim import BatchSim

    sim = BatchSim("humanoid", states.batch_size, threads=1)
    sim.set_state(states)
    assert torch.allclose(amp_features(sim.get_state(), HUMANOID), amp_features(states, HUMANOID), atol=1e-5)
