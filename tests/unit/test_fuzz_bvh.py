"""Property-based fuzzing of the BVH reader (issue 18).

Inputs are real BVH text, mutated: files that ampkit's own writer exports from shipped clips
(the humanoid walk y-up in centimetres, the Laikago z-up in metres, other channel orders) and
small hand-written skeletons (channel subsets and orders, lower-case names, position channels
on inner joints, CRLF, millimetres, a 200-joint chain), then edited: a truncated MOTION block,
frames with too few or too many values, NaN / inf / huge / non-ASCII numbers, unknown or
repeated channel names, bad CHANNELS counts, missing or odd ``Frames:`` and ``Frame Time:``
lines, duplicated joint names, unbalanced braces, stray line separators, a byte-order mark;
then byte edits: truncation, flipped bytes, non-UTF-8 bytes, an empty file, binary garbage.

Every input must end in a sound :class:`BVHMotion` (finite values within the reader's bound,
a frame time in its range, unit quaternions from its rotation channels, finite forward
kinematics, and the writer's text reads back to the same motion) or in an ampkit error
(``ampkit.errors``; MotionDataError subclasses ValueError, so the check is on the exact type's
module) whose message starts with the file and names the line, frame or field. Files of a
character's own skeleton that load are also converted to a clip
(:func:`ampkit.motion.skeleton_map.bvh_to_clip`), which must be sound or an ampkit error too.

The default suite runs ``FAST_EXAMPLES`` inputs; the ``slow`` test 10,000. Both are
derandomised, keep no hypothesis database and put hypothesis's files in a temporary directory.
Each input has a CPU-time limit (``INPUT_CPU_S``), so a reader that loops forever fails that input.
"""

from __future__ import annotations

import atexit
import re
import shutil
import signal
import tempfile
import time
import warnings
from collections import Counter
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from bvh_samples import TINY
from fuzz_settings import FAST, FAST_EXAMPLES, SLOW, SLOW_EXAMPLES
from hypothesis import event, given
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir

from ampkit.characters import get_character
from ampkit.errors import MotionDataError
from ampkit.motion.clip import MotionClip, load_clip
from ampkit.motion.commands import export_arrays
from ampkit.motion.formats import bvh
from ampkit.motion.skeleton_map import bvh_to_clip, clip_to_bvh

INPUT_CPU_S = 10.0

_WORKDIR = Path(tempfile.mkdtemp(prefix="ampkit-fuzz-bvh-"))
atexit.register(shutil.rmtree, _WORKDIR, True)
set_hypothesis_home_dir(_WORKDIR / "hypothesis")
_RUNS: Counter[str] = Counter()  # inputs tried, and how they ended
#: What an error message must name after the file: a line, frame or field, or a whole-file problem.
_NAMES_WHAT = re.compile(r"^line \d+|frame \d|field '|^not a text file|^BVH file not found|^no MOTION section")
#: The same for the conversion to a clip (which works on the parsed bones, not on lines).
_NAMES_WHAT_CLIP = re.compile(r"line \d+|frame|bone|skeleton|field '")


class InputTooSlow(Exception):
    """An input used more than INPUT_CPU_S seconds of CPU."""


@contextmanager
def cpu_limit(seconds: float):
    """Raise InputTooSlow in the block after ``seconds`` of CPU time (SIGPROF: pytest-timeout keeps SIGALRM)."""

    def on_timer(signum, frame):
        raise InputTooSlow(f"an input took more than {seconds} s of CPU (a hang?)")

    old = signal.signal(signal.SIGPROF, on_timer)
    signal.setitimer(signal.ITIMER_PROF, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, old)


# ---------------------------------------------------------------------------- the property


