"""A robot of one's own as a TOML file: read into the same spec as written by hand, and taken by every command.

The A1 written as a file (with the pd_gains default and clip_joints left to the URDF) must give the very spec
that ``ampkit.characters.quadruped.A1`` spells out field by field; every broken field must be an error that
names the file and the field; and the commands (retarget, train, eval, sim mjcf) take the file's path where
they take a character name.
"""

import dataclasses
import json
import os

import pytest

from ampkit.characters import A1, CHARACTERS, FILES, get_character
from ampkit.characters.spec_file import file_path, read_character_file
from ampkit.cli import main
from ampkit.errors import ConfigError

A1_FILE = """\
name = "my_a1"
urdf = "{urdf}"
root_link = "trunk"
clip_quat_order = "xyzw"
key_bodies = ["FR_toe", "FL_toe", "RR_toe", "RL_toe"]
foot_bodies = ["FR_toe", "FL_toe", "RR_toe", "RL_toe", "FR_lower", "FL_lower", "RR_lower", "RL_lower"]

[pd_gains]
default = {{ kp = 100.0, kd = 2.0, torque_limit = 55.0 }}
FR_hip_joint = {{ kp = 100.0, kd = 2.0, torque_limit = 20.0 }}
FL_hip_joint = {{ kp = 100.0, kd = 2.0, torque_limit = 20.0 }}
RR_hip_joint = {{ kp = 100.0, kd = 2.0, torque_limit = 20.0 }}
RL_hip_joint = {{ kp = 100.0, kd = 2.0, torque_limit = 20.0 }}
"""


@pytest.fixture
def a1_file(tmp_path):
    # the URDF by a path relative to the file's own folder, as a user keeps a robot's files together
    (tmp_path / "robot").mkdir()
    (tmp_path / "robot" / "a1.urdf").symlink_to(A1.urdf_path)
    (tmp_path / "robot" / "meshes").symlink_to(A1.urdf_path.parent / "meshes")
    f = tmp_path / "robot" / "my_a1.toml"
    f.write_text(A1_FILE.format(urdf="a1.urdf"))
    yield f
    forget()


def forget():
    """As in a new process: no robot read from a file is known."""
    CHARACTERS.pop("my_a1", None)
    FILES.pop("my_a1", None)


def test_the_a1_as_a_file_is_the_a1_spec(a1_file):
    spec = read_character_file(a1_file)
    assert spec.urdf == str(a1_file.parent / "a1.urdf") and (a1_file.parent / "meshes").is_dir()
    gains = {g.joint: g for g in spec.pd_gains}
    assert gains == {g.joint: g for g in A1.pd_gains} and len(spec.pd_gains) == 12
    assert gains["RL_hip_joint"].torque_limit == 20.0 and gains["RL_lower_joint"].torque_limit == 55.0
    mine = dataclasses.replace(spec, name="a1", urdf=A1.urdf, pd_gains=A1.pd_gains)
    assert mine == A1  # clip_joints from the URDF's order, signs 1, offsets 0, identity rotations, scale 1


def test_get_character_registers_the_file_once_and_reads_an_edit(a1_file):
    spec = get_character(str(a1_file))
    assert CHARACTERS["my_a1"] is spec and get_character(str(a1_file)) is spec
    a1_file.write_text(A1_FILE.format(urdf="a1.urdf").replace('"RL_lower"]', '"RL_lower", "FR_upper"]'))
    os.utime(a1_file, ns=(1, 1))  # a new stamp even on a coarse clock
    assert get_character(str(a1_file)).foot_bodies[-1] == "FR_upper" == CHARACTERS["my_a1"].foot_bodies[-1]


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.replace("root_link", "root_lnk"), r"unknown field\(s\) \['root_lnk'\]"),
        (lambda t: t.replace('root_link = "trunk"\n', ""), r"needs 'root_link'"),
        (lambda t: 'scale = "1"\n' + t, r"scale = '1': give a finite number"),
        (lambda t: t.replace("key_bodies = [", "key_bodies = [3, "), r"key_bodies\[0\] = 3: give a name in quotes"),
        (lambda t: "clip_root_is_inertial = 1\n" + t, r"clip_root_is_inertial = 1: true or false"),
        (lambda t: t.replace("default = {", "default = { kp = 1.0 }\nx = {"), r"pd_gains.default = \{'kp': 1.0\}"),
        (lambda t: t.replace("kp = 100.0, kd = 2.0, torque_limit = 20.0", "kp = 0.0, kd = 2.0, torque_limit = 20.0"),
         r"pd_gains.FR_hip_joint: JointPD 'FR_hip_joint': need kp > 0"),
        (lambda t: t.replace("[pd_gains]", "[pd_gains"), r"not a readable TOML file"),
        (lambda t: t.replace("kp = 100.0, kd = 2.0, torque_limit = 20.0", 'kp = "x", kd = 2.0, torque_limit = 20.0'),
         r"pd_gains.FR_hip_joint.kp = 'x': give a finite number"),
        (lambda t: "scale = " + "9" * 400 + "\n" + t, r"scale = 9999.*\.\.\.: give a finite number"),
        (lambda t: t.replace('urdf = "a1.urdf"', 'urdf = "gone.urdf"'),
         r"urdf = 'gone.urdf': no file at .*robot/gone.urdf \(a relative path starts at the folder of this file"),
    ],
)  # fmt: skip
def test_a_broken_field_is_named_with_the_file(a1_file, edit, message):
    a1_file.write_text(edit(A1_FILE.format(urdf="a1.urdf")))
    with pytest.raises(ConfigError, match=rf"character file {a1_file}: .*{message}") as err:
        read_character_file(a1_file)
    assert str(err.value).count("character file") == 1  # the file named once, not once per layer


