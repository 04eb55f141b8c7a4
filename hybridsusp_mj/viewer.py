"""The interactive viewer: MuJoCo's passive viewer (``mujoco.viewer.launch_passive``) showing the
full simulation - suspension, controller, road - paced to wall-clock time by
:class:`~hybridsusp_mj.realtime.RealTimePacer`.

Keys: space pauses and resumes, backspace restarts the run from the ``static`` keyframe (the
simulator's state at construction). The stage's cameras are in the left panel's camera list
(``[`` and ``]`` step through them). Figures on the right show the last :data:`FIGURE_WINDOW`
seconds of body acceleration, dynamic wheel load, wheel travel and actuator stroke, sampled at
every control tick.

The viewer opens a window through GLFW, so it needs a display and ``MUJOCO_GL=glfw``.
"""

from __future__ import annotations

import math
import os
import threading
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from hybridsusp_mj.realtime import PacingReport, RealTimePacer

__all__ = ["FIGURE_WINDOW", "ViewerOptions", "check_display", "view"]

FIGURE_WINDOW = 4.0
"""Seconds of history in each figure."""

FIGURE_SAMPLE = 0.005
"""Seconds between two points of a figure (the figures hold at most ``mujoco.mjMAXLINEPNT``)."""

KEY_SPACE, KEY_BACKSPACE = 32, 259
"""GLFW key codes."""


@dataclass(frozen=True)
class ViewerOptions:
    """How the viewer runs: pace, first camera, and an optional end."""

    speed: float = 1.0
    """Simulated seconds per wall-clock second."""
    camera: str | None = "corner"
    """Fixed camera to start with (None: MuJoCo's free camera)."""
    duration: float | None = None
    """Close the viewer after this many simulated seconds (None: when the window is closed)."""
    period: float = 1.0 / 30.0
    """Wall-clock seconds between two frames (one chunk of simulation each)."""

    def __post_init__(self) -> None:
        for name in ("speed", "duration", "period"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"viewer {name} must be a finite number > 0, got {value!r}")


OFFSCREEN_HINT = "use 'hybridsusp render SCENE --out video.mp4' for an offscreen video"


