"""The bugs that the BVH fuzzer (test_fuzz_bvh.py, issue 18) found, each pinned by the exact error it now gives."""

from __future__ import annotations

from pathlib import Path

import pytest
from bvh_samples import TINY

from ampkit.errors import MotionDataError
from ampkit.motion.formats import bvh


def read_error(tmp_path: Path, text: str) -> str:
    """The message of the MotionDataError that reading ``text`` raises (after the file name)."""
    p = tmp_path / "bad.bvh"
    p.write_text(text)
    with pytest.raises(MotionDataError) as e:
        bvh.read_bvh(p)
    assert type(e.value) is MotionDataError and str(e.value).startswith(f"{p}: ")
    return str(e.value)[len(str(p)) + 2 :]


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        # Bug 1: str.isdigit() takes superscripts, which int() refuses: a raw "invalid literal for int()" ValueError.
        (("Frames: 4", "Frames: \u00b2"), "line 17: expected 'Frames: <count>' after MOTION, got 'Frames: \u00b2'"),
        (
            ("CHANNELS 3 Zrotation", "CHANNELS \u00b3 Zrotation"),
            "line 9: CHANNELS of joint 'Chest': the count must be a whole number, got '\u00b3'",
        ),
        # Bug 2: a count of more than 4300 digits: a raw "Exceeds the limit (4300 digits)" ValueError.
        (("Frames: 4", "Frames: 1" + "0" * 5000), "line 17: expected 'Frames: <count>' after MOTION, got 'Frames: 100"),
        (("CHANNELS 3 Z", "CHANNELS 3" + "0" * 5000 + " Z"), "line 9: CHANNELS of joint 'Chest': the count must be"),
        # Bug 3: a subnormal frame time: 1 / 5e-324 is inf, and round(inf) a raw OverflowError in the 1/N snap.
        (
            ("Frame Time: 0.5", "Frame Time: 5e-324"),
            "line 18: field 'Frame Time' is '5e-324'; it must be > 0 seconds, from 1e-06 to 1e+06",
        ),
        (("Frame Time: 0.5", "Frame Time: 1e7"), "line 18: field 'Frame Time' is '1e7'; it must be > 0 seconds"),
        # Bug 4: values near the float limit loaded, and the file's own forward kinematics overflowed to inf.
        (
            ("1 2 3  90 0 0", "1e308 2 3  90 0 0"),
            "line 20, frame 1: joint 'Hips' channel Xposition is beyond +-1e+06 (1e308)",
        ),
        (("OFFSET 0 10 0", "OFFSET 0 1e300 0"), "line 8: OFFSET of joint 'Chest' (0 1e300 0) is beyond +-1e+06"),
    ],
)
def test_bugs_found_by_the_fuzzer(tmp_path, edit, expected):
    assert edit[0] in TINY
    assert read_error(tmp_path, TINY.replace(*edit, 1)).startswith(expected)


def test_a_byte_order_mark_is_read(tmp_path):
    """Bug 5: a UTF-8 byte-order mark (Windows editors write one) was refused as "expected 'HIERARCHY'"."""
    p = tmp_path / "bom.bvh"
    p.write_bytes(b"\xef\xbb\xbf" + TINY.encode())
    assert bvh.read_bvh(p).joint_names == ("Hips", "Chest")


def test_non_utf8_and_empty_files(tmp_path):
    assert read_error(tmp_path, "").startswith("no MOTION section")
    p = tmp_path / "latin1.bvh"
    p.write_bytes(TINY.replace("Chest", "T\u00eate").encode("latin-1"))
    with pytest.raises(MotionDataError, match=r"latin1\.bvh: not a text file \('utf-8' codec can't decode"):
        bvh.read_bvh(p)
