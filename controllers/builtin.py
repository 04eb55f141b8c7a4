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
from typing import ClassVar

import numba
import numpy as np

from hybridsusp_mj.control import (
    COMMAND_RECORD,
    MEASUREMENT_RECORD,
    Commands,
    Measurements,
    RigDescription,
    commands_from_record,
    controller_label,
    fill_measurement_record,
)
from hybridsusp_mj.controllers.damper_command import write_damper_law
from hybridsusp_mj.controllers.damper_observer import write_damper_observer
from hybridsusp_mj.controllers.lqr import (
    MEASURED_STATES,
    active_lq_update,
    concept_designs_for,
    hybrid_adaptive_update,
    hybrid_lq_update,
    release_rate,
    semi_active_lq_update,
    slow_active_lq_update,
    write_damper_range,
    write_design,
)
from hybridsusp_mj.controllers.records import BUILTIN_PARAMS, BUILTIN_STATE, MAX_GAIN_SETS, fill_rig
from hybridsusp_mj.controllers.skyhook import (
    active_skyhook_update,
    actuator_skyhook_update,
    hybrid_skyhook_update,
    skyhook_update,
)
from hybridsusp_mj.damper.params import DamperDynamicsParams
from hybridsusp_mj.linear.design import CONTROLLER_CONTROL_WEIGHT, sampled_spectral_radius
from hybridsusp_mj.records import new_record

__all__ = [
    "Passive", "SkyhookDamper", "GroundhookDamper", "ActuatorSkyhook", "HybridSkyhook", "ActiveSkyhook",
    "ActiveLQR", "SemiActiveLQ", "SlowActiveLQ", "HybridLQ", "HybridAdaptive", "BUILTIN_KINDS",
    "compiled_kind", "controller_update", "Limits", "check_limits",
]

KIND_PASSIVE, KIND_SKYHOOK, KIND_ACTUATOR_SKYHOOK, KIND_HYBRID_SKYHOOK = 0, 1, 2, 3
KIND_ACTIVE_SKYHOOK, KIND_ACTIVE_LQ, KIND_SLOW_ACTIVE_LQ, KIND_HYBRID_LQ, KIND_HYBRID_ADAPTIVE = 4, 5, 6, 7, 8
KIND_SEMI_ACTIVE_LQ = 9


@numba.njit(cache=True)
def controller_update(kind, params, state, y, commands):
    """One tick of the built-in controller ``kind`` (``KIND_*``) on the measurements ``y`` (a
    :data:`~hybridsusp_mj.control.MEASUREMENT_RECORD`): its commands into ``commands`` (a
    :data:`~hybridsusp_mj.control.COMMAND_RECORD`, cleared first), its state advanced in place."""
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
        skyhook_update(params, state, y, commands)
    elif kind == KIND_ACTUATOR_SKYHOOK:
        actuator_skyhook_update(params, state, y, commands)
    elif kind == KIND_HYBRID_SKYHOOK:
        hybrid_skyhook_update(params, state, y, commands)
    elif kind == KIND_ACTIVE_SKYHOOK:
        active_skyhook_update(params, state, y, commands)
    elif kind == KIND_ACTIVE_LQ:
        active_lq_update(params, state, y, commands)
    elif kind == KIND_SLOW_ACTIVE_LQ:
        slow_active_lq_update(params, state, y, commands)
    elif kind == KIND_HYBRID_LQ:
        hybrid_lq_update(params, state, y, commands)
    elif kind == KIND_HYBRID_ADAPTIVE:
        hybrid_adaptive_update(params, state, y, commands)
    elif kind == KIND_SEMI_ACTIVE_LQ:
        semi_active_lq_update(params, state, y, commands)


@dataclass(frozen=True)
class Limits:
    """The values a parameter may take: ``low`` to ``high``, each excluded where ``*_open``."""

    low: float = 0.0
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False

    def contains(self, value: float) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open or math.isinf(self.high) else value <= self.high
        return above and below

    def __str__(self) -> str:
        closed = not (self.high_open or math.isinf(self.high))
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}{']' if closed else ')'}"


