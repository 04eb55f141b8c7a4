"""Kernels of :class:`~hybridsusp_mj.damper.ContinuouslyVariableDamper` with a
:class:`~hybridsusp_mj.damper.ParametricDamperMap` (conventions: :mod:`hybridsusp_mj.compiled`).

Every kernel repeats the operations of the Python hot path it mirrors, in the same order:

* :func:`damper_set_command` - ``ContinuouslyVariableDamper.set_command``;
* :func:`damper_prepare` / :func:`damper_commit` - ``prepare`` / ``commit`` (the step constants
  ``exp(-h/T_el)``, ``a = h/T_mech``, ``1 + a`` are computed once by :func:`pack_damper`, in
  Python, exactly as ``_set_step`` computes them);
* :func:`damper_force` - ``ParametricDamperMap.force_scalar`` (the element's ``_force1``,
  ``F_ds`` of ``signals()``);
* :func:`damper_inverse_currents` - ``ParametricDamperMap.inverse_currents`` on floats
  (``_inverse_currents1``).

The map's per-valve weight memo is not mirrored: it returns exactly what ``_weight1`` computes,
so the kernels simply recompute the weight. The memoised constants (``_r8``, ``_c8``, ``_em1``,
``_w0``, ``_wmax``, ``i_max``) are copied from the map object itself, so the kernels use the very
doubles the Python path uses.
"""

# The clips and the NaN test are written as in damper.py (ternaries, ``v != v``), not as
# min/max/isnan, so that each kernel reads operation for operation like the code it mirrors.
# ruff: noqa: FURB136, PLR0124

from __future__ import annotations

import math

import numba
import numpy as np

from hybridsusp_mj.damper import (
    ContinuouslyVariableDamper,
    ParametricDamperMap,
    _finite_in,
)

__all__ = [
    "N_PARAMS",
    "N_STATE",
    "P_A",
    "P_COMP",
    "P_E",
    "P_EM1",
    "P_H",
    "P_I_MAX",
    "P_K",
    "P_LAG",
    "P_OPA",
    "P_REB",
    "P_W0",
    "P_WMAX",
    "S_CMD_C",
    "S_CMD_R",
    "S_F",
    "S_I_C",
    "S_I_R",
    "S_V",
    "damper_commit",
    "damper_force",
    "damper_inverse_currents",
    "damper_prepare",
    "damper_set_command",
    "pack_damper",
    "unpack_damper",
]

# --- params layout (float64, constant for a run) ---------------------------------------------
P_I_MAX = 0
"""``map.i_max`` (A)."""
P_K = 1
"""``map.params.current_shape`` ``k`` (-)."""
P_EM1 = 2
"""``map._em1 = expm1(-k)``."""
P_W0 = 3
"""``map._w0``, the weight at 0 A (1.0)."""
P_WMAX = 4
"""``map._wmax``, the weight at ``i_max`` (0.0)."""
P_E = 5
"""``exp(-h / T_el)`` of ``_set_step(h)``."""
P_A = 6
"""``a = h / T_mech`` of ``_set_step(h)``."""
P_OPA = 7
"""``1 + a`` of ``_set_step(h)``."""
P_LAG = 8
"""1.0 if ``damper.lag`` (the mechanical lag ``G_m``), else 0.0."""
P_H = 9
"""The physics step ``h`` (s) the step constants belong to."""
P_REB = 10
"""Start of ``map._r8``, 8 entries: rebound (hard c_high, (c_low - c_high) v_knee, v_knee,
c_low - c_high, then the same four of the soft curve)."""
P_COMP = 18
"""Start of ``map._c8``, 8 entries: the same for compression."""
N_PARAMS = 26

# Offsets inside one 8-block (P_REB or P_COMP).
_HC, _HA, _HV, _HD, _SC, _SA, _SV, _SD = range(8)

# --- state layout (float64, advanced by the kernels) -----------------------------------------
S_I_C = 0
"""Compression valve current ``i_c`` (A)."""
S_I_R = 1
"""Rebound valve current ``i_r`` (A)."""
S_F = 2
"""Damper force ``F_d`` (N)."""
S_V = 3
"""Strut velocity at the last commit (m/s)."""
S_CMD_C = 4
"""Compression current command (A, clipped)."""
S_CMD_R = 5
"""Rebound current command (A, clipped)."""
N_STATE = 6
"""Entries 0..5 are exactly ``damper.get_state()``; nothing else is kept between prepare and
commit (commit recomputes the currents with the same operations)."""


