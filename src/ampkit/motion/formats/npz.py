"""ampkit's own interchange format: one ``.npz`` per clip, sampled at a fixed frame rate.

Keys: ``fps``, ``character``, ``loop``, ``body_names``, ``body_pos [T, nbody, 3]``,
``body_rot [T, nbody, 4]``, ``root_pos [T, 3]``, ``root_rot [T, 4]``, ``root_lin_vel [T, 3]``,
``root_ang_vel [T, 3]``, ``joint_names``, ``dof_pos [T, ndof]``, ``dof_vel [T, ndof]``.
World frame, z-up, metres, (w, x, y, z). ``body_*`` are derived (FK) and kept for other tools.
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

import numpy as np

from ampkit.atomic import atomic_write
from ampkit.characters import CHARACTERS, CharacterSpec, get_character
from ampkit.characters.spec_file import is_character_file
from ampkit.errors import ConfigError, MotionDataError
from ampkit.motion.clip import MAX_ABS_VALUE, MIN_FRAME_DT, MotionClip, check_clip, is_file

_REQUIRED = ("fps", "root_pos", "root_rot", "dof_pos", "joint_names")


def save_npz(path: str | Path, **arrays: np.ndarray | float | str | list[str]) -> Path:
    """Write ``arrays`` atomically (:func:`ampkit.atomic.atomic_write`).

    A crash or a full disk never leaves half a file, and a failed write is a one-line error naming the file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:  # a file object: numpy adds no ``.npz`` to the temporary name
            np.savez(f, **{k: np.asarray(v) for k, v in arrays.items()})  # type: ignore[arg-type]

    atomic_write(path, write, then="write it again")
    return path


#: What a damaged archive raises while numpy and zipfile read it: bad zip structure or CRC
#: (BadZipFile), a bad .npy header or pickled objects (ValueError), short data (EOFError, OSError),
#: odd zip flags (NotImplementedError: compression, RuntimeError: encryption), bad deflate data
#: (zlib.error), a header asking for more memory than there is (MemoryError).
_READ_ERRORS = (
    zipfile.BadZipFile,
    ValueError,
    EOFError,
    OSError,
    NotImplementedError,
    RuntimeError,
    zlib.error,
    MemoryError,
)
_FIX = "export the clip again (ampkit motion export) or write it with ampkit.motion.formats.npz.save_npz"


def _read_archive(path: Path) -> dict[str, np.ndarray]:
    """Every member of the archive, read eagerly, so that no read error escapes later."""
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError as e:
        raise MotionDataError(f"{path}: cannot read the clip file ({e.strerror})") from e
    if not head:
        raise MotionDataError(f"{path}: the file is empty, not an .npz archive; {_FIX}")
    if not head.startswith((b"PK\x03\x04", b"PK\x05\x06", b"\x93NUMPY")):
        raise MotionDataError(f"{path}: not an .npz (zip) archive: it starts with {head!r}; {_FIX}")
    try:
        z = np.load(path, allow_pickle=False)
    except _READ_ERRORS as e:
        raise MotionDataError(f"{path}: not a readable .npz file ({e}); {_FIX}") from e
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise MotionDataError(f"{path}: holds one bare .npy array, not an .npz archive of named fields; {_FIX}")
    out: dict[str, np.ndarray] = {}
    with z:
        for key in z.files:
            try:
                a = z[key]
            except _READ_ERRORS as e:
                what = "pickled Python objects" if "allow_pickle" in str(e) else "damaged data"
                raise MotionDataError(f"{path}: field {key!r} cannot be read: {what} ({e}); {_FIX}") from e
            if isinstance(a, np.ndarray):  # a member that is not .npy comes back as bytes: not a field
                out[key] = a
    return out


def _holds(a: np.ndarray) -> str:
    """What an array holds, in words, for error messages."""
    words = {"U": "text", "S": "bytes", "c": "complex numbers", "b": "booleans", "f": "floats", "i": "integers"}
    return f"{words.get(a.dtype.kind, 'non-numbers')} (dtype {a.dtype}, shape {a.shape})"


def _numbers(path: Path, key: str, a: np.ndarray, shape: tuple[int | None, ...], who: str) -> np.ndarray:
    """Field ``key`` as float64 of ``shape`` (None: any length) for character ``who``, finite and in range."""
    if a.dtype.kind not in "iuf":
        raise MotionDataError(f"{path}: field {key!r} holds {_holds(a)}; it must hold real numbers (float64); {_FIX}")
    if a.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, a.shape, strict=True)):
        want = "(" + ", ".join("T" if n is None else str(n) for n in shape) + ")"
        raise MotionDataError(f"{path}: field {key!r} has shape {a.shape}; expected {want} for {who}")
    a = a.astype(np.float64)
    bad = ~np.isfinite(a) | (np.abs(a) > MAX_ABS_VALUE)
    if bad.any():
        idx = tuple(np.argwhere(bad)[0])
        where = f"frame {idx[0]}: " if a.ndim > 1 else ""
        raise MotionDataError(
            f"{path}: {where}field {key!r} holds {a[idx]}; values must be finite and within +-{MAX_ABS_VALUE:g}"
        )
    return a


_KIND_WORDS = {"iuf": "real number", "U": "string", "bi": "boolean"}


