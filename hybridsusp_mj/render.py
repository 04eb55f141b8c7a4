"""Offscreen video of a simulation (MuJoCo's Renderer through EGL, OSMesa as fallback).

``MUJOCO_GL`` must be chosen before :mod:`mujoco` creates a context; :func:`ensure_gl_backend`
sets EGL unless the user chose otherwise. The CLI retries once with OSMesa when EGL fails.

The scenes' own visual settings (models/stage.xml) are chosen for a CPU renderer (llvmpipe): a
1024 shadow map and no multisampling render 640x480 at about 30 frames/s on two cores, where
MuJoCo's 4096 map with 4x multisampling gives about 10. ``quality="high"`` sets a large shadow
map and 8x multisampling on the model before rendering, for a slow, smooth render.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import textwrap
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hybridsusp_mj.atomic_files import WriteError, atomic_path, make_folder

__all__ = ["PIXEL_FORMAT", "QUALITY", "LivePanel", "RenderError", "VideoSettings", "ensure_gl_backend", "prepare_model",
           "render_video"]

QUALITY = {"fast": None, "high": {"shadowsize": 4096, "offsamples": 8}}
"""Render quality: ``fast`` keeps the scene file's settings, ``high`` sets these ``visual/quality``
fields."""
ENCODER_PRESET = {"fast": "ultrafast", "high": "slow"}
"""The H.264 encoder's speed preset for each quality. At the same quantiser the image is the same
and the file differs: ultrafast encodes the panel video about 1.3x faster than x264's default
(medium) into a file about twice as large (about 150 kB per second of 1120x480 video)."""


PIXEL_FORMAT = "yuv420p"
"""The encoded pixel format: the one H.264 profile (High) that every browser plays; it needs even
sizes, which :class:`VideoSettings` requires."""


class RenderError(RuntimeError):
    """Offscreen rendering is not available or the video could not be written."""


def ensure_gl_backend() -> str:
    """Select EGL for offscreen rendering unless MUJOCO_GL is already set; returns the backend."""
    return os.environ.setdefault("MUJOCO_GL", "egl")


@dataclass(frozen=True)
class VideoSettings:
    """What the video shows and how: camera, size, frame rate, playback speed and quality."""

    camera: str = "corner"
    width: int = 640
    height: int = 480
    fps: float = 30.0
    speed: float = 1.0
    """Playback speed: 0.25 plays four times slower than real time (slow motion)."""
    panel: bool = False
    """Add a panel of live plots (body acceleration, tire force, actuator stroke) to the right;
    the video is then ``width + height`` pixels wide."""
    quality: str = "fast"
    """``fast`` (the scene's CPU-friendly settings) or ``high`` (see :data:`QUALITY`)."""
    title: str = ""
    """The scenario, shown above the live panel."""

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 1920 and 16 <= self.height <= 1080):
            raise ValueError(f"video size {self.width}x{self.height} must lie within 16x16..1920x1080")
        if self.width % 2 or self.height % 2:
            raise ValueError(f"video size {self.width}x{self.height}: width and height must be even (the "
                             f"{PIXEL_FORMAT} H.264 that browsers play halves the colour resolution)")
        if not (1.0 <= self.fps <= 240.0):
            raise ValueError(f"fps must lie in 1..240, got {self.fps}")
        if not (0.01 <= self.speed <= 10.0):
            raise ValueError(f"speed must lie in 0.01..10, got {self.speed}")
        if self.quality not in QUALITY:
            raise ValueError(f"quality must be one of {', '.join(QUALITY)}, got {self.quality!r}")

    @property
    def frame_interval(self) -> float:
        """Simulated seconds between two frames."""
        return self.speed / self.fps

    def frame_count(self, duration: float) -> int:
        """Frames of a video of ``duration`` simulated seconds."""
        return int(np.floor(duration / self.frame_interval + 1e-9))


def prepare_model(model, settings: VideoSettings) -> None:
    """Size the model's offscreen buffer to the video and apply the render quality (visual fields
    only: the physics does not read them)."""
    model.vis.global_.offwidth, model.vis.global_.offheight = settings.width, settings.height
    for field, value in (QUALITY[settings.quality] or {}).items():
        setattr(model.vis.quality, field, value)


