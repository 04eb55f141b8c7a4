"""A simulation paced to wall-clock time: the loop of an interactive viewer or a
hardware-in-the-loop set-up.

:class:`RealTimePacer` advances a :class:`~hybridsusp_mj.simulator.Simulator` in chunks of
``speed * period`` simulated seconds (``sim.run(chunk, record=False)``, one call of the compiled
loop each) and sleeps until the wall-clock time at which the chunk's end is due: ``speed``
simulated seconds per wall-clock second, a chunk every ``period`` s of wall-clock time. Each
``sim.run`` call costs some milliseconds of set-up whatever its length, which sets the shortest
period that keeps pace.

A chunk that ends more than ``lag_tolerance`` after its due time falls behind: the lag is
counted, reported to ``on_behind`` and the schedule restarts from now, so the simulation goes on
at pace instead of racing to catch up. Lateness within the tolerance is made up by the next
chunks (they sleep less). :func:`run_realtime` runs a given duration and returns the
:class:`PacingReport`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["RealTimePacer", "PacingReport", "Lag", "run_realtime"]


@dataclass(frozen=True)
class Lag:
    """One chunk that ended behind schedule."""

    sim_time: float
    """Simulated time (s) at the end of the chunk."""
    lag: float
    """Wall-clock seconds by which it was late."""


@dataclass(frozen=True)
class PacingReport:
    """How well a paced run kept up with wall-clock time."""

    simulated: float
    """Simulated seconds advanced."""
    wall: float
    """Wall-clock seconds the run took (pauses excluded)."""
    speed: float
    """Requested simulated seconds per wall-clock second."""
    chunks: int
    late_chunks: int
    """Chunks that ended more than the tolerance behind their due time."""
    max_lag: float
    """Largest lag of a late chunk (s of wall-clock time, 0 if none)."""
    time_lost: float
    """Wall-clock seconds lost to late chunks in all: how far the run is behind real time."""

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second achieved."""
        return self.simulated / self.wall if self.wall > 0 else math.nan

    @property
    def kept_pace(self) -> bool:
        return self.late_chunks == 0


class RealTimePacer:
    """Steps ``sim`` paced to ``speed`` x wall-clock time, a chunk every ``period`` wall-clock s.

    ``on_chunk(sim, recording)`` runs after each chunk (drawing, I/O) and counts as part of the
    chunk's time; ``recording`` is the chunk's :class:`~hybridsusp_mj.recording.Recording` with
    ``record=True``, else None. ``on_behind(Lag)`` is told of each late chunk. ``clock`` and ``sleep`` are the
    wall-clock (``time.perf_counter``, ``time.sleep``).
    """

    def __init__(
        self,
        sim,
        speed: float = 1.0,
        period: float = 1.0 / 30.0,
        *,
        lag_tolerance: float = 0.05,
        record: bool = False,
        on_chunk: Callable[[object, object], None] | None = None,
        on_behind: Callable[[Lag], None] | None = None,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        for name, value in (("speed", speed), ("period", period)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(lag_tolerance) and lag_tolerance >= 0):
            raise ValueError(f"lag_tolerance must be a finite number >= 0 s, got {lag_tolerance!r}")
        self.sim = sim
        self.speed = speed
        # whole control periods, so that recorded rows stay on the control ticks
        every = getattr(sim, "control_every", 1)
        self.steps_per_chunk = every * max(1, round(speed * period / (sim.timestep * every)))
        self.lag_tolerance = lag_tolerance
        self.record = record
        self.on_chunk = on_chunk
        self.on_behind = on_behind
        self.clock = clock
        self.sleep = sleep
        self.lags: list[Lag] = []
        self.chunks = 0
        self._simulated = 0.0
        self._wall = 0.0
        self.restart()

    def restart(self) -> None:
        """Take the schedule from here: the next chunk is due ``period`` from now (after a
        pause, a reset or a jump in simulated time); the time since the last chunk does not
        count as run time."""
        self._reschedule()
        self._last_wall = self._anchor_wall

    def _reschedule(self) -> None:
        self._anchor_wall = self.clock()
        self._since_anchor = 0.0  # simulated seconds run since the anchor

    def due(self) -> float:
        """The wall-clock time at which the chunks run since the schedule's start are due."""
        return self._anchor_wall + self._since_anchor / self.speed

    def advance(self, duration: float | None = None) -> bool:
        """Run one chunk (or ``duration`` s if shorter), call ``on_chunk``, then sleep until it
        is due; returns False if it ended behind schedule (the schedule then restarts). The
        schedule counts the simulated time the chunks ran, so ``on_chunk`` may reset the
        simulator (then call :meth:`restart`)."""
        start = self.sim.time
        steps = self.steps_per_chunk
        if duration is not None:
            steps = min(steps, round(duration / self.sim.timestep))
        recording = self.sim.run(steps * self.sim.timestep, record=self.record) if steps > 0 else None
        end = self.sim.time
        self.chunks += 1
        self._simulated += end - start
        self._since_anchor += end - start
        if self.on_chunk is not None:
            self.on_chunk(self.sim, recording if self.record else None)
        now = self.clock()
        wait = self.due() - now
        on_time = wait >= -self.lag_tolerance
        if wait > 0:
            self.sleep(wait)
        elif not on_time:
            lag = Lag(sim_time=end, lag=-wait)
            self.lags.append(lag)
            if self.on_behind is not None:
                self.on_behind(lag)
            self._reschedule()
        now = self.clock()
        self._wall += now - self._last_wall
        self._last_wall = now
        return on_time

    def report(self) -> PacingReport:
        """The pacing so far."""
        return PacingReport(
            simulated=self._simulated,
            wall=self._wall,
            speed=self.speed,
            chunks=self.chunks,
            late_chunks=len(self.lags),
            max_lag=max((x.lag for x in self.lags), default=0.0),
            time_lost=sum(x.lag for x in self.lags),
        )


def run_realtime(
    sim,
    duration: float,
    speed: float = 1.0,
    period: float = 1.0 / 30.0,
    **options,
) -> PacingReport:
    """Simulate ``duration`` s of ``sim`` paced to ``speed`` x wall-clock time; ``options`` go to
    :class:`RealTimePacer` (``lag_tolerance``, ``record``, ``on_chunk``, ``on_behind``)."""
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a finite number > 0 s, got {duration!r}")
    pacer = RealTimePacer(sim, speed, period, **options)
    end = sim.time + duration
    while end - sim.time > 0.5 * sim.timestep:
        pacer.advance(end - sim.time)
    return pacer.report()
