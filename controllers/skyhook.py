"""Kernels of the skyhook family of built-in controllers (classes in
:mod:`hybridsusp_mj.controllers.builtin`), on a :data:`~hybridsusp_mj.controllers.records.BUILTIN_PARAMS`
record ``params``, a :data:`~hybridsusp_mj.controllers.records.BUILTIN_STATE` record ``state``, the
tick's measurements ``y`` (a :data:`~hybridsusp_mj.control.MEASUREMENT_RECORD`) and a
:data:`~hybridsusp_mj.control.COMMAND_RECORD` ``commands`` that receives the outputs.

Sign conventions: ``F_d > 0`` resists strut extension; with transmission ratio ``i`` it acts on
the body as ``-i F_d`` (downwards) and on the wheel as ``+i F_d``. A parallel active force
``F_a > 0`` extends the strut and lifts the body by ``i F_a``. Extending the series actuator by
``dx`` compresses the spring and lifts the body by about ``i k dx``. Clips use Python's
``min``/``max`` (:mod:`hybridsusp_mj.compiled.pyfloat`), so NaN propagates as in CPython.
"""

from __future__ import annotations

import numba

from hybridsusp_mj.compiled.pyfloat import py_max, py_min
from hybridsusp_mj.controllers.damper_command import blended_currents

__all__ = [
    "active_skyhook_update",
    "actuator_reference",
    "actuator_skyhook_update",
    "damper_force",
    "hybrid_skyhook_update",
    "skyhook_update",
]


@numba.njit(cache=True)
def damper_force(params, c_sky, c_ground, body_vel, wheel_vel):
    """Skyhook/groundhook mix as a strut damper force demand (N)."""
    return (c_sky * body_vel - c_ground * wheel_vel) / params[0].transmission_ratio


@numba.njit(cache=True)
def actuator_reference(params, wheel_travel, body_vel, weight):
    """Series actuator reference (m) that cancels ``k_comp`` of the spring-force change from
    wheel travel and adds a skyhook force ``-c_sky v_body``, scaled by ``weight``, within the
    stroke less ``margin``."""
    p = params[0]
    i = p.transmission_ratio
    dx = -p.k_comp * i * wheel_travel - p.c_sky * body_vel / (i * p.spring_rate)
    return py_min(py_max(p.actuator_operating_point + weight * dx, p.margin), p.actuator_stroke - p.margin)


@numba.njit(cache=True)
def skyhook_update(params, state, y, commands):
    """Semi-active skyhook/groundhook: ``(c_sky v_body - c_ground v_wheel) / i`` as damper force,
    its valve currents ``passive_share`` of the way to the passive setting's."""
    p = params[0]
    m = y[0]
    c = commands[0]
    demand = damper_force(params, p.c_sky, p.c_ground, m.body_vel, m.wheel_vel)
    c.damper_current_c, c.damper_current_r = blended_currents(params, demand, m.strut_vel)
    c.has_damper_currents = True


@numba.njit(cache=True)
def actuator_skyhook_update(params, state, y, commands):
    """Slow active body control through the series actuator (:func:`actuator_reference`)."""
    m = y[0]
    c = commands[0]
    c.actuator_reference = actuator_reference(params, m.wheel_travel, m.body_vel, 1.0)
    c.has_actuator_reference = True


@numba.njit(cache=True)
def hybrid_skyhook_update(params, state, y, commands):
    """Hybrid skyhook: the actuator's body control and a damper skyhook, shifted towards wheel
    (groundhook) control as the travel or the dynamic wheel load approach their limits. The
    safety blend attacks at once and releases with a 0.5 s time constant."""
    p = params[0]
    st = state[0]
    m = y[0]
    wheel_travel, body_vel, wheel_vel = m.wheel_travel, m.body_vel, m.wheel_vel
    if wheel_travel > 0:
        travel_use = wheel_travel / p.travel_bump_limit
    else:
        travel_use = wheel_travel / p.travel_rebound_limit
    load_estimate = abs(p.sprung_mass * m.body_acc + p.unsprung_mass * m.wheel_acc) / p.static_wheel_load
    demand = py_max(
        (travel_use - p.travel_threshold) / (1.0 - p.travel_threshold),
        (load_estimate - p.load_threshold) / (1.0 - p.load_threshold),
    )
    target = py_min(py_max(demand, 0.0), 1.0)
    release = p.control_period / 0.5
    safety = st.safety
    safety = target if target > safety else safety + (target - safety) * release
    st.safety = safety
    ground = p.c_ground_comfort + safety * (p.c_ground - p.c_ground_comfort)
    c = commands[0]
    c.actuator_reference = actuator_reference(params, wheel_travel, body_vel, 1.0 - safety)
    c.has_actuator_reference = True
    c.damper_force = damper_force(params, (1.0 - safety) * p.c_sky_damper, ground, body_vel, wheel_vel)
    c.has_damper_force = True


@numba.njit(cache=True)
def active_skyhook_update(params, state, y, commands):
    """Fully active skyhook/groundhook: parallel force ``(-c_sky v_body + c_ground v_wheel) / i``."""
    p = params[0]
    m = y[0]
    c = commands[0]
    c.active_force = (-p.c_sky * m.body_vel + p.c_ground * m.wheel_vel) / p.transmission_ratio
    c.has_active_force = True
