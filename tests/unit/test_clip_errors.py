"""Bad clip files give errors that name the file, the frame and the field; nothing partial comes back."""

import json

import numpy as np
import pytest

from ampkit.errors import MotionDataError
from ampkit.motion.clip import load_clip, resolve_clip


@pytest.fixture
def walk_doc():
    return json.loads(resolve_clip("humanoid3d_walk").read_text())


def write(tmp_path, doc, name="clip.txt"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def test_missing_file(tmp_path):
    with pytest.raises(MotionDataError, match="no such file"):
        load_clip(tmp_path / "nope.txt")


def test_malformed_json(tmp_path):
    p = write(tmp_path, '{"Loop": "wrap", "Frames": [[0.1, 0.2,')
    with pytest.raises(MotionDataError, match=r"clip\.txt: malformed JSON.*line 1"):
        load_clip(p)


def test_missing_frames_field(tmp_path):
    with pytest.raises(MotionDataError, match="field 'Frames'"):
        load_clip(write(tmp_path, {"Loop": "wrap"}))


def test_wrong_number_of_values(tmp_path, walk_doc):
    walk_doc["Frames"][3] = walk_doc["Frames"][3][:-2]
    with pytest.raises(MotionDataError, match=r"clip\.txt: frame 3: expected 44 values .* got 42"):
        load_clip(write(tmp_path, walk_doc), "humanoid")


def test_nan_names_frame_and_field(tmp_path, walk_doc):
    walk_doc["Frames"][5][26] = float("nan")  # inside the right shoulder's quaternion [25:29]
    text = json.dumps(walk_doc).replace("NaN", "NaN")
    with pytest.raises(MotionDataError, match=r"frame 5: field joint 'right_shoulder' is not finite"):
        load_clip(write(tmp_path, text))


def test_infinite_root_position(tmp_path, walk_doc):
    walk_doc["Frames"][0][2] = float("inf")
    with pytest.raises(MotionDataError, match=r"frame 0: field root position is not finite"):
        load_clip(write(tmp_path, walk_doc))


def test_non_unit_quaternion(tmp_path, walk_doc):
    walk_doc["Frames"][7][16:20] = [0.0, 0.0, 0.0, 0.0]  # right hip
    with pytest.raises(MotionDataError, match=r"frame 7: field joint 'right_hip' has quaternion norm 0.0000"):
        load_clip(write(tmp_path, walk_doc))


def test_slightly_off_quaternions_are_renormalised(tmp_path, walk_doc):
    walk_doc["Frames"][2][4:8] = [v * 1.01 for v in walk_doc["Frames"][2][4:8]]
    clip = load_clip(write(tmp_path, walk_doc))
    np.testing.assert_allclose(np.linalg.norm(clip.root_rot, axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("dt", [0.0, -0.03])
def test_bad_durations(tmp_path, walk_doc, dt):
    walk_doc["Frames"][4][0] = dt
    with pytest.raises(MotionDataError, match=r"frame 4: field duration .* needs > 0"):
        load_clip(write(tmp_path, walk_doc))


def test_unknown_loop_mode(tmp_path, walk_doc):
    walk_doc["Loop"] = "forever"
    with pytest.raises(MotionDataError, match="field 'Loop'"):
        load_clip(write(tmp_path, walk_doc))


def test_frame_width_matching_no_character(tmp_path):
    with pytest.raises(MotionDataError, match="no character matches"):
        load_clip(write(tmp_path, {"Loop": "none", "Frames": [[0.1] * 9, [0.1] * 9]}))


def test_every_shipped_clip_loads():
    from ampkit.motion.clip import shipped_clips

    clips = {n: load_clip(n) for n in shipped_clips()}
    assert len(clips) == 16
    humanoid = [c for c in clips.values() if c.character.name == "humanoid"]
    assert len(humanoid) == 15 and abs(sum(c.duration for c in humanoid) - 33.565) < 0.01  # DESIGN: 33.6 s
    assert abs(clips["humanoid3d_walk"].duration - 1.2666) < 1e-3 and abs(clips["humanoid3d_run"].duration - 0.8) < 1e-3
    assert clips["laikago_walk"].num_dof == 12 and clips["humanoid3d_walk"].num_dof == 28
    assert clips["humanoid3d_kick"].loop is False and clips["humanoid3d_walk"].loop is True
    # Standing height of the walk's root: about 0.85 m, z-up.
    assert 0.8 < clips["humanoid3d_walk"].root_pos[0, 2] < 0.9


# Found by the fuzzing in test_fuzz_readers.py: each of these once escaped as a raw exception or loaded.
def exact_error(path, character=None):
    """The message of the ampkit error (exact type from ampkit.errors, not any ValueError)."""
    try:
        load_clip(path, character)
    except Exception as e:
        assert type(e).__module__ == "ampkit.errors", f"raw {type(e).__name__}: {e}"
        return str(e)
    raise AssertionError("loaded")


@pytest.fixture
def laikago_doc():
    return json.loads(resolve_clip("laikago_walk").read_text())


HIP = "joint 'FR_upper_leg_2_hip_motor_joint'"


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (
            lambda d: d.update(Loop={"mode": "wrap"}),
            "field 'Loop' is {'mode': 'wrap'}; expected one of ['clamp', 'none', 'wrap']",
        ),
        (lambda d: d.update(Loop=["wrap"]), "field 'Loop' is ['wrap']; expected one of ['clamp', 'none', 'wrap']"),
        (
            lambda d: d["Frames"][2].__setitem__(9, "0.5"),
            f"frame 2: field {HIP} is not a number ('0.5'); write plain numbers within +-1e+06",
        ),
        (
            lambda d: d["Frames"][2].__setitem__(9, None),
            f"frame 2: field {HIP} is not a number (None); write plain numbers within +-1e+06",
        ),
        (
            lambda d: d["Frames"][2].__setitem__(9, [0.5]),
            f"frame 2: field {HIP} is not a number ([0.5]); write plain numbers within +-1e+06",
        ),
        (
            lambda d: d["Frames"][1].__setitem__(0, True),
            "frame 1: field duration is not a number (True); write plain numbers within +-1e+06",
        ),
        (
            lambda d: d["Frames"][3].__setitem__(1, 10**400),
            "frame 3: field root position is out of range (an integer of about 401 digits); "
            "write plain numbers within +-1e+06",
        ),
        (
            lambda d: d["Frames"][3].__setitem__(1, 1e300),
            "frame 3: field root position is 1e+300; values beyond +-1e+06 are not motion data (fix the file)",
        ),
        (
            lambda d: d["Frames"][3].__setitem__(0, 1e-9),
            "frame 3: field duration is 1e-09; every frame but the last needs > 0 (at least 1e-06 s)",
        ),
        (lambda d: d.update(Frames=d["Frames"][:1]), "field 'Frames' holds 1 frame; a clip needs at least 2"),
        (lambda d: d.update(Frames=[]), "field 'Frames' must be a non-empty list of frames (got [])"),
        (lambda d: d["Frames"].__setitem__(0, {"dt": 1}), "frame 0: expected a list of numbers, got {'dt': 1}"),
    ],
)
def test_fuzz_found_deepmimic_errors(tmp_path, laikago_doc, edit, expected):
    edit(laikago_doc)
    p = write(tmp_path, laikago_doc)
    assert exact_error(p) == f"{p}: {expected}"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (b"", "the file is empty; a DeepMimic clip is a JSON object with 'Loop' and 'Frames'"),
        (
            b'{\n"Loop": "wrap",\n"Frames": [[0.0\xff]]}',
            "line 3: byte 33 is not UTF-8 (invalid start byte); "
            "a DeepMimic clip is JSON text (fix the file or export it again)",
        ),
        (b"[1, 2]", "field 'Frames' missing: the file holds a JSON list, not an object with 'Loop' and 'Frames'"),
    ],
)
def test_fuzz_found_text_errors(tmp_path, text, expected):
    p = tmp_path / "clip.txt"
    p.write_bytes(text)
    assert exact_error(p) == f"{p}: {expected}"


