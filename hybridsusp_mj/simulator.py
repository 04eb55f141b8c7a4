"""The simulator: owns MjModel/MjData, prescribes the road ram, injects Python force elements,
runs a controller at its control period, records named signals, and stops on divergence.

One physics step (no global ``mjcb_*`` callbacks, so simulators are independent)::

    ram qpos/qvel <- road(t)
    mj_step1                     positions, velocities, passive forces, pos/vel sensors at t
    controller (every n steps)   reads measurements at t, sets element inputs
    elements.prepare             force and implicit damping -> actuator ctrl / biasprm[2]
    mj_step2                     actuation, constraints, implicitfast integration to t + h
    elements.commit              internal states advanced with the new joint state

The element's damping enters through its MuJoCo actuator's affine bias (``biasprm[2] = -D``),
which ``implicitfast`` differentiates and integrates implicitly in the same ``mj_step2`` that
computes the force, so a stiff Python force stays stable at the default step.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from hybridsusp_mj.forces import JointForceElement
from hybridsusp_mj.rig import GRAVITY, Rig
from hybridsusp_mj.roads import ZeroRoad

__all__ = ["Simulator", "SimulationDiverged", "RoadInput", "Recording", "ELEMENT_ACTUATORS"]

ELEMENT_ACTUATORS = {"actuator": "cylinder", "strut": "damper"}
"""MuJoCo force actuator that carries the force of an element on each joint."""

EQUALITY_VIOLATION_LIMIT = 1e-3
"""Loop-closure violation (m) beyond which a run is stopped as diverged."""


class RoadInput(Protocol):
    """Vertical ram plate displacement (m) and velocity (m/s) as functions of time."""

    def displacement(self, t: float) -> float: ...

    def velocity(self, t: float) -> float: ...


class SimulationDiverged(RuntimeError):
    """Raised when the state stops being finite or physical; the message says when and where."""


@dataclass
class Recording:
    """Signals recorded at every control tick: ``signals[name]`` is a float array over ``time``."""

    time: np.ndarray
    signals: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal {name!r}; recorded: {', '.join(sorted(self.signals))}") from None


class Simulator:
    """Steps one rig with its force elements, road and controller."""

    def __init__(
        self,
        rig: Rig,
        road: RoadInput | None = None,
        elements: Sequence[JointForceElement] = (),
        controller: Callable[[float, "Simulator"], None] | None = None,
        control_period: float = 0.001,
        signal_sources: Sequence[Callable[[], dict[str, float]]] = (),
    ) -> None:
        self.rig = rig
        # Own copy: the simulator edits actuator bias and lock data in its model each step.
        self.model = copy.deepcopy(rig.model)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("static").id)
        self.road = road if road is not None else ZeroRoad()
        self.elements = list(elements)
        self.controller = controller
        self.signal_sources = list(signal_sources)
        h = self.model.opt.timestep
        ratio = control_period / h
        if control_period <= 0 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            raise ValueError(
                f"control period {control_period} s must be a positive whole multiple of the "
                f"physics step {h} s"
            )
        self.control_every = int(round(ratio))
        self.control_period = control_period
        m = self.model
        self._ram_qpos = m.joint("ram").qposadr[0]
        self._ram_dof = m.joint("ram").dofadr[0]
        self._element_slots = []
        for element in self.elements:
            if element.joint not in ELEMENT_ACTUATORS:
                raise ValueError(
                    f"force element on joint {element.joint!r}: elements act on "
                    f"{sorted(ELEMENT_ACTUATORS)}"
                )
            joint = m.joint(element.joint)
            actuator = m.actuator(ELEMENT_ACTUATORS[element.joint]).id
            self._element_slots.append((element, joint.qposadr[0], joint.dofadr[0], actuator))
            if element.joint == "strut":
                # The damper model replaces the MJCF's passive linear strut damping.
                m.dof_damping[joint.dofadr[0]] = 0.0
            if element.joint == "actuator":
                self.data.ctrl[actuator] = 0.0
        self._eq_rows = None
        self.step_count = 0
        self._sensor = {m.sensor(i).name: m.sensor(i) for i in range(m.nsensor)}
        self._prescribe_ram()
        mujoco.mj_forward(m, self.data)

    # -- state -------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    def sensor(self, name: str) -> np.ndarray:
        """Current value of a named MJCF sensor."""
        s = self._sensor[name]
        return self.data.sensordata[s.adr[0] : s.adr[0] + s.dim[0]]

    def measurements(self) -> dict[str, float]:
        """What the real rig measures, in SI units (accelerations without gravity)."""
        sensor = self.sensor
        out = {
            "body_acc": float(sensor("body_acc")[2]) - GRAVITY,
            "wheel_acc": float(sensor("wheel_acc")[2]) - GRAVITY,
            "wheel_travel": float(sensor("wheel_rel_pos")[2]) - self._design_wheel_z,
            "actuator_pos": float(sensor("actuator_pos")[0]),
            "strut_length": float(sensor("strut_length")[0]),
            "strut_vel": float(sensor("strut_vel")[0]),
            "tire_force": float(sensor("tire_force")[0]),
            "road": float(self.data.qpos[self._ram_qpos]),
        }
        for source in self.signal_sources:
            out.update(source())
        return out

    @property
    def _design_wheel_z(self) -> float:
        return self.rig.design_wheel_height

    # -- stepping ----------------------------------------------------------------------------
    def _prescribe_ram(self) -> None:
        t = float(self.data.time)
        self.data.qpos[self._ram_qpos] = self.road.displacement(t)
        self.data.qvel[self._ram_dof] = self.road.velocity(t)

    def step(self) -> None:
        """Advance one physics step."""
        m, d = self.model, self.data
        h = m.opt.timestep
        self._prescribe_ram()
        mujoco.mj_step1(m, d)
        if self.controller is not None and self.step_count % self.control_every == 0:
            self.controller(float(d.time), self)
        t = float(d.time)
        for element, qadr, dadr, act in self._element_slots:
            force = element.prepare(t, h, float(d.qpos[qadr]), float(d.qvel[dadr]))
            d.ctrl[act] = force.force
            m.actuator_biasprm[act, 2] = -force.damping
        mujoco.mj_step2(m, d)
        for element, qadr, dadr, _ in self._element_slots:
            element.commit(t, h, float(d.qpos[qadr]), float(d.qvel[dadr]))
        self.step_count += 1

    def check_health(self) -> None:
        """Raise :class:`SimulationDiverged` if the state is not finite or a loop opens."""
        d = self.data
        for name, values in (("qpos", d.qpos), ("qvel", d.qvel), ("qacc", d.qacc)):
            if not np.all(np.isfinite(values)):
                bad = int(np.flatnonzero(~np.isfinite(values))[0])
                raise SimulationDiverged(
                    f"t={d.time:.4f} s: {name} of joint {self._dof_joint(bad)!r} is {values[bad]}"
                )
        for element, *_ in self._element_slots:
            for key, value in element.signals().items():
                if not math.isfinite(value):
                    raise SimulationDiverged(
                        f"t={d.time:.4f} s: {type(element).__name__} signal {key!r} is {value}"
                    )
        violation = self.equality_violation()
        if violation > EQUALITY_VIOLATION_LIMIT:
            raise SimulationDiverged(
                f"t={d.time:.4f} s: loop-closure violation {violation * 1e3:.2f} mm exceeds "
                f"{EQUALITY_VIOLATION_LIMIT * 1e3:.1f} mm (step too large or forces too stiff)"
            )

    def equality_violation(self) -> float:
        """Largest loop-closure position error (m) of the equality constraints now."""
        d = self.data
        rows = d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        pos = d.efc_pos[: d.nefc][rows]
        return float(np.max(np.abs(pos))) if pos.size else 0.0

    def _dof_joint(self, index: int) -> str:
        if index >= self.model.nv:
            return f"#{index}"
        return self.model.joint(self.model.dof_jntid[index]).name

    def run(self, duration: float, record: bool = True) -> Recording:
        """Simulate ``duration`` seconds; returns the signals sampled at each control tick."""
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be a finite number > 0 s, got {duration!r}")
        n_steps = int(round(duration / self.timestep))
        n_ticks = -(-n_steps // self.control_every)
        times = np.empty(n_ticks)
        columns: dict[str, np.ndarray] = {}
        tick = 0
        for i in range(n_steps):
            if i % self.control_every == 0:
                self.check_health()
                if record:
                    times[tick] = self.time
                    for key, value in self.measurements().items():
                        column = columns.get(key)
                        if column is None:
                            column = columns[key] = np.full(n_ticks, np.nan)
                        column[tick] = value
                tick += 1
            self.step()
        self.check_health()
        return Recording(time=times[:tick] if record else times[:0], signals=columns)