def pack_damper(damper: ContinuouslyVariableDamper,
                h: float) -> tuple[np.ndarray, np.ndarray] | None:
    """``(params, state)`` of ``damper`` for the physics step ``h`` (s), or None if unsupported.

    Supported: exactly a :class:`ContinuouslyVariableDamper` (no subclass) whose map is exactly a
    :class:`ParametricDamperMap` with the class's own ``force_scalar`` / ``dforce_dv_scalar``
    (as the ``map`` setter installs them). ``h`` is validated as ``_set_step`` does (ValueError).
    """
    if type(damper) is not ContinuouslyVariableDamper:
        return None
    m = damper.map
    if type(m) is not ParametricDamperMap:
        return None
    if (getattr(damper._force1, "__func__", None) is not ParametricDamperMap.force_scalar
            or getattr(damper._force1, "__self__", None) is not m
            or getattr(damper._slope1, "__func__", None)
            is not ParametricDamperMap.dforce_dv_scalar
            or getattr(damper._slope1, "__self__", None) is not m):
        return None
    h = float(h)
    if not 0.0 < h <= 1.0:  # also NaN; the same check and error as _set_step
        _finite_in("h", h, 0.0, 1.0, lo_open=True)
    dyn = damper.dynamics
    a = h / dyn.T_mech
    params = np.empty(N_PARAMS, dtype=np.float64)
    params[P_I_MAX] = m.i_max
    params[P_K] = m._params.current_shape
    params[P_EM1] = m._em1
    params[P_W0] = m._w0
    params[P_WMAX] = m._wmax
    params[P_E] = math.exp(-h / dyn.T_el)
    params[P_A] = a
    params[P_OPA] = 1.0 + a
    params[P_LAG] = 1.0 if damper.lag else 0.0
    params[P_H] = h
    params[P_REB:P_REB + 8] = m._r8
    params[P_COMP:P_COMP + 8] = m._c8
    state = np.empty(N_STATE, dtype=np.float64)
    state[:6] = damper.get_state()
    return params, state


def unpack_damper(damper: ContinuouslyVariableDamper, state: np.ndarray) -> None:
    """Write the kernel state back into ``damper`` (its ``get_state()`` becomes ``state[:6]``)."""
    damper.set_state(tuple(float(x) for x in state[:6]))


# --- kernels ---------------------------------------------------------------------------------


@numba.njit(cache=True)
def _weight(params, i):
    """``ParametricDamperMap._weight1``."""
    i_max = params[P_I_MAX]
    x = (0.0 if i < 0.0 else (i_max if i > i_max else i)) / i_max
    k = params[P_K]
    if k == 0.0:
        return 1.0 - x
    em = params[P_EM1]
    return (math.expm1(-k * x) - em) / -em


@numba.njit(cache=True)
def _slope_w(params, base, speed, w):
    """``ParametricDamperMap._slope_w1`` with ``k8 = params[base:base + 8]``."""
    hc = params[base + _HC]
    hv = params[base + _HV]
    hd = params[base + _HD]
    sc = params[base + _SC]
    sv = params[base + _SV]
    sd = params[base + _SD]
    th = math.tanh(speed / sv)
    s_soft = sc + sd * (1.0 - th * th)
    th = math.tanh(speed / hv)
    return s_soft + w * (hc + hd * (1.0 - th * th) - s_soft)


@numba.njit(cache=True)
def damper_force(params, v, i_c, i_r):
    """Static force ``F_ds(v, i_c, i_r)`` (N): ``ParametricDamperMap.force_scalar``."""
    if v > 0.0:
        w = _weight(params, i_r)
        b = P_REB
        m_soft = params[b + _SC] * v + params[b + _SA] * math.tanh(v / params[b + _SV])
        return m_soft + w * (params[b + _HC] * v + params[b + _HA] * math.tanh(v / params[b + _HV])
                             - m_soft)
    if v < 0.0:
        w = _weight(params, i_c)
        b = P_COMP
        s = -v
        m_soft = params[b + _SC] * s + params[b + _SA] * math.tanh(s / params[b + _SV])
        return -(m_soft + w * (params[b + _HC] * s
                               + params[b + _HA] * math.tanh(s / params[b + _HV]) - m_soft))
    return v if v != v else 0.0  # NaN stays NaN, +-0 gives 0.0


