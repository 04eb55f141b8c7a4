"""A simulator's run paused at every control tick, so that a caller outside the loop (a
reinforcement-learning agent, a co-simulation master) gives the commands.

The simulator runs its one loop, :meth:`~hybridsusp_mj.simulator.Simulator.run`, for the whole
episode inside a greenlet; its controller is a :class:`TickController` whose ``update`` hands the
tick's measurements to the caller and returns the commands the caller sends back. Nothing of the
physics step is repeated here: a tick of :class:`TickDriver` is exactly a control tick of
``hybridsusp run`` with a controller called from Python.

Greenlets switch only within one thread: a driver is used from the thread that started it
(Gymnasium's ``AsyncVectorEnv`` runs each environment in its own process).
"""

from __future__ import annotations

from dataclasses import dataclass

import greenlet

from hybridsusp_mj.control import Commands, Measurements, RigDescription
from hybridsusp_mj.simulator import Recording, SimulationDiverged, Simulator

__all__ = ["TickController", "TickDriver", "Tick", "EpisodeEnd"]


class TickController:
    """The controller plug-in of a driven simulator: each ``update`` switches to the caller."""

    wall_clock_guard = False
    """No controller guard (:mod:`hybridsusp_mj.controller_guard`): between ticks the agent's code
    runs, for as long as it likes, with the run's ``update`` call suspended in its greenlet; a
    guard's alarms would fire into the agent's code."""

    def __init__(self) -> None:
        self.driver: TickDriver | None = None

    def reset(self, rig: RigDescription) -> None:
        self.description = rig

    def update(self, t: float, y: Measurements) -> Commands:
        return self.driver._caller.switch(Tick(t, y))


@dataclass(frozen=True)
class Tick:
    """A control tick the run paused at: its time (s) and the controller's measurements."""

    time: float
    measurements: Measurements


@dataclass(frozen=True)
class EpisodeEnd:
    """The run ended: its recording, and the divergence that stopped it (None: it ran its
    duration)."""

    recording: Recording
    diverged: SimulationDiverged | None = None


class TickDriver:
    """Runs ``sim`` (whose suspension's controller is ``controller``) for ``duration`` s, pausing
    at each control tick: :meth:`start` returns the first :class:`Tick`, :meth:`send` gives a
    tick's commands and returns the next tick or the :class:`EpisodeEnd`."""

    def __init__(self, sim: Simulator, controller: TickController, duration: float) -> None:
        if sim.suspension is None or sim.suspension.controller is not controller:
            raise ValueError("the driven simulator's controller must be its TickController")
        self.sim = sim
        self.duration = duration
        controller.driver = self
        self._run = greenlet.greenlet(self._episode)
        self._caller = greenlet.getcurrent()

    def _episode(self) -> EpisodeEnd:
        try:
            return EpisodeEnd(self.sim.run(self.duration))
        except SimulationDiverged as exc:
            return EpisodeEnd(exc.recording, exc)

    def start(self) -> Tick | EpisodeEnd:
        self._caller = greenlet.getcurrent()
        return self._run.switch()

    def send(self, commands: Commands) -> Tick | EpisodeEnd:
        if self._run.dead:
            raise RuntimeError("the driven run has ended")
        return self._run.switch(commands)

    def close(self) -> None:
        """Abandon a paused run (its simulator is left inside a step: build a new one)."""
        if self._run:  # started and not dead
            self._run.throw()
