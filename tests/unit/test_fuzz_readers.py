"""Property-based fuzzing of the motion readers (issue 18).

Every generated input must end in a sound :class:`MotionClip` (finite, positive frame times,
unit root rotations, the character's shapes) or in an ampkit error (``ampkit.errors``) whose
message names the file and a field, frame or whole-file problem. Raw ValueError / KeyError /
IndexError / TypeError tracebacks fail the test. ``MotionDataError`` subclasses ValueError, so
the checks look at the exact type's module rather than ``pytest.raises(ValueError)``.

The default suite runs a few hundred inputs per reader; the ``slow`` test runs 10,000 per reader.
Both are derandomised (the same inputs on every run); hypothesis keeps no database, and its caches
go to a temporary directory, not the repository. The timeouts catch a reader that hangs.
"""

from __future__ import annotations

import atexit
import io
import json
import re
import shutil
import tempfile
import time
import warnings
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from fuzz_settings import FAST, SLOW, SLOW_EXAMPLES
from hypothesis import event, given
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir

from ampkit.motion.clip import MotionClip, load_clip, resolve_clip
from ampkit.motion.formats.npz import load_npz, save_npz

#: What an error message must name besides the file: a field or frame, or a whole-file problem.
_NAMES_WHAT = re.compile(r"field|frame \d|JSON|UTF-8|\.npz|clip file not found|empty")
_WORKDIR = Path(tempfile.mkdtemp(prefix="ampkit-fuzz-"))
atexit.register(shutil.rmtree, _WORKDIR, True)
_RUNS: Counter[str] = Counter()  # inputs tried, per reader
set_hypothesis_home_dir(_WORKDIR / "hypothesis")  # its caches too stay out of the repository


# ---------------------------------------------------------------------------- the property


def assert_sound(clip: MotionClip) -> None:
    """A loaded clip holds nothing that could poison later maths."""
    assert isinstance(clip, MotionClip)
    t, ndof = clip.num_frames, clip.character.skeleton().num_dof
    assert t >= 2
    assert clip.frame_dt.shape == (t - 1,) and clip.root_pos.shape == (t, 3)
    assert clip.root_rot.shape == (t, 4) and clip.dof_pos.shape == (t, ndof)
    arrays = [clip.frame_dt, clip.root_pos, clip.root_rot, clip.dof_pos]
    for name, shape in (("root_lin_vel", (t, 3)), ("root_ang_vel", (t, 3)), ("dof_vel", (t, ndof))):
        a = getattr(clip, name)
        if a is not None:
            assert a.shape == shape, name
            arrays.append(a)
    for a in arrays:
        assert a.dtype == np.float64 and np.isfinite(a).all()
    assert (clip.frame_dt > 0).all()
    assert np.isfinite([clip.duration, clip.fps]).all() and clip.duration > 0
    np.testing.assert_allclose(np.linalg.norm(clip.root_rot, axis=1), 1.0, atol=1e-9)
    # Finite differences (what the library does without stored velocities) stay finite too.
    for a in (clip.root_pos, clip.dof_pos):
        assert np.isfinite(np.diff(a, axis=0) / clip.frame_dt[:, None]).all()


def check_outcome(path: Path, character: str | None) -> None:
    """Load ``path``: a sound clip or an ampkit error that names the file and what is wrong."""
    try:
        clip = load_clip(path, character)
    except Exception as e:
        if type(e).__module__ != "ampkit.errors":
            raise AssertionError(f"raw {type(e).__name__} from {path.name}: {e}") from e
        msg = str(e)
        assert str(path) in msg, msg
        assert _NAMES_WHAT.search(msg[len(str(path)) :]), msg
        event(f"{type(e).__name__}: {msg[len(str(path)) + 2 :][:28]}")
        return
    assert_sound(clip)
    event("loaded")


# ---------------------------------------------------------------------------- byte mutations

_NON_UTF8 = [b"\xff", b"\xfe\xff", b"\xc3\x28", b"\x80", b"\xed\xa0\x80", b"\xf8\x88\x80\x80\x80", b"\x00"]


