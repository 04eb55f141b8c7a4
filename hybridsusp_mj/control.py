"""Controller plug-in interface: what a suspension controller sees, what it commands, and how
controllers are found by name.

A controller is reset once with the rig's description, then called every control period with
the rig's measurements and returns its commands::

    class MyController:
        def reset(self, rig: RigDescription) -> None: ...
        def update(self, t: float, y: Measurements) -> Commands: ...

Built-ins are registered by name (:data:`BUILTIN`); third-party controllers come from the Python
entry-point group ``hybridsusp_mj.controllers`` or as ``path/to/file.py:ClassName``.

Compiled code (the built-ins' kernels, the compiled run loop) hands measurements over as a
:data:`MEASUREMENT_RECORD` and commands as a :data:`COMMAND_RECORD`; :func:`commands_from_record`
makes the :class:`Commands` it holds.
"""

from __future__ import annotations

import importlib
import importlib.util
import math
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from hybridsusp_mj.controller_guard import CallGuard, ControllerTimeout, controller_timeout, from_signal, guarded
from hybridsusp_mj.safe_read import MAX_SOURCE_BYTES, check_regular_file

__all__ = [
    "RigDescription",
    "Measurements",
    "Commands",
    "Controller",
    "COMMAND_RECORD",
    "COMMAND_NAMES",
    "MEASUREMENT_RECORD",
    "fill_measurement_record",
    "commands_from_record",
    "BUILTIN",
    "ENTRY_POINT_GROUP",
    "load_controller",
    "available_controllers",
    "ControllerError",
    "controller_label",
    "reset_controller",
    "update_controller",
]

ENTRY_POINT_GROUP = "hybridsusp_mj.controllers"


@dataclass(frozen=True)
class RigDescription:
    """What a controller may know about the rig before it runs (SI units)."""

    sprung_mass: float
    unsprung_mass: float
    wheel_rate: float
    tire_stiffness: float
    transmission_ratio: float
    static_wheel_load: float
    actuator_operating_point: float
    actuator_stroke: float
    travel_limits: tuple[float, float]
    control_period: float
    damper_current_max: float
    active_force_limit: float
    spring_rate: float
    """Primary spring rate at the strut (N/m): extending the series actuator by ``x`` lifts the
    body by ``transmission_ratio * spring_rate * x``."""
    tire_damping: float
    passive_current: float
    """Valve current (A, both valves) of a damper the configuration does not control."""
    active_bandwidth_hz: float
    """Bandwidth of the fully active force actuator's first-order lag."""
    actuator_bandwidth_hz: float
    """Reference low-pass of the series actuator's position control (report eq. 14)."""
    actuator_mode: str
    """The series actuator's model in the rig: "hydraulic" or "servo" (eq. 14 imposed)."""
    actuator_rod_mass: float
    """The series actuator's moving mass (kg, part of ``sprung_mass``)."""
    actuator_rod_lever: float
    """Downward rod travel per unit actuator extension (``cos`` of the strut's angle to the
    vertical): the rod's inertia reacts on the body with ``mass * lever * x_r''``."""
    damper_current_lag: float
    """The CVD's valve-current lag ``T_el`` (s, report eq. 16)."""
    damper_force_lag: float
    """The CVD's force lag ``T_mech`` (s, report eq. 17): its force follows the static map at the
    present strut velocity through it, also at a fixed current."""


@dataclass(frozen=True, init=False)
class Measurements:
    """What the real rig measures at one control tick (SI units, accelerations without g).

    ``wheel_travel`` is positive in bump; ``strut_vel`` positive in extension (rebound).
    ``body_vel`` and ``wheel_vel`` are the estimator's (integrated, high-passed accelerometers)
    unless the controller was given true states explicitly.
    """

    body_acc: float
    wheel_acc: float
    wheel_travel: float
    strut_vel: float
    actuator_pos: float
    cylinder_pressure: float
    damper_currents: tuple[float, float]
    body_vel: float
    wheel_vel: float

    # Built once per control tick: the dataclass's frozen __init__ (one object.__setattr__ per
    # field) costs three times this; same signature, same frozen instance.
    def __init__(self, body_acc: float, wheel_acc: float, wheel_travel: float, strut_vel: float,
                 actuator_pos: float, cylinder_pressure: float, damper_currents: tuple[float, float],
                 body_vel: float, wheel_vel: float) -> None:
        self.__dict__.update(
            body_acc=body_acc, wheel_acc=wheel_acc, wheel_travel=wheel_travel, strut_vel=strut_vel,
            actuator_pos=actuator_pos, cylinder_pressure=cylinder_pressure,
            damper_currents=damper_currents, body_vel=body_vel, wheel_vel=wheel_vel,
        )


