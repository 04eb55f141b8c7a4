"""Kernels of the built-in suspension
controllers of :mod:`hybridsusp_mj.controllers.builtin` (conventions: :mod:`hybridsusp_mj.compiled`).

Controllers (:data:`CONTROLLER_KINDS`, :func:`pack_controller`, :func:`controller_update`,
:func:`unpack_controller`)
    One kernel for the six parameterised built-ins (not the LQRs, not subclasses, not plug-ins:
    :func:`pack_controller` returns ``None`` for those). Sub-expressions that depend only on the
    controller's fields and the :class:`~hybridsusp_mj.control.RigDescription` (``i * spring_rate``,
    ``-k_comp * i``, ``stroke - margin``, ``1.0 - threshold``, ``control_period / 0.5``,
    ``c_ground - c_ground_comfort``) are computed once, in Python, by :func:`pack_controller`
    with the very expressions of the class; the kernel repeats the rest operation for
    operation. ``min``/``max`` are Python's (``max(a, b)`` is ``b if b > a else a``, so NaN and
    signed zeros propagate as in CPython).

    ``y`` (float64[:data:`N_MEASUREMENTS`]) holds the :class:`~hybridsusp_mj.control.Measurements`
    fields in the order of the ``Y_*`` constants; ``out`` (float64[:data:`N_COMMANDS`]) receives
    the :class:`~hybridsusp_mj.control.Commands` in the order of the ``OUT_*`` constants, each
    ``*_SET`` entry 1.0 where the field is not ``None`` (its value then follows), else 0.0 (value
    0.0). The kernel returns 0, or, where ``Commands`` would raise ``ValueError`` for a non-finite
    command, the code of the first such field in ``Commands``' order (:data:`ERR_ACTUATOR_REFERENCE`,
    :data:`ERR_DAMPER_FORCE`, :data:`ERR_ACTIVE_FORCE`); :func:`command_error` builds that
    exception with ``Commands``' message. A division by zero (e.g. ``travel_threshold = 1``)
    raises ``ZeroDivisionError`` in the kernel as in Python.
"""

# min/max are written as Python's (``b if b > a else a``), not as numba's builtins, whose NaN and
# signed-zero behaviour is not CPython's.

from __future__ import annotations

import math

import numba
import numpy as np

from hybridsusp_mj.compiled.pyfloat import py_max, py_min
from hybridsusp_mj.control import RigDescription
from hybridsusp_mj.controllers.builtin import (
    ActiveSkyhook,
    ActuatorSkyhook,
    GroundhookDamper,
    HybridSkyhook,
    Passive,
    SkyhookDamper,
)

__all__ = [
    "CONTROLLER_KINDS",
    "ERR_ACTIVE_FORCE",
    "ERR_ACTUATOR_REFERENCE",
    "ERR_DAMPER_FORCE",
    "KIND_ACTIVE_SKYHOOK",
    "KIND_ACTUATOR_SKYHOOK",
    "KIND_GROUNDHOOK",
    "KIND_HYBRID_SKYHOOK",
    "KIND_PASSIVE",
    "KIND_SKYHOOK",
    "N_COMMANDS",
    "N_MEASUREMENTS",
    "OUT_ACTIVE_FORCE",
    "OUT_ACTIVE_SET",
    "OUT_ACTUATOR_REFERENCE",
    "OUT_CURRENTS_SET",
    "OUT_DAMPER_FORCE",
    "OUT_FORCE_SET",
    "OUT_I_C",
    "OUT_I_R",
    "OUT_REF_SET",
    "Y_ACTUATOR_POS",
    "Y_BODY_ACC",
    "Y_BODY_VEL",
    "Y_CYLINDER_PRESSURE",
    "Y_DAMPER_CURRENT_C",
    "Y_DAMPER_CURRENT_R",
    "Y_STRUT_VEL",
    "Y_WHEEL_ACC",
    "Y_WHEEL_TRAVEL",
    "Y_WHEEL_VEL",
    "command_error",
    "commands_from_out",
    "controller_update",
    "measurements_array",
    "pack_controller",
    "unpack_controller",
]


