"""Built-in suspension controllers (see :mod:`hybridsusp_mj.control` for the interface).

Each class holds its tuning as dataclass fields; :meth:`reset` writes them and the rig's values
into the controller's own records (``params``, ``state``: :mod:`hybridsusp_mj.controllers.records`),
and ``update`` runs the controller's kernel (:mod:`hybridsusp_mj.controllers.skyhook`,
:mod:`hybridsusp_mj.controllers.lqr`) on them through :func:`controller_update`, the same call the
compiled run loop makes. Fields changed after ``reset`` take effect at the next ``reset``.
Sign conventions: :mod:`hybridsusp_mj.controllers.skyhook`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numba
import numpy as np
from hybridsusp_mj.controllers.lqr import (
    active_lqr_update,
    hybrid_lqr_update,
    lqr_design_model,
    lqr_gain,
    wk_filter,
    wk_state_space,
)
from hybridsusp_mj.controllers.records import BUILTIN_PARAMS, BUILTIN_STATE, fill_rig
from hybridsusp_mj.controllers.skyhook import (
    active_skyhook_update,
    actuator_skyhook_update,
    hybrid_skyhook_update,
    skyhook_update,
)

from hybridsusp_mj.control import (
    COMMAND_RECORD,
    Commands,
    Measurements,
    RigDescription,
    commands_from_record,
)
from hybridsusp_mj.records import new_record

__all__ = [
    "Passive", "SkyhookDamper", "GroundhookDamper", "ActuatorSkyhook", "HybridSkyhook", "ActiveSkyhook",
    "ActiveLQR", "HybridLQR", "wk_state_space", "BUILTIN_KINDS", "compiled_kind", "controller_update",
]

KIND_PASSIVE, KIND_SKYHOOK, KIND_ACTUATOR_SKYHOOK, KIND_HYBRID_SKYHOOK = 0, 1, 2, 3
KIND_ACTIVE_SKYHOOK, KIND_ACTIVE_LQR, KIND_HYBRID_LQR = 4, 5, 6


@numba.njit(cache=True)
def controller_update(kind, params, state, body_acc, wheel_acc, wheel_travel, body_vel, wheel_vel, commands):
    """One tick of the built-in controller ``kind`` (``KIND_*``): its commands into ``commands``
    (a :data:`~hybridsusp_mj.control.COMMAND_RECORD`, cleared first), its state advanced in place."""
    c = commands[0]
    c.actuator_reference = 0.0
    c.damper_force = 0.0
    c.damper_current_c = 0.0
    c.damper_current_r = 0.0
    c.active_force = 0.0
    c.has_actuator_reference = False
    c.has_damper_force = False
    c.has_damper_currents = False
    c.has_active_force = False
    if kind == KIND_SKYHOOK:
        skyhook_update(params, state, body_acc, wheel_acc, wheel_travel, body_vel, wheel_vel, commands)
    elif kind == KIND_ACTUATOR_SKYHOOK:
        actuator_skyhook_update(params, state, body_acc, wheel_acc, wheel_travel, body_vel, wheel_vel, commands)
    elif kind == KIND_HYBRID_SKYHOOK:
        hybrid_skyhook_update(params, state, body_acc, wheel_acc, wheel_travel, body_vel, wheel_vel, commands)
    elif kind == KIND_ACTIVE_SKYHOOK:
        active_skyhook_update(params, state, body_acc, wheel_acc, wheel_travel, body_vel, wheel_vel, commands)
    elif kind == KIND_ACTIVE_LQR:
        active_lqr_update(params, state, body_acc, wheel_acc, wheel_travel, body_vel, wheel_vel, commands)
    elif kind == KIND_HYBRID_LQR:
        hybrid_lqr_update(params, state, body_acc, wheel_acc, wheel_travel, body_vel, wheel_vel, commands)


def _real(controller, name: str) -> float:
    value = getattr(controller, name)
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{type(controller).__name__}.{name} must be a real number, got {value!r}")
    return float(value)


class _Builtin:
    """Records built at :meth:`reset`, ``update`` through :func:`controller_update`."""

    kind = KIND_PASSIVE
    outputs: tuple[str, ...] = ()
    """The :class:`Commands` fields it sets (checked against the configuration before a run)."""
    rig: RigDescription
    _fields: tuple[str, ...] = ()
    """The dataclass fields that go into the params record as they are."""

    def reset(self, rig: RigDescription) -> None:
        self.rig = rig
        self.params = new_record(BUILTIN_PARAMS)
        fill_rig(self.params, rig)
        for name in self._fields:
            self.params[name] = _real(self, name)
        self._design(rig)
        self.state = new_record(BUILTIN_STATE)
        self.commands = new_record(COMMAND_RECORD)

    def _design(self, rig: RigDescription) -> None:
        """Parameters derived from the fields and the rig (none here)."""

    def update(self, t: float, y: Measurements) -> Commands:
        controller_update(self.kind, self.params, self.state, y.body_acc, y.wheel_acc, y.wheel_travel,
                          y.body_vel, y.wheel_vel, self.commands)
        return commands_from_record(self.commands)

    def get_state(self) -> tuple[float, ...]:
        """The state record's values (floats), for checkpoints."""
        return tuple(self.state.view(np.float64).tolist())

    def set_state(self, values) -> None:
        self.state.view(np.float64)[:] = [float(v) for v in values]