def assert_sound_motion(m: bvh.BVHMotion) -> None:
    """A parsed file holds nothing that could poison later maths, and the writer reproduces it."""
    assert isinstance(m, bvh.BVHMotion) and m.joints
    names = [j.name for j in m.joints]
    assert len(set(names)) == len(names) and all(names)
    assert m.joints[0].parent == -1 and all(0 <= j.parent < n for n, j in enumerate(m.joints) if n)
    known = set(bvh.CHANNELS.values())
    for j in m.joints:
        assert set(j.channels) <= known and len(set(j.channels)) == len(j.channels)
        assert j.offset.shape == (3,) and np.isfinite(j.offset).all() and np.abs(j.offset).max() <= bvh.MAX_ABS_VALUE
    for s in m.end_sites:
        assert 0 <= s.parent < len(m.joints) and np.isfinite(s.offset).all()
    t, c = m.frames.shape
    assert t >= 1 and c == sum(len(j.channels) for j in m.joints) and m.frames.dtype == np.float64
    assert np.isfinite(m.frames).all() and np.abs(m.frames).max(initial=0) <= bvh.MAX_ABS_VALUE
    assert bvh.MIN_FRAME_TIME <= m.frame_time <= bvh.MAX_FRAME_TIME
    q = bvh.local_rotations(m)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-9)
    pos, rot, ends = bvh.forward_kinematics(m)
    assert np.isfinite(pos).all() and np.isfinite(ends).all()
    np.testing.assert_allclose(np.linalg.norm(rot, axis=-1), 1.0, atol=1e-9)
    back = bvh.parse_bvh(bvh.format_bvh(m), "round trip")
    assert back.joint_names == m.joint_names and [j.channels for j in back.joints] == [j.channels for j in m.joints]
    assert back.frame_time == m.frame_time
    np.testing.assert_allclose(back.frames, m.frames, atol=5e-7, rtol=0)  # 6 decimals
    assert sorted(s.parent for s in back.end_sites) == sorted(s.parent for s in m.end_sites)


def assert_sound_clip(clip: MotionClip) -> None:
    """The clip that an import makes: finite, positive frame times, unit root rotations, the character's shapes."""
    t, ndof = clip.num_frames, clip.character.skeleton().num_dof
    assert t >= 2 and clip.frame_dt.shape == (t - 1,) and (clip.frame_dt > 0).all()
    assert clip.root_pos.shape == (t, 3) and clip.root_rot.shape == (t, 4) and clip.dof_pos.shape == (t, ndof)
    for a in (clip.frame_dt, clip.root_pos, clip.root_rot, clip.dof_pos):
        assert a.dtype == np.float64 and np.isfinite(a).all()
    np.testing.assert_allclose(np.linalg.norm(clip.root_rot, axis=1), 1.0, atol=1e-9)
    for a in (clip.root_pos, clip.dof_pos):
        assert np.isfinite(np.diff(a, axis=0) / clip.frame_dt[:, None]).all()


def ampkit_message(e: Exception, path: Path, names_what: re.Pattern[str]) -> str:
    """The message of an ampkit error about ``path`` (a raw exception fails the test)."""
    if type(e).__module__ != "ampkit.errors":
        raise AssertionError(f"raw {type(e).__name__} from {path.name}: {e}") from e
    msg = str(e)
    assert msg.startswith(f"{path}: "), msg
    assert names_what.search(msg[len(str(path)) + 2 :]), msg
    return msg[len(str(path)) + 2 :]


def check_outcome(path: Path, character: str | None, up: str, scale: float) -> None:
    """Read ``path``: a sound motion or an ampkit error naming the file; a character's file also converts."""
    try:
        m = bvh.read_bvh(path)
    except Exception as e:
        msg = ampkit_message(e, path, _NAMES_WHAT)
        event(f"error: {re.sub(r'[0-9]+', 'N', msg)[:30]}")
        _RUNS["error"] += 1
        return
    assert m.source == str(path)
    assert_sound_motion(m)
    _RUNS["loaded"] += 1
    event("loaded")
    if character is None:
        return
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the unit note
            clip, _ = bvh_to_clip(m, get_character(character), up=up, scale=scale)
    except Exception as e:
        msg = ampkit_message(e, path, _NAMES_WHAT_CLIP)
        event(f"no clip: {msg[:30]}")
        return
    assert_sound_clip(clip)
    _RUNS["clip"] += 1
    event("clip")


# ---------------------------------------------------------------------------- base files