def render_video(
    sim,
    duration: float,
    out: Path,
    settings: VideoSettings = VideoSettings(),
    on_frame: Callable[[int], None] | None = None,
) -> int:
    """Run ``sim`` for ``duration`` s, rendering a frame every ``settings.frame_interval`` of
    simulated time, and stream an MP4 to ``out`` (ffmpeg encodes in its own process while the
    next frame is simulated and rendered; the file appears whole when done); returns the number
    of frames."""
    ensure_gl_backend()
    import imageio_ffmpeg
    import mediapy
    import mujoco

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    model = sim.model
    if settings.camera not in [model.camera(i).name for i in range(model.ncam)]:
        cams = ", ".join(model.camera(i).name for i in range(model.ncam)) or "none"
        raise ValueError(f"unknown camera {settings.camera!r}; this scene has: {cams}")
    prepare_model(model, settings)
    n_frames = settings.frame_count(duration)
    panel = LivePanel(sim.rig, settings.height, settings.height, title=settings.title) if settings.panel else None
    try:
        renderer = mujoco.Renderer(model, settings.height, settings.width)
    except Exception as exc:  # the GL backend reports failures with several exception types
        raise RenderError(f"offscreen rendering with MUJOCO_GL={os.environ.get('MUJOCO_GL')} failed: {exc}") from exc
    width = settings.width + (settings.height if panel is not None else 0)
    make_folder(out.parent)
    with renderer, atomic_path(out) as temporary:
        writer = mediapy.VideoWriter(str(temporary), shape=(settings.height, width), fps=settings.fps, qp=20,
                                     encoded_format=PIXEL_FORMAT,
                                     ffmpeg_args=["-preset", ENCODER_PRESET[settings.quality]])
        with _encoder_errors(out, writer):
            writer.__enter__()
        try:
            for i in range(n_frames):
                ahead = i * settings.frame_interval - sim.time
                if ahead > 0.5 * sim.timestep:
                    recording = sim.run(ahead, record=panel is not None)
                    if panel is not None:
                        panel.add(recording)
                renderer.update_scene(sim.data, camera=settings.camera)
                image = renderer.render()
                if panel is not None:
                    image = np.hstack([image, panel.draw(sim.time)])
                with _encoder_errors(out, writer):
                    writer.add_image(image)
                if on_frame is not None:
                    on_frame(i)
        except BaseException:
            with contextlib.suppress(Exception):  # the first error is the one to report
                writer.close()
            raise
        with _encoder_errors(out, writer):
            writer.close()
    return n_frames


WRITE_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EACCES, errno.EPERM, errno.EROFS, errno.EIO)
"""The system's reasons a write fails, looked for in ffmpeg's messages."""


@contextlib.contextmanager
def _encoder_errors(out: Path, writer) -> Iterator[None]:
    """ffmpeg stopping (disk full) as a :class:`WriteError` naming ``out`` with the encoder's last
    line, not mediapy's multi-line message about the temporary file. Where the pipe to ffmpeg
    broke, closing the writer collects ffmpeg's exit and its reason (the first close may meet the
    broken pipe again)."""
    try:
        yield
    except (RuntimeError, OSError) as exc:
        reason: BaseException = exc
        for _ in range(2 if isinstance(exc, BrokenPipeError) else 0):
            try:
                writer.close()
                break
            except (RuntimeError, OSError) as closed:
                reason = closed
                if isinstance(closed, RuntimeError):  # ffmpeg's exit, with its words
                    break
        text = str(reason)
        system = [os.strerror(code) for code in WRITE_ERRNOS if os.strerror(code) in text]
        lines = [re.sub(r"^\[[^]]*\]\s*", "", line.strip()) for line in text.splitlines() if line.strip()]
        words = system[0] if system else lines[-1] if lines else type(reason).__name__
        raise WriteError(out, RuntimeError(words)) from exc


PANEL_CHANNELS = (
    # signal, scale to the unit shown, smallest span shown, label, colour
    ("body_acc", 1.0, 2.0, "body acc (m/s$^2$)", "tab:blue"),
    ("tire_force", 1e-3, 0.5, "tire force (kN)", "tab:red"),
    ("actuator_pos", 1e3, 2.0, "actuator $x_r$ (mm)", "tab:green"),
)


