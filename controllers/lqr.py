"""The LQ built-ins (:class:`~hybridsusp_mj.controllers.builtin.ActiveLQR`, ``SlowActiveLQ``,
``HybridLQ``, ``HybridAdaptive``): their design on the rig's linear plants
(:mod:`hybridsusp_mj.linear`), and their kernels.

Design (Python, at reset): the controller's plant is the bounds' own
(:func:`hybridsusp_mj.linear.design.concept_designs` on the rig's quarter car, the CVD at its
passive current statistically linearised on the design road), and its gain is the bound's LQ
gain for the normalised weights ``(q_t, q_s)``
(:meth:`~hybridsusp_mj.linear.design.LqConcept.gain`): a controller's parameters and a point
of the bound's front are one to one.

The plant's state is ``x = [s, v_s, d, v_u, z]``: wheel travel ``s`` (bump positive), body and
wheel velocity, tire compression ``d = z_r - z_u`` and the states ``z`` no sensor gives (W_k's 8,
the force actuator's lag, the series actuator's loop, the damper's force and demand). In the rig
``s`` is measured, ``v_s`` and ``v_u`` are the estimator's, ``d = (m_s a_s + m_u a_u) / k_t`` is
the dynamic wheel load from the accelerometers, and the controller runs ``z`` itself: the
plant's ``z`` rows less the body acceleration they are driven by
(:attr:`~hybridsusp_mj.linear.plants.LinearPlant.body_acc_input`) are a linear system in
the measured ``a_s`` and the inputs as the rig applies them (the force after the limit, the
reference after the stroke clip, the damper's force after the clip to its feasible set),
advanced by its exact zero-order hold over the control period
(:func:`model_of_unmeasured_states`), except the damper's force, which depends on the measured
strut velocity and is read from the damper-force observer each tick
(:mod:`hybridsusp_mj.controllers.damper_observer`). Each input is ``-K_j x``.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.linalg import expm

from hybridsusp_mj.compiled.pyfloat import py_max, py_min
from hybridsusp_mj.control import RigDescription
from hybridsusp_mj.controllers.damper_command import PARAMETRIC_TABLE, blended_currents
from hybridsusp_mj.controllers.damper_observer import hold_observer_currents, observed_damper_force
from hybridsusp_mj.controllers.records import DAMPER_RANGE_POINTS, MAX_GAIN_SETS, MAX_MODEL_ORDER
from hybridsusp_mj.damper.law import map_force
from hybridsusp_mj.linear.design import concept_designs
from hybridsusp_mj.linear.plants import QuarterCar, parse_iso_road, road_velocity_intensity

__all__ = [
    "MEASURED_STATES",
    "active_lq_update",
    "concept_designs_for",
    "feasible_damper_force",
    "hybrid_adaptive_update",
    "hybrid_lq_update",
    "model_of_unmeasured_states",
    "release_rate",
    "semi_active_lq_update",
    "slow_active_lq_update",
    "write_damper_range",
    "write_design",
]

MEASURED_STATES = ("travel", "body_vel", "tire_compression", "wheel_vel")
"""The plant's first states, which the kernels take from the measurements and estimates."""


def concept_designs_for(rig: RigDescription, design_road: str):
    """The bound's LQ concepts (:func:`~hybridsusp_mj.linear.design.concept_designs`) for this
    rig on ``design_road`` (an ISO 8608 spec: the road the CVD is linearised on and whose passive
    RMS values normalise the cost)."""
    iso = parse_iso_road(design_road)
    x0, stroke = rig.actuator_operating_point, rig.actuator_stroke
    return concept_designs(QuarterCar.from_description(rig), road_velocity_intensity(iso.road_class, iso.speed),
                           rig.passive_current, active_bandwidth_hz=rig.active_bandwidth_hz,
                           actuator_bandwidth_hz=rig.actuator_bandwidth_hz, force_limit=rig.active_force_limit,
                           stroke_limit=min(x0, stroke - x0), actuator_model=rig.actuator_mode)


OBSERVED_STATES = ("damper_force",)
"""Model states set each tick from the damper-force observer
(:mod:`hybridsusp_mj.controllers.damper_observer`), not advanced by the model."""