GAIN = Limits()
"""A damping or compensation gain: >= 0 (a negative one pumps energy in: the wrong sign)."""
WEIGHT = Limits(low_open=True)
"""A cost weight or time constant: > 0."""
SHARE = Limits(0.0, 1.0)
"""A share of a range: [0, 1]."""
THRESHOLD = Limits(0.0, 1.0, high_open=True)
"""A threshold as a share of what is left to 1 (the schedules divide by 1 - threshold): [0, 1)."""


def check_limits(controller) -> None:
    """ValueError unless every parameter the controller's class declares in ``limits`` is a real
    number within its :class:`Limits` (one line naming the class, the parameter, the range)."""
    for name, limits in type(controller).limits.items():
        value = _real(controller, name)
        if not limits.contains(value):
            raise ValueError(f"{type(controller).__name__}.{name} must lie in {limits}, got {value!r}")


def _real(controller, name: str) -> float:
    value = getattr(controller, name)
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{type(controller).__name__}.{name} must be a real number, got {value!r}")
    return float(value)


def _check_sampled(controller, gain: np.ndarray, rig: RigDescription) -> None:
    """ValueError unless the LQ ``gain`` is stable on the controller's design plant sampled at the
    rig's control period (a continuous design can place poles past the tick's Nyquist rate)."""
    radius = sampled_spectral_radius(controller.design.plant, gain, rig.control_period)
    if not radius < 1.0:
        raise ValueError(
            f"{controller_label(controller)}: its LQ law on the {rig.actuator_mode} actuator loop is unstable "
            f"sampled at the {1e3 * rig.control_period:g} ms control period (closed-loop eigenvalue "
            f"modulus {radius:.3g}); see docs/limitations.md")


class _Builtin:
    """Records built at :meth:`reset`, ``update`` through :func:`controller_update`."""

    kind = KIND_PASSIVE
    outputs: tuple[str, ...] = ()
    """The :class:`Commands` fields it sets (checked against the configuration before a run)."""
    rig: RigDescription
    _fields: tuple[str, ...] = ()
    """The dataclass fields that go into the params record as they are."""
    limits: ClassVar[dict[str, Limits]] = {}
    """Each parameter's allowed values, declared once: checked when built and at reset; a
    search's box must lie within them."""

    def __post_init__(self) -> None:
        check_limits(self)

    def reset(self, rig: RigDescription) -> None:
        check_limits(self)
        self.rig = rig
        self.params = new_record(BUILTIN_PARAMS)
        fill_rig(self.params, rig)
        for name in self._fields:
            self.params[name] = _real(self, name)
        self._design(rig)
        self.state = new_record(BUILTIN_STATE)
        self.commands = new_record(COMMAND_RECORD)
        self.measured = new_record(MEASUREMENT_RECORD)

    def _design(self, rig: RigDescription) -> None:
        """Parameters derived from the fields and the rig (none here)."""

    def update(self, t: float, y: Measurements) -> Commands:
        fill_measurement_record(self.measured, y)
        controller_update(self.kind, self.params, self.state, self.measured, self.commands)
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
    """Semi-active skyhook: demand ``c_sky`` times body velocity, through the inverse map, its
    valve currents ``passive_share`` of the way to the passive setting's
    (:mod:`hybridsusp_mj.controllers.damper_command`; 1 is passive)."""

    kind = KIND_SKYHOOK
    outputs = ("damper_currents",)
    _fields = ("c_sky", "c_ground")
    limits = {"c_sky": GAIN, "c_ground": GAIN, "passive_share": SHARE}

    c_sky: float = 4000.0
    """Skyhook damping at the wheel (N s/m)."""
    c_ground: float = 0.0
    passive_share: float = 0.0
    """Share of the way from the law's valve currents to the passive current (0 to 1)."""

    def _design(self, rig: RigDescription) -> None:
        write_damper_law(self.params)
        self.params["passive_share"] = _real(self, "passive_share")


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
    limits = {"c_sky": GAIN, "k_comp": SHARE, "margin": GAIN}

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
    limits = {**ActuatorSkyhook.limits, "c_sky_damper": GAIN, "c_ground": GAIN, "c_ground_comfort": GAIN,
              "travel_threshold": THRESHOLD, "load_threshold": THRESHOLD}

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
    limits = {"c_sky": GAIN, "c_ground": GAIN}

    c_sky: float = 6000.0
    c_ground: float = 1000.0