@dataclass(frozen=True, init=False)
class Commands:
    """A controller's outputs; ``None`` leaves an input at its passive default."""

    actuator_reference: float | None = None
    """Series actuator position reference x_r* (m, absolute, within the stroke)."""
    damper_force: float | None = None
    """Desired damper force (N, > 0 resists extension), realised through the inverse map."""
    damper_currents: tuple[float, float] | None = None
    """Valve currents (i_c, i_r) in A, taking precedence over ``damper_force``."""
    active_force: float | None = None
    """Force of the ideal parallel actuator (N, > 0 extends the strut), fully active only."""

    # Built by the controller every tick: a cheaper __init__ than the frozen dataclass's, with
    # the same signature, checks (in the same order) and messages as __post_init__.
    def __init__(self, actuator_reference: float | None = None, damper_force: float | None = None,
                 damper_currents: tuple[float, float] | None = None, active_force: float | None = None) -> None:
        self.__dict__.update(actuator_reference=actuator_reference, damper_force=damper_force,
                             damper_currents=damper_currents, active_force=active_force)
        isfinite = math.isfinite
        if actuator_reference is not None and not isfinite(actuator_reference):
            raise ValueError(f"controller command actuator_reference is {actuator_reference}")
        if damper_force is not None and not isfinite(damper_force):
            raise ValueError(f"controller command damper_force is {damper_force}")
        if active_force is not None and not isfinite(active_force):
            raise ValueError(f"controller command active_force is {active_force}")

    def __post_init__(self) -> None:
        # Run by the generated __init__ of dataclass subclasses.
        for name in ("actuator_reference", "damper_force", "active_force"):
            value = getattr(self, name)
            if value is not None and not math.isfinite(value):
                raise ValueError(f"controller command {name} is {value}")


MEASUREMENT_RECORD = np.dtype([
    ("body_acc", "f8"), ("wheel_acc", "f8"), ("wheel_travel", "f8"), ("strut_vel", "f8"), ("actuator_pos", "f8"),
    ("cylinder_pressure", "f8"), ("current_c", "f8"), ("current_r", "f8"), ("body_vel", "f8"), ("wheel_vel", "f8"),
])
""":class:`Measurements` as a record for compiled code, in its order (``damper_currents`` is
``(current_c, current_r)``): what the run loop hands a built-in controller's kernel."""


def fill_measurement_record(record: np.ndarray, y: Measurements) -> None:
    """A one-element :data:`MEASUREMENT_RECORD` array set to ``y``."""
    i_c, i_r = y.damper_currents
    record[0] = (y.body_acc, y.wheel_acc, y.wheel_travel, y.strut_vel, y.actuator_pos, y.cylinder_pressure,
                 i_c, i_r, y.body_vel, y.wheel_vel)


COMMAND_NAMES = ("actuator_reference", "damper_force", "damper_currents", "active_force")
"""The fields of :class:`Commands`."""

COMMAND_RECORD = np.dtype([
    ("actuator_reference", "f8"), ("damper_force", "f8"), ("damper_current_c", "f8"),
    ("damper_current_r", "f8"), ("active_force", "f8"),
    ("has_actuator_reference", "?"), ("has_damper_force", "?"), ("has_damper_currents", "?"),
    ("has_active_force", "?"),
], align=True)
""":class:`Commands` as a record for compiled code: each value counts where its ``has_*`` flag is
set (``damper_currents`` is ``(damper_current_c, damper_current_r)``), else it is ``None``."""


