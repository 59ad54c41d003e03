"""Offscreen rendering of shipped clips: real MuJoCo frames, real mp4/gif files decoded back."""

from pathlib import Path

import numpy as np
import pytest
import torch

from ampkit import rotations as R
from ampkit.cli import main
from ampkit.errors import ConfigError
from ampkit.eval import render as rd
from ampkit.eval import video as vid
from ampkit.motion.clip import load_clip
from ampkit.motion.library import MotionLibrary

W, H, T = 160, 120, 12


def _walk_states(n: int = T, fps: float = 30.0):
    clip = load_clip("humanoid3d_walk")
    lib = MotionLibrary([clip], dtype=torch.float64)
    return clip, lib.sample(torch.zeros(n, dtype=torch.long), torch.arange(n, dtype=torch.float64) / fps)


def _mask(frame: np.ndarray, colour: str) -> np.ndarray:
    """Pixels of the orange (policy / clip) or blue (reference) character; the floor and sky are grey-blue."""
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (r - b > 60) & (r > g) if colour == "orange" else (b - r > 60) & (b > g)


@pytest.fixture(scope="module")
def walk_frames() -> tuple[np.ndarray, np.ndarray]:
    clip, states = _walk_states()
    with rd.MotionRenderer(clip.character, rd.RenderConfig(width=W, height=H)) as r:
        q = rd.states_to_qpos(clip.character, r.model, states)
        alone = np.stack(list(r.frames(q)))
        both = np.stack(list(r.frames(q, q)))
    return alone, both


def test_choose_backend() -> None:
    assert rd.choose_backend(None, lambda b: True) == "egl"
    assert rd.choose_backend("", lambda b: b == "osmesa") == "osmesa"
    assert rd.choose_backend("OSMesa", lambda b: True) == "osmesa"  # the user's choice is kept
    with pytest.raises(rd.RenderError, match="libOSMesa is not installed.*MUJOCO_GL=egl"):
        rd.choose_backend("osmesa", lambda b: b == "egl")
    with pytest.raises(rd.RenderError, match="MUJOCO_GL"):
        rd.choose_backend("glfw", lambda b: True)
    with pytest.raises(rd.RenderError, match="MUJOCO_GL=egl"):
        rd.choose_backend(None, lambda b: False)


def test_config_validation() -> None:
    with pytest.raises(ConfigError, match="even"):
        rd.RenderConfig(width=321)
    with pytest.raises(ConfigError, match="layout"):
        rd.RenderConfig(layout="grid")
    with pytest.raises(ConfigError, match="rgba"):
        rd.RenderConfig(rgba=(1.0, 0.0, 0.0, 2.0))