def _exported(name: str, frames: int, up: str, scale: float, order: str) -> str:
    clip = load_clip(name)
    a = export_arrays(clip, 30.0)
    m = clip_to_bvh(clip.character, a["root_pos"][:frames], a["root_rot"][:frames], a["dof_pos"][:frames], 1 / 30,
                    up=up, scale=scale, order=order)  # fmt: skip
    return bvh.format_bvh(m)


# z-up millimetres, channel subsets and orders, lower case, an inner joint with positions, a 0-channel joint, CRLF.
ZUP_MM = (
    "HIERARCHY\r\nROOT pelvis\r\n{\r\n\tOFFSET 0 0 900\r\n"
    "\tCHANNELS 6 Zposition xposition Yposition yrotation XROTATION Zrotation\r\n"
    "\tJOINT spine\r\n\t{\r\n\t\tOFFSET 0 0 120.5\r\n\t\tCHANNELS 2 Xrotation Zrotation\r\n"
    "\t\tJOINT head\r\n\t\t{\r\n\t\t\tOFFSET 0 0 300\r\n\t\t\tCHANNELS 1 Yrotation\r\n"
    "\t\t\tEnd Site\r\n\t\t\t{\r\n\t\t\t\tOFFSET 0 0 150\r\n\t\t\t}\r\n\t\t}\r\n\t}\r\n"
    "\tJOINT thigh\r\n\t{\r\n\t\tOFFSET 100 0 -50\r\n"
    "\t\tCHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation\r\n"
    "\t\tJOINT shin\r\n\t\t{\r\n\t\t\tOFFSET 0 0 -400\r\n\t\t\tCHANNELS 0\r\n"
    "\t\t\tEnd Site\r\n\t\t\t{\r\n\t\t\t\tOFFSET 0 0 -400\r\n\t\t\t}\r\n\t\t}\r\n\t}\r\n}\r\n"
    "MOTION\r\nFrames: 3\r\nFrame Time: 0.008333\r\n"
    "0 0 900 0 0 0 5 -5 30 100 0 -50 10 20 30\r\n"
    "1.5 -2.25 905 10 20 30 -5 5 -30 100 0 -50 -10 -20 -30\r\n"
    "3 -4.5 910 350 -170 720 0 0 0 101 1 -49 0 0 0\r\n"
)


def _chain(n: int) -> str:
    """A chain of ``n`` joints (depth n - 1), each a 1-channel joint, and 2 frames."""
    head = "HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 4 Xposition Yposition Zposition Zrotation\n"
    body = "".join(f"JOINT j{k}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\n" for k in range(1, n))
    tail = "End Site\n{\nOFFSET 0 1 0\n}\n" + "}\n" * n
    frames = " ".join(["0"] * (n + 3))
    return f"{head}{body}{tail}MOTION\nFrames: 2\nFrame Time: 0.1\n{frames}\n{frames}\n"


#: (name, text, character whose skeleton it is or None, its up axis, its metres per unit)
BASES = [
    ("humanoid_walk", _exported("humanoid3d_walk", 5, "y", 0.01, "ZXY"), "humanoid", "y", 0.01),
    ("humanoid_run_zup", _exported("humanoid3d_run", 3, "z", 1.0, "XYZ"), "humanoid", "z", 1.0),
    ("laikago_walk", _exported("laikago_walk", 4, "z", 1.0, "YZX"), "laikago", "z", 1.0),
    ("tiny", TINY, None, "y", 0.01),
    ("zup_mm", ZUP_MM, None, "z", 0.001),
    ("chain200", _chain(201), None, "y", 0.01),  # depth 200: the deepest accepted
]

# ---------------------------------------------------------------------------- text mutations

_ODD_NUMBERS = ["nan", "NaN", "inf", "-inf", "Infinity", "1e308", "-1e309", "1e400", "1000001", "-1e6", "1e-320",
                "", "0x10", "1_0", "1,5", "1e", "--1", "+", ".", "\u2212" "1", "\u0663", "\u00b2", "\uff11",
                "1" + "0" * 5000, "0" * 4000 + "1", "1" * 400 + ".5", "-0", "0.0000001"]  # fmt: skip
