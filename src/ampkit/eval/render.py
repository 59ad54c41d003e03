"""Offscreen MuJoCo videos of motion: a clip alone, or a policy beside its reference.

Rendering is kinematic: each frame sets ``qpos`` (from a :class:`BodyState` through
:class:`ampkit.sim.StateMap`), runs ``mj_kinematics`` and draws the character's collision
shapes on a checkered floor. A second character (the reference) is drawn into the same scene
with ``mjv_addGeoms``, translucent and shifted along the camera's horizontal axis, so it
appears beside the first whatever the camera angle (``layout="overlay"``); or the two are
drawn as two panels of one frame, each with its own camera (``layout="split"``).

The camera follows the first character (the policy): it looks at a moving average of its root
and, with ``follow_heading``, turns with a moving average of its heading. In the overlay the
reference is re-anchored beside the policy (:mod:`ampkit.eval.anchor`) at each cycle of its
clip or at every frame, so heading and speed drift do not carry it out of the picture.

OpenGL runs headless through Mesa: EGL by default, OSMesa where EGL is missing; the backend
is chosen through ``MUJOCO_GL`` before MuJoCo's GL modules load (see :func:`choose_backend`).
Videos are written as ``.mp4`` (H.264 through the encoder inside the PyAV wheel) or ``.gif``
(Pillow), with the first frames optionally saved as PNGs.
"""

from __future__ import annotations

import ctypes.util
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ampkit.characters.spec import CharacterSpec
from ampkit.errors import ConfigError
from ampkit.eval.anchor import ANCHORS, anchor_frames, facing_yaw, reanchor_qpos
from ampkit.eval.video import write_video
from ampkit.state import BodyState

BACKENDS = ("egl", "osmesa")
LAYOUTS = ("overlay", "split")
_LIBRARIES = {"egl": "EGL", "osmesa": "OSMesa"}
_PACKAGES = {"egl": "apt-get install libegl1", "osmesa": "apt-get install libosmesa6"}
ARROW_RGBA = np.array([0.15, 0.75, 0.25, 1.0], dtype=np.float32)
"""Colour of a goal arrow (``MotionRenderer.frames(arrows=...)``)."""


class RenderError(ConfigError):
    """Offscreen OpenGL could not start (a setup problem; the CLI prints it as a one-line error)."""


def choose_backend(requested: str | None, available: Callable[[str], bool]) -> str:
    """The offscreen backend to use.

    Args:
        requested: the value of ``MUJOCO_GL`` (None or empty: not set).
        available: whether a backend's system library (``egl``: libEGL, ``osmesa``: libOSMesa) is installed.

    Returns:
        ``requested`` where it is set, else ``egl`` if available, else ``osmesa``.

    Raises:
        RenderError: ``MUJOCO_GL`` names a backend that cannot run headless or whose library is
            missing, or neither library is installed.
    """
    if requested:
        b = requested.lower()
        if b not in BACKENDS:
            raise RenderError(
                f"MUJOCO_GL={requested!r} cannot render without a display; set MUJOCO_GL=egl or MUJOCO_GL=osmesa"
            )
        if not available(b):
            other = BACKENDS[1 - BACKENDS.index(b)]
            raise RenderError(
                f"MUJOCO_GL={b} but lib{_LIBRARIES[b]} is not installed: install it ({_PACKAGES[b]}) "
                f"or set MUJOCO_GL={other}"
            )
        return b
    for b in BACKENDS:
        if available(b):
            return b
    raise RenderError(
        "no offscreen OpenGL: neither libEGL nor libOSMesa is installed. Install Mesa's EGL "
        "(apt-get install libegl1) and set MUJOCO_GL=egl, or OSMesa (apt-get install libosmesa6) and MUJOCO_GL=osmesa"
    )