def commands_from_record(record: np.ndarray) -> Commands:
    """The :class:`Commands` a one-element :data:`COMMAND_RECORD` array holds (raising as
    :class:`Commands` does for a non-finite value)."""
    reference, force, current_c, current_r, active, has_reference, has_force, has_currents, has_active = (
        record.item())
    return Commands(
        actuator_reference=reference if has_reference else None,
        damper_force=force if has_force else None,
        damper_currents=(current_c, current_r) if has_currents else None,
        active_force=active if has_active else None,
    )


@runtime_checkable
class Controller(Protocol):
    def reset(self, rig: RigDescription) -> None: ...

    def update(self, t: float, y: Measurements) -> Commands: ...


BUILTIN = {
    "passive": "hybridsusp_mj.controllers.builtin:Passive",
    "skyhook": "hybridsusp_mj.controllers.builtin:SkyhookDamper",
    "semi-active-lq": "hybridsusp_mj.controllers.builtin:SemiActiveLQ",
    "groundhook": "hybridsusp_mj.controllers.builtin:GroundhookDamper",
    "hybrid-skyhook": "hybridsusp_mj.controllers.builtin:HybridSkyhook",
    "actuator-skyhook": "hybridsusp_mj.controllers.builtin:ActuatorSkyhook",
    "active-skyhook": "hybridsusp_mj.controllers.builtin:ActiveSkyhook",
    "active-lqr": "hybridsusp_mj.controllers.builtin:ActiveLQR",
    "slow-active-lq": "hybridsusp_mj.controllers.builtin:SlowActiveLQ",
    "hybrid-lq": "hybridsusp_mj.controllers.builtin:HybridLQ",
    "hybrid-adaptive": "hybridsusp_mj.controllers.builtin:HybridAdaptive",
}
"""Built-in controllers by name, as lazy ``module:Class`` strings."""


class ControllerError(RuntimeError):
    """A controller's ``reset`` or ``update`` raised (any exception, ``BaseException`` subclasses
    included, but a real signal's), ran past its timeout or returned something that is not
    :class:`Commands`; the message names the controller, the call and the time."""


def controller_label(controller) -> str:
    """The name the command line gives a controller, for messages and figures (``hybrid-skyhook``,
    not its class ``HybridSkyhook``); a plug-in keeps its class name."""
    cls = type(controller)
    for name, target in BUILTIN.items():
        module, _, qualname = target.partition(":")
        if qualname == cls.__qualname__ and module.rsplit(".", 1)[-1] == cls.__module__.rsplit(".", 1)[-1]:
            return name
    return cls.__qualname__


def _failure(label: str, call: str, exc: BaseException, timeout: float) -> ControllerError:
    """The one-line error of a controller's ``call`` that raised ``exc`` (a real signal's
    exception is not the controller's: re-raised)."""
    if isinstance(exc, ControllerTimeout):
        return ControllerError(f"controller {label} did not return from {call} within {timeout:g} s "
                               "(--controller-timeout)")
    if from_signal(exc):
        raise exc
    detail = f": {exc}" if str(exc) else ""
    return ControllerError(f"controller {label} raised {type(exc).__name__} in {call}{detail}")


def reset_controller(controller, rig: RigDescription, guard: CallGuard | None = None) -> None:
    """``controller.reset(rig)`` under ``guard`` (a new one by default); whatever it raises
    becomes a one-line :class:`ControllerError`."""
    guard = guard or CallGuard(label=controller_label(controller))
    try:
        with guard.watching():
            guard.call("reset", controller.reset, rig)
    except BaseException as exc:  # noqa: BLE001 - a plug-in's code: every failure is its own
        raise _failure(controller_label(controller), "reset", exc, guard.timeout) from exc