def check_display() -> None:
    """ValueError unless an X or Wayland display is there for the viewer's window: GLFW is
    started and a hidden window opened and closed again, GLFW's own error reports collected into
    the one message (MuJoCo's viewer would print them and exit the process)."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ValueError(f"the interactive viewer needs a display ($DISPLAY is not set); {OFFSCREEN_HINT}")
    try:
        import glfw
    except Exception as exc:  # the GLFW library missing or failing to load
        reason = " ".join(str(exc).split())
        raise ValueError(f"the interactive viewer needs GLFW ({reason}); {OFFSCREEN_HINT}") from None
    reports: list[str] = []

    def collect(code, description) -> None:
        reports.append(description.decode(errors="replace") if isinstance(description, bytes) else str(description))

    previous = glfw.set_error_callback(collect)
    try:
        window = None
        if glfw.init():
            glfw.window_hint(glfw.VISIBLE, glfw.FALSE)
            window = glfw.create_window(16, 16, "hybridsusp display check", None, None)
            if window:
                glfw.destroy_window(window)
            glfw.terminate()
    finally:
        glfw.set_error_callback(previous)
    if not window:
        where = f"DISPLAY={os.environ.get('DISPLAY')!r}" if os.environ.get("DISPLAY") else "the Wayland display"
        reason = "; ".join(reports) or "GLFW could not open a window"
        raise ValueError(f"the interactive viewer cannot open a window on {where} ({reason}); {OFFSCREEN_HINT}")


class Figures:
    """The viewer's figure overlay: one MjvFigure per signal, scrolling over the last
    :data:`FIGURE_WINDOW` seconds, stacked on the right of the window.

    ``handle.set_figures`` and ``handle.set_texts`` wait for the viewer to draw a frame, so a
    thread of its own hands them over: :meth:`add` and :meth:`set_status` only store what to
    show, and the pacing loop never waits on drawing.
    """

    def __init__(self, sim, handle) -> None:
        static_load = sim.rig.static.tire_force
        # (signal, scale, offset, title, colour)
        self.channels = (
            ("body_acc", 1.0, 0.0, "body acceleration (m/s^2)", (0.12, 0.47, 0.71)),
            ("tire_force", 1e-3, -static_load * 1e-3, "dynamic wheel load (kN)", (0.84, 0.15, 0.16)),
            ("wheel_travel", 1e3, 0.0, "wheel travel (mm)", (0.58, 0.40, 0.74)),
            ("actuator_pos", 1e3, 0.0, "actuator stroke x_r (mm)", (0.17, 0.63, 0.17)),
        )
        self.figures = []
        for _, _, _, title, colour in self.channels:
            figure = mujoco.MjvFigure()
            mujoco.mjv_defaultFigure(figure)
            figure.title = title
            figure.xlabel = "time before now (s)"
            figure.flg_extend = 1
            figure.range[0] = (-FIGURE_WINDOW, 0.0)
            figure.linergb[0] = colour
            figure.linewidth = 1.5
            figure.figurergba[3] = 0.6
            figure.gridsize = (5, 5)
            self.figures.append(figure)
        self.handle = handle
        self._lock = threading.Lock()
        self._new = threading.Event()
        self._stop = False
        self.status = ("", "")
        self.clear()
        self._thread = threading.Thread(target=self._hand_over, name="viewer figures", daemon=True)
        self._thread.start()

    def clear(self) -> None:
        with self._lock:
            self.times = np.empty(0)
            self.values = np.empty((0, len(self.channels)))
        self._new.set()

    def add(self, recording) -> None:
        """Append a chunk's recorded rows, thinned to :data:`FIGURE_SAMPLE`."""
        if recording is None or recording.time.size == 0:
            return
        spacing = float(np.median(np.diff(recording.time))) if recording.time.size > 1 else FIGURE_SAMPLE
        rows = slice(None, None, max(1, round(FIGURE_SAMPLE / spacing)))
        values = np.column_stack([recording[name][rows] * scale + offset for name, scale, offset, *_ in self.channels])
        with self._lock:
            times = np.concatenate([self.times, recording.time[rows]])
            keep = times >= times[-1] - FIGURE_WINDOW
            self.times, self.values = times[keep], np.concatenate([self.values, values])[keep]
        self._new.set()

    def set_status(self, left: str, right: str) -> None:
        """The two columns of the text box at the bottom left."""
        self.status = (left, right)
        self._new.set()

    def close(self) -> None:
        self._stop = True
        self._new.set()
        self._thread.join()

    def _hand_over(self) -> None:
        while True:
            self._new.wait()
            self._new.clear()
            if self._stop or not self.handle.is_running():
                return
            with self._lock:
                times, values = self.times, self.values
            n = min(times.size, mujoco.mjMAXLINEPNT)
            viewport = self.handle.viewport
            width, height = viewport.width // 3, viewport.height // len(self.figures)
            placed = []
            for k, figure in enumerate(self.figures):
                figure.linepnt[0] = n
                if n:
                    figure.linedata[0, 0 : 2 * n : 2] = times[-n:] - times[-1]
                    figure.linedata[0, 1 : 2 * n : 2] = values[-n:, k]
                rect = mujoco.MjrRect(viewport.left + viewport.width - width,
                                      viewport.bottom + viewport.height - (k + 1) * height, width, height)
                placed.append((rect, figure))
            self.handle.set_figures(placed)
            self.handle.set_texts((None, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, *self.status))