def _gl_context_class() -> tuple[str, Any]:
    """Pick the backend (setting ``MUJOCO_GL`` for MuJoCo) and import its ``GLContext`` class."""
    backend = choose_backend(os.environ.get("MUJOCO_GL"), lambda b: ctypes.util.find_library(_LIBRARIES[b]) is not None)
    os.environ["MUJOCO_GL"] = backend
    try:
        if backend == "egl":
            from mujoco.egl import GLContext
        else:
            from mujoco.osmesa import GLContext
    except Exception as e:  # PyOpenGL fails with ImportError, OSError or AttributeError where a library is off
        raise RenderError(
            f"MUJOCO_GL={backend}: could not load the OpenGL backend ({e}); try the other of egl/osmesa"
        ) from e
    return backend, GLContext


@dataclass(frozen=True)
class RenderConfig:
    """How a motion is drawn and framed."""

    width: int = 640
    """Frame width in pixels (even, for H.264)."""
    height: int = 360
    """Frame height in pixels (even, for H.264)."""
    layout: str = "overlay"
    """``overlay``: the reference in the same scene, beside the policy; ``split``: two panels, policy left."""
    reference_offset: float | None = None
    """Overlay only: metres the reference is shifted along the camera's horizontal axis (None: 1.2 body sizes)."""
    anchor: str = "loop"
    """Overlay only: where the reference's root stands. ``loop``: put beside the policy (its horizontal
    position plus the offset, and its heading) at the first frame and each time the clip starts a new
    cycle, moving as in the clip in between; ``continuous``: beside the policy at every frame (limbs
    from the clip, root from the policy); ``none``: at its own world position plus the first frame's offset."""
    distance: float | None = None
    """Camera distance to its target in metres (None: from the character's size)."""
    azimuth: float = 90.0
    """Camera azimuth in degrees (90: looking along +y, so motion along +x runs to the right)."""
    follow_heading: bool = True
    """Add the character's heading (a moving average over ``track_seconds``) to ``azimuth`` at every frame,
    so the camera turns with it (90 then is a side view, walking right); split: each panel its own character's."""
    elevation: float = -15.0
    """Camera elevation in degrees (negative: looking down)."""
    track_seconds: float = 1.0
    """Width of the moving averages the camera's target and heading follow, in seconds (0: follow exactly)."""
    rgba: tuple[float, float, float, float] = (0.85, 0.55, 0.30, 1.0)
    """Colour of the first character (the policy, or the clip)."""
    reference_rgba: tuple[float, float, float, float] = (0.35, 0.60, 0.95, 0.55)
    """Colour of the reference; alpha below 1 draws it translucent."""

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16 or self.width % 2 or self.height % 2:
            raise ConfigError(f"RenderConfig.width/height must be even and >= 16, got {self.width}x{self.height}")
        if self.layout not in LAYOUTS:
            raise ConfigError(f"RenderConfig.layout is {self.layout!r}; use one of {LAYOUTS}")
        if self.anchor not in ANCHORS:
            raise ConfigError(f"RenderConfig.anchor is {self.anchor!r}; use one of {ANCHORS}")
        if self.layout == "split" and self.width % 4:
            raise ConfigError(f"RenderConfig.width must be a multiple of 4 for the split layout, got {self.width}")
        if self.distance is not None and not self.distance > 0:
            raise ConfigError(f"RenderConfig.distance must be > 0 metres, got {self.distance}")
        if self.track_seconds < 0:
            raise ConfigError(f"RenderConfig.track_seconds must be >= 0, got {self.track_seconds}")
        for name in ("rgba", "reference_rgba"):
            c = getattr(self, name)
            if len(c) != 4 or not all(0.0 <= v <= 1.0 for v in c):
                raise ConfigError(f"RenderConfig.{name} must be 4 numbers in [0, 1], got {c}")