@numba.njit(cache=True)
def _dforce_dv(params, v, i_c, i_r):
    """``ParametricDamperMap.dforce_dv_scalar``."""
    if v > 0.0:
        return _slope_w(params, P_REB, v, _weight(params, i_r))
    if v < 0.0:
        return _slope_w(params, P_COMP, -v, _weight(params, i_c))
    up = _slope_w(params, P_REB, abs(v), _weight(params, i_r))
    down = _slope_w(params, P_COMP, abs(v), _weight(params, i_c))
    return down if down > up else up


@numba.njit(cache=True)
def damper_set_command(params, state, i_c, i_r):
    """``ContinuouslyVariableDamper.set_command``: commands clipped to [0, i_max]."""
    if not (math.isfinite(i_c) and math.isfinite(i_r)):
        raise ValueError("valve current commands must be finite")
    i_max = params[P_I_MAX]
    state[S_CMD_C] = 0.0 if i_c < 0.0 else (i_max if i_c > i_max else i_c)
    state[S_CMD_R] = 0.0 if i_r < 0.0 else (i_max if i_r > i_max else i_r)


@numba.njit(cache=True)
def damper_prepare(params, state, h, qd):
    """``ContinuouslyVariableDamper.prepare``: ``(force, damping)`` of its StepForce."""
    if h != params[P_H]:
        raise ValueError("damper_prepare: h differs from the h given to pack_damper")
    e = params[P_E]
    c = state[S_CMD_C]
    i_c = c + (state[S_I_C] - c) * e
    c = state[S_CMD_R]
    i_r = c + (state[S_I_R] - c) * e
    if qd != 0.0:
        c = damper_force(params, qd, i_c, i_r) / qd
    else:
        c = _dforce_dv(params, qd, i_c, i_r)
    if params[P_LAG] == 0.0:
        return 0.0, c
    opa = params[P_OPA]
    return -state[S_F] / opa, params[P_A] * c / opa


@numba.njit(cache=True)
def damper_commit(params, state, h, qd):
    """``ContinuouslyVariableDamper.commit``: currents and ``F_d`` advanced to ``t + h``."""
    if h != params[P_H]:
        raise ValueError("damper_commit: h differs from the h given to pack_damper")
    e = params[P_E]
    c = state[S_CMD_C]
    i_c = c + (state[S_I_C] - c) * e
    state[S_I_C] = i_c
    c = state[S_CMD_R]
    i_r = c + (state[S_I_R] - c) * e
    state[S_I_R] = i_r
    f_s = damper_force(params, qd, i_c, i_r)
    if params[P_LAG] != 0.0:
        state[S_F] = (state[S_F] + params[P_A] * f_s) / params[P_OPA]
    else:
        state[S_F] = f_s
    state[S_V] = qd


@numba.njit(cache=True)
def _active(params, mag, m_soft, diff):
    """``ParametricDamperMap._active1``."""
    w = (mag - m_soft) / diff
    w = 0.0 if w < 0.0 else (1.0 if w > 1.0 else w)
    k = params[P_K]
    if k == 0.0:
        x = 1.0 - w
    else:
        em = params[P_EM1]
        x = -math.log1p(-w * em + em) / k
    return (0.0 if x < 0.0 else (1.0 if x > 1.0 else x)) * params[P_I_MAX]


@numba.njit(cache=True)
def damper_inverse_currents(params, force_des, v_est):
    """``ParametricDamperMap.inverse_currents`` on floats: ``(i_c, i_r)`` (A)."""
    f = force_des
    v = v_est
    if not (math.isfinite(f) and math.isfinite(v)):
        raise ValueError("force_des and v_est must be finite")
    i_max = params[P_I_MAX]
    if v == 0.0 or f * v < 0.0:
        return i_max, i_max
    if v > 0.0:
        b = P_REB
        speed = v
    else:
        b = P_COMP
        speed = -v
    mag = abs(f)
    m_soft = params[b + _SC] * speed + params[b + _SA] * math.tanh(speed / params[b + _SV])
    diff = (params[b + _HC] * speed + params[b + _HA] * math.tanh(speed / params[b + _HV])
            - m_soft)
    if mag > m_soft + params[P_W0] * diff:
        active = 0.0
    elif mag < m_soft + params[P_WMAX] * diff:
        active = i_max
    else:
        active = _active(params, mag, m_soft, diff)
    if v > 0.0:
        return i_max, active
    return active, i_max