@dataclass
class _LqBuiltin(_Builtin):
    """The LQ law of one concept of the rig's linear model (:mod:`hybridsusp_mj.linear.design`),
    designed at reset on the bound's own plant and normalised cost
    (:mod:`hybridsusp_mj.controllers.lqr`): the weights ``(q_t, q_s)`` of a controller and of a
    point of the bound's front are the same numbers. The plant's damper-force state (the CVD
    through its force lag) is read each tick from a damper-force observer
    (:mod:`hybridsusp_mj.controllers.damper_observer`): the CVD's map at the measured strut
    velocity and the commanded currents through the current and force lags
    (``observer_current_lag``, ``observer_force_lag``), its force times ``observer_map_scale``.
    After reset: ``design`` (the concept's :class:`~hybridsusp_mj.linear.design.LqConcept` at this
    control weight), ``damping`` (the CVD's linearised strut damping in it, N s/m) and ``gain``
    (``K`` of ``u = -K x``)."""

    concept = ""
    """The concept whose plant and cost the law is designed on."""
    limits = {"wheel_load_weight": WEIGHT, "travel_weight": WEIGHT, "control_weight": WEIGHT,
              "observer_current_lag": WEIGHT, "observer_force_lag": WEIGHT, "observer_map_scale": WEIGHT}

    wheel_load_weight: float = 1.06
    """``q_t``: weight of the squared dynamic wheel load against a_w's 1, both over the passive
    reference's RMS on the design road (default: each law's own, a point at or below passive's
    wheel load and travel on the rig, class C at 20 m/s; for the fully active law also the
    design plant's point there)."""
    travel_weight: float = 0.096
    """``q_s``: weight of the squared travel, likewise."""
    control_weight: float = CONTROLLER_CONTROL_WEIGHT
    """Weight of each squared input over its scale (force over the static wheel load, reference
    over the half stroke; :data:`~hybridsusp_mj.linear.design.CONTROLLER_CONTROL_WEIGHT`)."""
    design_road: str = "iso:C:20"
    """ISO 8608 road the CVD is linearised on and the cost normalised by."""
    observer_current_lag: float = DamperDynamicsParams().T_el
    """The observer's valve-current lag (s): the element's ``T_el``."""
    observer_force_lag: float = DamperDynamicsParams().T_mech
    """The observer's force lag (s): the element's ``T_mech``."""
    observer_map_scale: float = 1.0
    """Factor on the observer's static map (1: the rig's map)."""

    def _weights(self) -> tuple[float, float]:
        return _real(self, "wheel_load_weight"), _real(self, "travel_weight")

    def _gain_weights(self) -> list[tuple[float, float]]:
        """The ``(q_t, q_s)`` of each gain set."""
        return [self._weights()]

    def _control_weights(self) -> float | tuple[float, ...]:
        """The weight on each normalised input (one for all here)."""
        return _real(self, "control_weight")

    def _design(self, rig: RigDescription) -> None:
        designs = concept_designs_for(rig, self.design_road)
        self.design = designs.concepts[self.concept].with_control_weight(self._control_weights())
        self.damping = designs.damping
        gains = [self.design.gain(q_t, q_s) for q_t, q_s in self._gain_weights()]
        for gain in gains:
            _check_sampled(self, gain, rig)
        self.gain = gains[0]
        write_design(self.params, self.design.plant, gains, rig.control_period)
        if "actuator_reference" in self.outputs:
            self.params["margin"] = _real(self, "margin")
        if "damper_currents" in self.outputs:
            write_damper_range(self.params, self.damping)
            self.params["passive_share"] = _real(self, "passive_share")
        dynamics = DamperDynamicsParams(T_el=_real(self, "observer_current_lag"),
                                        T_mech=_real(self, "observer_force_lag"))
        write_damper_observer(self.params, self.design.plant.states.index("damper_force") - len(MEASURED_STATES),
                              dynamics, _real(self, "observer_map_scale"))

    def reset(self, rig: RigDescription) -> None:
        super().reset(rig)
        observer = self.state["damper"]  # the rig's damper starts at its passive current
        for name in ("current_c", "current_r", "command_c", "command_r"):
            observer[name] = rig.passive_current

    def bound(self) -> dict:
        """This law's figures on its linear design plant (the parallel force unclipped): the
        front point of its weights (:meth:`~hybridsusp_mj.linear.design.LqConcept.point`)."""
        return self.design.point(*self._weights())

    @property
    def model_state(self) -> np.ndarray:
        """The states the controller runs itself (W_k, then its actuator's and damper's; a copy)."""
        return self.state["model"][0, : int(self.params["model_order"][0])].copy()