def model_of_unmeasured_states(plant, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Phi, g_acc, G_command)`` of ``z <- Phi z + g_acc a_s + G_command u``: the plant's
    states after :data:`MEASURED_STATES` with the body acceleration as a measured input, exact
    zero-order hold over ``dt`` (``u``: the inputs as the rig applies them); the rows of
    :data:`OBSERVED_STATES` are zero (the observer sets them). ValueError if the other states
    depend on the measured ones."""
    n_q = len(MEASURED_STATES)
    if tuple(plant.states[:n_q]) != MEASURED_STATES:
        raise ValueError(f"plant states start {plant.states[:n_q]}, not {MEASURED_STATES}")
    A = plant.A - np.outer(plant.body_acc_input, plant.C["body_acc"])
    B = plant.B_control - np.outer(plant.body_acc_input, plant.D["body_acc"])
    acc_input = plant.body_acc_input.copy()
    observed = [plant.states.index(name) for name in OBSERVED_STATES if name in plant.states]
    A[observed], B[observed], acc_input[observed] = 0.0, 0.0, 0.0
    z = slice(n_q, None)
    if np.abs(A[z, :n_q]).max() > 1e-12 * np.abs(plant.A[z]).max():
        raise ValueError("the unmeasured states depend on the measured ones")
    n_z, m = plant.A.shape[0] - n_q, plant.inputs
    if n_z > MAX_MODEL_ORDER or m > 2:
        raise ValueError(f"{n_z} model states and {m} inputs, more than {MAX_MODEL_ORDER} and 2")
    augmented = np.zeros((n_z + 1 + m, n_z + 1 + m))
    augmented[:n_z, :n_z] = A[z, z]
    augmented[:n_z, n_z] = acc_input[z]
    augmented[:n_z, n_z + 1:] = B[z]
    step = expm(augmented * dt)
    return step[:n_z, :n_z], step[:n_z, n_z], step[:n_z, n_z + 1:]


def write_design(params: np.ndarray, plant, gains: list[np.ndarray], dt: float) -> None:
    """The model (:func:`model_of_unmeasured_states`) and each gain set's feedback rows ``-K``
    into a ``BUILTIN_PARAMS`` record."""
    if not 1 <= len(gains) <= MAX_GAIN_SETS:
        raise ValueError(f"1 to {MAX_GAIN_SETS} gain sets, got {len(gains)}")
    transition, acc_input, command_input = model_of_unmeasured_states(plant, dt)
    n = transition.shape[0]
    p = params[0]
    p["model_order"] = n
    p["model_transition"][:n, :n] = transition
    p["model_acc_input"][:n] = acc_input
    p["model_command_input"][:n, : command_input.shape[1]] = command_input
    p["gain_sets"] = len(gains)
    for k, gain in enumerate(gains):
        p["feedback"][k, : gain.shape[0], : gain.shape[1]] = -gain


def write_damper_range(params: np.ndarray, damping: float, damper_map=None, top_speed: float = 3.0) -> None:
    """The linearised strut damping (N s/m) and the CVD's feasible forces over strut speeds
    (``force_range`` of the default map unless given) into a ``BUILTIN_PARAMS`` record: nodes
    spaced as the square of their index, dense near the kink at rest, out to ``top_speed`` (m/s),
    beyond which the end forces hold."""
    from hybridsusp_mj.damper import DamperMapParams, ParametricDamperMap

    dmap = damper_map or ParametricDamperMap(DamperMapParams())
    s = np.linspace(-1.0, 1.0, DAMPER_RANGE_POINTS)
    speeds = top_speed * np.sign(s) * s**2
    low, high = dmap.force_range(speeds)
    p = params[0]
    p["damper_slope"] = damping
    p["damper_range_speed"][:] = speeds
    p["damper_range_low"][:] = low
    p["damper_range_high"][:] = high


@numba.njit(cache=True)
def _feedback(params, state, gain_set, row, m, tire_compression):
    """LQ input ``row`` of gain set ``gain_set``, ``-K_row x``, on the measured and model states."""
    p = params[0]
    st = state[0]
    f = p.feedback[gain_set, row]
    value = f[0] * m.wheel_travel + f[1] * m.body_vel + f[2] * tire_compression + f[3] * m.wheel_vel
    for j in range(p.model_order):
        value += f[4 + j] * st.model[j]
    return value


@numba.njit(cache=True)
def _command(params, state, row, y, schedule):
    """LQ input ``row``, the gain sets interpolated at ``schedule`` (0: the first, 1: the last)."""
    p = params[0]
    m = y[0]
    tire_compression = (p.sprung_mass * m.body_acc + p.unsprung_mass * m.wheel_acc) / p.tire_stiffness
    position = schedule * (p.gain_sets - 1)
    if not position >= 0.0:  # a NaN measurement: NaN commands, which the run loop reports
        return math.nan
    lower = min(int(position), p.gain_sets - 1)
    value = _feedback(params, state, lower, row, m, tire_compression)
    share = position - lower
    if share > 0.0:
        value += share * (_feedback(params, state, lower + 1, row, m, tire_compression) - value)
    return value


@numba.njit(cache=True)
def _advance_model(params, state, body_acc, first, second):
    """The model states one control period on, driven by the measured body acceleration and
    the two inputs as applied."""
    p = params[0]
    st = state[0]
    n = p.model_order
    advanced = np.empty(n)
    for k in range(n):
        total = p.model_acc_input[k] * body_acc + p.model_command_input[k, 0] * first
        total += p.model_command_input[k, 1] * second
        for j in range(n):
            total += p.model_transition[k, j] * st.model[j]
        advanced[k] = total
    for k in range(n):
        st.model[k] = advanced[k]


@numba.njit(cache=True)
def feasible_damper_force(params, demand, strut_vel):
    """``demand`` (N, > 0 resists extension) clipped to the CVD's feasible forces at
    ``strut_vel`` (the tabulated range, linear between nodes)."""
    p = params[0]
    speeds = p.damper_range_speed
    n = speeds.size
    if not strut_vel == strut_vel:
        return math.nan
    k = min(max(np.searchsorted(speeds, strut_vel) - 1, 0), n - 2)
    share = py_min(py_max((strut_vel - speeds[k]) / (speeds[k + 1] - speeds[k]), 0.0), 1.0)
    low = p.damper_range_low[k] + share * (p.damper_range_low[k + 1] - p.damper_range_low[k])
    high = p.damper_range_high[k] + share * (p.damper_range_high[k + 1] - p.damper_range_high[k])
    return py_min(py_max(demand, low), high)


@numba.njit(cache=True)
def _observe_damper(params, state, strut_vel):
    """The model's damper-force state (over the static wheel load) from the observer, committed
    to now on the measured ``strut_vel``."""
    p = params[0]
    if p.damper_observer:
        state[0].model[p.observer_force_state] = observed_damper_force(params, state, strut_vel) / p.static_wheel_load


@numba.njit(cache=True)
def active_lq_update(params, state, y, commands):
    """Fully active LQ: the parallel force demand within the force limit (its lag in the model)."""
    p = params[0]
    _observe_damper(params, state, y[0].strut_vel)
    demand = _command(params, state, 0, y, 0.0)
    force = py_min(py_max(demand, -p.active_force_limit), p.active_force_limit)
    _advance_model(params, state, y[0].body_acc, force, 0.0)
    c = commands[0]
    c.active_force = force
    c.has_active_force = True


@numba.njit(cache=True)
def _actuator_reference(params, state, y, schedule):
    """The series actuator's LQ reference within the stroke less ``margin``."""
    p = params[0]
    extension = _command(params, state, 0, y, schedule)
    return py_min(py_max(p.actuator_operating_point + extension, p.margin), p.actuator_stroke - p.margin)


