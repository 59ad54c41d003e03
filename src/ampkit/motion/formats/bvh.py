"""BVH (Biovision Hierarchy) files: a reader and a writer of the format itself, with its FK.

A file holds a ``HIERARCHY`` of joints (each an ``OFFSET`` from its parent and a list of
``CHANNELS``; a leaf may end in an ``End Site``), then a ``MOTION`` block: ``Frames: N``,
``Frame Time: dt`` and N lines of channel values in the order that the hierarchy declares
them, angles in degrees. The conventions are the de-facto ones (Blender's, MotionBuilder's):

- A joint's rotation channels compose in the order listed: ``Zrotation Xrotation Yrotation``
  is ``R = Rz(a) Rx(b) Ry(c)`` acting on column vectors (intrinsic Euler angles). Any order
  and any subset of the three axes is read.
- At rest (all channels 0) every joint frame is aligned with the file's world axes. A joint's
  world rotation is ``G_j = G_parent L_j`` and its world position ``p_j = p_parent + G_parent t_j``.
- ``t_j`` is the ``OFFSET``; a joint with position channels takes their values in its place
  on the axes they list (the root's are its position in the world).
- Lengths are in the file's unit, which the format does not store (usually centimetres),
  and the world is usually y-up. Mapping onto a character in ampkit's z-up metres is
  :mod:`ampkit.motion.skeleton_map`'s job; this module knows nothing about characters.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ampkit import rotations as R
from ampkit.atomic import atomic_write
from ampkit.errors import MotionDataError
from ampkit.rotations import euler_to_quat

#: Channel names by their lower-case spelling (files vary in case).
CHANNELS = {f"{a}{k}".lower(): f"{a}{k}" for k in ("position", "rotation") for a in "XYZ"}
_AXIS = {"X": 0, "Y": 1, "Z": 2}
#: Deepest accepted nesting of joints (the reader recurses once per level).
MAX_DEPTH = 200
#: Largest magnitude of an OFFSET or channel value (file units or degrees); like the clip readers'
#: bound, no capture comes near it, and it keeps the file's own forward kinematics finite.
MAX_ABS_VALUE = 1e6
#: Frame rates (Hz) that a ``Frame Time`` of two significant digits snaps to (see :func:`_snap`).
CAPTURE_RATES = (24, 25, 30, 48, 50, 60, 90, 100, 120, 240)

#: Accepted ``Frame Time`` range in seconds: the clip readers' (1 MHz to one frame per 11.6 days).
MIN_FRAME_TIME, MAX_FRAME_TIME = 1e-6, 1e6
#: A count (``Frames``, ``CHANNELS``): ASCII digits only (``str.isdigit`` also takes '²', which ``int`` refuses).
_COUNT = re.compile(r"[0-9]{1,9}")


@dataclass(frozen=True)
class BVHJoint:
    """One ``ROOT`` or ``JOINT`` of a hierarchy."""

    name: str
    """The joint (bone) name."""
    parent: int
    """Index of the parent joint (``-1`` for the root)."""
    offset: np.ndarray
    """``[3]`` rest translation from the parent, in the file's unit and axes."""
    channels: tuple[str, ...]
    """Channel names in file order, e.g. ``("Xposition", ..., "Zrotation", "Xrotation", "Yrotation")``."""
    line: int = 0
    """Line of the file that declares it (0 when built in code)."""

    @property
    def rotation_order(self) -> str:
        """Axes of the rotation channels in the order they compose, e.g. ``"ZXY"``."""
        return "".join(c[0] for c in self.channels if c.endswith("rotation"))

    @property
    def position_axes(self) -> str:
        """Axes of the position channels, e.g. ``"XYZ"`` (empty for most non-root joints)."""
        return "".join(c[0] for c in self.channels if c.endswith("position"))