@pytest.mark.parametrize(
    ("text", "python_says"),
    [(b"[" * 100_000, "recursion depth"), (b'{"Frames": [[1' + b"0" * 5000 + b"]]}", "4300 digits")],
)
def test_json_the_parser_refuses(tmp_path, text, python_says):
    """Nesting too deep and integers too long: the parser's words (CPython's, so not matched exactly)."""
    p = tmp_path / "clip.txt"
    p.write_bytes(text)
    msg = exact_error(p)
    assert msg.startswith(f"{p}: malformed JSON (") and python_says in msg
    assert msg.endswith("); a DeepMimic clip is an object with 'Loop' and 'Frames'")


def test_a_frame_width_two_characters_share_is_read_as_told_or_with_a_warning(tmp_path):
    import shutil
    import warnings

    from ampkit.motion.library import MotionLibrary

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a shipped clip animates the character that ships it: no guess
        assert load_clip("laikago_walk").character.name == "laikago"
    p = tmp_path / "my_dog.txt"
    shutil.copy(resolve_clip("laikago_walk"), p)  # 20 numbers a frame: the Laikago's width and the A1's
    with pytest.warns(UserWarning, match=r"20 numbers a frame fit \['laikago', 'a1'\]; read as 'laikago'"):
        assert load_clip(p).character.name == "laikago"
    assert load_clip(p, "a1").character.name == "a1"
    assert MotionLibrary([str(p)], character="a1").character.name == "a1"


def test_a_shipped_clip_for_another_character_names_both():
    from ampkit.envs.character_config import CharacterEnvConfig
    from ampkit.envs.character_env import CharacterEnv
    from ampkit.errors import ConfigError

    with pytest.raises(ConfigError, match="humanoid3d_walk animates 'humanoid', not 'laikago'"):
        CharacterEnv(1, 0, CharacterEnvConfig(character="laikago", clips=("humanoid3d_walk",), threads=1))