@dataclass
class ActiveLQR(_LqBuiltin):
    """Fully active LQ: the bound's ``active_lag`` law, designed on the quarter car with the
    force actuator's first-order lag, the CVD in parallel at its passive current and the W_k
    filter's states, for the bound's normalised cost (a_w, body acceleration, dynamic wheel load,
    travel). The lag and W_k states run in the controller, on its own force commands (within the
    force limit, as the rig applies them) and the measured body acceleration."""

    kind = KIND_ACTIVE_LQ
    outputs = ("active_force",)
    concept = "active_lag"


@dataclass
class SlowActiveLQ(_LqBuiltin):
    """Slow active LQ: the bound's ``slow_active`` law, the series actuator's reference through
    its loop identified on the rig (whose states the controller runs on its own references),
    the CVD at its passive current."""

    kind = KIND_SLOW_ACTIVE_LQ
    outputs = ("actuator_reference",)
    concept = "slow_active"
    limits = {**_LqBuiltin.limits, "margin": GAIN}

    wheel_load_weight: float = 0.6
    travel_weight: float = 0.05

    margin: float = 0.004
    """Distance (m) the actuator reference keeps from the end stops."""


@dataclass
class SemiActiveLQ(_LqBuiltin):
    """Semi-active clipped-optimal LQ: the LQ parallel force on the quarter car with the CVD
    linearised at its passive current, the force realised by the damper through its current and
    force lags (the ``semi_active`` design plant): the linearised damper's ``c v`` less it,
    clipped to the CVD's feasible forces at the measured strut velocity, into valve currents
    ``passive_share`` of the way to the passive setting's (1: passive)."""

    kind = KIND_SEMI_ACTIVE_LQ
    outputs = ("damper_currents",)
    concept = "semi_active"
    limits = {**_LqBuiltin.limits, "passive_share": SHARE}

    wheel_load_weight: float = 1.5
    travel_weight: float = 0.1
    passive_share: float = 0.0
    """Share of the way from the law's valve currents to the passive current (0 to 1)."""


@dataclass
class HybridLQ(SlowActiveLQ):
    """Hybrid clipped-optimal LQ: the ``hybrid`` concept's law, the series actuator through its
    identified loop and a parallel force realised by the damper through its current and force
    lags. The damper's demand is the linearised damper's ``c v`` less that force, clipped in the
    controller to what the CVD can give at the measured strut velocity (the damper map's range);
    the inverse map turns it into valve currents, ``passive_share`` of the way to the passive
    setting's, which the damper-force observer runs on. The parallel force has its own weight
    (``damper_control_weight``): as it grows the law tends to ``slow-active-lq``'s of the same
    weights, and with ``passive_share`` 1 the damper is the passive one, so the family holds the
    slow-active law."""

    kind = KIND_HYBRID_LQ
    outputs = ("actuator_reference", "damper_currents")
    concept = "hybrid"
    limits = {**SlowActiveLQ.limits, "damper_control_weight": WEIGHT, "passive_share": SHARE}

    wheel_load_weight: float = 1.0
    """``q_t``, and the three below: a point the rig holds at passive's wheel load (the design
    plant's own point there, -65 % a_w with the damper unclipped, asks the damper for forces it
    cannot give)."""
    travel_weight: float = 0.3
    damper_control_weight: float = 0.3
    """Weight of the squared parallel force over the static wheel load."""
    passive_share: float = 0.5
    """Share of the way from the law's valve currents to the passive current (0 to 1)."""

    def _control_weights(self) -> tuple[float, float]:
        return _real(self, "control_weight"), _real(self, "damper_control_weight")