class Passive(_Builtin):
    """No control: damper at its passive current, actuator held at its operating point."""


@dataclass
class SkyhookDamper(_Builtin):
    """Semi-active skyhook: demand ``c_sky`` times body velocity, through the inverse map."""

    kind = KIND_SKYHOOK
    outputs = ("damper_force",)
    _fields = ("c_sky", "c_ground")

    c_sky: float = 4000.0
    """Skyhook damping at the wheel (N s/m)."""
    c_ground: float = 0.0


@dataclass
class GroundhookDamper(SkyhookDamper):
    """Semi-active groundhook: damping of the wheel's absolute velocity (wheel-load control)."""

    c_sky: float = 0.0
    c_ground: float = 3000.0


@dataclass
class ActuatorSkyhook(_Builtin):
    """Slow active body control through the series actuator, within its bandwidth and stroke.

    The reference extends the actuator to (a) cancel the spring-force change from wheel travel
    (``k_comp`` of it, which makes the spring look softer to the body at low frequency) and
    (b) produce a skyhook force ``-c_sky v_body``.
    """

    kind = KIND_ACTUATOR_SKYHOOK
    outputs = ("actuator_reference",)
    _fields = ("c_sky", "k_comp", "margin")

    c_sky: float = 6000.0
    k_comp: float = 0.5
    margin: float = 0.004
    """Distance (m) kept from the end stops."""


@dataclass
class HybridSkyhook(ActuatorSkyhook):
    """Hybrid: the actuator does the low-frequency body control, the damper the rest, and both
    shift from comfort to safety as the wheel travel or the dynamic wheel load approach limits
    (an adaptive blend in the spirit of the report's references [4, 5])."""

    kind = KIND_HYBRID_SKYHOOK
    outputs = ("actuator_reference", "damper_force")
    _fields = ("c_sky", "k_comp", "margin", "c_sky_damper", "c_ground", "c_ground_comfort",
               "travel_threshold", "load_threshold")

    c_sky_damper: float = 2500.0
    c_ground: float = 2500.0
    """Groundhook damping of the wheel in the safety mode (N s/m at the wheel)."""
    c_ground_comfort: float = 0.0
    """Groundhook damping kept in the comfort mode, against wheel hop (N s/m at the wheel)."""
    travel_threshold: float = 0.6
    """Share of the travel to the stops where the shift to safety begins."""
    load_threshold: float = 0.5
    """Share of the static wheel load (dynamic part) where the shift to safety begins."""

    @property
    def safety(self) -> float:
        """The comfort (0) to safety (1) blend."""
        return float(self.state["safety"][0])


@dataclass
class ActiveSkyhook(_Builtin):
    """Fully active reference: ideal parallel force ``(-c_sky v_body + c_ground v_wheel) / i``,
    a skyhook force ``-c_sky v_body`` on the body and a groundhook force ``-c_ground v_wheel``
    on the wheel (which the strut force pushes the other way), within the force limit (applied
    by the rig)."""

    kind = KIND_ACTIVE_SKYHOOK
    outputs = ("active_force",)
    _fields = ("c_sky", "c_ground")

    c_sky: float = 6000.0
    c_ground: float = 1000.0


