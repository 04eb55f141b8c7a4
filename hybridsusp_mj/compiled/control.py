"""Kernels of :class:`~hybridsusp_mj.estimation.KalmanEstimator` and of the built-in suspension
controllers of :mod:`hybridsusp_mj.controllers.builtin` (conventions: :mod:`hybridsusp_mj.compiled`).

Kalman filter (:func:`pack_kalman`, :func:`kalman_update`, :func:`unpack_kalman`)
    ``KalmanEstimator.update`` is one matrix-vector product ``x = F @ z`` of the ``6 x 13``
    matrix ``F = est._F`` with ``z = [x, u_prev, y, u]``. NumPy hands that product to OpenBLAS
    (``cblas_dgemv``, column-major transposed, i.e. the ``dgemv_t`` kernel with ``m = 13``,
    ``n = 6``), so the summation order is OpenBLAS's, not a plain loop's. :func:`kalman_update`
    repeats the order of the ``dgemv_t_4.c`` kernel of the x86-64 Haswell family (Haswell, Zen,
    SkylakeX, Cooper Lake, Sapphire Rapids cores):

    * rows 0-3 (``dgemv_kernel_4x4``, AVX2 FMA): four lane accumulators over ``z[0:12]``,
      ``lane_l = fma(F[j, 8+l], z[8+l], fma(F[j, 4+l], z[4+l], fma(F[j, l], z[l], 0.0)))``, then
      ``t = (lane_0 + lane_2) + (lane_1 + lane_3)``;
    * rows 4-5 (``dgemv_kernel_4x2``, SSE2 ``mulpd``/``addpd``, no FMA): two lanes over the even
      and the odd entries of ``z[0:12]``, each ``((0.0 + p_0) + p_2) + ...`` with rounded
      products ``p_k = F[j, k] * z[k]``, then ``t = lane_even + lane_odd``;
    * every row: ``y = 0.0 + t`` (``beta = 0`` zeroes ``y``, ``add_y`` adds ``alpha t``,
      ``alpha = 1``), then the left-over 13th column ``y = fma(F[j, 12], z[12], y)``.

    The fused multiply-adds are LLVM's ``llvm.fma.f64`` (correctly rounded on every CPU, in
    hardware where it has FMA); nothing else is fused (no fastmath). On this order the kernel is
    bit-identical to NumPy (checked on 20000-tick runs by ``tests/test_compiled_control.py``).
    Another BLAS (MKL, Accelerate, an OpenBLAS core without AVX2 such as Sandy Bridge, aarch64)
    may sum in another order: :func:`pack_kalman` therefore checks the kernel against
    ``est._F @ z`` on a few hundred random vectors and returns ``None`` (the run stays on the
    Python backend) unless every result is identical.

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
from numba.core import types
from numba.extending import intrinsic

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
from hybridsusp_mj.estimation import KalmanEstimator

__all__ = [
    "CONTROLLER_KINDS",
    "ERR_ACTIVE_FORCE",
    "ERR_ACTUATOR_REFERENCE",
    "ERR_DAMPER_FORCE",
    "KALMAN_BODY_VEL",
    "KALMAN_N_PARAMS",
    "KALMAN_N_STATE",
    "KALMAN_WHEEL_VEL",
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
    "kalman_update",
    "measurements_array",
    "pack_controller",
    "pack_kalman",
    "unpack_controller",
    "unpack_kalman",
]


# ================================================================================================
# Kalman filter
# ================================================================================================
_KALMAN_N = 6
"""States of the quarter-car filter ``[z_s - z_u, v_s, z_u - z_r, v_u, f_s, f_u]``."""
_KALMAN_COLS = _KALMAN_N + 7
"""Columns of ``F``: ``z = [x (6), u_prev (2), y (3), u (2)]``."""

KALMAN_N_PARAMS = _KALMAN_N * _KALMAN_COLS
"""``params`` of :func:`pack_kalman`: ``est._F`` flattened row-major (``F[j, k]`` at ``13 j + k``)."""
KALMAN_N_STATE = _KALMAN_N + 2
"""``state`` of :func:`pack_kalman`: ``get_state()``, i.e. ``x[0:6]`` then ``u_prev[0:2]``."""
KALMAN_BODY_VEL = 1
"""Index of ``body_vel`` (``x[1]``) in the Kalman state."""
KALMAN_WHEEL_VEL = 3
"""Index of ``wheel_vel`` (``x[3]``) in the Kalman state."""


@intrinsic
def _fma(typingctx, a, b, c):
    """``fma(a, b, c)``: ``a * b + c`` rounded once (``llvm.fma.f64``)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(args[0], args[1], args[2])

    return sig, codegen


@numba.njit(cache=True)
def _row_fma4(p, o, z0, z1, z2, z3, z4, z5, z6, z7, z8, z9, z10, z11, z12):
    """Row ``F[j] @ z`` (``o = 13 j``) in the order of OpenBLAS's ``dgemv_kernel_4x4`` (Haswell
    microkernel: four FMA lanes, ``(l0 + l2) + (l1 + l3)``) plus the 13th column by FMA."""
    a0 = _fma(p[o], z0, 0.0)
    a1 = _fma(p[o + 1], z1, 0.0)
    a2 = _fma(p[o + 2], z2, 0.0)
    a3 = _fma(p[o + 3], z3, 0.0)
    a0 = _fma(p[o + 4], z4, a0)
    a1 = _fma(p[o + 5], z5, a1)
    a2 = _fma(p[o + 6], z6, a2)
    a3 = _fma(p[o + 7], z7, a3)
    a0 = _fma(p[o + 8], z8, a0)
    a1 = _fma(p[o + 9], z9, a1)
    a2 = _fma(p[o + 10], z10, a2)
    a3 = _fma(p[o + 11], z11, a3)
    t = (a0 + a2) + (a1 + a3)
    y = 0.0 + t
    return _fma(p[o + 12], z12, y)


