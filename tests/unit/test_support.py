"""Free-fall checks of a clip's frames in the air (ampkit.sim.support), against hand-worked numbers."""

from __future__ import annotations

import numpy as np
import pytest

from ampkit.sim.support import GRAVITY, body_momentum, support_report

FREE_BOX = """<mujoco><worldbody><geom name="floor" type="plane" size="5 5 0.1"/>
<body name="box" pos="0 0 1"><freejoint/><inertial pos="0 0 0" mass="2" diaginertia="1 2 3"/>
<geom type="box" size=".1 .1 .1" mass="0"/></body></worldbody></mujoco>"""

TWO_BALLS = """<mujoco><worldbody><geom name="floor" type="plane" size="5 5 0.1"/>
<body name="a" pos="1 0 1"><freejoint/><inertial pos="0 0 0" mass="1" diaginertia="1e-9 1e-9 1e-9"/></body>
<body name="b" pos="-1 0 1"><freejoint/><inertial pos="0 0 0" mass="1" diaginertia="1e-9 1e-9 1e-9"/></body>
</worldbody></mujoco>"""


def test_spinning_box_momentum_in_world_frame():
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_string(FREE_BOX)
    # Turned 90 degrees about z: the body's x axis points along world y. A free joint's angular velocity is in
    # the body frame, so 0.5 rad/s about body x spins it about world y, where its inertia is I_xx = 1.
    half = np.sqrt(0.5)
    qpos = np.array([[0.3, -0.2, 1.5, half, 0.0, 0.0, half]])
    qvel = np.array([[0.7, 0.0, -1.0, 0.5, 0.0, 0.0]])
    com, ang = body_momentum(model, qpos, qvel)
    np.testing.assert_allclose(com, [[0.3, -0.2, 1.5]], atol=1e-12)
    np.testing.assert_allclose(ang, [[0.0, 0.5, 0.0]], atol=1e-9)  # I_world_yy * 0.5; linear motion adds none


def test_orbital_momentum_about_the_centre_of_mass():
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_string(TWO_BALLS)
    qpos = np.array([[1.0, 0, 1, 1, 0, 0, 0, -1.0, 0, 1, 1, 0, 0, 0]])
    qvel = np.array([[0, 1.0, 0, 0, 0, 0, 0, -1.0, 0, 0, 0, 0]])
    com, ang = body_momentum(model, qpos, qvel)
    np.testing.assert_allclose(com, [[0.0, 0.0, 1.0]], atol=1e-12)
    # m r x v for each: (1,0,0) x (0,1,0) = (0,0,1) and (-1,0,0) x (0,-1,0) = (0,0,1)
    np.testing.assert_allclose(ang, [[0.0, 0.0, 2.0]], atol=1e-6)


def _flight(z: np.ndarray) -> np.ndarray:
    com = np.zeros((len(z), 3))
    com[:, 2] = z
    return com


def test_ballistic_flight_is_not_pushed_and_keeps_its_momentum():
    dt = 0.05
    t = np.arange(9) * dt  # 0 .. 0.4 s; z = 1 + 2t - g t^2 / 2 stays at or above 1 m
    z = 1.0 + 2.0 * t - 0.5 * GRAVITY * t**2
    ang = np.tile([0.0, 4.0, 0.0], (9, 1))
    rep = support_report(z - 0.9, _flight(z), ang, dt)
    assert rep.airborne_share == 1.0 and rep.pushed_share == 0.0 and rep.pushed_spans == []
    assert rep.worst_flight_momentum == pytest.approx(0.0) and rep.worst_flight_span == pytest.approx((0.0, 0.4))


def test_rising_at_constant_speed_in_the_air_is_pushed():
    dt = 0.1
    z = 1.0 + 1.0 * np.arange(6) * dt  # no acceleration: g too little, by far more than tol
    rep = support_report(np.full(6, 0.5), _flight(z), np.zeros((6, 3)), dt)
    # The first and last frames have no second difference and count as free fall: 4 of 6 pushed.
    assert rep.pushed_share == pytest.approx(4 / 6) and np.allclose(rep.pushed_spans, [(0.1, 0.4)])


def test_within_tolerance_of_free_fall_is_not_pushed():
    dt = 0.1
    t = np.arange(5) * dt
    for acc, pushed in ((-GRAVITY + 2.0, 0.0), (-GRAVITY + 3.0, 3 / 5)):  # tol is 0.25 g = 2.45 m/s^2
        z = 2.0 + 0.5 * acc * t**2
        assert support_report(np.full(5, 1.0), _flight(z), np.zeros((5, 3)), dt).pushed_share == pytest.approx(pushed)


def test_the_worst_stretch_in_the_air_and_frames_on_the_floor():
    dt = 0.1
    lowest = np.array([0.05, 0.05, 0.05, 0.0, 0.05, 0.05, 0.005, 0.05])  # stretches 0-2, 4-5; a lone frame at 7
    ang = np.zeros((8, 3))
    ang[:, 0] = [0.0, 1.0, 3.0, 9.0, 0.0, -5.0, 0.0, 0.0]
    ang[:, 1] = [0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    rep = support_report(lowest, _flight(np.full(8, 1.0)), ang, dt, gap=0.01)
    assert rep.airborne_share == pytest.approx(6 / 8)
    # |(3, 4) - (0, 0)| = 5 over frames 0-2 against |(-5) - 0| = 5 over 4-5: the first of equals is kept
    assert rep.worst_flight_momentum == pytest.approx(5.0) and rep.worst_flight_span == pytest.approx((0.0, 0.2))
    ang[5, 0] = -6.0
    rep = support_report(lowest, _flight(np.full(8, 1.0)), ang, dt, gap=0.01)
    assert rep.worst_flight_momentum == pytest.approx(6.0) and rep.worst_flight_span == pytest.approx((0.4, 0.5))
    on_floor = support_report(np.zeros(8), _flight(np.full(8, 1.0)), ang, dt)
    assert on_floor.airborne_share == 0.0 and on_floor.worst_flight_span is None


def test_shipped_clips_support():
    pytest.importorskip("mujoco")
    from ampkit.motion.clip import load_clip
    from ampkit.motion.commands import clip_support, support_line

    # The walk's stance feet stand at most 1.4 cm above the floor: never in the air at the 2 cm gap.
    walk = clip_support(load_clip("humanoid3d_walk"))
    assert walk["airborne_share"] == 0.0 and walk["worst_flight_span"] is None
    assert support_line(walk) == "some body is within 2 cm of the floor in every frame"
    # The jump's push-off (the centre of mass speeding up from 0.5 to 2.1 m/s upwards, 0.6-0.78 s) happens
    # with its feet 2-3.3 cm above the floor, and the flight (feet up to 23 cm) follows it to 1.23 s.
    jump = clip_support(load_clip("humanoid3d_jump"))
    assert jump["pushed_share"] > 0.1
    assert all(0.5 <= a <= b <= 0.85 for a, b in jump["pushed_spans"])
    assert jump["worst_flight_span"][0] <= 0.6 and jump["worst_flight_span"][1] >= 1.15
    assert "rise faster than free fall allows" in support_line(jump)