def test_a_bvh_given_as_a_clip_says_how_to_import_it(tmp_path):
    p = tmp_path / "dance.bvh"
    p.write_text("HIERARCHY\nROOT Hips\n{\n}\n")
    with pytest.raises(
        MotionDataError, match=r"dance.bvh: a BVH file .* `ampkit motion import .*dance.bvh -o dance.npz`"
    ):
        load_clip(p)


def test_train_refuses_an_empty_clip_list(capsys):
    from ampkit.cli import main

    assert main(["train", "--clip"]) != 0
    assert "--clip: give at least one clip" in capsys.readouterr().err


def test_a_flag_given_twice_is_refused_instead_of_keeping_the_last(capsys, monkeypatch):
    # `--clip humanoid3d_walk --clip humanoid3d_run` trained on the run clip alone, without a word
    import ampkit.train.commands as cmd
    from ampkit.cli import main, repeated_flag

    monkeypatch.setattr(cmd, "train", lambda **kw: pytest.fail("the command ran"))
    assert main(["train", "--clip", "humanoid3d_walk", "--clip", "humanoid3d_run"]) == 2
    assert "--clip is given more than once, and only the last would count" in capsys.readouterr().err
    assert repeated_flag(["--seed=1", "--steps", "5", "--seed", "2"]) == "--seed"
    assert repeated_flag(["--set", "a=1", "--set", "b=2", "--clip", "x", "y"]) is None  # --set adds up
    assert repeated_flag(["--", "--x", "--x"]) is None
    assert repeated_flag(["-o", "a.npz", "-o", "b.npz"]) == "-o" and repeated_flag(["--w", "-1", "-1"]) is None


def test_an_npz_field_out_of_step_is_the_one_named(tmp_path):
    from ampkit.cli import main

    out = tmp_path / "w.npz"
    assert main(["motion", "export", "humanoid3d_walk", "-o", str(out)]) == 0
    arrays = dict(np.load(out))
    arrays["root_pos"] = arrays["root_pos"][:30]  # 39 frames elsewhere
    np.savez(tmp_path / "cut.npz", **arrays)
    want = r"cut.npz: the per-frame fields disagree .*\(root_pos 30, root_rot 39, dof_pos 39.*root_pos is out of step"
    with pytest.raises(MotionDataError, match=want):
        load_clip(tmp_path / "cut.npz")


def test_clip_outputs_must_end_in_their_format_and_an_npz_reads_back_under_any_name(tmp_path, capsys):
    # `motion export walk -o walk.txt` wrote an .npz named .txt; reading it back blamed a "DeepMimic clip"
    import numpy as np

    from ampkit.cli import main
    from ampkit.motion.clip import load_clip

    assert main(["motion", "export", "humanoid3d_walk", "-o", str(tmp_path / "walk.txt")]) == 2
    assert f"-o/--output {tmp_path / 'walk.txt'}: this writes a .npz file; give a name ending in .npz" in (
        capsys.readouterr().err
    )
    assert not (tmp_path / "walk.txt").exists()
    assert main(["motion", "export", "humanoid3d_walk", "--format", "bvh", "-o", str(tmp_path / "w.npz")]) == 2
    assert "this writes a .bvh file; give a name ending in .bvh" in capsys.readouterr().err
    good = tmp_path / "walk.npz"
    assert main(["motion", "export", "humanoid3d_walk", "-o", str(good)]) == 0
    ref = load_clip(good)
    for name in ("WALK.NPZ", "walk.dat"):  # upper case, or renamed: read as the .npz it is
        (tmp_path / name).write_bytes(good.read_bytes())
        np.testing.assert_array_equal(load_clip(tmp_path / name).dof_pos, ref.dof_pos)


def test_an_unknown_command_is_named_with_the_nearest_one(capsys):
    from ampkit.cli import main

    assert main(["trian", "--steps", "5"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ampkit: unknown command 'trian' (did you mean 'train'?)") and "commands:" in err
    assert main(["motion", "lst"]) == 2
    assert capsys.readouterr().err.startswith("ampkit: unknown command 'motion lst' (did you mean 'motion list'?)")
    assert main(["zzzz"]) == 2
    assert capsys.readouterr().err.startswith("ampkit: unknown command 'zzzz'\n")
    assert main(["--help"]) == 0 and "unknown" not in capsys.readouterr().out
    for bare in (["motion"], ["motion", "--help"]):
        assert main(bare) == 2
        assert capsys.readouterr().err.startswith("ampkit: motion needs a subcommand: motion list, motion info, ")


def test_train_names_the_flags_the_user_typed(capsys):
    from ampkit.cli import main

    assert main(["train", "--steps", "0"]) == 2
    assert "--steps 0: give a positive number of environment steps" in capsys.readouterr().err
    assert main(["train", "--env", "toy-style", "--clip", "humanoid3d_walk"]) == 2
    assert "--clip: --env 'toy-style' is not a character environment and has no clips" in capsys.readouterr().err
