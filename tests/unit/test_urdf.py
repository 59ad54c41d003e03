"""The URDF reader: joint limits as pybullet reads them, and bad numbers as clear errors naming the element."""

import warnings

import numpy as np
import pytest

from ampkit.errors import MotionDataError
from ampkit.motion.urdf import load_urdf

LINK = '<link name="{n}"><inertial><mass value="{m}"/><inertia ixx="1" iyy="1" izz="1"/></inertial></link>'


def _urdf(tmp_path, limit: str = '<limit lower="-1" upper="2" effort="5" velocity="1"/>', mass: str = "1",
          extra: str = "") -> str:  # fmt: skip
    text = (
        f'<robot name="r">{LINK.format(n="a", m=mass)}{LINK.format(n="b", m="1")}'
        f'<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>{limit}{extra}</joint>'
        "</robot>"
    )
    p = tmp_path / "r.urdf"
    p.write_text(text)
    return str(p)


def test_limits_both_or_neither(tmp_path):
    pb = pytest.importorskip("pybullet")
    j = load_urdf(_urdf(tmp_path)).joints[0]
    assert (j.lower, j.upper, j.effort) == (-1.0, 2.0, 5.0)
    none = _urdf(tmp_path, '<limit effort="5" velocity="1"/>')
    j = load_urdf(none).joints[0]
    assert j.lower == -np.inf and j.upper == np.inf
    cid = pb.connect(pb.DIRECT)  # pybullet reads the same joint as unlimited: lower 0 above upper -1
    try:
        info = pb.getJointInfo(pb.loadURDF(none, physicsClientId=cid), 0, physicsClientId=cid)
        assert (info[8], info[9]) == (0.0, -1.0)
    finally:
        pb.disconnect(cid)


@pytest.mark.parametrize(
    ("limit", "mass", "extra", "match"),
    [
        ('<limit lower="-1" effort="5"/>', "1", "", "only one of lower and upper"),
        ('<limit lower="1" upper="-1"/>', "1", "", "lower is above upper"),
        ('<limit lower="abc" upper="1"/>', "1", "", "joint 'j' limit lower: cannot parse numbers from 'abc'"),
        ('<limit lower="-1" upper="1" effort="-3"/>', "1", "", "effort='-3'>: must be a finite number >= 0"),
        ("", "1kg", "", "link 'a' mass value: cannot parse numbers from '1kg'"),
        ("", "nan", "", "<mass value='nan'>: must be a finite number >= 0"),
        ("", "-3", "", "<mass value='-3'>: must be a finite number >= 0"),
    ],
)
def test_bad_numbers_name_the_element(tmp_path, limit, mass, extra, match):
    with pytest.raises(MotionDataError, match=match):
        load_urdf(_urdf(tmp_path, limit, mass, extra))


def test_scaled_meshes_and_mimic_joints_are_not_followed_silently(tmp_path):
    p = tmp_path / "m.urdf"
    p.write_text(
        '<robot name="r"><link name="a"><collision><geometry><mesh filename="a.obj" scale="0.001 0.001 0.001"/>'
        "</geometry></collision></link></robot>"
    )
    with pytest.raises(MotionDataError, match="scaled meshes are not supported"):
        load_urdf(p)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        load_urdf(_urdf(tmp_path, extra='<mimic joint="k"/>'))
    assert any("<mimic> is not followed" in str(w.message) for w in seen)


@pytest.mark.parametrize("xyz", ["0 0 0", "nan 0 1"])
def test_a_moving_joint_axis_without_direction_is_an_error(tmp_path, xyz):
    p = tmp_path / "axis.urdf"
    p.write_text(
        f'<robot name="r">{LINK.format(n="a", m="1")}{LINK.format(n="b", m="1")}<joint name="k" type="revolute">'
        f'<parent link="a"/><child link="b"/><axis xyz="{xyz}"/><limit lower="-1" upper="1"/></joint></robot>'
    )
    with pytest.raises(MotionDataError, match=f"joint 'k': <axis xyz='{xyz}'> has no direction"):
        load_urdf(p)


def test_an_absent_axis_is_x_and_a_given_one_points_where_pybullet_reads_it(tmp_path):
    pb = pytest.importorskip("pybullet")
    p = tmp_path / "axes.urdf"
    p.write_text(
        f'<robot name="r">{LINK.format(n="a", m="1")}{LINK.format(n="b", m="1")}{LINK.format(n="c", m="1")}'
        '<joint name="j0" type="continuous"><parent link="a"/><child link="b"/></joint>'
        '<joint name="j1" type="continuous"><parent link="b"/><child link="c"/><axis xyz="0 3 4"/></joint></robot>'
    )
    axes = [j.axis for j in load_urdf(p).joints]
    np.testing.assert_allclose(axes, [[1.0, 0.0, 0.0], [0.0, 0.6, 0.8]])
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(p), physicsClientId=cid)
        seen = [pb.getJointInfo(body, k, physicsClientId=cid)[13] for k in range(2)]
    finally:
        pb.disconnect(cid)
    seen = np.asarray(seen)  # pybullet reports the axis as written; its direction is what moves the joint
    np.testing.assert_allclose(seen / np.linalg.norm(seen, axis=1, keepdims=True), axes, atol=1e-12)