def scene_model(character: CharacterSpec, width: int, height: int) -> Any:
    """The character's ``MjModel`` with a checkered floor, a sky, a light and a ``width x height`` offscreen buffer."""
    import mujoco

    from ampkit.characters.mjcf import MJCFConfig, build_mjcf

    s = mujoco.MjSpec.from_string(build_mjcf(character, MJCFConfig(contact_sensors=False, visual_geoms=True)))
    s.add_texture(
        name="checker",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.42, 0.46, 0.50],
        rgb2=[0.31, 0.34, 0.37],
        width=256,
        height=256,
    )
    s.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.62, 0.72, 0.84],
        rgb2=[0.95, 0.96, 0.98],
        width=64,
        height=64,
    )
    mat = s.add_material(name="checker", texrepeat=[1, 1], texuniform=True, reflectance=0.0)
    mat.textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = "checker"
    floor = s.geom("floor")
    floor.size = [0.0, 0.0, 0.05]
    floor.material = "checker"
    s.worldbody.add_light(pos=[0, 0, 6], dir=[0, 0, -1], diffuse=[0.5, 0.5, 0.5], castshadow=False)
    s.visual.global_.offwidth = width
    s.visual.global_.offheight = height
    s.visual.headlight.ambient = [0.35, 0.35, 0.35]
    s.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    return s.compile()


def states_to_qpos(character: CharacterSpec, model: Any, states: BodyState) -> np.ndarray:
    """``[T, nq]`` MuJoCo positions of a sequence of ``T`` body states (the batch axis is time)."""
    from ampkit.sim import StateMap

    smap = StateMap(character.skeleton(), model)

    def a(x: Any) -> np.ndarray:
        return np.asarray(x.detach().cpu().numpy() if hasattr(x, "detach") else x, dtype=np.float64)

    return smap.qpos(a(states.root_pos), a(states.root_rot), a(states.dof_pos))


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average of ``x [T, D]`` over ``window`` samples, edges padded by the end values."""
    if window <= 1 or x.shape[0] < 2:
        return x.copy()
    half = window // 2
    padded = np.concatenate([np.repeat(x[:1], half, 0), x, np.repeat(x[-1:], window - 1 - half, 0)])
    c = np.cumsum(np.concatenate([np.zeros((1, x.shape[1])), padded]), axis=0)
    return (c[window:] - c[:-window]) / window


def camera_right(azimuth_deg: float | np.ndarray) -> np.ndarray:
    """``[..., 3]`` world direction of the image's +x axis for a MuJoCo free camera at ``azimuth_deg [...]``."""
    a = np.deg2rad(np.asarray(azimuth_deg, dtype=np.float64))
    return np.stack([np.sin(a), -np.cos(a), np.zeros_like(a)], axis=-1)


