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

__all__ = ["VideoSettings", "ensure_gl_backend", "RenderError", "render_video", "LivePanel"]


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
    panel: bool = False
    """Add a panel of live plots (body acceleration, tire force, actuator stroke) to the right;
    the video is then ``width + height`` pixels wide."""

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
    import imageio_ffmpeg
    import mediapy
    import mujoco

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
    panel = LivePanel(sim, settings.height, settings.height) if settings.panel else None
    sample_every = max(1, int(round(0.004 / sim.timestep)))
    try:
        renderer = mujoco.Renderer(model, settings.height, settings.width)
    except Exception as exc:  # the GL backend reports failures with several exception types
        raise RenderError(f"offscreen rendering with MUJOCO_GL={os.environ.get('MUJOCO_GL')} failed: {exc}") from exc
    with renderer:
        for i in range(n_frames):
            target = i * settings.frame_interval
            while sim.time < target - 0.5 * sim.timestep:
                sim.step()
                if panel is not None and sim.step_count % sample_every == 0:
                    panel.sample(sim)
            renderer.update_scene(sim.data, camera=settings.camera)
            image = renderer.render()
            if panel is not None:
                panel.sample(sim)
                image = np.hstack([image, panel.draw(sim.time)])
            frames.append(image)
            if on_frame is not None:
                on_frame(i)
    out.parent.mkdir(parents=True, exist_ok=True)
    mediapy.write_video(str(out), frames, fps=settings.fps)
    return len(frames)


class LivePanel:
    """Scrolling plots drawn into an RGB image next to the 3-D view.

    The axes, labels and ticks are drawn once with matplotlib; each frame only rasterises the
    lines of the last ``window`` seconds with numpy, which keeps rendering fast.
    """

    def __init__(self, sim, width: int, height: int, window: float = 2.0) -> None:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        static = sim.rig.static.tire_force
        stroke = sim.rig.params.hydraulics.stroke
        self.channels = (
            ("body_acc", 1.0, (-6.0, 6.0), "body acc (m/s^2)", (31, 119, 180)),
            ("tire_force", 1e-3, (0.0, 2.5 * static * 1e-3), "tire force (kN)", (214, 39, 40)),
            ("actuator_pos", 1e3, (0.0, stroke * 1e3), "actuator x_r (mm)", (44, 160, 44)),
        )
        self.window = window
        dpi = 100
        fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        canvas = FigureCanvasAgg(fig)
        axes = fig.subplots(len(self.channels), 1, sharex=True)
        for ax, (_, _, limits, label, _) in zip(axes, self.channels):
            ax.set_xlim(-window, 0.0)
            ax.set_ylim(*limits)
            ax.set_ylabel(label, fontsize=7)
            ax.tick_params(labelsize=6)
            ax.grid(True, alpha=0.3)
        axes[-1].set_xlabel("time before now (s)", fontsize=7)
        fig.tight_layout(pad=0.4)
        canvas.draw()
        self.background = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        self.height = self.background.shape[0]
        self.transforms = [ax.transData for ax in axes]
        self.times: list[float] = []
        self.values: list[tuple[float, ...]] = []

    def sample(self, sim) -> None:
        y = sim.measurements()
        self.times.append(sim.time)
        self.values.append(tuple(y[name] * scale for name, scale, *_ in self.channels))

    def draw(self, now: float) -> np.ndarray:
        image = self.background.copy()
        t = np.asarray(self.times)
        keep = t >= now - self.window
        if keep.sum() < 2:
            return image
        values = np.asarray(self.values)[keep]
        for k, (transform, channel) in enumerate(zip(self.transforms, self.channels)):
            lo, hi = channel[2]
            data = np.column_stack([t[keep] - now, np.clip(values[:, k], lo, hi)])
            pixels = transform.transform(data)
            self._polyline(image, pixels[:, 0], self.height - 1 - pixels[:, 1], channel[4])
        return image

    @staticmethod
    def _polyline(image: np.ndarray, x: np.ndarray, y: np.ndarray, color: tuple[int, int, int]) -> None:
        n = np.maximum(np.abs(np.diff(x)), np.abs(np.diff(y))).astype(int) + 1
        steps = np.concatenate([np.linspace(0.0, 1.0, m, endpoint=False) for m in n])
        index = np.repeat(np.arange(len(n)), n)
        px = np.rint(x[index] + steps * np.diff(x)[index]).astype(int)
        py = np.rint(y[index] + steps * np.diff(y)[index]).astype(int)
        h, w = image.shape[:2]
        for dy in (0, 1):
            inside = (px >= 0) & (px < w) & (py + dy >= 0) & (py + dy < h)
            image[py[inside] + dy, px[inside]] = color