# ================================================================================================
# Controllers
# ================================================================================================
KIND_PASSIVE = 0
KIND_SKYHOOK = 1
KIND_GROUNDHOOK = 2
KIND_ACTUATOR_SKYHOOK = 3
KIND_HYBRID_SKYHOOK = 4
KIND_ACTIVE_SKYHOOK = 5

CONTROLLER_KINDS = {
    Passive: KIND_PASSIVE,
    SkyhookDamper: KIND_SKYHOOK,
    GroundhookDamper: KIND_GROUNDHOOK,
    ActuatorSkyhook: KIND_ACTUATOR_SKYHOOK,
    HybridSkyhook: KIND_HYBRID_SKYHOOK,
    ActiveSkyhook: KIND_ACTIVE_SKYHOOK,
}
"""The built-in classes the kernel runs (exact types, no subclasses) and their ``kind``."""

# --- measurements y (float64[10]) ---------------------------------------------------------------
Y_BODY_ACC = 0
Y_WHEEL_ACC = 1
Y_WHEEL_TRAVEL = 2
Y_STRUT_VEL = 3
Y_ACTUATOR_POS = 4
Y_CYLINDER_PRESSURE = 5
Y_DAMPER_CURRENT_C = 6
Y_DAMPER_CURRENT_R = 7
Y_BODY_VEL = 8
Y_WHEEL_VEL = 9
N_MEASUREMENTS = 10

# --- commands out (float64[9]) ------------------------------------------------------------------
OUT_REF_SET = 0
OUT_ACTUATOR_REFERENCE = 1
OUT_FORCE_SET = 2
OUT_DAMPER_FORCE = 3
OUT_CURRENTS_SET = 4
OUT_I_C = 5
OUT_I_R = 6
OUT_ACTIVE_SET = 7
OUT_ACTIVE_FORCE = 8
N_COMMANDS = 9

# --- return codes of controller_update: the first non-finite command in Commands' check order ---
ERR_ACTUATOR_REFERENCE = 1
ERR_DAMPER_FORCE = 2
ERR_ACTIVE_FORCE = 3
_ERR_FIELDS = {ERR_ACTUATOR_REFERENCE: ("actuator_reference", OUT_ACTUATOR_REFERENCE),
               ERR_DAMPER_FORCE: ("damper_force", OUT_DAMPER_FORCE),
               ERR_ACTIVE_FORCE: ("active_force", OUT_ACTIVE_FORCE)}

# --- params layouts -----------------------------------------------------------------------------
# Passive: none. State: none for every kind but HybridSkyhook ([safety]).
#
# SkyhookDamper / GroundhookDamper: [c_sky, c_ground, i]
_SK_C_SKY, _SK_C_GROUND, _SK_I = 0, 1, 2
# ActiveSkyhook: [c_sky, c_ground, i]
_AS_C_SKY, _AS_C_GROUND, _AS_I = 0, 1, 2
# ActuatorSkyhook: fields [c_sky, k_comp, margin], rig [i, wheel_rate, actuator_operating_point,
# actuator_stroke], derived [-k_comp * i, i * spring_rate, actuator_stroke - margin]
_AK_C_SKY, _AK_K_COMP, _AK_MARGIN = 0, 1, 2
_AK_I, _AK_WHEEL_RATE, _AK_OP, _AK_STROKE = 3, 4, 5, 6
_AK_NEG_KCOMP_I, _AK_DEN, _AK_HI = 7, 8, 9
_AK_N = 10
# HybridSkyhook: the ActuatorSkyhook block (0..9), then fields [c_sky_damper, c_ground,
# c_ground_comfort, travel_threshold, load_threshold], rig [travel_lo, travel_hi, sprung_mass,
# unsprung_mass, static_wheel_load, control_period], derived [1.0 - travel_threshold,
# 1.0 - load_threshold, control_period / 0.5, c_ground - c_ground_comfort]
_HS_C_SKY_DAMPER, _HS_C_GROUND, _HS_C_GROUND_COMFORT, _HS_TT, _HS_LT = 10, 11, 12, 13, 14
_HS_LO, _HS_HI, _HS_MS, _HS_MU, _HS_LOAD, _HS_DT = 15, 16, 17, 18, 19, 20
_HS_ONE_MINUS_TT, _HS_ONE_MINUS_LT, _HS_RELEASE, _HS_DGROUND = 21, 22, 23, 24
_HS_N = 25
_HS_SAFETY = 0