class LivePanel:
    """Scrolling plots of the last ``window`` seconds drawn into an RGB image next to the 3-D view.

    Matplotlib blitting: the axes, labels and ticks are drawn once into a background; each frame
    restores it and draws only the three lines. An axis follows its signal: when the signal
    leaves the axis' range, or fills less than a quarter of it, the limits are set afresh (1.5 times
    the signal's range, at least the channel's smallest span, so a flat signal shows as flat) and
    the background is redrawn (about 0.1 s, rare: a clip with a bump redraws a few times).
    """

    def __init__(self, rig, width: int, height: int, window: float = 2.0, title: str = "",
                 sample_interval: float = 0.004) -> None:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.window, self.sample_interval = window, sample_interval
        dpi = 100
        self.figure = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        title = textwrap.fill(title, width=int(width / 5.5))
        lines = title.count("\n") + 1 if title else 0
        self.figure.subplots_adjust(left=0.16, right=0.97, bottom=0.09, top=0.98 - lines * 14 / height, hspace=0.12)
        self.canvas = FigureCanvasAgg(self.figure)
        self.axes = self.figure.subplots(len(PANEL_CHANNELS), 1, sharex=True)
        static = {"body_acc": 0.0, "tire_force": rig.static.tire_force * 1e-3,
                  "actuator_pos": rig.params.actuator_operating_point * 1e3}
        self.lines = []
        for ax, (name, _, span, label, colour) in zip(self.axes, PANEL_CHANNELS):
            ax.set_xlim(-window, 0.0)
            ax.set_ylim(static[name] - span, static[name] + span)
            ax.set_ylabel(label, fontsize=7)
            ax.tick_params(labelsize=6)
            ax.ticklabel_format(axis="y", useOffset=False)
            ax.grid(True, alpha=0.3)
            self.lines.append(ax.plot([], [], color=colour, lw=1.0, animated=True)[0])
        self.axes[-1].set_xlabel("time before now (s)", fontsize=7)
        if title:
            self.figure.suptitle(title, fontsize=7, y=0.995, va="top")
        self.times = np.empty(0)
        self.values = np.empty((0, len(PANEL_CHANNELS)))
        self.redraws = 0
        self._draw_background()

    def _draw_background(self) -> None:
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.figure.bbox)
        self.redraws += 1

    def add(self, recording) -> None:
        """Append a recording's samples, thinned to about one per ``sample_interval``."""
        t = recording.time
        if t.size == 0:
            return
        step = max(1, round(float(self.sample_interval / max(np.median(np.diff(t)), 1e-12)))) if t.size > 1 else 1
        pick = slice(None, None, step)
        new = np.column_stack([recording[name][pick] * scale for name, scale, *_ in PANEL_CHANNELS])
        self.times = np.concatenate([self.times, t[pick]])
        self.values = np.concatenate([self.values, new])
        keep = self.times >= self.times[-1] - self.window - 0.1
        self.times, self.values = self.times[keep], self.values[keep]

    def draw(self, now: float) -> np.ndarray:
        """The panel at simulated time ``now`` as an RGB image."""
        keep = self.times >= now - self.window
        t, values = self.times[keep] - now, self.values[keep]
        if t.size >= 2 and self._follow(values):
            self._draw_background()
        self.canvas.restore_region(self.background)
        for ax, line, k in zip(self.axes, self.lines, range(values.shape[1])):
            line.set_data(t, values[:, k])
            ax.draw_artist(line)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def _follow(self, values: np.ndarray) -> bool:
        """Set new limits where a signal left its axis or fills too little of it; True if any."""
        from matplotlib.ticker import MaxNLocator

        changed = False
        for ax, (_, _, span, *_), lo, hi in zip(self.axes, PANEL_CHANNELS, values.min(0), values.max(0)):
            bottom, top = ax.get_ylim()
            needed = max(hi - lo, span)
            if bottom <= lo and hi <= top and top - bottom <= 4.0 * needed:
                continue
            centre, half = 0.5 * (lo + hi), 0.75 * needed
            ticks = MaxNLocator(5).tick_values(centre - half, centre + half)
            ax.set_ylim(ticks[0], ticks[-1])
            changed = True
        return changed