_ODD_COUNTS = ["0", "-1", "1", "2", "5", "7", "99", "999999999", "1000000000", "\u00b2", "\u0666", "\uff16",
               "6.0", "six", "", "1" + "0" * 5000, "0" * 30 + "6", "+6", "6 6"]  # fmt: skip
_ODD_FRAME_TIMES = ["0", "-0.0333", "0.0", "-0", "5e-324", "1e-310", "1e-7", "1e-6", "0.000001", "1e6", "1e7",
                    "nan", "inf", "-inf", "0.033333", "0.0083333", "0.041708", "1/30", "", "0.033 s", "\u0660.5",
                    "1e-3000", "3" * 400]  # fmt: skip
_ODD_TOKENS = _ODD_NUMBERS + [
    "{", "}", "{{", "JOINT", "ROOT", "End", "Site", "OFFSET", "CHANNELS", "MOTION", "HIERARCHY", "Frames:",
    "Frame", "Time:", "Xrotation", "Wrotation", "xROTATION", "Xposition", "rotation", "\x00", "\u00e9",
    "\ufeff", "Hips", "root",
]  # fmt: skip
_SEPARATORS = ["\r\n", "\r", "\x0b", "\x0c", "\x1c", "\x85", "\u2028", "\t", "  ", "\n\n", "\x00"]


def _motion_line(lines: list[str]) -> int | None:
    return next((n for n, ln in enumerate(lines) if ln.split()[:1] == ["MOTION"]), None)