def _number(value) -> bool:
    """A Python (or NumPy float64) real whose arithmetic with floats is IEEE double arithmetic."""
    return isinstance(value, float) or (isinstance(value, int) and not isinstance(value, bool))


def pack_controller(controller) -> tuple[int, np.ndarray, np.ndarray] | None:
    """``(kind, params, state)`` of a built-in controller after ``reset(rig)``, or ``None`` where
    its type is not exactly one of :data:`CONTROLLER_KINDS` (subclasses, the LQRs and plug-ins
    stay in Python) or a parameter is not a plain real (e.g. a ``numpy.float32``, whose
    arithmetic is single precision)."""
    kind = CONTROLLER_KINDS.get(type(controller))
    if kind is None:
        return None
    empty = np.zeros(0)
    if kind == KIND_PASSIVE:
        return kind, empty, np.zeros(0)
    c = controller
    r: RigDescription | None = getattr(c, "rig", None)
    if r is None:
        raise ValueError(f"pack_controller: {type(c).__name__} has no rig description (call reset(rig) first)")
    i = r.transmission_ratio
    if kind in (KIND_SKYHOOK, KIND_GROUNDHOOK, KIND_ACTIVE_SKYHOOK):
        values = (c.c_sky, c.c_ground, i)
        if not all(_number(v) for v in values):
            return None
        return kind, np.array([float(v) for v in values]), np.zeros(0)
    # ActuatorSkyhook and HybridSkyhook: the derived constants with the class's own expressions.
    lo, hi = r.travel_limits
    raw = [c.c_sky, c.k_comp, c.margin, i, r.wheel_rate, r.actuator_operating_point, r.actuator_stroke]
    if kind == KIND_HYBRID_SKYHOOK:
        raw += [c.c_sky_damper, c.c_ground, c.c_ground_comfort, c.travel_threshold, c.load_threshold,
                lo, hi, r.sprung_mass, r.unsprung_mass, r.static_wheel_load, r.control_period]
        if not _number(getattr(c, "safety", None)):
            return None
    if not all(_number(v) for v in raw):
        return None
    spring_rate = r.wheel_rate / i**2
    values = [*raw[:7], -c.k_comp * i, i * spring_rate, r.actuator_stroke - c.margin]
    if kind == KIND_ACTUATOR_SKYHOOK:
        return kind, np.array([float(v) for v in values]), np.zeros(0)
    values += raw[7:]
    values += [1.0 - c.travel_threshold, 1.0 - c.load_threshold, r.control_period / 0.5,
               c.c_ground - c.c_ground_comfort]
    params = np.array([float(v) for v in values])
    assert params.shape == (_HS_N,)
    return kind, params, np.array([float(c.safety)])


def unpack_controller(controller, state: np.ndarray) -> None:
    """Write the kernel state back (``HybridSkyhook.safety``; the other kinds have none)."""
    if type(controller) is HybridSkyhook:
        controller.safety = float(state[_HS_SAFETY])


def measurements_array(y, out: np.ndarray | None = None) -> np.ndarray:
    """The kernel's ``y`` from a :class:`~hybridsusp_mj.control.Measurements` (``Y_*`` order)."""
    if out is None:
        out = np.empty(N_MEASUREMENTS)
    ic, ir = y.damper_currents
    out[:] = (y.body_acc, y.wheel_acc, y.wheel_travel, y.strut_vel, y.actuator_pos, y.cylinder_pressure,
              ic, ir, y.body_vel, y.wheel_vel)
    return out


def commands_from_out(out: np.ndarray):
    """The :class:`~hybridsusp_mj.control.Commands` that ``out`` encodes (for tests and the
    Python side of a run)."""
    from hybridsusp_mj.control import Commands

    return Commands(
        actuator_reference=float(out[OUT_ACTUATOR_REFERENCE]) if out[OUT_REF_SET] != 0.0 else None,
        damper_force=float(out[OUT_DAMPER_FORCE]) if out[OUT_FORCE_SET] != 0.0 else None,
        damper_currents=(float(out[OUT_I_C]), float(out[OUT_I_R])) if out[OUT_CURRENTS_SET] != 0.0 else None,
        active_force=float(out[OUT_ACTIVE_FORCE]) if out[OUT_ACTIVE_SET] != 0.0 else None,
    )


