"""A robot of one's own: a CharacterSpec checked against its URDF, registered by name, and simulated.

The registered copy of the A1 (same URDF, another name) must step exactly as the built-in A1 does,
and every broken field of a spec must be an error naming that field.
"""

from dataclasses import replace

import pytest
import torch

from ampkit.characters import A1, CHARACTERS, HUMANOID, check_character, register_character
from ampkit.characters.spec import JointPD
from ampkit.cli import main
from ampkit.envs.character_env import CharacterEnv, CharacterEnvConfig
from ampkit.errors import ConfigError


@pytest.fixture
def mine():
    spec = replace(A1, name="my_a1", urdf=str(A1.urdf_path), clip_glob="")
    yield spec
    CHARACTERS.pop("my_a1", None)


def test_a_registered_copy_of_the_a1_steps_exactly_as_the_a1(tmp_path, mine, capsys):
    clip = tmp_path / "trot.npz"
    assert main(["motion", "export", "a1_dog_trot", "-o", str(clip)]) == 0
    register_character(mine)
    assert CHARACTERS["my_a1"] is mine
    envs = [
        CharacterEnv(4, 0, CharacterEnvConfig(character=c, clips=(str(clip),), action_scale=0.5, threads=1))
        for c in ("a1", "my_a1")
    ]
    assert envs[1].lib.character is mine and envs[1].sim.spec is mine
    obs = [e.reset() for e in envs]
    torch.testing.assert_close(obs[0], obs[1], rtol=0, atol=0)
    g = torch.Generator().manual_seed(0)
    for _ in range(10):
        a = 0.3 * torch.randn(4, envs[0].action_dim, generator=g)
        out = [e.step(a) for e in envs]
        for x, y in zip(out[0], out[1], strict=True):
            if isinstance(x, dict):
                for k in x:
                    torch.testing.assert_close(x[k], y[k], rtol=0, atol=0)
            else:
                torch.testing.assert_close(x, y, rtol=0, atol=0)


def test_names_are_taken_once(mine):
    with pytest.raises(ConfigError, match="character 'a1' is built in; give yours another name"):
        register_character(replace(A1, urdf=str(A1.urdf_path)))
    register_character(mine)
    register_character(mine)  # the same spec again: nothing changes
    other = replace(mine, key_bodies=("FR_toe", "FL_toe"))
    with pytest.raises(ConfigError, match="already registered; pass replace=True"):
        register_character(other)
    assert register_character(other, replace=True) is CHARACTERS["my_a1"] is other


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"key_bodies": ("FR_toe", "FR_foot")}, r"key_bodies names \['FR_foot'\], not a link of the URDF"),
        ({"foot_bodies": ("FR_toe", "FR_toe")}, r"foot_bodies lists \['FR_toe'\] more than once"),
        ({"key_bodies": ()}, "key_bodies is empty"),
        ({"clip_joints": A1.clip_joints[:-1]}, rf"clip_joints leaves out \['{A1.clip_joints[-1]}'\]"),
        ({"clip_joints": (*A1.clip_joints[:-1], "RL_knee")}, r"clip_joints names \['RL_knee'\], not a joint with DoF"),
        ({"clip_hinge_sign": A1.clip_hinge_sign[:-1]}, "clip_hinge_sign has 11 entries for 12 clip_joints"),
        ({"clip_hinge_sign": (2.0, *A1.clip_hinge_sign[1:])}, "a hinge's sign is 1 or -1"),
        ({"pd_gains": A1.pd_gains[1:]}, rf"pd_gains has no JointPD for \['{A1.pd_gains[0].joint}'\]"),
        ({"pd_gains": (*A1.pd_gains, JointPD("hip", 1.0, 0.1, 1.0))}, r"pd_gains names \['hip'\]"),
        ({"root_link": "torso"}, "root link 'torso' not found.*; root_link='torso': give the name of the URDF's base"),
        ({"foot_bodies": ()}, "foot_bodies is empty; name the links that stand on the floor"),
        ({"foot_bodies": ("FR_hip", "FL_hip")}, "no link of foot_bodies has a box or sphere <collision> shape"),
        ({"clip_hinge_offset": (float("nan"), *A1.clip_hinge_offset[1:])}, "clip_hinge_offset of .* is nan; give a"),
        ({"key_bodies": ("FR_toe", "paw")}, r"not a link of the URDF; its links are \['trunk'"),
        ({"urdf": "/nonexistent/robot.urdf"}, "no URDF at /nonexistent/robot.urdf"),
        ({"scale": 0.0}, "scale=0.0 must be a positive length scale"),
        ({"clip_quat_order": "wzyx"}, "clip_quat_order='wzyx'"),
        ({"heading_offset": (1.0, 0.0, 0.0, 1.0)}, "heading_offset=.* must be a unit quaternion"),
        ({"name": "my a1"}, "name must be letters, digits"),
    ],
)
def test_each_broken_field_is_named(mine, change, match):
    with pytest.raises(ConfigError, match=match):
        register_character(replace(mine, **change))
    assert "my_a1" not in CHARACTERS and "my a1" not in CHARACTERS