@st.composite
def mutate_bytes(draw: st.DrawFn, data: bytes) -> bytes:
    """Truncate, flip, insert (non-UTF-8 too), delete; sometimes empty or random bytes."""
    kind = draw(st.sampled_from(["none"] * 4 + ["edit"] * 3 + ["empty", "random"]))
    if kind == "empty":
        return b""
    if kind == "random":
        return draw(st.binary(max_size=64))
    buf = bytearray(data)
    for _ in range(draw(st.integers(0, 3)) if kind == "edit" else 0):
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


# ---------------------------------------------------------------------------- DeepMimic text


def _shipped_doc(name: str, frames: int) -> dict:
    doc = json.loads(resolve_clip(name).read_text())
    doc["Frames"] = doc["Frames"][:frames]
    return doc


DEEPMIMIC_BASES = {"humanoid": _shipped_doc("humanoid3d_walk", 6), "laikago": _shipped_doc("laikago_walk", 6)}
LAIKAGO_RAW = resolve_clip("laikago_walk").read_bytes()  # original formatting, for byte-level edits

_HUGE_INT = "<5001-digit integer>"  # json.dumps refuses ints past 4300 digits: spliced into the text
_ODD_VALUES = st.sampled_from(
    [float("nan"), float("inf"), -float("inf"), 0.0, -1.0, 1e308, -1e308, 5e-324, 1e7, 10**400, _HUGE_INT]
    + ["1.0", "", None, True, False, [], [1.0], {}, {"a": 1}]
)
# No subnormals: the conftest makes torch flush denormals, and hypothesis then refuses to draw them.
_NUMBERS = st.floats(allow_subnormal=False) | st.integers(-(10**20), 10**20)
_JSON = st.recursive(
    st.none() | st.booleans() | _NUMBERS | st.text(max_size=6),
    lambda c: st.lists(c, max_size=5) | st.dictionaries(st.sampled_from(["Loop", "Frames", "x"]), c, max_size=3),
    max_leaves=12,
)
_LOOPS = st.sampled_from(["wrap", "none", "clamp", "Wrap", "loop", "", None, 1, True, [], {}, ["wrap"]]) | st.text(
    max_size=6
)


