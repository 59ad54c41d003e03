"""``ampkit motion render`` (a clip alone) and ``ampkit render`` (a trained policy beside its reference)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import tyro

from ampkit.errors import ConfigError

#: Largest frame side a render accepts (8K is 7680 x 4320): bigger buffers exhaust memory, not the eye.
MAX_RENDER_SIZE = 8192
#: Longest rollout ``ampkit render`` runs and draws (an hour of video).
MAX_RENDER_SECONDS = 3600.0


def check_render_args(width: int, height: int, output: Path) -> None:
    """ConfigError naming --width/--height past :data:`MAX_RENDER_SIZE` or -o that no video can be written to.

    Checked before the work (RenderConfig checks the rest of the size), not after the rollout and the drawing.
    """
    from ampkit.eval.video import VIDEO_SUFFIXES
    from ampkit.motion.commands import check_output

    if max(width, height) > MAX_RENDER_SIZE:
        raise ConfigError(f"--width {width} --height {height}: each must be at most {MAX_RENDER_SIZE} pixels")
    if output.suffix.lower() not in VIDEO_SUFFIXES:
        raise ConfigError(f"-o {output}: unsupported video type {output.suffix!r}; use one of {VIDEO_SUFFIXES}")
    check_output(output, "-o/--output")


def motion_render(
    clip: Annotated[str, tyro.conf.Positional],
    output: Annotated[Path, tyro.conf.arg(aliases=["-o"])],
    fps: float = 30.0,
    width: int = 640,
    height: int = 360,
    seconds: float | None = None,
    png_dir: Path | None = None,
    num_png: int = 0,
    progress: bool = True,
) -> int:
    """Render a motion clip alone to an .mp4 or .gif with MuJoCo's offscreen renderer.

    Args:
        clip: a shipped clip's name (e.g. humanoid3d_walk) or a path (.txt or .npz).
        output: the video file (.mp4 or .gif).
        fps: frames per second; the clip is sampled at this rate.
        width: frame width in pixels (even).
        height: frame height in pixels (even).
        seconds: how long to render (default: the clip's duration; looping clips repeat past it).
        png_dir: also save the first frames as PNGs in this directory.
        num_png: how many leading frames to save as PNGs (with --png-dir).
        progress: show the progress bar.
    """
    import torch

    from ampkit.eval.render import RenderConfig, render_video
    from ampkit.motion.clip import load_clip
    from ampkit.motion.commands import check_output, frame_count
    from ampkit.motion.library import MotionLibrary

    if not fps > 0:
        raise ConfigError(f"--fps must be > 0, got {fps}")
    if seconds is not None and not seconds > 0:
        raise ConfigError(f"--seconds must be > 0, got {seconds}")
    check_render_args(width, height, output)
    cfg = RenderConfig(width=width, height=height)
    if png_dir is not None:
        check_output(png_dir, "--png-dir", "dir")
    elif num_png:
        raise ConfigError(f"--num-png {num_png}: give --png-dir DIR for the PNGs to go to")
    c = load_clip(clip)
    duration = c.duration if seconds is None else seconds
    n = frame_count(duration, fps, f"the video of {c.name}", least=1)
    lib = MotionLibrary([c], dtype=torch.float64)
    states = lib.sample(torch.zeros(n, dtype=torch.long), torch.arange(n, dtype=torch.float64) / fps)
    count = render_video(c.character, states, output, fps=fps, config=cfg, png_dir=png_dir,
                         num_png=num_png if png_dir is not None else 0, progress=progress)  # fmt: skip
    print(f"wrote {output}: {count} frames at {fps:g} fps, {width}x{height}")
    return 0


def render(
    run_dir: Annotated[Path, tyro.conf.Positional],
    output: Annotated[Path, tyro.conf.arg(aliases=["-o"])],
    seconds: float = 10.0,
    width: int = 640,
    height: int = 360,
    layout: str = "overlay",
    anchor: str = "loop",
    num_png: int = 4,
    progress: bool = True,
    style: str | None = None,
    switch_to: str | None = None,
    switch_at: float = 5.0,
    targets: str | None = None,
) -> int:
    """Render a trained policy (orange) beside its reference motion (blue) to an .mp4 or .gif.

    For a multi-style run, ``--style NAME`` renders the policy alone under that commanded style (from its
    first clip's start), and ``--switch-to OTHER --switch-at S`` switches the command mid-episode.
    For a heading run, ``--targets 0:0:1,4:90:1`` sets the goal (from SECONDS on, DEGREES about z,
    SPEED m/s): the goal is drawn as a green arrow, a plot of commanded against achieved velocity
    stands beside the character (also written as OUTPUT.png), and each goal's speed ratio is printed.

    Args:
        run_dir: a directory written by `ampkit train`.
        output: the video file (.mp4 or .gif).
        seconds: length of the deterministic rollout to render.
        width: frame width in pixels (even).
        height: frame height in pixels (even).
        layout: overlay (both characters in one scene, side by side) or split (two panels).
        anchor: loop (the reference is put beside the policy at each clip cycle), continuous (every frame), none.
        num_png: the first frames also go to RUN_DIR/frames/OUTPUT_NAME/frame_000.png, ... (0: none), so that
            renders to other files keep theirs.
        progress: show the progress bar.
        style: (multi-style runs) the commanded style to render, by name.
        switch_to: (with --style) the style commanded from --switch-at on.
        switch_at: seconds into the episode of the switch.
        targets: (heading runs) the goal schedule, SECONDS:DEGREES:SPEED,... starting at 0.
    """
    from ampkit.characters import get_character
    from ampkit.eval.render import RenderConfig, render_video
    from ampkit.train.rollout import character_config, load_run_policy, rollout_states, style_episode

    if not 0 < seconds <= MAX_RENDER_SECONDS:
        raise ConfigError(f"--seconds must be > 0 and at most {MAX_RENDER_SECONDS:g} (an hour), got {seconds}")
    check_render_args(width, height, output)
    cfg = RenderConfig(width=width, height=height, layout=layout, anchor=anchor)  # validated before the rollout
    if switch_to is not None and style is None:
        raise ConfigError("--switch-to needs --style (the style commanded before the switch)")
    if targets is not None:
        if style is not None:
            raise ConfigError("--targets and --style: choose one (a heading schedule or a commanded style)")
        return _render_heading(run_dir, output, seconds, cfg, targets, progress)
    pngs = Path(run_dir) / "frames" / output.name  # one folder per output: another render keeps its frames
    where = f"; first frames in {pngs}/" if num_png > 0 else ""
    if style is not None:
        run_cfg, policy, _ = load_run_policy(run_dir)
        states, commanded, fps = style_episode(policy, run_cfg, seconds, style, switch_to, switch_at)
        count = render_video(get_character(character_config(run_cfg).character), states, output, fps=fps, config=cfg,
                             png_dir=pngs, num_png=num_png, progress=progress)  # fmt: skip
        switched = f", {switch_to} from {switch_at:g} s" if switch_to is not None else ""
        print(f"wrote {output}: {count} frames at {fps:g} fps (the policy under {style}{switched}){where}")
        return 0
    ep = rollout_states(run_dir, seconds)
    fps = ep.fps
    count = render_video(get_character(ep.character), ep.policy, output, reference=ep.reference, fps=fps, config=cfg,
                         png_dir=pngs, num_png=num_png, progress=progress, period=ep.clip_period)  # fmt: skip
    print(f"wrote {output}: {count} frames at {fps:g} fps (policy orange, reference blue){where}")
    return 0


def _render_heading(run_dir: Path, output: Path, seconds: float, cfg: Any, targets: str, progress: bool) -> int:
    """``render --targets``: the scripted heading episode, its video with arrow and plot, a line per goal."""
    from ampkit.train.rollout import character_config, load_run_policy
    from ampkit.train.task_episode import heading_episode, parse_targets, segment_summary, write_heading_video

    goals = parse_targets(targets)
    run_cfg, policy, _ = load_run_policy(run_dir)
    ep = heading_episode(policy, run_cfg, seconds, goals)
    count, plot_path = write_heading_video(ep, character_config(run_cfg).character, output, cfg, progress,
                                           title=f"{run_cfg.env}: {targets}")  # fmt: skip
    print(f"wrote {output} ({count} frames at {ep.fps:g} fps, the goal as a green arrow) and {plot_path}")
    for g in segment_summary(ep, goals):
        print(f"  from {g['at']:g} s, {g['direction']:g} deg at {g['speed']:g} m/s: {g['speed_along']:.2f} m/s along "
              f"the goal (ratio {g['speed_ratio']:.2f}), direction error {g['direction_error']:.0f} deg")  # fmt: skip
    return 0


def plot(
    run_dir: Annotated[Path, tyro.conf.Positional],
    output: Annotated[Path | None, tyro.conf.arg(aliases=["-o"])] = None,
) -> int:
    """Plot a run's learning curves (rewards, discriminator accuracy, pose error, ...) from its metrics.jsonl.

    Args:
        run_dir: a directory written by `ampkit train`.
        output: the PNG to write (default RUN_DIR/learning_curves.png).
    """
    from matplotlib.backend_bases import FigureCanvasBase

    from ampkit.eval.plots import plot_learning_curves
    from ampkit.motion.commands import check_output

    if output is not None:
        check_output(output, "-o/--output")
        kinds = FigureCanvasBase.get_supported_filetypes()
        if output.suffix and output.suffix[1:].lower() not in kinds:
            raise ConfigError(f"-o {output}: matplotlib cannot write {output.suffix!r} files; use .png (or one of "
                              f"{', '.join('.' + k for k in sorted(kinds))})")  # fmt: skip
    print(f"wrote {plot_learning_curves(run_dir, output)}")
    return 0
