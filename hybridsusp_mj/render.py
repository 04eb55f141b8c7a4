"""Offscreen video of a simulation (MuJoCo's Renderer through EGL, OSMesa as fallback).

``MUJOCO_GL`` must be chosen before :mod:`mujoco` creates a context; :func:`ensure_gl_backend`
sets EGL unless the user chose otherwise. The CLI retries once with OSMesa when EGL fails.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["VideoSettings", "ensure_gl_backend", "RenderError", "render_video"]


class RenderError(RuntimeError):
    """Offscreen rendering is not available or the video could not be written."""


def ensure_gl_backend() -> str:
    """Select EGL for offscreen rendering unless MUJOCO_GL is already set; returns the backend."""
    return os.environ.setdefault("MUJOCO_GL", "egl")


@dataclass(frozen=True)
class VideoSettings:
    """What the video shows and how: camera, size, frame rate and playback speed."""

    camera: str = "corner"
    width: int = 640
    height: int = 480
    fps: float = 30.0
    speed: float = 1.0
    """Playback speed: 0.25 plays four times slower than real time (slow motion)."""

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 1920 and 16 <= self.height <= 1080):
            raise ValueError(f"video size {self.width}x{self.height} must lie within 16x16..1920x1080")
        if not (1.0 <= self.fps <= 240.0):
            raise ValueError(f"fps must lie in 1..240, got {self.fps}")
        if not (0.01 <= self.speed <= 10.0):
            raise ValueError(f"speed must lie in 0.01..10, got {self.speed}")

    @property
    def frame_interval(self) -> float:
        """Simulated seconds between two frames."""
        return self.speed / self.fps


def render_video(
    sim,
    duration: float,
    out: Path,
    settings: VideoSettings = VideoSettings(),
    on_frame: Callable[[int], None] | None = None,
) -> int:
    """Run ``sim`` for ``duration`` s, rendering a frame every ``settings.frame_interval`` of
    simulated time, and write an MP4 to ``out``; returns the number of frames."""
    ensure_gl_backend()
    import mediapy
    import mujoco
    import imageio_ffmpeg

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    model = sim.model
    if settings.camera not in [model.camera(i).name for i in range(model.ncam)]:
        cams = ", ".join(model.camera(i).name for i in range(model.ncam)) or "none"
        raise ValueError(f"unknown camera {settings.camera!r}; this scene has: {cams}")
    if settings.width > model.vis.global_.offwidth or settings.height > model.vis.global_.offheight:
        raise ValueError(
            f"video size {settings.width}x{settings.height} exceeds the scene's offscreen buffer "
            f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}"
        )
    n_frames = int(np.floor(duration / settings.frame_interval + 1e-9))
    frames = []
    try:
        renderer = mujoco.Renderer(model, settings.height, settings.width)
    except Exception as exc:  # the GL backend reports failures with several exception types
        raise RenderError(f"offscreen rendering with MUJOCO_GL={os.environ.get('MUJOCO_GL')} failed: {exc}") from exc
    with renderer:
        for i in range(n_frames):
            target = i * settings.frame_interval
            while sim.time < target - 0.5 * sim.timestep:
                sim.step()
            renderer.update_scene(sim.data, camera=settings.camera)
            frames.append(renderer.render())
            if on_frame is not None:
                on_frame(i)
    out.parent.mkdir(parents=True, exist_ok=True)
    mediapy.write_video(str(out), frames, fps=settings.fps)
    return len(frames)