class MotionRenderer:
    """Draws one or two poses of a character per frame into an offscreen buffer."""

    def __init__(self, character: CharacterSpec, config: RenderConfig | None = None) -> None:
        """Build the scene and the OpenGL context.

        Raises:
            RenderError: offscreen OpenGL is unavailable (the message names ``MUJOCO_GL``).
        """
        self.cfg = config or RenderConfig()
        self.character = character
        self.panel_width = self.cfg.width // 2 if self.cfg.layout == "split" else self.cfg.width
        backend, context_cls = _gl_context_class()
        import mujoco

        self._mj = mujoco
        self.model = scene_model(character, self.cfg.width, self.cfg.height)
        self.data = [mujoco.MjData(self.model), mujoco.MjData(self.model)]
        floor = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self._body_geoms = np.array([g for g in range(self.model.ngeom) if g != floor])
        try:
            self._gl = context_cls(self.cfg.width, self.cfg.height)
            self._gl.make_current()
            self._ctx = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_150)
        except Exception as e:  # any GL failure becomes one clear message
            raise RenderError(
                f"offscreen OpenGL failed with MUJOCO_GL={backend} ({type(e).__name__}: {e}); "
                "install Mesa (libegl1 for egl, libosmesa6 for osmesa) or set MUJOCO_GL to the other backend"
            ) from e
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        self.scene = mujoco.MjvScene(self.model, maxgeom=4 * self.model.ngeom + 16)
        self.option = mujoco.MjvOption()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.azimuth, self.camera.elevation = self.cfg.azimuth, self.cfg.elevation
        self._pert = mujoco.MjvPerturb()
        self._rgb = np.zeros((self.cfg.height, self.panel_width, 3), dtype=np.uint8)

    def _pose(self, k: int, qpos: np.ndarray) -> Any:
        d = self.data[k]
        d.qpos[:] = qpos
        self._mj.mj_kinematics(self.model, d)
        return d

    def _draw(
        self,
        lookat: np.ndarray,
        distance: float,
        azimuth: float,
        poses: list[tuple[np.ndarray, tuple[float, ...]]],
        arrow: np.ndarray | None = None,
    ) -> np.ndarray:
        mj, m = self._mj, self.model
        self.camera.lookat[:] = lookat
        self.camera.distance = distance
        self.camera.azimuth = azimuth
        saved = m.geom_rgba[self._body_geoms].copy()
        for k, (qpos, rgba) in enumerate(poses):
            m.geom_rgba[self._body_geoms] = rgba  # read from the model while the geoms are added
            d = self._pose(k, qpos)
            if k == 0:
                mj.mjv_updateScene(m, d, self.option, None, self.camera, mj.mjtCatBit.mjCAT_ALL, self.scene)
            else:
                mj.mjv_addGeoms(m, d, self.option, self._pert, mj.mjtCatBit.mjCAT_DYNAMIC, self.scene)
        m.geom_rgba[self._body_geoms] = saved
        if arrow is not None and self.scene.ngeom < self.scene.maxgeom:  # a goal marker: [2, 3] from, to
            g = self.scene.geoms[self.scene.ngeom]
            mj.mjv_initGeom(g, mj.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.zeros(9), ARROW_RGBA)
            mj.mjv_connector(g, mj.mjtGeom.mjGEOM_ARROW, 0.05, arrow[0], arrow[1])
            self.scene.ngeom += 1
        rect = mj.MjrRect(0, 0, self.panel_width, self.cfg.height)
        mj.mjr_render(rect, self.scene, self._ctx)
        mj.mjr_readPixels(self._rgb, None, rect, self._ctx)
        return np.flipud(self._rgb).copy()

    def frames(
        self,
        qpos: np.ndarray,
        reference: np.ndarray | None = None,
        fps: float = 30.0,
        period: float | None = None,
        arrows: np.ndarray | None = None,
    ) -> Iterator[np.ndarray]:
        """Yield ``[H, W, 3]`` uint8 frames of ``qpos [T, nq]`` (and ``reference [T', nq]``, cut to the shorter).

        ``arrows [T, 2, 3]`` (from, to; world metres) draws one green arrow per frame: a task's goal.

        A camera follows the first character (in the split layout, each panel's its own): it looks at
        the moving average of the root over ``track_seconds``, at the highest mean root height, and
        (``follow_heading``) turns with the moving average of the heading. In the overlay the
        reference is re-anchored beside the first character as ``anchor`` says, ``period`` being its
        clip's cycle in seconds (None: a clip that does not loop, anchored at frame 0 only), and the
        camera looks between the two. Unless ``distance`` is set, the camera stands far enough to
        frame the character (and, in the overlay, both as they drift apart between anchors), given
        the field of view and the panel's aspect ratio.
        """
        cfg = self.cfg
        seqs = [np.asarray(qpos, dtype=np.float64)]
        if reference is not None:
            seqs.append(np.asarray(reference, dtype=np.float64))
        n = min(len(s) for s in seqs)
        seqs = [s[:n] for s in seqs]
        for s in seqs:
            if s.ndim != 2 or s.shape[1] != self.model.nq:
                raise ConfigError(f"render: qpos must be [T, {self.model.nq}] for {self.character.name}, got {s.shape}")
        if arrows is not None and (arrows.ndim != 3 or arrows.shape[1:] != (2, 3) or len(arrows) < n):
            raise ConfigError(f"render: arrows must be [T, 2, 3] with T >= {n} frames, got {arrows.shape}")
        size = self._size(seqs[0][0])
        window = max(1, int(round(cfg.track_seconds * fps)))
        overlay = cfg.layout == "overlay"
        followed = seqs[:1] if overlay else seqs  # the characters a camera follows
        azimuths = [
            np.full(n, cfg.azimuth) + (self._heading_track(s, window) if cfg.follow_heading else 0) for s in followed
        ]
        targets = [moving_average(s[:, 0:3], window) for s in followed]
        for t in targets:
            t[:, 2] = max(float(s[:, 2].mean()) for s in seqs)  # a fallen policy does not lower the view
        half_width = np.full(n, 0.6 * size)  # image half-width to keep in view, metres
        if overlay and len(seqs) == 2:
            right = camera_right(azimuths[0])  # [n, 3]
            length = cfg.reference_offset if cfg.reference_offset is not None else 1.2 * size
            anchors = anchor_frames(cfg.anchor, n, fps, period)
            seqs[1] = reanchor_qpos(seqs[1], seqs[0], anchors, length * right, self.character.heading_offset)
            targets[0] += length * right / 2
            extent = [np.abs(np.sum((s[:, 0:3] - targets[0]) * right, axis=1)) for s in seqs]  # [n] along the image
            extent[1] = np.full(n, abs(length) / 2) if cfg.anchor == "none" else extent[1]  # follow the policy only
            half_width += moving_average(np.maximum(*extent)[:, None], window)[:, 0]
        tan = np.tan(np.deg2rad(self.model.vis.global_.fovy) / 2)
        fit = np.maximum(0.9 * size / tan, half_width / (tan * self.panel_width / cfg.height))
        dist = np.full(n, cfg.distance) if cfg.distance is not None else fit
        colours = [cfg.rgba, cfg.reference_rgba]
        for i in range(n):
            if overlay:
                poses: list[tuple[np.ndarray, tuple[float, ...]]] = [(s[i], colours[k]) for k, s in enumerate(seqs)]
                yield self._draw(targets[0][i], dist[i], azimuths[0][i], poses, None if arrows is None else arrows[i])
            else:
                panels = [
                    self._draw(targets[k][i], dist[i], azimuths[k][i], [(s[i], colours[k])]) for k, s in enumerate(seqs)
                ]
                frame = np.concatenate(panels, axis=1)
                if len(panels) == 2:
                    frame[:, self.panel_width - 1 : self.panel_width + 1] = 255  # a white line between the panels
                yield frame

    def _size(self, qpos: np.ndarray) -> float:
        """Largest extent of the character's body origins in one pose, in metres (at least 0.3)."""
        d = self._pose(0, qpos)
        pos = np.asarray(d.xpos[1:])
        return float(max(0.3, np.ptp(pos, axis=0).max()))

    def _heading_track(self, qpos: np.ndarray, window: int) -> np.ndarray:
        """``[T]`` moving average over ``window`` frames of the facing heading of ``qpos [T, nq]``, degrees about +z."""
        yaw = np.unwrap(facing_yaw(qpos[:, 3:7], self.character.heading_offset))
        return np.rad2deg(moving_average(yaw[:, None], window)[:, 0])

    def close(self) -> None:
        """Free the OpenGL context."""
        if getattr(self, "_gl", None) is not None:
            self._ctx.free()
            self._gl.free()
            self._gl = None

    def __enter__(self) -> MotionRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def render_video(
    character: CharacterSpec,
    motion: BodyState | np.ndarray,
    path: str | Path,
    reference: BodyState | np.ndarray | None = None,
    fps: float = 30.0,
    config: RenderConfig | None = None,
    png_dir: str | Path | None = None,
    num_png: int = 0,
    progress: bool = True,
    period: float | None = None,
) -> int:
    """Render a motion (``T`` body states, or ``[T, nq]`` qpos), optionally beside a reference, to a video.

    The reference is sampled at the same times as the motion, from its clip's start; ``period`` is
    its clip's cycle in seconds, where ``RenderConfig.anchor`` is ``loop`` (None: anchored at frame 0 only).

    Returns:
        The number of frames written (one per state, played at ``fps``).

    Raises:
        RenderError: no offscreen OpenGL. ConfigError: bad output type or shapes.
    """
    with MotionRenderer(character, config) as r:

        def qpos(m: BodyState | np.ndarray) -> np.ndarray:
            return states_to_qpos(character, r.model, m) if isinstance(m, BodyState) else np.asarray(m)

        q = qpos(motion)
        ref = None if reference is None else qpos(reference)
        n = len(q) if ref is None else min(len(q), len(ref))
        return write_video(r.frames(q, ref, fps, period), path, fps, n, png_dir, num_png, progress)