@st.composite
def deepmimic_doc(draw: st.DrawFn) -> object:
    """A shipped clip's document with 0-3 structural edits, or random JSON."""
    if draw(st.integers(0, 9)) == 0:
        return draw(_JSON)
    doc = json.loads(json.dumps(DEEPMIMIC_BASES[draw(st.sampled_from(sorted(DEEPMIMIC_BASES)))]))
    frames = doc["Frames"]
    for _ in range(draw(st.integers(0, 3))):
        op = draw(
            st.sampled_from(
                ["value", "value", "duration", "quat", "width", "nframes", "frame", "loop", "key", "frames", "top"]
            )
        )
        if not isinstance(frames, list) or not frames or not all(isinstance(f, list) and f for f in frames):
            break
        i = draw(st.integers(0, len(frames) - 1))
        c = draw(st.integers(0, len(frames[i]) - 1))
        if op == "value":
            frames[i][c] = draw(_ODD_VALUES | _NUMBERS)
        elif op == "duration":
            frames[i][0] = draw(st.sampled_from([0.0, -0.0, -0.03, 1e-9, 5e-324, 1e6, 1e300, 0]))
        elif op == "quat":
            q = 4 + 4 * draw(st.integers(0, max(0, min(3, (len(frames[i]) - 8) // 4))))  # root, chest, neck, hip
            f = draw(st.sampled_from([0.0, 0.4, 1.01, 1.6, 2.0, -1.0]))
            frames[i][q : q + 4] = [v * f if type(v) is float else v for v in frames[i][q : q + 4]]
        elif op == "width":
            k = draw(st.integers(1, 5))
            frames[i] = frames[i][:-k] if draw(st.booleans()) else frames[i] + [0.1] * k
        elif op == "nframes":
            del frames[draw(st.integers(0, 2)) :]
        elif op == "frame":
            frames[i] = draw(_JSON)
        elif op == "loop":
            doc["Loop"] = draw(_LOOPS)
        elif op == "key":
            doc.pop(draw(st.sampled_from(["Loop", "Frames"])), None)
        elif op == "frames":
            doc["Frames"] = draw(st.sampled_from([None, "x", {}, 3, [[]], [1, 2], [[0.1] * 44]]))
        elif op == "top":
            return draw(st.sampled_from([frames, "clip", 3, None, []]))
    return doc


@st.composite
def deepmimic_input(draw: st.DrawFn) -> tuple[bytes, str | None]:
    """File bytes and the character argument."""
    if draw(st.integers(0, 4)) == 0:
        data = LAIKAGO_RAW
    else:
        data = json.dumps(draw(deepmimic_doc())).replace(f'"{_HUGE_INT}"', "1" + "0" * 5000).encode()
    return draw(mutate_bytes(data)), draw(st.sampled_from([None, None, "humanoid", "laikago"]))


def _fuzz_deepmimic(case: tuple[bytes, str | None]) -> None:
    data, character = case
    _RUNS["deepmimic"] += 1
    path = _WORKDIR / "fuzz_clip.txt"
    path.write_bytes(data)
    check_outcome(path, character)


@pytest.mark.timeout(300)
@FAST
@given(deepmimic_input())
def test_fuzz_deepmimic(case):
    _fuzz_deepmimic(case)


# ---------------------------------------------------------------------------- ampkit .npz


def _npz_base(name: str) -> dict[str, np.ndarray]:
    clip = load_clip(name)
    skel = clip.character.skeleton()
    return dict(
        fps=np.asarray(1.0 / clip.frame_dt.mean()),
        character=np.asarray(clip.character.name),
        loop=np.asarray(clip.loop),
        root_pos=clip.root_pos[:8],
        root_rot=clip.root_rot[:8],
        dof_pos=clip.dof_pos[:8],
        root_lin_vel=np.gradient(clip.root_pos[:8], axis=0),
        root_ang_vel=np.zeros((8, 3)),
        dof_vel=np.gradient(clip.dof_pos[:8], axis=0),
        joint_names=np.array(skel.dof_joint_names),
        body_names=np.array(skel.body_names),
    )


NPZ_BASES = {"humanoid": _npz_base("humanoid3d_walk"), "laikago": _npz_base("laikago_walk")}
_SCALAR_VALUES = {
    "fps": [0.0, -30.0, float("nan"), float("inf"), 1e-320, 1e9, "30", "thirty", [30.0, 30.0], 30 + 1j, 30, True],
    "character": ["humanoid", "laikago", "Humanoid", "", 3, ["humanoid", "x"], b"humanoid"],
    "loop": [True, False, 0, 1, 2, "wrap", "none", "forever", [True, False], 1.5, "True"],
}
_DTYPES = ["str", "bytes", "object", "int64", "uint8", "bool", "complex", "float32", "float16", "datetime64[s]"]


def _astype(a: np.ndarray, dtype: str) -> np.ndarray:
    """``a`` retyped however numpy manages it (an input generator: any failure gives zeros)."""
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            if dtype in ("str", "bytes", "object"):
                return a.astype({"str": str, "bytes": "S", "object": object}[dtype])
            return np.nan_to_num(a).astype(dtype) if a.dtype.kind in "fc" else a.astype(dtype)
    except (ValueError, TypeError, OverflowError):  # names to numbers, objects to ints, ...
        return np.zeros(a.shape, dtype=dtype)


@st.composite
def npz_arrays(draw: st.DrawFn) -> dict[str, object]:
    """A clip's fields with 0-3 edits: removed, shortened, retyped, reshaped, poisoned, replaced."""
    arrays: dict[str, object] = dict(NPZ_BASES[draw(st.sampled_from(sorted(NPZ_BASES)))])
    for _ in range(draw(st.integers(0, 3))):
        key = draw(st.sampled_from(sorted(arrays) + ["junk"]))
        op = draw(st.sampled_from(["remove", "shorten", "dtype", "shape", "poison", "scalar", "names"]))
        if key not in arrays:
            arrays[key] = np.zeros(3)
            continue
        a = np.asarray(arrays[key])
        if op == "remove":
            del arrays[key]
        elif op == "shorten" and a.ndim:
            axis = draw(st.integers(0, a.ndim - 1))
            arrays[key] = np.take(a, range(draw(st.integers(0, max(a.shape[axis] - 1, 0)))), axis=axis)
        elif op == "dtype":
            arrays[key] = _astype(a, draw(st.sampled_from(_DTYPES)))
        elif op == "shape":
            shaped = [a.reshape(-1), a[None], a[..., None], a.reshape(-1)[:1].reshape(()) if a.size else a[()], a.T]
            arrays[key] = draw(st.sampled_from(shaped))
        elif op == "poison" and a.dtype.kind == "f" and a.size:
            a = a.copy()
            a.flat[draw(st.integers(0, a.size - 1))] = draw(
                st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e300, 1e7, 0.0])
            )
            arrays[key] = a
        elif op == "scalar" and key in _SCALAR_VALUES:
            arrays[key] = draw(st.sampled_from(_SCALAR_VALUES[key]))
        elif op == "names" and key in ("joint_names", "body_names"):
            names = list(a.reshape(-1))
            arrays[key] = draw(
                st.sampled_from([names[::-1], names[:-1], list(range(len(names))), names[0] if names else ""])
            )
    return arrays


def _npz_bytes(arrays: dict[str, object]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})  # object arrays are pickled
    return buf.getvalue()


@st.composite
def npz_input(draw: st.DrawFn) -> tuple[bytes, str | None]:
    """File bytes (an npz, then maybe byte edits) and the character argument."""
    data = draw(mutate_bytes(_npz_bytes(draw(npz_arrays()))))
    return data, draw(st.sampled_from([None, None, "humanoid", "laikago"]))


def _fuzz_npz(case: tuple[bytes, str | None]) -> None:
    data, character = case
    _RUNS["npz"] += 1
    path = _WORKDIR / "fuzz_clip.npz"
    path.write_bytes(data)
    check_outcome(path, character)


@pytest.mark.timeout(300)
@FAST
@given(npz_input())
def test_fuzz_npz(case):
    _fuzz_npz(case)


# ---------------------------------------------------------------------------- 10,000 per reader


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_fuzz_readers_10k():
    for reader, strategy, fuzz in (("deepmimic", deepmimic_input(), _fuzz_deepmimic), ("npz", npz_input(), _fuzz_npz)):
        _RUNS[reader] = 0
        t0 = time.perf_counter()
        SLOW(given(strategy)(fuzz))()
        print(f"{reader}: {_RUNS[reader]} inputs in {time.perf_counter() - t0:.0f} s")
        assert _RUNS[reader] >= SLOW_EXAMPLES


# ---------------------------------------------------------------------------- hand-written cases

FIX = "export the clip again (ampkit motion export) or write it with ampkit.motion.formats.npz.save_npz"


def ampkit_error(call: object) -> str:
    """The message of the ampkit error that ``call()`` raises (any other outcome fails)."""
    try:
        call()  # type: ignore[operator]
    except Exception as e:
        assert type(e).__module__ == "ampkit.errors", f"raw {type(e).__name__}: {e}"
        return str(e)
    raise AssertionError("no error raised")


@pytest.fixture(scope="module")
def laikago():
    return load_clip("laikago_walk")


def laikago_npz(tmp_path, clip, **edits):
    arrays = dict(
        fps=np.asarray(16.0),
        character=np.asarray("laikago"),
        loop=np.asarray(True),
        root_pos=clip.root_pos,
        root_rot=clip.root_rot,
        dof_pos=clip.dof_pos,
        joint_names=np.array(clip.character.skeleton().dof_joint_names),
    )
    arrays.update(edits)
    return save_npz(tmp_path / "walk.npz", **{k: v for k, v in arrays.items() if v is not None})


@pytest.mark.parametrize(
    ("edits", "expected"),
    [
        # The bug this test was written for: a raw "could not convert string to float" ValueError.
        (
            dict(fps=np.asarray("thirty")),
            f"field 'fps' holds text (dtype <U6, shape ()); expected a single real number; {FIX}",
        ),
        (
            dict(root_pos="text"),
            f"field 'root_pos' holds text (dtype <U4, shape ()); it must hold real numbers (float64); {FIX}",
        ),
        (
            dict(dof_pos=np.ones((21, 12), complex)),
            f"field 'dof_pos' holds complex numbers (dtype complex128, shape (21, 12)); it must hold real numbers "
            f"(float64); {FIX}",
        ),
        (
            dict(dof_pos=np.ones((21, 12)).astype(object)),
            "field 'dof_pos' cannot be read: pickled Python objects (Object arrays cannot be loaded when "
            f"allow_pickle=False); {FIX}",
        ),
        (
            dict(loop=np.asarray("none")),
            f"field 'loop' holds text (dtype <U4, shape ()); expected a single boolean; {FIX}",
        ),
        (dict(loop=np.asarray(2)), f"field 'loop' is 2; expected a single boolean; {FIX}"),
        (
            dict(character=np.asarray("robot")),
            "field 'character' is 'robot'; known characters: ['a1', 'humanoid', 'laikago'] "
            "(fix the field or pass the character)",
        ),
        (
            dict(fps=np.asarray(1e-9)),
            "field 'fps' is 1e-09; it must be a number of frames per second from 1e-06 to 1e+06",
        ),
        (dict(root_pos=np.zeros(())), "field 'root_pos' has shape (); expected (T, 3) for laikago"),
        (dict(dof_pos=np.ones((21, 11))), "field 'dof_pos' has shape (21, 11); expected (21, 12) for laikago"),
        (
            dict(root_pos=np.full((21, 3), 1e300)),
            "frame 0: field 'root_pos' holds 1e+300; values must be finite and within +-1e+06",
        ),
        (
            dict(dof_vel=np.full((21, 12), np.inf)),
            "frame 0: field 'dof_vel' holds inf; values must be finite and within +-1e+06",
        ),
        (
            dict(root_pos=np.zeros((0, 3)), root_rot=np.zeros((0, 4)), dof_pos=np.zeros((0, 12))),
            "field 'root_pos' holds 0 frame(s); a clip needs at least 2",
        ),
        (
            dict(joint_names=None),
            "missing field(s) ['joint_names']; an ampkit clip needs "
            "['fps', 'root_pos', 'root_rot', 'dof_pos', 'joint_names']",
        ),
    ],
)
def test_npz_errors_name_file_and_field(tmp_path, laikago, edits, expected):
    p = laikago_npz(tmp_path, laikago, **edits)
    assert ampkit_error(lambda: load_clip(p)) == f"{p}: {expected}"


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (b"", f"the file is empty, not an .npz archive; {FIX}"),
        (b"hello world", f"not an .npz (zip) archive: it starts with b'hello wo'; {FIX}"),
        (b"PK\x03\x04garbage", f"not a readable .npz file (File is not a zip file); {FIX}"),
    ],
)
def test_npz_damaged_files(tmp_path, data, expected):
    p = tmp_path / "bad.npz"
    p.write_bytes(data)
    assert ampkit_error(lambda: load_npz(p)) == f"{p}: {expected}"