@st.composite
def bvh_text(draw: st.DrawFn) -> tuple[str, str, str | None, str, float]:
    """A base file with 0-4 structural edits: ``(base name, text, character, up, scale)``."""
    name, text, character, up, scale = draw(st.sampled_from(BASES))
    lines = text.splitlines()
    for _ in range(draw(st.integers(0, 4))):
        if not lines:
            break
        op = draw(st.sampled_from([
            "token", "token", "number", "truncate", "truncate", "width", "frames", "frame_time", "drop_header",
            "channels", "channel_name", "dup_joint", "brace", "keyword", "line", "separator", "offset",
            "joint_name", "second_root", "bom",
        ]))  # fmt: skip
        at = _motion_line(lines)
        n = draw(st.integers(0, len(lines) - 1))
        if op == "token":  # any token of any line
            toks = lines[n].split()
            if toks:
                toks[draw(st.integers(0, len(toks) - 1))] = draw(st.sampled_from(_ODD_TOKENS))
                lines[n] = " ".join(toks)
        elif op == "number" and at is not None and at + 3 < len(lines):  # a value of a frame
            k = draw(st.integers(at + 3, len(lines) - 1))
            toks = lines[k].split()
            if toks:
                toks[draw(st.integers(0, len(toks) - 1))] = draw(st.sampled_from(_ODD_NUMBERS))
                lines[k] = " ".join(toks)
        elif op == "truncate":  # cut the MOTION block (or anything) short, maybe mid-line
            lines = lines[: draw(st.integers(0, len(lines)))]
            if lines and draw(st.booleans()):
                lines[-1] = lines[-1][: draw(st.integers(0, len(lines[-1])))]
        elif op == "width" and at is not None and at + 3 < len(lines):  # a frame with too few or too many values
            k = draw(st.integers(at + 3, len(lines) - 1))
            toks = lines[k].split()
            d = draw(st.integers(1, 4))
            lines[k] = " ".join(toks[:-d] if draw(st.booleans()) else toks + ["0.5"] * d)
        elif op == "frames" and at is not None and at + 1 < len(lines):
            lines[at + 1] = draw(st.sampled_from(["Frames: ", "Frames:", "frames: ", "Frames "])) + draw(
                st.sampled_from(_ODD_COUNTS)
            )
        elif op == "frame_time" and at is not None and at + 2 < len(lines):
            lines[at + 2] = draw(st.sampled_from(["Frame Time: ", "Frame Time:", "frame time: ", "FrameTime: "]))
            lines[at + 2] += draw(st.sampled_from(_ODD_FRAME_TIMES))
        elif op == "drop_header" and at is not None and at + 2 < len(lines):
            del lines[at + draw(st.integers(0, 2))]  # MOTION, Frames: or Frame Time:
        elif op in ("channels", "channel_name"):
            rows = [k for k, ln in enumerate(lines) if ln.split()[:1] == ["CHANNELS"]]
            if rows:
                k = draw(st.sampled_from(rows))
                toks = lines[k].split()
                if op == "channels" or len(toks) < 3:
                    toks[1 if len(toks) > 1 else 0] = draw(st.sampled_from(_ODD_COUNTS))
                else:
                    toks[draw(st.integers(2, len(toks) - 1))] = draw(
                        st.sampled_from(["Wrotation", "Xrot", "rotationX", "Xposition", "Zrotation", "zrotation",
                                         "Yposition", "X", "", "Xrotation Xrotation"])
                    )  # fmt: skip
                lines[k] = " ".join(toks)
        elif op == "dup_joint":  # a joint renamed to another one's name
            rows = [k for k, ln in enumerate(lines) if ln.split()[:1] in (["JOINT"], ["ROOT"])]
            if len(rows) >= 2:
                a, b = draw(st.sampled_from(rows)), draw(st.sampled_from(rows))
                lines[a] = lines[a].split()[0] + " " + " ".join(lines[b].split()[1:])
        elif op == "brace":  # unbalanced braces
            rows = [k for k, ln in enumerate(lines) if ln.strip() in ("{", "}")]
            if rows and draw(st.booleans()):
                del lines[draw(st.sampled_from(rows))]
            else:
                lines.insert(n, draw(st.sampled_from(["{", "}", "}}", "{ }"])))
        elif op == "keyword":
            a, b = draw(st.sampled_from([("HIERARCHY", "hierarchy"), ("MOTION", "Motion"), ("ROOT", "JOINT"),
                                         ("JOINT", "ROOT"), ("End Site", "EndSite"), ("OFFSET", "OFFSETS"),
                                         ("CHANNELS", "CHANNEL"), ("End Site", "JOINT x")]))  # fmt: skip
            rows = [k for k, ln in enumerate(lines) if a in ln]
            if rows:
                k = draw(st.sampled_from(rows))
                lines[k] = lines[k].replace(a, b, 1)
        elif op == "line":  # delete, duplicate, swap or insert a line
            how = draw(st.sampled_from(["delete", "dup", "swap", "insert"]))
            if how == "delete":
                del lines[n]
            elif how == "dup":
                lines.insert(n, lines[n])
            elif how == "swap" and n + 1 < len(lines):
                lines[n], lines[n + 1] = lines[n + 1], lines[n]
            else:
                lines.insert(n, draw(st.text(max_size=12)))
        elif op == "separator":  # odd line breaks and blanks inside a line
            cut = draw(st.integers(0, len(lines[n])))
            lines[n] = lines[n][:cut] + draw(st.sampled_from(_SEPARATORS)) + lines[n][cut:]
        elif op == "offset":
            rows = [k for k, ln in enumerate(lines) if ln.split()[:1] == ["OFFSET"]]
            if rows:
                k = draw(st.sampled_from(rows))
                toks = lines[k].split()
                pick = draw(st.sampled_from(["value", "fewer", "more"]))
                if pick == "value" and len(toks) > 1:
                    toks[draw(st.integers(1, len(toks) - 1))] = draw(st.sampled_from(_ODD_NUMBERS))
                elif pick == "fewer":
                    toks = toks[:-1]
                else:
                    toks.append("1")
                lines[k] = " ".join(toks)
        elif op == "joint_name":
            rows = [k for k, ln in enumerate(lines) if ln.split()[:1] in (["JOINT"], ["ROOT"])]
            if rows:
                k = draw(st.sampled_from(rows))
                new = draw(st.sampled_from(["", "Left Arm", "{", "}", "x" * 300, "\u00e9t\u00e9", "End", "a{b"]))
                lines[k] = lines[k].split()[0] + " " + new
        elif op == "second_root" and at is not None:
            lines[at:at] = ["ROOT Extra", "{", "OFFSET 0 0 0", "CHANNELS 1 Xrotation", "}"]
        elif op == "bom":
            lines[0] = "\ufeff" + lines[0]
    sep = "\r\n" if "\r\n" in text else "\n"
    return name, sep.join(lines) + sep * draw(st.sampled_from([1, 1, 0, 2])), character, up, scale