def _scalar(path: Path, z: dict[str, np.ndarray], key: str, kinds: str) -> object:
    """Field ``key`` as one Python value whose dtype kind is in ``kinds`` (a key of ``_KIND_WORDS``)."""
    a = z[key]
    if a.size != 1 or a.dtype.kind not in kinds:
        raise MotionDataError(
            f"{path}: field {key!r} holds {_holds(a)}; expected a single {_KIND_WORDS[kinds]}; {_FIX}"
        )
    return a.reshape(()).item()


def load_npz(path: str | Path, character: CharacterSpec | None = None) -> MotionClip:
    """Read an ampkit ``.npz`` clip.

    Raises:
        MotionDataError: missing or damaged file, a missing field, a field of the wrong type or
            shape, NaN/inf or values beyond :data:`~ampkit.motion.clip.MAX_ABS_VALUE`, an fps
            outside ``[1 / MAX_ABS_VALUE, 1 / MIN_FRAME_DT]``, an unknown character, or joint names that do not
            match the character. The message names the file and the field (and the frame).
    """
    path = Path(path)
    if not is_file(path):
        raise MotionDataError(f"{path}: clip file not found")
    z = _read_archive(path)
    missing = [k for k in _REQUIRED if k not in z]
    if missing:
        raise MotionDataError(f"{path}: missing field(s) {missing}; an ampkit clip needs {list(_REQUIRED)}")
    if character is None:
        name = _scalar(path, z, "character", "U") if "character" in z else "humanoid"
        if is_character_file(str(name)):  # a robot from a TOML file: read it again
            try:
                character = get_character(str(name))
            except ConfigError as e:
                raise MotionDataError(
                    f"{path}: field 'character': {e}; the clip names its robot by that file: put the file back "
                    "there, or pass the character"
                ) from None
        elif name not in CHARACTERS:
            raise MotionDataError(
                f"{path}: field 'character' is {str(name)[:40]!r}; known characters: {sorted(CHARACTERS)} "
                "(fix the field or pass the character)"
            )
        else:
            character = CHARACTERS[str(name)]
    skel = character.skeleton()
    fps = float(_scalar(path, z, "fps", "iuf"))  # type: ignore[arg-type]
    if not np.isfinite(fps) or not 1.0 / MAX_ABS_VALUE <= fps <= 1.0 / MIN_FRAME_DT:
        raise MotionDataError(
            f"{path}: field 'fps' is {fps}; it must be a number of frames per second "
            f"from {1.0 / MAX_ABS_VALUE:g} to {1.0 / MIN_FRAME_DT:g}"
        )
    per_frame = [k for k in ("root_pos", "root_rot", "dof_pos", "root_lin_vel", "root_ang_vel", "dof_vel") if k in z]
    counts = {k: int(np.shape(z[k])[0]) for k in per_frame if np.ndim(z[k])}  # a scalar: its shape error below
    if len(set(counts.values())) > 1:  # name the field that is out of step, not whichever is compared second
        most = max(set(counts.values()), key=list(counts.values()).count)
        odd = [k for k, n in counts.items() if n != most]
        listing = ", ".join(f"{k} {n}" for k, n in counts.items())
        verb = "is" if len(odd) == 1 else "are"
        raise MotionDataError(
            f"{path}: the per-frame fields disagree on the number of frames ({listing}): "
            f"{', '.join(odd)} {verb} out of step with the others' {most}"
        )
    root_pos = _numbers(path, "root_pos", z["root_pos"], (None, 3), character.name)
    t = int(root_pos.shape[0])
    shapes = {"root_rot": (t, 4), "dof_pos": (t, skel.num_dof)}
    for opt, shp in (("root_lin_vel", (t, 3)), ("root_ang_vel", (t, 3)), ("dof_vel", (t, skel.num_dof))):
        if opt in z:
            shapes[opt] = shp
    arrays = {"root_pos": root_pos}
    arrays.update({key: _numbers(path, key, z[key], shp, character.name) for key, shp in shapes.items()})
    names_a = z["joint_names"]
    want = skel.dof_joint_names
    if names_a.dtype.kind != "U" or names_a.shape != (len(want),) or tuple(names_a.tolist()) != want:
        shown = tuple(names_a.tolist()) if names_a.dtype.kind == "U" and names_a.ndim == 1 else _holds(names_a)
        raise MotionDataError(f"{path}: field 'joint_names' {shown} does not match {character.name}'s {want}")
    loop = _scalar(path, z, "loop", "bi") if "loop" in z else False
    if loop not in (0, 1):
        raise MotionDataError(f"{path}: field 'loop' is {loop}; expected a single boolean; {_FIX}")
    if t < 2:
        raise MotionDataError(f"{path}: field 'root_pos' holds {t} frame(s); a clip needs at least 2")
    norms = np.linalg.norm(arrays["root_rot"], axis=-1)
    if (np.abs(norms - 1) > 0.02).any():
        i = int(np.argmax(np.abs(norms - 1) > 0.02))
        raise MotionDataError(
            f"{path}: frame {i}: field 'root_rot' has norm {norms[i]:.4f}; expected a unit quaternion"
        )
    return check_clip(
        MotionClip(
            name=path.stem,
            source=str(path),
            character=character,
            loop=bool(loop),
            frame_dt=np.full(t - 1, 1.0 / fps),
            root_pos=arrays["root_pos"],
            root_rot=arrays["root_rot"] / norms[:, None],
            dof_pos=arrays["dof_pos"],
            root_lin_vel=arrays.get("root_lin_vel"),
            root_ang_vel=arrays.get("root_ang_vel"),
            dof_vel=arrays.get("dof_vel"),
        )
    )
