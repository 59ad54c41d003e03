"""Property-based fuzzing of the motion_imitation dog-clip reader (issue 18), as for the other readers.

Inputs are a real clip's text (``dog_trot`` from the archive when it is there, else a synthetic
clip of the same layout: 19 numbers a frame) with JSON-level edits (keys dropped or renamed,
values of the wrong type, odd numbers in frames, frames shortened or lengthened) and byte-level
edits (truncation, flipped and inserted bytes, non-UTF-8). Each input must end in a sound clip
(:func:`test_fuzz_readers.assert_sound`) or in an ampkit error naming the source and what is wrong.
300 inputs in the default suite, 10,000 in the slow test.
"""

from __future__ import annotations

import json
import re
import time

import pytest
from fuzz_settings import FAST, SLOW, SLOW_EXAMPLES
from hypothesis import event, given
from hypothesis import strategies as st
from test_fuzz_readers import assert_sound, mutate_bytes

from ampkit.motion.formats import dog_json

SOURCE = "archive.tar.gz/motion_imitation/data/motions/dog_fuzz.txt"
_NAMES_WHAT = re.compile(r"field|frame \d|line \d|JSON|UTF-8|empty")


def _base_doc() -> dict:
    names, _ = dog_json.available_clips()
    if "dog_trot" in names:
        doc = json.loads(dog_json.archive_clips()["dog_trot"][1])
    else:  # the same layout: root position, root quaternion (x, y, z, w), 12 joint angles
        frame = [0.0, 0.0, 0.43, 0.5, 0.5, 0.5, 0.5] + [0.0, 0.7, -1.2] * 4
        doc = {"LoopMode": "Wrap", "FrameDuration": 0.01667, "EnableCycleOffsetPosition": True,
               "Frames": [[frame[0] + 0.01 * i, *frame[1:]] for i in range(8)]}  # fmt: skip
    doc["Frames"] = doc["Frames"][:8]
    return doc


BASE = _base_doc()
_ODD = st.sampled_from([float("nan"), float("inf"), -float("inf"), 0.0, -1.0, 1e308, 5e-324, 1e7, "x", None, [], {}])


@st.composite
def doc_edits(draw: st.DrawFn) -> bytes:
    """The base clip with 0-3 JSON-level edits, serialised (sometimes with byte edits after)."""
    doc = json.loads(json.dumps(BASE))
    for _ in range(draw(st.integers(0, 3))):
        op = draw(st.sampled_from(["drop_key", "key_value", "frame_value", "frame_len", "frames_count", "frames_type"]))
        keys = sorted(doc) if isinstance(doc, dict) else []
        if op == "drop_key" and keys:
            doc.pop(draw(st.sampled_from(keys)))
        elif op == "key_value" and keys:
            doc[draw(st.sampled_from(keys))] = draw(_ODD | st.floats(allow_subnormal=False) | st.text(max_size=5))
        elif op == "frame_value" and isinstance(doc.get("Frames"), list) and doc["Frames"]:
            f = doc["Frames"][draw(st.integers(0, len(doc["Frames"]) - 1))]
            if isinstance(f, list) and f:
                f[draw(st.integers(0, len(f) - 1))] = draw(_ODD)
        elif op == "frame_len" and isinstance(doc.get("Frames"), list) and doc["Frames"]:
            i = draw(st.integers(0, len(doc["Frames"]) - 1))
            if isinstance(doc["Frames"][i], list):
                doc["Frames"][i] = doc["Frames"][i][: draw(st.integers(0, 25))] + [0.0] * draw(st.integers(0, 2))
        elif op == "frames_count" and isinstance(doc.get("Frames"), list):
            doc["Frames"] = doc["Frames"][: draw(st.integers(0, 3))]
        elif op == "frames_type":
            doc["Frames"] = draw(_ODD)
    raw = json.dumps(doc, allow_nan=True).encode()
    return draw(mutate_bytes(raw)) if draw(st.booleans()) else raw


def check(raw: bytes) -> None:
    """A sound clip, or an ampkit error that names the source and what is wrong."""
    try:
        clip = dog_json.parse_dog_clip(raw, "dog_fuzz", SOURCE)
    except Exception as e:
        if type(e).__module__ != "ampkit.errors":
            raise AssertionError(f"raw {type(e).__name__}: {e}") from e
        msg = str(e)
        assert msg.startswith(SOURCE), msg
        assert _NAMES_WHAT.search(msg[len(SOURCE) :]), msg
        event(f"{type(e).__name__}: {msg[len(SOURCE) + 2 :][:28]}")
        return
    assert_sound(clip)
    event("loaded")


_RUNS = {"n": 0}


def _fuzz(raw: bytes) -> None:
    _RUNS["n"] += 1
    check(raw)


@pytest.mark.timeout(300)
@FAST
@given(doc_edits())
def test_fuzz_dog_clip_reader(raw):
    check(raw)


def test_the_unedited_base_loads():
    assert dog_json.parse_dog_clip(json.dumps(BASE).encode(), "dog_fuzz", SOURCE).num_frames == 8


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_fuzz_dog_clip_reader_10k():
    t0 = time.perf_counter()
    SLOW(given(doc_edits())(_fuzz))()
    print(f"dog clips: {_RUNS['n']} inputs in {time.perf_counter() - t0:.0f} s")
    assert _RUNS["n"] >= SLOW_EXAMPLES