@numba.njit(cache=True)
def slow_active_lq_update(params, state, y, commands):
    """Slow active LQ: the series actuator's reference (the CVD at its passive current)."""
    p = params[0]
    _observe_damper(params, state, y[0].strut_vel)
    reference = _actuator_reference(params, state, y, 0.0)
    _advance_model(params, state, y[0].body_acc, reference - p.actuator_operating_point, 0.0)
    c = commands[0]
    c.actuator_reference = reference
    c.has_actuator_reference = True


@numba.njit(cache=True)
def _damper_currents(params, state, free, strut_vel):
    """Valve currents for the parallel force ``free``: the linearised damper's ``c v`` less it,
    clipped to what the CVD can give at the measured ``strut_vel``, through the inverse map and
    ``passive_share`` of the way to the passive setting's; held for the observer. Also the
    parallel force those currents give (the static map at ``strut_vel``), the model's input as
    applied."""
    p = params[0]
    linear = p.damper_slope * strut_vel
    damper = feasible_damper_force(params, linear - free, strut_vel)
    i_c, i_r = blended_currents(params, damper, strut_vel)
    hold_observer_currents(params, state, i_c, i_r)
    if p.passive_share > 0.0 and math.isfinite(i_c) and math.isfinite(i_r):
        damper = map_force(params["damper_law"], PARAMETRIC_TABLE, strut_vel, i_c, i_r)
    return i_c, i_r, linear - damper


