"""Offscreen rendering of shipped clips: real MuJoCo frames, real mp4/gif files decoded back."""

from pathlib import Path

import numpy as np
import pytest
import torch

from ampkit.cli import main
from ampkit.errors import ConfigError
from ampkit.eval import render as rd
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


def test_mp4_and_gif_decode_back(walk_frames: tuple[np.ndarray, np.ndarray], tmp_path: Path) -> None:
    import av
    from PIL import Image

    alone, _ = walk_frames
    mp4, gif = tmp_path / "walk.mp4", tmp_path / "walk.gif"
    assert rd.write_video(iter(alone), mp4, fps=30, png_dir=tmp_path / "png", num_png=3, progress=False) == T
    assert rd.write_video(iter(alone), gif, fps=30, progress=False) == T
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
        rd.write_video(iter(alone), tmp_path / "x.avi", progress=False)


def test_motion_render_cli_quadruped(tmp_path: Path) -> None:
    from PIL import Image

    out = tmp_path / "laikago.gif"
    args = ["motion", "render", "laikago_walk", "-o", str(out), "--width", "96", "--height", "64"]
    assert main([*args, "--seconds", "0.3", "--fps", "20", "--no-progress"]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 7 and im.size == (96, 64)  # frames at 0, 0.05, ..., 0.3 s
    assert main(["motion", "render", "laikago_walk", "-o", str(out), "--fps", "0"]) == 2


def test_render_run_dir_policy_beside_reference(tmp_path: Path) -> None:
    """`ampkit render RUN_DIR`: a (barely) trained humanoid run's rollout, policy and reference in every frame."""
    from PIL import Image

    from ampkit.train.commands import make_config
    from ampkit.train.trainer import Trainer

    run = tmp_path / "run"
    small = {"ppo.actor_hidden": (64, 64), "ppo.critic_hidden": (64,), "amp.hidden": (64,)}  # one quick iteration
    Trainer(make_config("humanoid-imitate", steps=64, num_envs=2, **small), run).train(progress=False)
    out = tmp_path / "policy.gif"
    args = ["render", str(run), "-o", str(out), "--seconds", "0.5", "--width", "128", "--height", "96"]
    assert main([*args, "--num-png", "2", "--no-progress"]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 16 and im.size == (128, 96)  # round(0.5 s * 30 Hz) + 1 frames
    first = np.asarray(Image.open(run / "frames" / "frame_000.png"))
    assert _mask(first, "orange").sum() > 30 and _mask(first, "blue").sum() > 30
    assert sorted(p.name for p in (run / "frames").iterdir()) == ["frame_000.png", "frame_001.png"]
    assert main(["render", str(run), "-o", str(out), "--layout", "grid"]) == 2  # validated before the rollout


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