class Keys:
    """What the keyboard asked for since the main loop last looked (set from the viewer's thread)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.paused = False
        self._restart = False

    def __call__(self, key: int) -> None:
        with self._lock:
            if key == KEY_SPACE:
                self.paused = not self.paused
            elif key == KEY_BACKSPACE:
                self._restart = True

    def take_restart(self) -> bool:
        with self._lock:
            asked, self._restart = self._restart, False
            return asked


def _camera_id(model, name: str) -> int:
    cameras = [model.camera(i).name for i in range(model.ncam)]
    if name not in cameras:
        raise ValueError(f"unknown camera {name!r}; this scene has: {', '.join(cameras) or 'none'}")
    return cameras.index(name)


def view(sim, options: ViewerOptions = ViewerOptions(), on_event=None) -> PacingReport:
    """Show ``sim`` in MuJoCo's passive viewer, paced to ``options.speed`` x wall-clock time,
    until the window is closed or ``options.duration`` simulated seconds have run; returns the
    pacing of the run (pauses excluded). ``on_event(text)`` hears "open" once the window is up,
    then "paused at T s", "resumed" and "restarted at T s"."""
    tell = on_event if on_event is not None else (lambda text: None)
    camera = _camera_id(sim.model, options.camera) if options.camera is not None else None
    check_display()
    from mujoco import viewer as mujoco_viewer  # imports GLFW

    start = sim.get_checkpoint()
    sim.run(options.period * options.speed, record=True)  # the first call loads the compiled loop
    sim.set_checkpoint(start)
    keys = Keys()
    status = {"behind": 0, "restart": None}  # restart: the simulated time at which it was asked

    def on_behind(lag) -> None:
        status["behind"] += 1

    def on_chunk(sim, recording) -> None:
        figures.add(recording)
        state = "paused" if keys.paused else f"{options.speed:g}x real time"
        figures.set_status("time\npace\nbehind\nkeys",
                           f"{sim.time:.2f} s\n{state}\n{status['behind']} frames\nspace pause, backspace restart")
        time_before, qpos_before = sim.data.time, sim.data.qpos.copy()
        handle.sync()
        # MuJoCo's own reset (backspace, the Reset button) puts the data at qpos0 during sync
        moved = sim.data.time != time_before or not np.array_equal(sim.data.qpos, qpos_before)
        if keys.take_restart() or moved:
            status["restart"] = time_before

    before = set(threading.enumerate())
    try:
        handle = mujoco_viewer.launch_passive(sim.model, sim.data, key_callback=keys, show_right_ui=False)
    except Exception as exc:  # GLFW reports a missing or refused display with several types
        raise RuntimeError(
            f"could not open the viewer window on display {os.environ.get('DISPLAY')!r} ({exc}); "
            "use 'hybridsusp render SCENE --out video.mp4' for an offscreen video"
        ) from exc
    figures = Figures(sim, handle)
    try:
        if camera is not None:
            with handle.lock():
                handle.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
                handle.cam.fixedcamid = camera
        pacer = RealTimePacer(sim, options.speed, options.period, record=True,
                              on_chunk=on_chunk, on_behind=on_behind)
        on_chunk(sim, None)
        tell("open")
        pacer.restart()
        end = sim.time + options.duration if options.duration is not None else None
        paused = False
        while handle.is_running():
            if status["restart"] is not None:
                tell(f"restarted at {status['restart']:.3f} s")
                status["restart"] = None
                sim.set_checkpoint(start)
                figures.clear()
                end = sim.time + options.duration if options.duration is not None else None
                on_chunk(sim, None)
                pacer.restart()
            if keys.paused != paused:
                paused = keys.paused
                tell(f"paused at {sim.time:.3f} s" if paused else "resumed")
            if paused:
                on_chunk(sim, None)
                time.sleep(options.period)
                pacer.restart()
                continue
            if end is not None and end - sim.time <= 0.5 * sim.timestep:
                break
            pacer.advance(end - sim.time if end is not None else None)
    finally:
        figures.close()
        handle.close()
        # the window goes with the viewer's threads: let them end before GLFW is terminated at exit
        for thread in set(threading.enumerate()) - before:
            thread.join(timeout=5.0)
    return pacer.report()