@dataclass(frozen=True)
class BVHEndSite:
    """An ``End Site``: a leaf point with an offset and no channels."""

    parent: int
    """Index of the joint it ends."""
    offset: np.ndarray
    """``[3]`` translation from that joint, in the file's unit and axes."""


@dataclass(frozen=True)
class BVHMotion:
    """A parsed BVH file: joints in file (depth-first) order and the raw channel values."""

    joints: tuple[BVHJoint, ...]
    """Joints, parents before children, in the order of their channel columns."""
    end_sites: tuple[BVHEndSite, ...]
    """End sites."""
    frame_time: float
    """Seconds between frames (> 0)."""
    frames: np.ndarray
    """``[T, C]`` channel values per frame (degrees for rotations, the file's unit for positions)."""
    source: str = "<memory>"
    """Where it came from (a path), for messages."""

    def __post_init__(self) -> None:
        c = sum(len(j.channels) for j in self.joints)
        if self.frames.ndim != 2 or self.frames.shape[1] != c or not self.joints:
            raise MotionDataError(f"{self.source}: frames have shape {self.frames.shape}; the joints declare {c}")
        if not (np.isfinite(self.frame_time) and self.frame_time > 0):
            raise MotionDataError(f"{self.source}: field 'Frame Time' is {self.frame_time}; it must be > 0")

    @property
    def num_frames(self) -> int:
        """Number of frames."""
        return int(self.frames.shape[0])

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in file order."""
        return tuple(j.name for j in self.joints)

    @property
    def channel_starts(self) -> tuple[int, ...]:
        """Column of each joint's first channel."""
        return tuple(int(x) for x in np.cumsum([0] + [len(j.channels) for j in self.joints])[:-1])

    def channel_label(self, column: int) -> str:
        """``"joint 'Hips' channel Zrotation"`` for a column of :attr:`frames`."""
        for j, start in zip(self.joints, self.channel_starts, strict=True):
            if start <= column < start + len(j.channels):
                return f"joint {j.name!r} channel {j.channels[column - start]}"
        raise IndexError(column)


def local_rotations(m: BVHMotion) -> np.ndarray:
    """``[T, J, 4]`` each joint's rotation relative to its parent, from its rotation channels."""
    out = np.zeros((m.num_frames, len(m.joints), 4))
    for n, (j, start) in enumerate(zip(m.joints, m.channel_starts, strict=True)):
        cols = [start + k for k, c in enumerate(j.channels) if c.endswith("rotation")]
        out[:, n] = euler_to_quat(np.deg2rad(m.frames[:, cols]), j.rotation_order)
    return out


def local_translations(m: BVHMotion) -> np.ndarray:
    """``[T, J, 3]`` each joint's translation from its parent: the OFFSET, or its position channels."""
    out = np.broadcast_to(np.stack([j.offset for j in m.joints]), (m.num_frames, len(m.joints), 3)).copy()
    for n, (j, start) in enumerate(zip(m.joints, m.channel_starts, strict=True)):
        for k, c in enumerate(j.channels):
            if c.endswith("position"):
                out[:, n, _AXIS[c[0]]] = m.frames[:, start + k]
    return out