@numba.njit(cache=True)
def _row_sse2(p, o, z0, z1, z2, z3, z4, z5, z6, z7, z8, z9, z10, z11, z12):
    """Row ``F[j] @ z`` (``o = 13 j``) in the order of OpenBLAS's ``dgemv_kernel_4x2`` (two
    ``mulpd``/``addpd`` lanes, even and odd columns, then ``haddpd``) plus the 13th column by FMA."""
    e = 0.0 + p[o] * z0
    d = 0.0 + p[o + 1] * z1
    e = e + p[o + 2] * z2
    d = d + p[o + 3] * z3
    e = e + p[o + 4] * z4
    d = d + p[o + 5] * z5
    e = e + p[o + 6] * z6
    d = d + p[o + 7] * z7
    e = e + p[o + 8] * z8
    d = d + p[o + 9] * z9
    e = e + p[o + 10] * z10
    d = d + p[o + 11] * z11
    t = e + d
    y = 0.0 + t
    return _fma(p[o + 12], z12, y)


@numba.njit(cache=True)
def kalman_update(params, state, y0, y1, y2, u0, u1):
    """``KalmanEstimator.update((y0, y1, y2), (u0, u1))`` on ``state`` (in place): the new
    ``x = F @ [x, u_prev, y, u]`` in ``state[0:6]``, ``u_prev = (u0, u1)`` in ``state[6:8]``."""
    z0 = state[0]
    z1 = state[1]
    z2 = state[2]
    z3 = state[3]
    z4 = state[4]
    z5 = state[5]
    z6 = state[6]
    z7 = state[7]
    x0 = _row_fma4(params, 0, z0, z1, z2, z3, z4, z5, z6, z7, y0, y1, y2, u0, u1)
    x1 = _row_fma4(params, 13, z0, z1, z2, z3, z4, z5, z6, z7, y0, y1, y2, u0, u1)
    x2 = _row_fma4(params, 26, z0, z1, z2, z3, z4, z5, z6, z7, y0, y1, y2, u0, u1)
    x3 = _row_fma4(params, 39, z0, z1, z2, z3, z4, z5, z6, z7, y0, y1, y2, u0, u1)
    x4 = _row_sse2(params, 52, z0, z1, z2, z3, z4, z5, z6, z7, y0, y1, y2, u0, u1)
    x5 = _row_sse2(params, 65, z0, z1, z2, z3, z4, z5, z6, z7, y0, y1, y2, u0, u1)
    state[0] = x0
    state[1] = x1
    state[2] = x2
    state[3] = x3
    state[4] = x4
    state[5] = x5
    state[6] = u0
    state[7] = u1


def _kalman_kernel_matches(est: KalmanEstimator, params: np.ndarray, samples: int = 256) -> bool:
    """Whether :func:`kalman_update` reproduces ``est._F @ z`` bit for bit on ``samples`` random
    ``z`` (magnitudes 1e-6..1e4, both signs) and on ``z = 0``: the BLAS behind NumPy sums in the
    order the kernel assumes."""
    rng = np.random.Generator(np.random.PCG64(20240607))
    f = est._F
    state = np.empty(KALMAN_N_STATE)
    for k in range(samples + 1):
        z = np.zeros(_KALMAN_COLS) if k == 0 else rng.standard_normal(_KALMAN_COLS) * 10.0 ** rng.uniform(-6, 4, _KALMAN_COLS)
        ref = f @ z
        state[:] = z[:KALMAN_N_STATE]
        kalman_update(params, state, z[8], z[9], z[10], z[11], z[12])
        if ref.tobytes() != state[:_KALMAN_N].tobytes():
            return False
    return True


def pack_kalman(est: KalmanEstimator) -> tuple[np.ndarray, np.ndarray] | None:
    """``(params, state)`` of a :class:`KalmanEstimator` (layouts: :data:`KALMAN_N_PARAMS`,
    :data:`KALMAN_N_STATE`), or ``None`` for a subclass, another model size, or a NumPy whose BLAS
    sums ``F @ z`` in another order than :func:`kalman_update` (module docstring)."""
    if type(est) is not KalmanEstimator:
        return None
    f = np.asarray(est._F)
    if est.n != _KALMAN_N or f.shape != (_KALMAN_N, _KALMAN_COLS) or f.dtype != np.float64:
        return None
    params = np.ascontiguousarray(f, dtype=np.float64).reshape(-1).copy()
    if not _kalman_kernel_matches(est, params):
        return None
    state = np.array(est.get_state(), dtype=np.float64)
    return params, state


def unpack_kalman(est: KalmanEstimator, state: np.ndarray) -> None:
    """Write the kernel state back: ``est.x`` and ``est._u_prev`` as ``set_state`` leaves them."""
    est.set_state(state[:KALMAN_N_STATE].tolist())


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