def test_npz_flipped_data_byte_fails_the_crc(tmp_path, laikago):
    p = laikago_npz(tmp_path, laikago)
    data = bytearray(p.read_bytes())
    data[data.index(b"root_pos.npy") + 200] ^= 0x10  # inside root_pos's float data
    p.write_bytes(bytes(data))
    assert ampkit_error(lambda: load_clip(p)).startswith(
        f"{p}: field 'root_pos' cannot be read: damaged data (Bad CRC-32"
    )


def test_unknown_character_argument(tmp_path):
    assert ampkit_error(lambda: load_clip("laikago_walk", "robot")).endswith(
        "laikago_walk: character 'robot' is unknown; pass one of ['a1', 'humanoid', 'laikago']"
    )


# ---------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("name", ["humanoid3d_walk", "humanoid3d_backflip", "laikago_walk"])
def test_load_save_load_round_trip(tmp_path, name):
    src = load_clip(name)
    np.testing.assert_allclose(src.frame_dt, src.frame_dt[0], atol=1e-12)  # uniform: an fps says it all
    skel = src.character.skeleton()
    p = save_npz(
        tmp_path / f"{name}.npz",
        fps=np.asarray(1.0 / src.frame_dt[0]),
        character=np.asarray(src.character.name),
        loop=np.asarray(src.loop),
        root_pos=src.root_pos,
        root_rot=src.root_rot,
        dof_pos=src.dof_pos,
        joint_names=np.array(skel.dof_joint_names),
    )
    back = load_clip(p)
    assert_sound(back)
    assert back.character is src.character and back.loop == src.loop and back.num_frames == src.num_frames
    for field in ("frame_dt", "root_pos", "root_rot", "dof_pos"):
        np.testing.assert_allclose(getattr(back, field), getattr(src, field), atol=1e-6, rtol=0, err_msg=field)
    again = load_npz(save_npz(tmp_path / "again.npz", **dict(np.load(p))))  # npz -> npz is exact
    for field in ("frame_dt", "root_pos", "root_rot", "dof_pos"):
        np.testing.assert_array_equal(getattr(again, field), getattr(back, field))