_NON_UTF8 = [b"\xff", b"\xfe\xff", b"\xc3\x28", b"\x80", b"\xed\xa0\x80", b"\xf8\x88\x80\x80\x80", b"\x00"]


@st.composite
def mutate_bytes(draw: st.DrawFn, data: bytes) -> bytes:
    """Truncate, flip, insert (non-UTF-8 too), delete; sometimes an empty file or random bytes."""
    kind = draw(st.sampled_from(["none"] * 6 + ["edit"] * 3 + ["empty", "random", "utf16"]))
    if kind == "empty":
        return b""
    if kind == "random":
        return draw(st.binary(max_size=64))
    if kind == "utf16":
        return data.decode("utf-8", "replace").encode("utf-16")
    buf = bytearray(data)
    for _ in range(draw(st.integers(1, 3)) if kind == "edit" else 0):
        op = draw(st.sampled_from(["truncate", "flip", "insert", "delete"]))
        p = draw(st.integers(0, len(buf)))
        if op == "truncate":
            del buf[p:]
        elif op == "flip" and p < len(buf):
            buf[p] ^= draw(st.integers(1, 255))
        elif op == "insert":
            buf[p:p] = draw(st.sampled_from(_NON_UTF8) | st.binary(min_size=1, max_size=6))
        elif op == "delete":
            del buf[p : p + draw(st.integers(1, 16))]
    return bytes(buf)


@st.composite
def bvh_input(draw: st.DrawFn) -> tuple[bytes, str | None, str, float]:
    """File bytes, and the character, up axis and scale to convert it with."""
    _, text, character, up, scale = draw(bvh_text())
    return draw(mutate_bytes(text.encode("utf-8"))), character, up, scale


def _fuzz(case: tuple[bytes, str | None, str, float]) -> None:
    data, character, up, scale = case
    _RUNS["inputs"] += 1
    path = _WORKDIR / "fuzz.bvh"
    path.write_bytes(data)
    with cpu_limit(INPUT_CPU_S):
        check_outcome(path, character, up, scale)


@pytest.mark.timeout(300)
@FAST
@given(bvh_input())
def test_fuzz_bvh(case):
    _fuzz(case)


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_fuzz_bvh_10k():
    _RUNS.clear()
    t0 = time.perf_counter()
    SLOW(given(bvh_input())(_fuzz))()
    print(f"bvh: {_RUNS['inputs']} inputs in {time.perf_counter() - t0:.0f} s: {dict(_RUNS)}")
    assert _RUNS["inputs"] >= SLOW_EXAMPLES


def test_the_fuzzer_reaches_every_outcome():
    """The default run's inputs both load (and convert to clips) and fail: the mutations are neither too weak nor
    too strong. Runs after test_fuzz_bvh in file order; alone, it runs its own few inputs."""
    if _RUNS["inputs"] < FAST_EXAMPLES:
        FAST(given(bvh_input())(_fuzz))()
    assert _RUNS["loaded"] >= 30 and _RUNS["clip"] >= 10 and _RUNS["error"] >= 30, dict(_RUNS)


# ------------------------------------------- the base files (the bugs it found: test_bvh_fuzz_regressions.py)


def test_every_base_file_loads_and_the_characters_convert():
    for name, text, character, up, scale in BASES:
        m = bvh.parse_bvh(text, name)
        assert_sound_motion(m)
        if character is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # the right unit: no warning
                clip, report = bvh_to_clip(m, get_character(character), up=up, scale=scale)
            assert_sound_clip(clip)
            assert report.offset_error_m < 1e-6


def test_one_level_deeper_than_max_depth_is_refused():
    assert bvh.parse_bvh(_chain(bvh.MAX_DEPTH + 1)).num_frames == 2
    with pytest.raises(MotionDataError, match=f"joints nest deeper than {bvh.MAX_DEPTH} levels"):
        bvh.parse_bvh(_chain(bvh.MAX_DEPTH + 2))