def test_moving_average() -> None:
    x = np.array([[0.0], [1.0], [2.0], [3.0], [10.0]])
    np.testing.assert_allclose(rd.moving_average(x, 3)[:, 0], [1 / 3, 1.0, 2.0, 5.0, 23 / 3])
    np.testing.assert_allclose(rd.moving_average(x, 1), x)
    # Image +x for azimuth 90 (looking along +y) is world +x; for azimuth 0 (looking along +x) it is world -y.
    np.testing.assert_allclose(rd.camera_right(90.0), [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(rd.camera_right(0.0), [0, -1, 0], atol=1e-12)


def test_qpos_poses_match_library_bodies() -> None:
    """The pose drawn is the clip's: MuJoCo kinematics of the mapped qpos give the library's body positions."""
    import mujoco

    from ampkit.sim import StateMap

    clip, states = _walk_states(5)
    model = rd.scene_model(clip.character, W, H)
    q = rd.states_to_qpos(clip.character, model, states)
    data = mujoco.MjData(model)
    ids = StateMap(clip.character.skeleton(), model).body_ids
    for t in range(5):
        data.qpos[:] = q[t]
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(data.xpos[ids], states.body_pos[t].numpy(), atol=1e-6)


def test_frames_show_a_moving_character(walk_frames: tuple[np.ndarray, np.ndarray]) -> None:
    alone, _ = walk_frames
    assert alone.shape == (T, H, W, 3) and alone.dtype == np.uint8
    assert alone.std() > 20  # not blank
    masks = [_mask(f, "orange") for f in alone]
    counts = np.array([m.sum() for m in masks])
    assert (counts > 150).all(), counts  # the character is in every frame
    assert not _mask(alone[0], "blue").any()
    # Its limbs move: the silhouette of frame 0 and frame 10 (a third of a second later) overlap far from fully.
    iou = (masks[0] & masks[10]).sum() / (masks[0] | masks[10]).sum()
    assert iou < 0.8, iou
    # The tracking camera keeps it near the middle of the image.
    cols = np.nonzero(masks[0])[1]
    assert W * 0.25 < cols.mean() < W * 0.75


def test_reference_is_drawn_beside(walk_frames: tuple[np.ndarray, np.ndarray]) -> None:
    _, both = walk_frames
    orange, blue = _mask(both[0], "orange"), _mask(both[0], "blue")
    assert orange.sum() > 100 and blue.sum() > 100
    assert np.nonzero(blue)[1].mean() > np.nonzero(orange)[1].mean() + 0.1 * W  # shifted to the image's right


def test_split_layout_panels() -> None:
    clip, states = _walk_states(2)
    with rd.MotionRenderer(clip.character, rd.RenderConfig(width=W, height=H, layout="split")) as r:
        q = rd.states_to_qpos(clip.character, r.model, states)
        frame = next(r.frames(q, q))
    left, right = frame[:, : W // 2], frame[:, W // 2 :]
    assert _mask(left, "orange").sum() > 50 and not _mask(left, "blue").any()
    assert _mask(right, "blue").sum() > 50 and not _mask(right, "orange").any()


def _yawed(q: np.ndarray, fps: float, yaw_rate: float) -> np.ndarray:
    """``q [T, nq]`` turned progressively: each frame's root step and root rotation yawed by ``yaw_rate * t``."""
    out = q.copy()
    yaw = yaw_rate * np.arange(len(q)) / fps
    c, s, d = np.cos(yaw[1:]), np.sin(yaw[1:]), np.diff(q[:, 0:2], axis=0)
    out[1:, 0:2] = q[0, 0:2] + np.cumsum(np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], 1), 0)
    z = np.zeros_like(yaw)
    out[:, 3:7] = R.quat_mul(np.stack([np.cos(yaw / 2), z, z, np.sin(yaw / 2)], 1), np.ascontiguousarray(q[:, 3:7]))
    return out


def _walk_qpos(r: rd.MotionRenderer, n: int, fps: float, speed: float = 1.0) -> np.ndarray:
    clip = load_clip("humanoid3d_walk")
    lib = MotionLibrary([clip], dtype=torch.float64)
    times = speed * torch.arange(n, dtype=torch.float64) / fps
    return rd.states_to_qpos(clip.character, r.model, lib.sample(torch.zeros(n, dtype=torch.long), times))


def test_reference_stays_beside_a_drifting_policy() -> None:
    """10 s of the walk against itself at 0.8x speed turning 6 deg/s: re-anchored at each loop, both stay in view."""
    clip = load_clip("humanoid3d_walk")
    counts, cols = {}, {}
    for anchor, fps in (("loop", 5.0), ("none", 2.0)):  # frames every 0.2 s (every 0.5 s is enough to fail)
        n = int(10 * fps) + 1
        with rd.MotionRenderer(clip.character, rd.RenderConfig(width=W, height=H, anchor=anchor)) as r:
            ref = _walk_qpos(r, n, fps)
            policy = _yawed(_walk_qpos(r, n, fps, speed=0.8), fps, np.deg2rad(6.0))
            frames = list(r.frames(policy, ref, fps, period=clip.duration))
        masks = {c: [_mask(f, c) for f in frames] for c in ("orange", "blue")}
        counts[anchor] = {c: np.array([m.sum() for m in ms]) for c, ms in masks.items()}
        cols[anchor] = {
            c: np.array([np.nonzero(m)[1].mean() if m.any() else np.nan for m in ms]) for c, ms in masks.items()
        }
    # The world poses drift apart: 10 s at 0.8x, 60 degrees off the clip's straight line, ends about 5 m away.
    assert np.linalg.norm(policy[-1, 0:2] - ref[-1, 0:2]) > 4.0
    loop = counts["loop"]
    assert (loop["orange"] > 200).all() and (loop["blue"] > 200).all(), loop  # both in every frame
    # Side by side, the reference on the right; the camera follows the policy (left of centre in every frame).
    assert (cols["loop"]["blue"] > cols["loop"]["orange"] + 0.25 * W).all(), cols["loop"]
    assert ((cols["loop"]["orange"] > 0.1 * W) & (cols["loop"]["orange"] < 0.5 * W)).all()
    # Drawn at its own world position, the reference leaves the picture of the followed policy for good.
    assert (counts["none"]["orange"] > 200).all()
    assert (counts["none"]["blue"] == 0).sum() > 10 and counts["none"]["blue"][-5:].max() == 0, counts["none"]


def test_split_panels_follow_each_character() -> None:
    """The policy is the clip turned 90 degrees and moved 3 m: each panel's camera follows its own character."""
    fps, n = 2.0, 21  # 0, 0.5, ..., 10 s
    clip = load_clip("humanoid3d_walk")
    opaque = (0.35, 0.60, 0.95, 1.0)
    ious = {}
    for follow in (True, False):
        cfg = rd.RenderConfig(width=W, height=H, layout="split", reference_rgba=opaque, follow_heading=follow)
        with rd.MotionRenderer(clip.character, cfg) as r:
            ref = _walk_qpos(r, n if follow else 3, fps)
            policy = ref.copy()
            policy[:, 0], policy[:, 1] = 3.0 - ref[:, 1], ref[:, 0]  # (x, y) -> (3 - y, x): +90 degrees about z
            policy[:, 3:7] = R.quat_mul(np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]), ref[:, 3:7])
            frames = list(r.frames(policy, ref, fps))
        left = [_mask(f[:, : W // 2], "orange") for f in frames]
        right = [_mask(f[:, W // 2 :], "blue") for f in frames]
        ious[follow] = np.array([(a & b).sum() / (a | b).sum() for a, b in zip(left, right, strict=True)])
        if follow:
            for m in (*left, *right):  # each character in every frame, near its panel's middle
                assert m.sum() > 150 and 0.3 * W / 2 < np.nonzero(m)[1].mean() < 0.7 * W / 2
    # Each camera turns with its character, so the two panels show the same picture of the same pose;
    # with one camera heading for both, the turned policy is seen from another side.
    assert (ious[True] > 0.8).all(), ious[True]
    assert (ious[False] < 0.5).all(), ious[False]


def test_mp4_and_gif_decode_back(walk_frames: tuple[np.ndarray, np.ndarray], tmp_path: Path) -> None:
    import av
    from PIL import Image

    alone, _ = walk_frames
    mp4, gif = tmp_path / "walk.mp4", tmp_path / "walk.gif"
    assert vid.write_video(iter(alone), mp4, fps=30, png_dir=tmp_path / "png", num_png=3, progress=False) == T
    assert vid.write_video(iter(alone), gif, fps=30, progress=False) == T
    with av.open(str(mp4)) as c:
        decoded = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
        assert abs(float(c.streams.video[0].average_rate) - 30.0) < 1e-6
    assert len(decoded) == T and decoded[0].shape == (H, W, 3)
    assert np.abs(decoded[5].astype(int) - alone[5].astype(int)).mean() < 6  # lossy, but the same picture
    with Image.open(gif) as im:
        assert im.n_frames == T and im.size == (W, H)
        im.seek(5)
        assert np.abs(np.asarray(im.convert("RGB")).astype(int) - alone[5].astype(int)).mean() < 6
    pngs = sorted((tmp_path / "png").glob("*.png"))
    assert [p.name for p in pngs] == ["frame_000.png", "frame_001.png", "frame_002.png"]
    np.testing.assert_array_equal(np.asarray(Image.open(pngs[1])), alone[1])
    with pytest.raises(ConfigError, match="unsupported video"):
        vid.write_video(iter(alone), tmp_path / "x.avi", progress=False)


def test_motion_render_cli_quadruped(tmp_path: Path) -> None:
    from PIL import Image

    out = tmp_path / "laikago.gif"
    args = ["motion", "render", "laikago_walk", "-o", str(out), "--width", "96", "--height", "64"]
    assert main([*args, "--seconds", "0.3", "--fps", "20", "--no-progress"]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 7 and im.size == (96, 64)  # frames at 0, 0.05, ..., 0.3 s
    assert main(["motion", "render", "laikago_walk", "-o", str(out), "--fps", "0"]) == 2
    assert main(["motion", "render", "laikago_walk", "-o", str(out), "--num-png", "3"]) == 2  # PNGs to nowhere


def test_render_run_dir_policy_beside_reference(tmp_path: Path) -> None:
    """`ampkit render RUN_DIR`: a (barely) trained humanoid run's rollout, policy and reference in every frame."""
    from PIL import Image

    from ampkit.train.recipes import make_config
    from ampkit.train.trainer import Trainer

    run = tmp_path / "run"
    small = {"ppo.actor_hidden": (64, 64), "ppo.critic_hidden": (64,), "amp.hidden": (64,)}  # one quick iteration
    Trainer(make_config("humanoid-imitate", steps=64, num_envs=2, **small), run).train(progress=False)
    out = tmp_path / "policy.gif"
    args = ["render", str(run), "-o", str(out), "--seconds", "0.5", "--width", "128", "--height", "96"]
    assert main([*args, "--num-png", "2", "--no-progress"]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 16 and im.size == (128, 96)  # round(0.5 s * 30 Hz) + 1 frames
    first = np.asarray(Image.open(run / "frames" / "policy.gif" / "frame_000.png"))
    assert _mask(first, "orange").sum() > 30 and _mask(first, "blue").sum() > 30
    assert sorted(p.name for p in (run / "frames" / "policy.gif").iterdir()) == ["frame_000.png", "frame_001.png"]
    # another render keeps the first one's frames (they were all written to RUN_DIR/frames)
    other = [
        "render",
        str(run),
        "-o",
        str(tmp_path / "again.gif"),
        "--seconds",
        "0.2",
        "--width",
        "64",
        "--height",
        "48",
    ]
    assert main([*other, "--num-png", "1", "--no-progress"]) == 0
    assert sorted(p.name for p in (run / "frames").iterdir()) == ["again.gif", "policy.gif"]
    assert np.array_equal(np.asarray(Image.open(run / "frames" / "policy.gif" / "frame_000.png")), first)
    assert main(["render", str(run), "-o", str(out), "--layout", "grid"]) == 2  # validated before the rollout
    assert main(["render", str(run), "-o", str(out), "--anchor", "sometimes"]) == 2
    # The reference re-anchors at each cycle of the run's clip: humanoid3d_walk, 38 frames of 0.033332 s.
    from ampkit.train.rollout import rollout_states

    assert abs(rollout_states(run, 0.1).clip_period - 38 * 0.033332) < 1e-9


def test_motion_render_npz_clip(tmp_path: Path) -> None:
    import av

    npz, out = tmp_path / "walk.npz", tmp_path / "walk.mp4"
    assert main(["motion", "export", "humanoid3d_walk", "--fps", "20", "-o", str(npz)]) == 0
    assert main(["motion", "render", str(npz), "-o", str(out), "--width", "64", "--height", "48", "--fps", "10",
                 "--no-progress"]) == 0  # fmt: skip
    with av.open(str(out)) as c:
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    # walk is 1.27 s; exported at 20 fps it keeps 0..1.25 s, rendered at 10 fps that is 0, 0.1, ..., 1.2 s.
    assert abs(load_clip(npz).duration - 1.25) < 1e-9
    assert len(frames) == 13 and frames[0].shape == (48, 64, 3)


@pytest.mark.parametrize("fps,kept", [(30, 30), (60, 30), (25, 30)])
def test_a_gif_lasts_its_frames_time(tmp_path: Path, fps: int, kept: int) -> None:
    # delays of round(1000 / fps) ms were stored as whole hundredths cut down: 30 fps played 10% fast,
    # 60 fps as 1/100 s, which players show as 1/10 s (6x slow)
    from PIL import Image

    n = fps if fps != 25 else 30  # one second (30 frames at 25 fps: 1.2 s)
    frames = (np.full((8, 8, 3), 8 * i % 256, dtype=np.uint8) for i in range(n))  # no two alike
    gif = tmp_path / "t.gif"
    assert vid.write_video(frames, gif, fps=fps, progress=False) == n
    with Image.open(gif) as im:
        delays = []
        for i in range(im.n_frames):
            im.seek(i)
            delays.append(im.info["duration"])
    assert len(delays) == kept and sum(delays) == round(1000 * n / fps) and min(delays) >= 20
