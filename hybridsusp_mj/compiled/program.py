"""A :class:`~hybridsusp_mj.suspension.Suspension` as the run loop's compiled program.

:func:`suspension_program` gives the loop what it runs of the suspension inside the kernel
(measurement, sensor noise, estimator, built-in controller, damper inverse, position
controller or servo, damper and cylinder), or one line saying why the suspension has no compiled
program (then the simulator refuses to run it). A controller that is not
built in is called from Python at each control tick (:meth:`SuspensionProgram.python_controller`).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import numpy as np

from hybridsusp_mj.compiled import loop
from hybridsusp_mj.control import (
    COMMAND_NAMES,
    Commands,
    ControllerError,
    Measurements,
    controller_label,
    update_controller,
)
from hybridsusp_mj.controllers.builtin import compiled_kind
from hybridsusp_mj.damper import ContinuouslyVariableDamper
from hybridsusp_mj.estimation import KalmanEstimator, LeakyIntegrator
from hybridsusp_mj.hydraulics import ActuatorPositionController, HydraulicCylinder

__all__ = ["SuspensionProgram", "suspension_program"]

_COMMAND_NAMES = ("actuator_reference", "damper_force", "active_force")


@dataclass
class SuspensionProgram:
    """The suspension's kernel inputs for one run (built by :func:`suspension_program`)."""

    suspension: object
    config: dict[str, float]
    """The suspension's fields of the loop's configuration (:data:`loop.CONFIG`)."""
    damper: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    """The damper's and its map's own arrays (``ContinuouslyVariableDamper.kernel_arrays``)."""
    cylinder: tuple[np.ndarray, np.ndarray]
    position_controller: tuple[np.ndarray, np.ndarray]
    servo: tuple[np.ndarray, np.ndarray]
    kalman: tuple[np.ndarray, np.ndarray]
    """The Kalman estimator's own transition matrix and state record."""
    integrator: tuple[np.ndarray, np.ndarray]
    """The leaky integrator's own params and state records."""
    controller_kind: int
    controller: tuple[np.ndarray, np.ndarray]
    noise_index: np.ndarray
    noise_sigma: np.ndarray
    sources: tuple
    """The controller (and its records), damper map, estimator and integrator the arrays come from."""

    def is_current(self) -> bool:
        """Whether the suspension still holds the objects whose arrays this program hands over."""
        sus = self.suspension
        return all(a is b for a, b in zip(self.sources, _sources(sus)))

    @property
    def elements(self) -> list:
        """The force elements the kernel runs."""
        return self.suspension.elements

    @property
    def signals(self) -> tuple[str, ...]:
        """The recorded signals after the sensors."""
        return loop.SUSPENSION_SIGNALS + (loop.CYLINDER_SIGNALS if self.suspension.cylinder is not None else ())

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        return (self.suspension.tick_state, *self.damper, *self.cylinder, *self.position_controller, *self.servo,
                *self.kalman,
                *self.integrator, *self.controller)

    @property
    def python_sources(self) -> list:
        """Signal sources of the suspension that are read in Python at each row (the servo's
        force, from MuJoCo's constraint forces)."""
        return [self.suspension.servo_signals] if self.suspension.servo is not None else []

    @property
    def python_controller(self):
        """The controller called from Python at each tick (``NEED_COMMANDS``), or None."""
        return self._call_controller if self.controller_kind < 0 else None

    def watching(self):
        """The guard of the Python controller's calls on for a run (a no-op context without one)."""
        guard = getattr(self.suspension, "guard", None)
        return guard.watching() if guard is not None and self.controller_kind < 0 else contextlib.nullcontext()

    def fill(self, config: np.record) -> None:
        """The suspension's fields of the loop's configuration."""
        for name, value in self.config.items():
            config[name] = value

    def draw_noise(self, ticks: int) -> np.ndarray:
        """The sensor noise of the next ``ticks`` control ticks (one ``standard_normal(k)`` per
        tick from the suspension's generator)."""
        k = self.noise_sigma.size
        if k == 0 or ticks == 0:
            return loop.NO_NOISE
        return self.suspension._rng.standard_normal((ticks, k)) * self.noise_sigma

    def _call_controller(self, t: float, y: np.ndarray, commands: np.ndarray) -> None:
        b = y.item()  # loop.MEASUREMENTS, in Measurements' order
        measured = Measurements(b[0], b[1], b[2], b[3], b[4], b[5], (b[6], b[7]), b[8], b[9])
        sus = self.suspension
        cmd: Commands = update_controller(sus.controller, t, measured, sus.guard)
        currents = cmd.damper_currents
        accepts = sus.accepts
        if ((cmd.actuator_reference is not None and not accepts.actuator_reference)
                or ((cmd.damper_force is not None or currents is not None) and not accepts.damper_force)
                or (cmd.active_force is not None and not accepts.active_force)):
            sus.check_commands(name for name in COMMAND_NAMES if getattr(cmd, name) is not None)
        try:
            commands[0] = (
                _value(cmd.actuator_reference), _value(cmd.damper_force),
                *(currents if currents is not None else (0.0, 0.0)), _value(cmd.active_force),
                cmd.actuator_reference is not None, cmd.damper_force is not None, currents is not None,
                cmd.active_force is not None,
            )
        except (TypeError, ValueError) as exc:
            raise ControllerError(f"controller {controller_label(sus.controller)} update at t={t:.4f} s: "
                                  f"commands are not numbers ({exc})") from None

    def raise_error(self, status: int, info: np.ndarray, t: float) -> None:
        """The error of a suspension status of the kernel at time ``t`` (s)."""
        where = f"(controller {type(self.suspension.controller).__name__} at t={t:.4f} s)"
        if status == loop.BAD_COMMAND:
            k = int(info[0])
            if 0 <= k < len(_COMMAND_NAMES):
                raise ValueError(f"controller command {_COMMAND_NAMES[k]} is {float(info[1])} {where}")
            if k == 3:
                raise ValueError(f"valve current commands must be finite, got {[float(info[1]), float(info[2])]} "
                                 f"{where}")
            raise RuntimeError(f"run loop: unknown command error {k}")
        if status == loop.BAD_VOLTAGE:
            raise ValueError(f"the position controller's valve voltage u is NaN {where}")