@numba.njit(cache=True)
def _hybrid_commands(params, state, y, commands, schedule):
    """The series actuator's reference and the damper's valve currents (:func:`_damper_currents`);
    the model advanced on both as applied, its damper force from the observer."""
    p = params[0]
    m = y[0]
    _observe_damper(params, state, m.strut_vel)
    reference = _actuator_reference(params, state, y, schedule)
    free = _command(params, state, 1, y, schedule)
    i_c, i_r, applied = _damper_currents(params, state, free, m.strut_vel)
    _advance_model(params, state, m.body_acc, reference - p.actuator_operating_point, applied)
    c = commands[0]
    c.actuator_reference = reference
    c.has_actuator_reference = True
    c.damper_current_c = i_c
    c.damper_current_r = i_r
    c.has_damper_currents = True


@numba.njit(cache=True)
def semi_active_lq_update(params, state, y, commands):
    """Semi-active clipped-optimal LQ: the design's free parallel force (its damper-force state
    from the observer) as the linearised damper's ``c v`` less it, clipped to what the CVD can
    give at the measured strut velocity, into valve currents ``passive_share`` of the way to the
    passive setting's (:mod:`hybridsusp_mj.controllers.damper_command`)."""
    m = y[0]
    _observe_damper(params, state, m.strut_vel)
    free = _command(params, state, 0, y, 0.0)
    i_c, i_r, applied = _damper_currents(params, state, free, m.strut_vel)
    _advance_model(params, state, m.body_acc, applied, 0.0)
    c = commands[0]
    c.damper_current_c = i_c
    c.damper_current_r = i_r
    c.has_damper_currents = True


@numba.njit(cache=True)
def hybrid_lq_update(params, state, y, commands):
    """Hybrid clipped-optimal LQ (:func:`_hybrid_commands`)."""
    _hybrid_commands(params, state, y, commands, 0.0)


@numba.njit(cache=True)
def hybrid_adaptive_update(params, state, y, commands):
    """Hybrid adaptive: the clipped-optimal law of the bank scheduled by how critical the driving
    state is, the larger of the dynamic wheel load over the static and the travel over its stop,
    each past its threshold as a share of what is left to 1; the schedule follows a rise at once
    and falls at ``release_rate`` per control period."""
    p = params[0]
    st = state[0]
    m = y[0]
    if m.wheel_travel > 0:
        travel_use = m.wheel_travel / p.travel_bump_limit
    else:
        travel_use = m.wheel_travel / p.travel_rebound_limit
    load_use = abs(p.sprung_mass * m.body_acc + p.unsprung_mass * m.wheel_acc) / p.static_wheel_load
    demand = py_max((travel_use - p.travel_threshold) / (1.0 - p.travel_threshold),
                    (load_use - p.load_threshold) / (1.0 - p.load_threshold))
    target = py_min(py_max(demand, 0.0), 1.0)
    safety = st.safety
    safety = target if target > safety else safety + (target - safety) * p.release_rate
    st.safety = safety
    _hybrid_commands(params, state, y, commands, safety)


def release_rate(release_time: float, control_period: float) -> float:
    """Per-period share of the gap that a first-order fall of ``release_time`` (s) closes."""
    return 1.0 - math.exp(-control_period / release_time)