def test_a_missing_file_or_a_foot_the_urdf_lacks(tmp_path, a1_file, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match=rf"character file nope.toml: No such file .*start at {tmp_path}"):
        get_character("nope.toml")
    a1_file.write_text(A1_FILE.format(urdf="a1.urdf").replace('"FR_lower", ', '"FR_shin", '))
    with pytest.raises(ConfigError, match=rf"character file {a1_file}: character 'my_a1' .*foot_bodies .*'FR_shin'"):
        get_character(str(a1_file))  # check_character's message, behind the file's name


def test_a_name_from_the_stem_and_any_case_of_the_suffix(tmp_path, a1_file):
    spaced = tmp_path / "robot" / "my robot.toml"
    spaced.write_text(A1_FILE.format(urdf="a1.urdf").replace('name = "my_a1"\n', ""))
    with pytest.raises(ConfigError, match=r"the file's stem 'my robot', its name where it has no name field: a"):
        get_character(str(spaced))
    upper = tmp_path / "robot" / "MY_A1.TOML"
    upper.write_text(A1_FILE.format(urdf="a1.urdf"))
    assert get_character(str(upper)).name == "my_a1" and FILES["my_a1"] == str(upper)


def test_one_file_by_two_paths_is_one_robot(tmp_path, a1_file, monkeypatch):
    get_character(str(a1_file))
    monkeypatch.chdir(tmp_path / "robot")
    assert get_character("../robot/my_a1.toml") is CHARACTERS["my_a1"]  # '..' collapsed, not another file
    assert FILES["my_a1"] == str(a1_file)
    (tmp_path / "link.toml").symlink_to(a1_file)  # a link: the same file, its urdf beside the link
    (tmp_path / "a1.urdf").symlink_to(A1.urdf_path)
    assert get_character(str(tmp_path / "link.toml")).urdf == str(tmp_path / "a1.urdf")
    assert FILES["my_a1"] == str(tmp_path / "link.toml")
    (tmp_path / "deep" / "inner").mkdir(parents=True)
    (tmp_path / "deep" / "mine.toml").symlink_to(a1_file)
    (tmp_path / "to_inner").symlink_to(tmp_path / "deep" / "inner")  # to_inner/.. is deep, as the system reads it
    assert file_path(tmp_path / "to_inner" / ".." / "mine.toml") == str(tmp_path / "deep" / "mine.toml")


def test_a_name_is_one_robot(tmp_path, a1_file):
    builtin = tmp_path / "a1.toml"
    builtin.write_text(A1_FILE.format(urdf=A1.urdf_path).replace('name = "my_a1"', 'name = "a1"'))
    with pytest.raises(ConfigError, match=rf"character file {builtin}: the name 'a1' is taken by a built-in"):
        get_character(str(builtin))
    get_character(str(a1_file))
    twin = tmp_path / "twin.toml"
    twin.write_text(A1_FILE.format(urdf=A1.urdf_path))  # another file of the same name: its clips would mix
    with pytest.raises(ConfigError, match=rf"character file {twin}: the name 'my_a1' is taken by {a1_file}"):
        get_character(str(twin))


def test_the_commands_take_the_file_retarget_train_eval_and_mjcf(tmp_path, a1_file, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    f = "robot/my_a1.toml"  # relative: the run's config keeps its absolute path
    assert main(["motion", "retarget", "a1_dog_trot", "--character", f, "-o", "trot.npz"]) == 0
    forget()  # the clip names its robot's file, and a new process reads it from there
    assert main(["motion", "info", "trot.npz", "--json"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["character"] == "my_a1"
    args = ["--set", "num_envs=8", "--set", "total_steps=128", "--set", "eval_every=0", "--set", "rollout_steps=8"]
    assert main(["train", "--env", "a1-imitate", "--set", f"env_config.character={f}", "--clip", "trot.npz",
                 "--run-dir", "run", "--no-progress", *args]) == 0  # fmt: skip
    saved = json.loads((tmp_path / "run" / "config.json").read_text())["env_config"]["character"]
    assert saved == str(tmp_path / f)  # absolute: eval and resume read it from any folder
    forget()  # eval reads the file again, from another folder
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    eval_args = ["--phases", "1", "--rsi", "0", "--seconds", "1", "--no-classifier", "--steps", "20", "--num-envs", "2"]
    assert main(["eval", str(tmp_path / "run"), "--json", "--record", "../rec.npz", *eval_args]) == 0
    monkeypatch.chdir(tmp_path)
    out = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert out["episodes"] >= 1 and 0 <= out["fall_rate"] <= 1
    assert CHARACTERS["my_a1"].urdf == str(tmp_path / "robot" / "a1.urdf")
    forget()  # the recorded episode, too, opens in a new process
    assert main(["motion", "info", "rec.npz", "--json"]) == 0
    assert json.loads(capsys.readouterr().out.splitlines()[-1])["character"] == "my_a1"
    # the same robot, so the same generated model as the built-in A1's but for its name
    assert main(["sim", "mjcf", f, "--out", "mine.xml"]) == 0 and main(["sim", "mjcf", "a1", "--out", "a1.xml"]) == 0
    mine, a1 = ((tmp_path / n).read_text() for n in ("mine.xml", "a1.xml"))
    assert 'model="my_a1"' in mine and mine.replace('model="my_a1"', 'model="a1"') == a1