def command_error(code: int, out: np.ndarray) -> ValueError:
    """The ``ValueError`` that ``Commands`` raises for the non-finite command ``code`` reports."""
    name, index = _ERR_FIELDS[code]
    return ValueError(f"controller command {name} is {float(out[index])}")




@numba.njit(cache=True)
def _actuator_reference(p, y, weight):
    """``ActuatorSkyhook.actuator_reference(y, weight)``."""
    dx = p[_AK_NEG_KCOMP_I] * y[Y_WHEEL_TRAVEL] - p[_AK_C_SKY] * y[Y_BODY_VEL] / p[_AK_DEN]
    return py_min(py_max(p[_AK_OP] + weight * dx, p[_AK_MARGIN]), p[_AK_HI])


@numba.njit(cache=True)
def _finite(v):
    return math.isfinite(v)


@numba.njit(cache=True)
def controller_update(kind, params, state, t, y, out):
    """``controller.update(t, y)`` of the packed built-in ``kind``: the commands into ``out``
    (module docstring), the state (``HybridSkyhook.safety``) advanced in place. Returns 0, or the
    ``ERR_*`` code of the first non-finite command, or -1 for an unknown ``kind``."""
    for k in range(N_COMMANDS):
        out[k] = 0.0
    p = params
    if kind == KIND_PASSIVE:
        return 0
    if kind == KIND_SKYHOOK or kind == KIND_GROUNDHOOK:
        force = (p[_SK_C_SKY] * y[Y_BODY_VEL] - p[_SK_C_GROUND] * y[Y_WHEEL_VEL]) / p[_SK_I]
        out[OUT_FORCE_SET] = 1.0
        out[OUT_DAMPER_FORCE] = force
        return 0 if _finite(force) else ERR_DAMPER_FORCE
    if kind == KIND_ACTUATOR_SKYHOOK:
        ref = _actuator_reference(p, y, 1.0)
        out[OUT_REF_SET] = 1.0
        out[OUT_ACTUATOR_REFERENCE] = ref
        return 0 if _finite(ref) else ERR_ACTUATOR_REFERENCE
    if kind == KIND_HYBRID_SKYHOOK:
        wt = y[Y_WHEEL_TRAVEL]
        travel_use = wt / p[_HS_HI] if wt > 0 else wt / p[_HS_LO]
        load_estimate = abs(p[_HS_MS] * y[Y_BODY_ACC] + p[_HS_MU] * y[Y_WHEEL_ACC]) / p[_HS_LOAD]
        demand = py_max(
            (travel_use - p[_HS_TT]) / p[_HS_ONE_MINUS_TT],
            (load_estimate - p[_HS_LT]) / p[_HS_ONE_MINUS_LT],
        )
        target = py_min(py_max(demand, 0.0), 1.0)
        safety = state[_HS_SAFETY]
        safety = target if target > safety else safety + (target - safety) * p[_HS_RELEASE]
        state[_HS_SAFETY] = safety
        w = safety
        ground = p[_HS_C_GROUND_COMFORT] + w * p[_HS_DGROUND]
        force = ((1.0 - w) * p[_HS_C_SKY_DAMPER] * y[Y_BODY_VEL] - ground * y[Y_WHEEL_VEL]) / p[_AK_I]
        ref = _actuator_reference(p, y, 1.0 - w)
        out[OUT_REF_SET] = 1.0
        out[OUT_ACTUATOR_REFERENCE] = ref
        out[OUT_FORCE_SET] = 1.0
        out[OUT_DAMPER_FORCE] = force
        if not _finite(ref):
            return ERR_ACTUATOR_REFERENCE
        return 0 if _finite(force) else ERR_DAMPER_FORCE
    if kind == KIND_ACTIVE_SKYHOOK:
        force = (-p[_AS_C_SKY] * y[Y_BODY_VEL] + p[_AS_C_GROUND] * y[Y_WHEEL_VEL]) / p[_AS_I]
        out[OUT_ACTIVE_SET] = 1.0
        out[OUT_ACTIVE_FORCE] = force
        return 0 if _finite(force) else ERR_ACTIVE_FORCE
    return -1