def test_a_ball_joint_takes_no_sign():
    spec = replace(HUMANOID, name="my_humanoid", urdf=str(HUMANOID.urdf_path), clip_glob="")
    check_character(spec)
    ball = HUMANOID.skeleton().joint_kinds.index("ball")
    name = HUMANOID.skeleton().joint_names[ball]
    k = HUMANOID.clip_joints.index(name)
    signs = list(HUMANOID.clip_hinge_sign)
    signs[k] = -1.0
    with pytest.raises(ConfigError, match=f"clip joint '{name}' is a ball joint: its sign must be 1 and offset 0"):
        check_character(replace(spec, clip_hinge_sign=tuple(signs)))


def test_a_robot_claiming_built_in_clips_is_refused_and_the_built_in_keeps_them():
    # a copy of the Laikago under another name with the Laikago's clip_glob took laikago_walk over: the
    # built-in quadruped's env then failed with "laikago_walk animates 'my_dog', not 'laikago'"
    from ampkit.characters import LAIKAGO
    from ampkit.motion.clip import load_clip

    dog = replace(LAIKAGO, name="my_dog", urdf=str(LAIKAGO.urdf_path))
    try:
        with pytest.raises(ConfigError, match=r"clip_glob='data/motions/laikago_\*.txt' finds \['laikago_walk'\], "
                           r"which are 'laikago''s clips"):  # fmt: skip
            register_character(dog)
        assert "my_dog" not in CHARACTERS
        CHARACTERS["my_dog"] = dog  # even if one gets in around the check, the first claim (built-in) wins
        assert load_clip("laikago_walk").character is LAIKAGO
    finally:
        CHARACTERS.pop("my_dog", None)


def test_an_edited_urdf_is_read_again(tmp_path, mine):
    # the kinematic tree was cached by the spec alone: after the user fixed the URDF, the check kept failing
    import os

    urdf = tmp_path / "a1.urdf"
    text = A1.urdf_path.read_text()
    assert text.count('"imu_link"') == 2  # its link and the joint that carries it
    urdf.write_text(text.replace('"imu_link"', '"imu_box"'))
    spec = replace(mine, urdf=str(urdf))  # only the tree is read here, not the meshes
    assert "imu_box" in spec.skeleton().body_names and "imu_link" not in spec.skeleton().body_names
    urdf.write_text(text)
    os.utime(urdf, ns=(1, 1))  # a different stamp even where the file system's clock is coarse
    assert "imu_link" in spec.skeleton().body_names and "imu_box" not in spec.skeleton().body_names


def test_an_unknown_character_is_a_config_error_that_says_where_registered_ones_live():
    from ampkit.characters import get_character

    known = r"unknown character 'my_bot'; known: \['a1', 'humanoid', 'laikago'\]\. "
    with pytest.raises(ConfigError, match=known + "A robot of your own: give the path of its TOML file"):
        get_character("my_bot")


def test_the_readme_example_runs_as_written(tmp_path, monkeypatch):
    # the example named a my_trot.npz that nothing in the README made; now it retargets and saves one
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    (block,) = [b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "register_character" in b]
    code = "\n".join(line[2:] if line.startswith("  ") else line for line in block.splitlines())
    code = code.replace("/path/to/my_robot.urdf", str(A1.urdf_path)).replace("CharacterEnv(256,", "CharacterEnv(4,")
    monkeypatch.chdir(tmp_path)
    names: dict = {}
    try:
        exec(compile(code, "README.md", "exec"), names)  # noqa: S102
        env = names["env"]
        assert env.lib.character is CHARACTERS["my_robot"] and (tmp_path / "my_trot.npz").is_file()
        assert env.reset().shape[0] == 4 and torch.isfinite(env.step(torch.zeros(4, env.action_dim))[0]).all()
    finally:
        CHARACTERS.pop("my_robot", None)


def test_a_foot_without_a_collision_shape_is_named(tmp_path, mine):
    # a foot without a collision shape failed only later, in the simulator's contact read-outs
    import re

    text = A1.urdf_path.read_text()
    toe = re.search(r'<link name="FR_toe">.*?</link>', text, re.S).group(0)
    bare = re.sub(r"<collision>.*?</collision>", "", toe, flags=re.S)
    assert "<collision>" in toe and "<collision>" not in bare
    urdf = tmp_path / "a1.urdf"
    urdf.write_text(text.replace(toe, bare))
    with pytest.raises(ConfigError, match=r"foot_bodies \['FR_toe'\] have no <collision> shape in the URDF"):
        check_character(replace(mine, urdf=str(urdf)))