@dataclass
class ActiveLQR(_Builtin):
    """Fully active reference: LQR on the linear quarter car with the ideal parallel force
    (design: :mod:`hybridsusp_mj.controllers.lqr`).

    The model includes the damping that acts in parallel (``model_damping`` at the wheel).
    ``weighting="wk"`` weighs the W_k-weighted body acceleration (the comfort metric) instead of
    the raw one; W_k is strictly proper, so some raw acceleration (``q_acc_raw`` > 0, the only
    force penalty) keeps the problem regular. The gain is the continuous-time design, applied at
    the control period.
    """

    kind = KIND_ACTIVE_LQR
    outputs = ("active_force",)

    q_deflection: float = 2.0e3
    """Weight on suspension stroke ((m/s^2)^2 per m^2)."""
    q_tire: float = 100.0
    """Weight on dynamic tire force relative to the static wheel load ((m/s^2)^2 per unit;
    1 mm of tire deflection is 0.0047 of that unit, so useful values are 1e1..1e3)."""
    model_damping: float = 0.0
    """Linear damping in parallel with the force (N s/m at the wheel) in the design model."""
    weighting: str = "raw"
    """Acceleration in the cost: "raw" (body acceleration) or "wk" (W_k-weighted)."""
    q_acc_raw: float = 0.1
    """With ``weighting="wk"``: weight on raw body acceleration added to the W_k-weighted one."""
    wk_order: int = 4
    """With ``weighting="wk"``: order of the W_k realisation (4 or 6, see :func:`wk_state_space`)."""

    def design_model(self, rig: RigDescription):
        """Design plant ``(A, B)`` and cost ``(Q, R, N)`` (:func:`~hybridsusp_mj.controllers.lqr.lqr_design_model`)."""
        return lqr_design_model(rig, self.q_deflection, self.q_tire, self.model_damping, self.weighting,
                                self.q_acc_raw, self.wk_order)

    def _design(self, rig: RigDescription) -> None:
        self.gain = lqr_gain(*self.design_model(rig))  # force at the wheel: -gain @ [x, x_f]
        p = self.params[0]
        p["gain"][: self.gain.size] = self.gain
        if self.weighting == "wk":
            transition, input_ = wk_filter(self.wk_order, rig.control_period)
            n = transition.shape[0]
            p["filter_order"] = n
            p["filter_transition"][:n, :n] = transition
            p["filter_input"][:n] = input_

    @property
    def filter_state(self) -> np.ndarray:
        """The W_k filter's states (a copy; empty with ``weighting="raw"``)."""
        return self.state["filter"][0, : int(self.params["filter_order"][0])].copy()


@dataclass
class HybridLQR(ActiveLQR):
    """Hybrid: the LQR force of a fully active suspension, split by frequency between the two
    actuators of the hybrid strut. Below ``split_hz`` the series actuator realises it (an
    extension ``dx`` changes the wheel force by ``i k dx``); the rest goes to the CVD as a force
    demand through its inverse map (clipped to what a damper can do). The design model has no
    parallel damping: the CVD is the damping."""

    kind = KIND_HYBRID_LQR
    outputs = ("actuator_reference", "damper_force")

    model_damping: float = 0.0
    split_hz: float = 2.0
    """Crossover of the first-order split between actuator (below) and damper (above)."""
    margin: float = 0.004
    """Distance (m) the actuator reference keeps from the end stops."""

    def _design(self, rig: RigDescription) -> None:
        super()._design(rig)
        self.params["margin"] = _real(self, "margin")
        self.params["split_decay"] = math.exp(-2.0 * math.pi * _real(self, "split_hz") * rig.control_period)


BUILTIN_KINDS = {cls: cls.kind for cls in (Passive, SkyhookDamper, GroundhookDamper, ActuatorSkyhook,
                                           HybridSkyhook, ActiveSkyhook, ActiveLQR, HybridLQR)}
"""The built-in classes and their kernel ``kind``."""


def compiled_kind(controller) -> int:
    """The kernel ``kind`` of a built-in controller, -1 for any other (a subclass included,
    which may change ``update``): that one is called from Python."""
    return BUILTIN_KINDS.get(type(controller), -1)