def update_controller(controller, t: float, y: Measurements, guard: CallGuard | None = None) -> Commands:
    """``controller.update(t, y)``, checked: whatever it raises, a call past the timeout of
    ``guard`` (whose watch the run holds), or a result that is not :class:`Commands` (None, a
    dict, a tuple), becomes a one-line :class:`ControllerError`; only a driven controller's
    (``wall_clock_guard = False``) ``BaseException`` that is no ``Exception`` passes unchanged."""
    try:
        cmd = guard.call("update", controller.update, t, y) if guard is not None else controller.update(t, y)
    except BaseException as exc:  # noqa: BLE001 - a plug-in's code: every failure is its own
        if not isinstance(exc, Exception) and not getattr(controller, "wall_clock_guard", True):
            raise  # a driven controller's control flow (the environment's greenlet ending at close)
        raise _failure(controller_label(controller), f"update at t={t:.4f} s", exc,
                       guard.timeout if guard is not None else math.inf) from exc
    if not isinstance(cmd, Commands):
        raise ControllerError(f"controller {controller_label(controller)} update at t={t:.4f} s returned "
                              f"{type(cmd).__name__} {cmd!r:.60}, not Commands")
    return cmd


def _import_target(target: str):
    module_name, _, attr = target.partition(":")
    return getattr(importlib.import_module(module_name), attr)


def _load_from_file(spec: str):
    path_text, _, cls_name = spec.rpartition(":")
    path = Path(path_text)
    check_regular_file(path, "controller file", MAX_SOURCE_BYTES)  # a FIFO would block the import
    module_spec = importlib.util.spec_from_file_location(f"hybridsusp_user_{path.stem}", path)
    module = importlib.util.module_from_spec(module_spec)
    timeout = controller_timeout()
    try:
        guarded("import", module_spec.loader.exec_module, module, timeout=timeout, label=spec)
    except SyntaxError as exc:
        raise ValueError(f"controller file {path} line {exc.lineno}: syntax error: {exc.msg}") from None
    except ControllerTimeout:
        raise ValueError(f"controller file {path}: its import did not finish within {timeout:g} s "
                         "(--controller-timeout)") from None
    except BaseException as exc:  # noqa: BLE001 - a plug-in's own module code: its user's to fix
        if from_signal(exc):
            raise
        raise ValueError(f"controller file {path} failed to load: {type(exc).__name__}: {exc}") from None
    try:
        return getattr(module, cls_name)
    except AttributeError:
        raise ValueError(f"controller file {path} defines no {cls_name!r}") from None


def available_controllers() -> list[str]:
    """Names of built-in and entry-point controllers."""
    names = set(BUILTIN)
    names.update(ep.name for ep in entry_points(group=ENTRY_POINT_GROUP))
    return sorted(names)


def load_controller(name: str, **params: object) -> Controller:
    """A controller instance from a built-in name, an entry-point name, ``file.py:Class`` or
    ``fmu:controller.fmu`` (a co-simulation FMU, :mod:`hybridsusp_mj.fmi.controller`)."""
    if name.startswith("fmu:"):
        if params:
            raise ValueError(f"controller {name!r}: an FMU takes no parameters here (its own are set in the FMU)")
        from hybridsusp_mj.fmi.controller import FmuController

        return FmuController(name[len("fmu:"):])
    if name.endswith(".py") or ".py:" in name:
        if ":" not in name:
            raise ValueError(f"controller {name!r}: give the class as path/to/file.py:ClassName")
        cls = _load_from_file(name)
    elif name in BUILTIN:
        cls = _import_target(BUILTIN[name])
    else:
        found = [ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name == name]
        if not found:
            raise ValueError(f"unknown controller {name!r}; available: {', '.join(available_controllers())}")
        try:
            cls = guarded("import", found[0].load, label=name)
        except BaseException as exc:  # noqa: BLE001 - a plug-in's own module code
            raise ValueError(_failure(name, "import", exc, controller_timeout()).args[0]) from None
    try:
        controller = guarded("construction", lambda: cls(**params), label=name)
    except TypeError as exc:
        raise ValueError(f"controller {name!r}: bad parameters {sorted(params)}: {exc}") from None
    except BaseException as exc:  # noqa: BLE001 - a plug-in's own code
        raise ValueError(_failure(name, "construction", exc, controller_timeout()).args[0]) from None
    if not isinstance(controller, Controller):
        raise ValueError(f"controller {name!r} lacks reset(rig) and update(t, measurements)")
    return controller
