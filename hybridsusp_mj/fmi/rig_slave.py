"""The rig as an FMI 3.0 co-simulation slave (pythonfmu3): the script ``hybridsusp export-fmu``
packs into the FMU (:mod:`hybridsusp_mj.fmi.export`). It runs in the Python that loads the FMU,
which needs hybridsusp-mj installed (as every pythonfmu3 FMU needs its Python packages).

Parameters (fixed, start values from the exported scenario, ``resources/scenario.json``):
``scene``, ``configuration``, ``actuator_mode``, ``estimator``. Inputs: the configuration's
commands (``damper_current_c``, ``damper_current_r`` in A, ``actuator_reference`` in m,
``active_force`` in N; those of hardware the configuration lacks are ignored), applied at the
control tick that starts the step, and the road: ``road_height`` (m) and ``road_velocity``
(m/s) of the ram at the END of the communication step (a master gives a prescribed motion one
step ahead); the ram moves between its state at the step's start and these on a cubic Hermite
curve. Outputs at each communication point: the row ``hybridsusp run`` records there (the rig's
sensors, :data:`~hybridsusp_mj.compiled.loop.SENSOR_SIGNALS`, ``road`` being the ram's height,
then the suspension's signals, four renamed apart from the inputs: :data:`RENAMED`; the
cylinder's are NaN without a cylinder). The communication step
must be a whole number of control periods.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from pythonfmu3 import Float64, Fmi3Causality, Fmi3Slave, Fmi3Status, Fmi3Variability, String

from hybridsusp_mj.compiled.loop import CYLINDER_SIGNALS, SENSOR_SIGNALS, SUSPENSION_SIGNALS
from hybridsusp_mj.control import Commands
from hybridsusp_mj.roads import Road
from hybridsusp_mj.scenario import Scenario

PARAMETERS = ("scene", "configuration", "actuator_mode", "estimator")
COMMAND_INPUTS = ("damper_current_c", "damper_current_r", "actuator_reference", "active_force")
RENAMED = {"damper_current_c": "valve_current_c", "damper_current_r": "valve_current_r",
           "actuator_reference": "actuator_reference_applied", "active_force": "active_force_applied"}
"""Recorded signals whose output names differ from the command inputs' (the valves' currents,
the reference within the stroke, the parallel force after its lag)."""
OUTPUTS = tuple(RENAMED.get(n, n) for n in SENSOR_SIGNALS + SUSPENSION_SIGNALS + CYLINDER_SIGNALS)


class HermiteRoad(Road):
    """The ram over one communication step: from ``(z0, v0)`` at ``t0`` to ``(z1, v1)`` at
    ``t0 + dt`` on a cubic Hermite curve (held on its end tangent after it)."""

    kind = "cosimulation"
    duration = math.inf

    def __init__(self) -> None:
        self.t0, self.dt, self.z0, self.v0, self.z1, self.v1 = 0.0, 1.0, 0.0, 0.0, 0.0, 0.0

    def spec(self) -> str:
        raise ValueError("a co-simulation road has no spec: its values are the FMU's inputs")

    def _s(self, t: np.ndarray) -> np.ndarray:
        return np.minimum((t - self.t0) / self.dt, 1.0)

    def _displacement(self, t: np.ndarray) -> np.ndarray:
        s, dt = self._s(t), self.dt
        z = ((2 * s**3 - 3 * s**2 + 1) * self.z0 + (s**3 - 2 * s**2 + s) * dt * self.v0
             + (-2 * s**3 + 3 * s**2) * self.z1 + (s**3 - s**2) * dt * self.v1)
        return z + np.maximum(t - self.t0 - dt, 0.0) * self.v1

    def _velocity(self, t: np.ndarray) -> np.ndarray:
        s, dt = self._s(t), self.dt
        return ((6 * s**2 - 6 * s) * self.z0 / dt + (3 * s**2 - 4 * s + 1) * self.v0
                + (-6 * s**2 + 6 * s) * self.z1 / dt + (3 * s**2 - 2 * s) * self.v1)


class InputCommands:
    """The rig's controller: the slave's command inputs at each tick."""

    def __init__(self, slave: "HybridSuspensionRig") -> None:
        self.slave = slave

    def reset(self, rig) -> None:
        self.configuration = self.slave.configuration

    def update(self, t: float, y) -> Commands:
        s, c = self.slave, self.configuration
        currents = (s.damper_current_c, s.damper_current_r) if c in ("semi_active", "hybrid") else None
        return Commands(damper_currents=currents,
                        actuator_reference=s.actuator_reference if c in ("slow_active", "hybrid") else None,
                        active_force=s.active_force if c == "fully_active" else None)


class HybridSuspensionRig(Fmi3Slave):
    """The hybrid suspension quarter-car rig (hybridsusp-mj), see the module docstring."""

    author = "hybridsusp-mj"
    description = "MuJoCo quarter-car rig: CVD damper and series hydraulic actuator"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        found = Path(self.resources or ".") / "scenario.json"
        scenario = json.loads(found.read_text()) if found.is_file() else {}
        self.time = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        for name in PARAMETERS:
            setattr(self, name, str(scenario.get(name) or Scenario.__dataclass_fields__[name].default or "hybrid"))
            self.register_variable(String(name, causality=Fmi3Causality.parameter,
                                          variability=Fmi3Variability.fixed))
        self.control_period = float(scenario.get("control_period", 0.001))
        starts = {"damper_current_c": 0.6, "damper_current_r": 0.6,
                  "actuator_reference": scenario.get("actuator_operating_point", 0.0)}
        for name in COMMAND_INPUTS + ("road_height", "road_velocity"):
            setattr(self, name, float(starts.get(name, 0.0)))
            self.register_variable(Float64(name, causality=Fmi3Causality.input, start=getattr(self, name)))
        for name in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Float64(name, causality=Fmi3Causality.output))
        self.sim = None

    def exit_initialization_mode(self):
        scenario = Scenario(scene=self.scene, road="zero", configuration=self.configuration,
                            actuator_mode=self.actuator_mode, estimator=self.estimator,
                            control_period=self.control_period)
        self.sim = scenario.make_simulator(controller=InputCommands(self))
        self._ram = HermiteRoad()  # from the rest the zero road leaves the ram at
        self.sim.road = self._ram
        self.sim.road_changed()
        self._outputs()
        return True

    def _outputs(self) -> None:
        values = {name: math.nan for name in CYLINDER_SIGNALS}
        values.update(self.sim.sensor_measurements())
        values.update(self.sim.suspension_signals())
        for name, value in values.items():
            setattr(self, RENAMED.get(name, name), float(value))

    def do_step(self, current_time, step_size):
        sim, road = self.sim, self._ram
        periods = step_size / self.control_period
        if abs(periods - round(periods)) > 1e-9 * periods or round(periods) < 1 or abs(current_time - sim.time) > 1e-9:
            self.log(f"step {step_size} s at {current_time} s: steps are whole control periods "
                     f"({self.control_period} s) from the rig's time {sim.time} s", Fmi3Status.error)
            return False
        road.t0, road.dt = sim.time, step_size
        road.z0, road.v0 = road.z1, road.v1
        road.z1, road.v1 = self.road_height, self.road_velocity
        sim.road_changed()
        sim.run(round(periods) * self.control_period, record=False)
        self._outputs()
        self.time = sim.time
        return True