def forward_kinematics(
    m: BVHMotion, translations: np.ndarray | None = None, rotations: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World poses of every joint and end site, in the file's unit and axes.

    Args:
        m: the motion (its hierarchy, and its frames unless both arrays are given).
        translations: ``[T, J, 3]`` local translations; default :func:`local_translations`.
        rotations: ``[T, J, 4]`` local rotations; default :func:`local_rotations`.

    Returns:
        ``(joint_pos [T, J, 3], joint_rot [T, J, 4], end_site_pos [T, E, 3])``.
    """
    t = local_translations(m) if translations is None else translations
    q = local_rotations(m) if rotations is None else rotations
    pos, rot = np.zeros_like(t), np.zeros_like(q)
    for n, j in enumerate(m.joints):
        if j.parent < 0:
            pos[:, n], rot[:, n] = t[:, n], q[:, n]
        else:
            pos[:, n] = pos[:, j.parent] + R.quat_rotate(rot[:, j.parent], t[:, n])
            rot[:, n] = R.quat_mul(rot[:, j.parent], q[:, n])
    ends = np.zeros((t.shape[0], len(m.end_sites), 3))
    for n, s in enumerate(m.end_sites):
        ends[:, n] = pos[:, s.parent] + R.quat_rotate(rot[:, s.parent], np.broadcast_to(s.offset, (t.shape[0], 3)))
    return pos, rot, ends


def rest_positions(m: BVHMotion) -> np.ndarray:
    """``[J + E, 3]`` positions of joints, then end sites, at rest (offsets only, root at its OFFSET)."""
    identity = np.tile([1.0, 0.0, 0.0, 0.0], (1, len(m.joints), 1))
    pos, _, ends = forward_kinematics(m, np.stack([j.offset for j in m.joints])[None], identity)
    return np.concatenate((pos[0], ends[0]))


# ---------------------------------------------------------------- reading


class _Tokens:
    """Hierarchy tokens with their line numbers."""

    def __init__(self, items: list[tuple[str, int]], source: str, end_line: int) -> None:
        self.items, self.i, self.source, self.end_line = items, 0, source, end_line

    def error(self, msg: str, line: int | None = None) -> MotionDataError:
        return MotionDataError(f"{self.source}: line {self.line if line is None else line}: {msg}")

    @property
    def line(self) -> int:
        return self.items[self.i][1] if self.i < len(self.items) else self.end_line

    def peek(self) -> str | None:
        return self.items[self.i][0] if self.i < len(self.items) else None

    def take(self, what: str) -> str:
        tok = self.peek()
        if tok is None:
            raise self.error(f"the HIERARCHY ends where {what} was expected (is the file cut short?)")
        self.i += 1
        return tok

    def expect(self, word: str, what: str) -> None:
        line = self.line
        tok = self.take(what)
        if tok != word:
            raise self.error(f"expected {word!r} ({what}), got {tok!r}", line)

    def rest_of_line(self) -> list[str]:
        line = self.line
        out = []
        while self.i < len(self.items) and self.items[self.i][1] == line and self.items[self.i][0] != "{":
            out.append(self.items[self.i][0])
            self.i += 1
        return out

    def numbers(self, n: int, what: str) -> np.ndarray:
        line = self.line
        vals = [self.take(what) for _ in range(n)]
        try:
            arr = np.array([float(v) for v in vals])
        except ValueError:
            raise self.error(f"{what} needs {n} numbers, got {' '.join(vals)!r}", line) from None
        if not np.isfinite(arr).all():
            raise self.error(f"{what} is not finite ({' '.join(vals)})", line)
        if (np.abs(arr) > MAX_ABS_VALUE).any():
            raise self.error(f"{what} ({' '.join(vals)}) is beyond +-{MAX_ABS_VALUE:g} file units", line)
        return arr


def _parse_joint(tk: _Tokens, parent: int, joints: list[BVHJoint], ends: list[BVHEndSite], depth: int = 0) -> None:
    """Parse ``NAME { OFFSET .. CHANNELS .. children }`` after its ROOT/JOINT keyword."""
    line = tk.line
    if depth > MAX_DEPTH:
        raise tk.error(f"joints nest deeper than {MAX_DEPTH} levels; no skeleton does (is a '}}' missing?)")
    name = " ".join(tk.rest_of_line())
    if not name:
        raise tk.error("a ROOT or JOINT needs a name", line)
    first = next((j.line for j in joints if j.name == name), None)
    if first is not None:
        raise tk.error(f"joint name {name!r} is declared twice (first on line {first})", line)
    tk.expect("{", f"the block of joint {name!r}")
    tk.expect("OFFSET", f"OFFSET of joint {name!r}")
    offset = tk.numbers(3, f"OFFSET of joint {name!r}")
    ch_line = tk.line
    tk.expect("CHANNELS", f"CHANNELS of joint {name!r}")
    count = tk.take(f"the channel count of joint {name!r}")
    if not _COUNT.fullmatch(count):
        raise tk.error(f"CHANNELS of joint {name!r}: the count must be a whole number, got {count!r:.40}", ch_line)
    channels: list[str] = []
    for _ in range(int(count)):
        tok = tk.peek()
        if tok is None or tk.line != ch_line:
            raise tk.error(f"CHANNELS of joint {name!r} declares {count} channels but lists {len(channels)}", ch_line)
        tk.take("a channel")
        if tok.lower() not in CHANNELS:
            known = ", ".join(CHANNELS.values())
            raise tk.error(f"CHANNELS of joint {name!r}: unknown channel {tok!r}; expected one of {known}", ch_line)
        if CHANNELS[tok.lower()] in channels:
            raise tk.error(f"CHANNELS of joint {name!r} lists {tok!r} twice", ch_line)
        channels.append(CHANNELS[tok.lower()])
    if tk.peek() is not None and tk.line == ch_line:
        raise tk.error(f"CHANNELS of joint {name!r} declares {count} channels but lists more", ch_line)
    me = len(joints)
    joints.append(BVHJoint(name, parent, offset, tuple(channels), line))
    while True:
        line = tk.line
        tok = tk.take(f"a JOINT, End Site or '}}' closing joint {name!r}")
        if tok == "}":
            return
        if tok == "JOINT":
            _parse_joint(tk, me, joints, ends, depth + 1)
        elif tok == "End":
            tk.expect("Site", "End Site")
            tk.expect("{", "the block of an End Site")
            tk.expect("OFFSET", f"OFFSET of the End Site of joint {name!r}")
            ends.append(BVHEndSite(me, tk.numbers(3, f"OFFSET of the End Site of joint {name!r}")))
            tk.expect("}", f"'}}' closing the End Site of joint {name!r}")
        else:
            raise tk.error(f"expected JOINT, End Site or '}}' in joint {name!r}, got {tok!r}", line)


def parse_bvh(text: str, source: str = "<string>") -> BVHMotion:
    """Parse the text of a BVH file (see :func:`read_bvh`)."""
    lines = text.removeprefix("\ufeff").splitlines()  # a byte-order mark, as Windows editors write
    motion_at = next((n for n, ln in enumerate(lines) if ln.split()[:1] == ["MOTION"]), None)
    if motion_at is None:
        raise MotionDataError(f"{source}: no MOTION section (a BVH file is a HIERARCHY, then MOTION and its frames)")
    items = [(tok, n + 1) for n, ln in enumerate(lines[:motion_at]) for tok in ln.split()]
    tk = _Tokens(items, source, motion_at + 1)
    tk.expect("HIERARCHY", "the start of a BVH file")
    tk.expect("ROOT", "the root joint")
    joints: list[BVHJoint] = []
    ends: list[BVHEndSite] = []
    _parse_joint(tk, -1, joints, ends)
    if tk.peek() is not None:
        raise tk.error(f"unexpected {tk.peek()!r} after the root joint's block (one ROOT per file is supported)")
    body = [(n + 1, ln.split()) for n, ln in enumerate(lines) if n > motion_at and ln.strip()]
    if not body or body[0][1][0].lower() != "frames:" or len(body[0][1]) != 2 or not _COUNT.fullmatch(body[0][1][1]):
        ln, toks = body[0] if body else (motion_at + 1, ["end of file"])
        raise MotionDataError(
            f"{source}: line {ln}: expected 'Frames: <count>' after MOTION, got {' '.join(toks)!r:.80}"
        )
    n_frames, frames_line = int(body[0][1][1]), body[0][0]
    head = body[1][1] if len(body) > 1 else []
    if len(body) < 2 or [t.lower() for t in head[:2]] != ["frame", "time:"] or len(head) != 3:
        ln = body[1][0] if len(body) > 1 else frames_line
        got = " ".join(head) if head else "end of file"
        raise MotionDataError(
            f"{source}: line {ln}: missing field 'Frame Time' (expected 'Frame Time: <seconds>'), got {got!r}"
        )
    try:
        frame_time = float(head[2])
    except ValueError:
        frame_time = float("nan")
    if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:  # NaN fails too
        raise MotionDataError(
            f"{source}: line {body[1][0]}: field 'Frame Time' is {head[2]!r}; it must be > 0 seconds, "
            f"from {MIN_FRAME_TIME:g} to {MAX_FRAME_TIME:g}"
        )
    frames = _parse_frames(body[2:], n_frames, joints, source, frames_line)
    return BVHMotion(tuple(joints), tuple(ends), _snap(frame_time, head[2]), frames, source)


def _snap(frame_time: float, literal: str) -> float:
    """``1/N`` when ``literal`` is ``1/N`` (N a whole rate) cut or rounded to its decimals, else ``frame_time``.

    Files often write ``0.008333`` (cut) or ``0.016667`` (rounded) for 120 and 60 Hz, which drift by a
    frame every few minutes; a value written to more digits (``0.00833299986``, 120.005 Hz) is kept as it
    is, and so is one with a single significant digit (``0.03`` may mean 0.03 s as well as 1/33). Two
    significant digits snap only to a common capture rate (:data:`CAPTURE_RATES`): ``0.033`` is 1/30 s, but
    ``0.12`` stays 0.12 s, not 1/8, and ``0.015`` stays 0.015 s, not 1/67.
    :func:`format_bvh` writes 17 significant digits so that its own files are never snapped. (Until
    2026-12-25 any value within a whole last decimal snapped: ``0.4`` read as 0.5 s.)
    """
    whole, _, digits = literal.partition(".")
    significant = len(digits.lstrip("0")) + len(whole.lstrip("0"))
    if not (whole.isdigit() and digits.isdigit()) or significant < 2:
        return frame_time
    rate = round(1.0 / frame_time)
    if rate <= 0 or (significant == 2 and rate not in CAPTURE_RATES):
        return frame_time
    shown, scaled = int(whole + digits), 10 ** len(digits) / rate  # the literal and 1/N in its last digit's units
    return 1.0 / rate if shown in (math.floor(scaled + 1e-9), round(scaled)) else frame_time


def _parse_frames(
    rows: list[tuple[int, list[str]]], n: int, joints: list[BVHJoint], source: str, frames_line: int
) -> np.ndarray:
    """``[n, C]`` values of the frame lines; errors name the line, the frame and the channel."""
    c = sum(len(j.channels) for j in joints)
    if n == 0:
        raise MotionDataError(f"{source}: line {frames_line}: field 'Frames' is 0; a clip needs at least one frame")
    if len(rows) < n:
        last = rows[-1][0] if rows else frames_line + 1
        raise MotionDataError(
            f"{source}: line {last}: the MOTION block ends after {len(rows)} frames, but field 'Frames' "
            f"(line {frames_line}) declares {n}: the file is truncated"
        )
    if len(rows) > n:
        raise MotionDataError(
            f"{source}: line {rows[n][0]}: frame {n} is more than field 'Frames' (line {frames_line}) declares ({n})"
        )
    for k, (ln, toks) in enumerate(rows):
        if len(toks) != c:
            raise MotionDataError(
                f"{source}: line {ln}, frame {k}: {len(toks)} values, but the HIERARCHY declares {c} channels"
            )
    motion = BVHMotion(tuple(joints), (), 1.0, np.zeros((0, c)), source)
    try:
        data = np.array([t for _, toks in rows for t in toks], dtype=np.float64).reshape(n, c)
    except ValueError:
        for k, (ln, toks) in enumerate(rows):
            for col, t in enumerate(toks):
                try:
                    float(t)
                except ValueError:
                    raise MotionDataError(
                        f"{source}: line {ln}, frame {k}: {motion.channel_label(col)} is not a number ({t!r})"
                    ) from None
        raise MotionDataError(f"{source}: line {rows[0][0]}: the frames are not numbers") from None
    bad = np.argwhere(~np.isfinite(data) | (np.abs(data) > MAX_ABS_VALUE))
    if len(bad):
        k, col = (int(x) for x in bad[0])
        what = "is not finite" if not np.isfinite(data[k, col]) else f"is beyond +-{MAX_ABS_VALUE:g}"
        raise MotionDataError(
            f"{source}: line {rows[k][0]}, frame {k}: {motion.channel_label(col)} {what} ({rows[k][1][col]:.40})"
        )
    return data


def read_bvh(path: str | Path) -> BVHMotion:
    """Read a BVH file.

    Raises:
        MotionDataError: a missing file, a malformed hierarchy (unknown channel names, a wrong
            channel count, a block cut short), a missing ``Frames`` or ``Frame Time``, a
            truncated MOTION block, a frame with the wrong number of values, a value that is not a
            finite number within +-:data:`MAX_ABS_VALUE`, or a ``Frame Time`` outside
            [:data:`MIN_FRAME_TIME`, :data:`MAX_FRAME_TIME`]. The message names the file, the line
            (and frame) and the field.
    """
    path = Path(path)
    if not path.is_file():
        raise MotionDataError(f"{path}: BVH file not found")
    try:
        text = path.read_text(encoding="utf-8")  # not the locale's: BVH files are ASCII
    except UnicodeDecodeError as e:
        raise MotionDataError(f"{path}: not a text file ({e}); a BVH file is text") from e
    return parse_bvh(text, str(path))


# ---------------------------------------------------------------- writing


def format_bvh(m: BVHMotion, decimals: int = 6) -> str:
    """The text of a BVH file; joints must be in depth-first order (as :func:`parse_bvh` gives them)."""
    children: dict[int, list[int]] = {n: [] for n in range(-1, len(m.joints))}
    for n, j in enumerate(m.joints):
        children[j.parent].append(n)
    out = ["HIERARCHY"]
    order: list[int] = []

    def num(v: np.ndarray) -> str:
        return " ".join(f"{x:.{decimals}f}" for x in np.round(v, decimals) + 0.0)  # + 0.0: no "-0.000000"

    def write(n: int, depth: int) -> None:
        j, pad = m.joints[n], "\t" * depth
        order.append(n)
        out.extend(
            [f"{pad}{'ROOT' if j.parent < 0 else 'JOINT'} {j.name}", f"{pad}{{", f"{pad}\tOFFSET {num(j.offset)}"]
        )
        out.append(f"{pad}\tCHANNELS {len(j.channels)} {' '.join(j.channels)}".rstrip())
        for c in children[n]:
            write(c, depth + 1)
        for s in m.end_sites:
            if s.parent == n:
                out.extend([f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET {num(s.offset)}", f"{pad}\t}}"])
        out.append(f"{pad}}}")

    if children[-1] != [0]:
        raise ValueError("a BVH file has exactly one root, and it is joint 0")
    write(0, 0)
    if order != list(range(len(m.joints))):
        raise ValueError("joints must be in depth-first order so that channel columns follow the nesting")
    out += ["MOTION", f"Frames: {m.num_frames}", f"Frame Time: {m.frame_time:.17g}"]
    out += [num(row) for row in m.frames]
    return "\n".join(out) + "\n"


def write_bvh(path: str | Path, m: BVHMotion, decimals: int = 6) -> Path:
    """Write ``m`` as a BVH file atomically (:func:`ampkit.atomic.atomic_write`); values at ``decimals`` places."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = format_bvh(m, decimals)
    atomic_write(path, lambda tmp: Path(tmp).write_text(text), then="write it again")
    return path