def _sources(sus) -> tuple:
    """The objects and arrays a program takes from the suspension (a controller's reset renews
    its records)."""
    c = sus.controller
    return (c, getattr(c, "params", None), getattr(c, "state", None), sus.damper.map, sus.estimator, sus.integrator)


def _value(command: float | None) -> float:
    return 0.0 if command is None else command


def suspension_program(sus, sim) -> SuspensionProgram | str:
    """The suspension's kernel inputs on ``sim``, or why it has none (one line)."""
    if sus.damper.joint != "strut" or (sus.cylinder is not None and sus.cylinder.joint != "actuator"):
        return "force elements on other joints than the strut and the series actuator"
    h = sim.timestep
    if type(sus.damper) is not ContinuouslyVariableDamper:
        return f"a {type(sus.damper).__name__} (the ContinuouslyVariableDamper's kernels run compiled)"
    settings = sus.settings
    pc = sus.position_controller
    estimator = sus.estimator
    if estimator is not None and type(estimator) is not KalmanEstimator:
        return f"the estimator ({type(estimator).__name__}) is not a KalmanEstimator"
    if type(sus.integrator) is not LeakyIntegrator:
        return f"the velocity integrator ({type(sus.integrator).__name__}) is not a LeakyIntegrator"
    kalman = (estimator.transition, estimator.state) if estimator is not None else loop.NO_KALMAN
    kind = compiled_kind(sus.controller)
    controller = (sus.controller.params, sus.controller.state) if kind >= 0 else loop.NO_CONTROLLER
    m = sim.model
    strut, actuator = m.joint("strut"), m.joint("actuator")
    config = {
        "has_cylinder": sus.cylinder is not None,
        "damper_controlled": settings.damper_controlled,
        "actuator_controlled": settings.actuator_controlled,
        "fully_active": settings.configuration == "fully_active",
        "estimator": loop.ESTIMATOR_KALMAN if estimator is not None else loop.ESTIMATOR_INTEGRATOR,
        "true_states": settings.true_states,
        "controller_kind": kind,
        "strut_dof": strut.dofadr[0],
        "actuator_qpos": actuator.qposadr[0],
        "actuator_dof": actuator.dofadr[0],
        "damper_actuator": m.actuator("damper").id,
        "cylinder_actuator": m.actuator("cylinder").id,
        "active_actuator": m.actuator("active_force").id,
        "actuator_operating_point": sus._x0,
        "actuator_stroke": sus._stroke,
        "static_pressure": sus._p_static,
        "active_lag_decay": sus._a_active,
        "active_force_limit": settings.active_force_limit,
        "supply_pressure": sus.cylinder.params.p_V if sus.cylinder is not None else math.nan,
    }
    if sus.cylinder is not None and (type(sus.cylinder) is not HydraulicCylinder
                                     or type(pc) is not ActuatorPositionController):
        return "a subclass of the cylinder or its position controller (its kernels run compiled)"
    if sus.cylinder is not None:
        if sus.cylinder.constants["h"][0] != h:
            sus.cylinder.configure(h)
        cylinder = (sus.cylinder.constants, sus.cylinder.state)
        position_controller = (pc.constants, pc.state)
    else:
        cylinder, position_controller = loop.NO_CYLINDER, loop.NO_POSITION_CONTROLLER
    servo = loop.NO_SERVO
    if sus.servo is not None:
        if sus.servo.constants["dt"][0] != sus.control_period:
            sus.servo.configure(sus.control_period)
        servo = (sus.servo.constants, sus.servo.state)
    return SuspensionProgram(
        suspension=sus,
        config=config,
        damper=sus.damper.kernel_arrays(),
        cylinder=cylinder,
        position_controller=position_controller,
        servo=servo,
        kalman=kalman,
        controller_kind=kind,
        integrator=(sus.integrator.params, sus.integrator.state),
        controller=controller,
        noise_index=np.array(sus._noise_index, dtype=np.int64),
        noise_sigma=np.array(sus._noise_sigma, dtype=float),
        sources=_sources(sus),
    )