@dataclass
class HybridAdaptive(HybridLQ):
    """Hybrid adaptive: a bank of :class:`HybridLQ` laws from the comfort-oriented weights
    (``wheel_load_weight``, ``travel_weight``) to safety-oriented ones
    (``safety_wheel_load_weight``, ``safety_travel_weight``; ``gain_sets`` laws, the weights
    geometrically spaced), interpolated by how critical the driving state is: the larger of
    ``|F_dyn| / F_stat`` and the travel over its stop, each past its threshold as a share of what
    is left to 1, through an envelope that rises at once and falls with ``release_time``.

    Reconstructed from the report's description of its references [4]-[6] (Koch et al.: a
    controller that adapts the suspension's behaviour to the driving state, for the most comfort
    the wheel-load and travel limits allow); the report gives no equations, so the bank, the
    measure of criticality and the envelope are this project's."""

    kind = KIND_HYBRID_ADAPTIVE
    _fields = ("travel_threshold", "load_threshold")
    limits = {**HybridLQ.limits, "safety_wheel_load_weight": WEIGHT, "safety_travel_weight": WEIGHT,
              "travel_threshold": THRESHOLD, "load_threshold": THRESHOLD, "release_time": WEIGHT}

    wheel_load_weight: float = 0.6
    travel_weight: float = 0.28
    safety_wheel_load_weight: float = 1.5
    safety_travel_weight: float = 1.0
    gain_sets: int = 3
    """Laws in the bank (2 to 5)."""
    travel_threshold: float = 0.5
    """Share of the travel to the stops where the shift to safety begins."""
    load_threshold: float = 0.3
    """Share of the static wheel load (dynamic part) where the shift to safety begins."""
    release_time: float = 0.5
    """Time constant (s) of the envelope's fall."""

    def _gain_weights(self) -> list[tuple[float, float]]:
        n = self.gain_sets
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or not 2 <= n <= MAX_GAIN_SETS:
            raise ValueError(f"HybridAdaptive.gain_sets must be an integer in 2..{MAX_GAIN_SETS}, got {n!r}")
        comfort = np.log(self._weights())
        safety = np.log([_real(self, "safety_wheel_load_weight"), _real(self, "safety_travel_weight")])
        return [tuple(np.exp(comfort + share * (safety - comfort))) for share in np.linspace(0.0, 1.0, n)]

    def _design(self, rig: RigDescription) -> None:
        super()._design(rig)
        self.params["release_rate"] = release_rate(_real(self, "release_time"), rig.control_period)

    @property
    def safety(self) -> float:
        """The schedule: 0 the comfort law, 1 the safety law."""
        return float(self.state["safety"][0])


BUILTIN_KINDS = {cls: cls.kind for cls in (Passive, SkyhookDamper, GroundhookDamper, ActuatorSkyhook,
                                           HybridSkyhook, ActiveSkyhook, ActiveLQR, SemiActiveLQ, SlowActiveLQ,
                                           HybridLQ, HybridAdaptive)}
"""The built-in classes and their kernel ``kind``."""


def compiled_kind(controller) -> int:
    """The kernel ``kind`` of a built-in controller, -1 for any other (a subclass included,
    which may change ``update``): that one is called from Python."""
    return BUILTIN_KINDS.get(type(controller), -1)
