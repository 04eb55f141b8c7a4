"""The damper's laws as numba kernels: the static map ``F_ds``, its slope and inverse, the element.

These functions are the only implementation: :class:`~hybridsusp_mj.damper.ParametricDamperMap`,
:class:`~hybridsusp_mj.damper.TabulatedDamperMap` and
:class:`~hybridsusp_mj.damper.ContinuouslyVariableDamper` call them from Python, and the compiled
run loop calls them directly. ``NUMBA_DISABLE_JIT=1`` runs this same source as plain Python.

Sign convention: ``v > 0`` is extension (rebound), ``v < 0`` compression; ``F_ds > 0`` resists
extension, so a passive map has ``F_ds v >= 0``. The compression valve current ``i_c`` acts for
``v < 0``, the rebound valve current ``i_r`` for ``v > 0``; 0 A is the hardest setting.

Arguments are 1-element structured arrays addressed by field name (plain ndarrays, not
recarrays: numba dispatches a recarray argument about ten times slower):

* ``law`` (:data:`MAP`) and ``table`` (float64 nodes of a tabulated map, empty for the
  parametric one): a map, owned by the map object;
* ``params`` (:data:`ELEMENT`) and ``state`` (:data:`STATE`): the element, owned by it.
"""

# The clips and the NaN test are ternaries (``v != v``), so that NaN and signed zeros come out
# as in the map's documented semantics, not as numba's min/max/isnan would give them.
# ruff: noqa: FURB136, PLR0124

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "CURVE",
    "DIRECTION",
    "ELEMENT",
    "MAP",
    "REASONS",
    "STATE",
    "damper_commit",
    "damper_prepare",
    "damper_set_command",
    "forces",
    "inverse_command",
    "inverse_commands",
    "inverse_currents",
    "map_force",
    "map_slope",
    "pack_direction",
    "slopes",
    "state_finite",
]

CURVE = np.dtype([
    ("c_high", "f8"),  # high-speed slope (N s/m)
    ("blowoff_force", "f8"),  # (c_low - c_high) v_knee (N)
    ("v_knee", "f8"),  # knee velocity (m/s)
    ("slope_drop", "f8"),  # c_low - c_high (N s/m)
])
"""One :class:`~hybridsusp_mj.damper.DigressiveCurve` in the form the kernels evaluate."""

DIRECTION = np.dtype([
    ("hard", CURVE),  # parametric map: the 0 A curve
    ("soft", CURVE),  # parametric map: the i_max curve
    ("speeds", "i8"),  # tabulated map: number of speed nodes (the first at 0 m/s)
    ("currents", "i8"),  # tabulated map: number of current nodes (the first at 0 A)
    ("start", "i8"),  # tabulated map: where this direction's nodes begin in ``table``
])
"""One direction (rebound or compression) of a map."""

MAP = np.dtype([
    ("tabulated", "?"),  # False: parametric curves, True: nodes in ``table``
    ("i_max", "f8"),  # largest valve current (A); currents are clipped to [0, i_max]
    ("current_shape", "f8"),  # parametric map: curvature k of the current weight
    ("expm1_shape", "f8"),  # parametric map: expm1(-k)
    ("rebound", DIRECTION),
    ("compression", DIRECTION),
])
"""A static damper map."""

ELEMENT = np.dtype([
    ("T_el", "f8"),  # electrical time constant (s)
    ("T_mech", "f8"),  # mechanical time constant (s)
    ("lag", "?"),  # the mechanical lag G_m on (False: F_d = F_ds)
    ("h", "f8"),  # the step the next three belong to (NaN: none computed yet)
    ("current_decay", "f8"),  # exp(-h / T_el)
    ("lag_ratio", "f8"),  # a = h / T_mech
    ("lag_divisor", "f8"),  # 1 + a
])
"""The element's parameters and its step constants, recomputed when ``h`` changes."""

STATE = np.dtype([
    ("current_c", "f8"),  # compression valve current (A)
    ("current_r", "f8"),  # rebound valve current (A)
    ("force", "f8"),  # damper force F_d (N)
    ("velocity", "f8"),  # strut velocity at the last commit (m/s)
    ("command_c", "f8"),  # compression current command (A, clipped)
    ("command_r", "f8"),  # rebound current command (A, clipped)
])
"""The element's state, in the order of ``ContinuouslyVariableDamper.get_state()``."""

OK, WRONG_SIGN, TOO_HARD, TOO_SOFT, ZERO_VELOCITY = range(5)
REASONS = ("ok", "wrong_sign", "too_hard", "too_soft", "zero_velocity")
"""Names of the inverse's reason codes (see :class:`~hybridsusp_mj.damper.DamperCommand`)."""


# --- tabulated map: PCHIP in speed per current node, linear in current ----------------------


def pack_direction(speeds: np.ndarray, currents: np.ndarray, end_slopes: np.ndarray,
                   coefficients: np.ndarray) -> np.ndarray:
    """One direction's nodes as the kernels read them (:func:`_nodes`).

    ``coefficients`` has scipy's PPoly shape ``(4, intervals, currents)``, highest power first;
    ``end_slopes`` is each current's slope at the last speed node, used beyond it."""
    return np.concatenate([speeds, currents, end_slopes,
                           np.ascontiguousarray(coefficients.transpose(1, 2, 0)).ravel()])


@numba.njit(cache=True)
def _nodes(table, direction):
    """(speeds, currents, end slopes, coefficients) of one direction; coefficients flat as
    ``[interval][current][power]``, highest power first."""
    n_s, n_c = direction["speeds"], direction["currents"]
    a = direction["start"]
    b = a + n_s
    c = b + n_c
    d = c + n_c
    return table[a:b], table[b:c], table[c:d], table[d:d + 4 * (n_s - 1) * n_c]


@numba.njit(cache=True)
def _interval(nodes, x):
    """Index ``k`` of the interval ``nodes[k] <= x < nodes[k + 1]``, clamped to the first and
    last interval (NaN: the last)."""
    lo, hi = 0, nodes.size
    while lo < hi:
        mid = (lo + hi) // 2
        if x < nodes[mid]:
            hi = mid
        else:
            lo = mid + 1
    k = lo - 1
    return 0 if k < 0 else (nodes.size - 2 if k > nodes.size - 2 else k)


@numba.njit(cache=True)
def _cubic(coefficients, n_c, k, j, dx):
    """Value of current node ``j``'s PCHIP piece ``k`` at ``dx`` into it."""
    b = (k * n_c + j) * 4
    z2 = dx * dx
    return (coefficients[b + 3] + coefficients[b + 2] * dx + coefficients[b + 1] * z2
            + coefficients[b] * (z2 * dx))


@numba.njit(cache=True)
def _cubic_slope(coefficients, n_c, k, j, dx):
    """Derivative of current node ``j``'s PCHIP piece ``k`` at ``dx`` into it."""
    b = (k * n_c + j) * 4
    return coefficients[b + 2] + coefficients[b + 1] * dx * 2.0 + coefficients[b] * (dx * dx) * 3.0


@numba.njit(cache=True)
def _column(table, direction, speed, j):
    """Magnitude of current node ``j``'s curve at ``speed`` (linear beyond the last node)."""
    speeds, currents, end_slopes, coefficients = _nodes(table, direction)
    s_end = speeds[speeds.size - 1]
    s = s_end if speed > s_end else speed
    k = _interval(speeds, s)
    extra = speed - s_end
    extra = extra if extra > 0.0 else 0.0
    return _cubic(coefficients, currents.size, k, j, s - speeds[k]) + extra * end_slopes[j]


@numba.njit(cache=True)
def _table_magnitude(table, direction, speed, i):
    """Magnitude at ``speed`` and the clipped current ``i``: linear between current nodes."""
    currents = _nodes(table, direction)[1]
    j = _interval(currents, i)
    t = (i - currents[j]) / (currents[j + 1] - currents[j])
    lo = _column(table, direction, speed, j)
    return lo + t * (_column(table, direction, speed, j + 1) - lo)


@numba.njit(cache=True)
def _table_slope(table, direction, speed, i):
    """``d magnitude / d speed`` at ``speed`` and the clipped current ``i``, at least 0."""
    speeds, currents, end_slopes, coefficients = _nodes(table, direction)
    j = _interval(currents, i)
    t = (i - currents[j]) / (currents[j + 1] - currents[j])
    if speed > speeds[speeds.size - 1]:
        lo, hi = end_slopes[j], end_slopes[j + 1]
    else:
        k = _interval(speeds, speed)
        dx = speed - speeds[k]
        lo = _cubic_slope(coefficients, currents.size, k, j, dx)
        hi = _cubic_slope(coefficients, currents.size, k, j + 1, dx)
    x = lo + t * (hi - lo)
    return 0.0 if x < 0.0 else x


@numba.njit(cache=True)
def _table_current_for(table, direction, speed, m):
    """Current giving the magnitude ``m`` at ``speed``: the exact inverse of the linear blend
    (the current nodes' curves decrease with current)."""
    currents = _nodes(table, direction)[1]
    above = 0
    for j in range(currents.size):
        if _column(table, direction, speed, j) > m:
            above += 1
    j = above - 1
    j = 0 if j < 0 else (currents.size - 2 if j > currents.size - 2 else j)
    lo = _column(table, direction, speed, j)
    hi = _column(table, direction, speed, j + 1)
    t = (lo - m) / (lo - hi)
    t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    return currents[j] + t * (currents[j + 1] - currents[j])


# --- parametric map: digressive curves blended by the current weight ------------------------


@numba.njit(cache=True)
def _curve_magnitude(curve, speed):
    """``M(s) = c_high s + (c_low - c_high) v_knee tanh(s / v_knee)``."""
    return curve["c_high"] * speed + curve["blowoff_force"] * math.tanh(speed / curve["v_knee"])


@numba.njit(cache=True)
def _curve_slope(curve, speed):
    """``dM/ds = c_high + (c_low - c_high) (1 - tanh(s / v_knee)^2)``."""
    th = math.tanh(speed / curve["v_knee"])
    return curve["c_high"] + curve["slope_drop"] * (1.0 - th * th)


@numba.njit(cache=True)
def _clip(law, i):
    """``i`` clipped to [0, i_max] (NaN passes through)."""
    i_max = law["i_max"]
    return 0.0 if i < 0.0 else (i_max if i > i_max else i)


@numba.njit(cache=True)
def _weight(law, i):
    """Current weight ``w(i)``: 1 at 0 A (hard), 0 at ``i_max`` (soft); ``i`` is clipped."""
    x = _clip(law, i) / law["i_max"]
    k = law["current_shape"]
    if k == 0.0:
        return 1.0 - x
    em = law["expm1_shape"]
    return (math.expm1(-k * x) - em) / -em


@numba.njit(cache=True)
def _weight_inverse(law, w):
    """The current (A) of the weight ``w``, clipped to [0, 1] first."""
    w = 0.0 if w < 0.0 else (1.0 if w > 1.0 else w)
    k = law["current_shape"]
    if k == 0.0:
        x = 1.0 - w
    else:
        em = law["expm1_shape"]
        x = -math.log1p(-w * em + em) / k
    return (0.0 if x < 0.0 else (1.0 if x > 1.0 else x)) * law["i_max"]


# --- either map, per direction --------------------------------------------------------------


@numba.njit(cache=True)
def _magnitude(law, table, rebound, speed, i):
    """Force magnitude (N) of one direction at ``speed >= 0`` and the valve current ``i``."""
    direction = law["rebound"] if rebound else law["compression"]
    if law["tabulated"]:
        return _table_magnitude(table, direction, speed, _clip(law, i))
    m_soft = _curve_magnitude(direction["soft"], speed)
    return m_soft + _weight(law, i) * (_curve_magnitude(direction["hard"], speed) - m_soft)


@numba.njit(cache=True)
def _slope(law, table, rebound, speed, i):
    """``d magnitude / d speed`` (N s/m) of one direction."""
    direction = law["rebound"] if rebound else law["compression"]
    if law["tabulated"]:
        return _table_slope(table, direction, speed, _clip(law, i))
    s_soft = _curve_slope(direction["soft"], speed)
    return s_soft + _weight(law, i) * (_curve_slope(direction["hard"], speed) - s_soft)


# --- the map -----------------------------------------------------------------------------------


@numba.njit(cache=True)
def map_force(law, table, v, i_c, i_r):
    """Static force ``F_ds(v, i_c, i_r)`` (N); exactly 0 at ``v = 0``, NaN for NaN."""
    m = law[0]
    if v > 0.0:
        return _magnitude(m, table, True, v, i_r)
    if v < 0.0:
        return -_magnitude(m, table, False, -v, i_c)
    return v if v != v else 0.0


@numba.njit(cache=True)
def map_slope(law, table, v, i_c, i_r):
    """``dF_ds/dv`` (N s/m, >= 0); at ``v = 0`` the larger one-sided slope."""
    m = law[0]
    if v > 0.0:
        return _slope(m, table, True, v, i_r)
    if v < 0.0:
        return _slope(m, table, False, -v, i_c)
    speed = abs(v)
    up = _slope(m, table, True, speed, i_r)
    down = _slope(m, table, False, speed, i_c)
    return down if down > up else up


@numba.njit(cache=True)
def inverse_command(law, table, force_des, v_est):
    """``(i_c, i_r, force_achievable, reason)`` for the force ``force_des`` at ``v_est``.

    ``reason`` indexes :data:`REASONS`; the inactive valve is set soft (``i_max``). Within the
    feasible band the active current is the exact inverse of the map (the weight's closed form,
    the table's linear blend), and ``force_achievable`` is the map's force at it."""
    if not (math.isfinite(force_des) and math.isfinite(v_est)):
        raise ValueError("force_des and v_est must be finite")
    m = law[0]
    i_max = m["i_max"]
    if v_est == 0.0:
        return i_max, i_max, 0.0, (OK if force_des == 0.0 else ZERO_VELOCITY)
    rebound = v_est > 0.0
    speed = v_est if rebound else -v_est
    direction = m["rebound"] if rebound else m["compression"]
    tabulated = m["tabulated"]
    if tabulated:
        soft = _table_magnitude(table, direction, speed, i_max)
        hard = _table_magnitude(table, direction, speed, 0.0)
    else:  # the weight is exactly 1 at 0 A and 0 at i_max: _magnitude's two ends
        soft = _curve_magnitude(direction["soft"], speed)
        spread = _curve_magnitude(direction["hard"], speed) - soft
        hard = soft + spread
    magnitude = abs(force_des)
    if force_des * v_est < 0.0:
        active, achieved, reason = i_max, soft, WRONG_SIGN
    elif magnitude > hard:
        active, achieved, reason = 0.0, hard, TOO_HARD
    elif magnitude < soft:
        active, achieved, reason = i_max, soft, TOO_SOFT
    elif tabulated:
        active = _table_current_for(table, direction, speed, magnitude)
        achieved, reason = _table_magnitude(table, direction, speed, active), OK
    else:
        active = _weight_inverse(m, (magnitude - soft) / spread)
        achieved, reason = soft + _weight(m, active) * spread, OK
    if rebound:
        return i_max, active, achieved, reason
    return active, i_max, -achieved, reason


@numba.njit(cache=True)
def inverse_currents(law, table, force_des, v_est):
    """``(i_c, i_r)`` of :func:`inverse_command`: the controller's per-tick call."""
    i_c, i_r, _, _ = inverse_command(law, table, force_des, v_est)
    return i_c, i_r


@numba.njit(cache=True)
def forces(law, table, v, i_c, i_r, out):
    """:func:`map_force` over 1-D arrays of equal length, into ``out``."""
    for k in range(out.size):
        out[k] = map_force(law, table, v[k], i_c[k], i_r[k])


@numba.njit(cache=True)
def slopes(law, table, v, i_c, i_r, out):
    """:func:`map_slope` over 1-D arrays of equal length, into ``out``."""
    for k in range(out.size):
        out[k] = map_slope(law, table, v[k], i_c[k], i_r[k])


@numba.njit(cache=True)
def inverse_commands(law, table, force_des, v_est, i_c, i_r, achieved, reason):
    """:func:`inverse_command` over 1-D arrays of equal length, into the last four."""
    for k in range(force_des.size):
        i_c[k], i_r[k], achieved[k], reason[k] = inverse_command(law, table, force_des[k], v_est[k])


# --- the element: G_el on the currents, G_m on the force ------------------------------------


@numba.njit(cache=True)
def _step_constants(element, h):
    """Recompute ``exp(-h/T_el)``, ``a = h/T_mech`` and ``1 + a`` when ``h`` changed."""
    if h != element["h"]:
        if not 0.0 < h <= 1.0:  # also NaN
            raise ValueError("h must be in (0, 1] s")
        element["current_decay"] = math.exp(-h / element["T_el"])
        a = h / element["T_mech"]
        element["lag_ratio"] = a
        element["lag_divisor"] = 1.0 + a
        element["h"] = h


@numba.njit(cache=True)
def _currents_after(element, st):
    """Valve currents at the end of the step: the exact zero-order-hold solution of G_el."""
    e = element["current_decay"]
    c = st["command_c"]
    i_c = c + (st["current_c"] - c) * e
    c = st["command_r"]
    return i_c, c + (st["current_r"] - c) * e


@numba.njit(cache=True)
def damper_set_command(law, state, i_c, i_r):
    """Valve current commands (A), clipped to [0, i_max]; the callers refuse non-finite ones
    (with the values in the message, which a kernel cannot format)."""
    m = law[0]
    st = state[0]
    st["command_c"] = _clip(m, i_c)
    st["command_r"] = _clip(m, i_r)


@numba.njit(cache=True)
def damper_prepare(law, table, params, state, h, qd):
    """``(force, damping)`` of the joint force ``-F_d`` linearised over the step (see
    :class:`~hybridsusp_mj.damper.ContinuouslyVariableDamper`): the secant slope
    ``F_ds(v, i+) / v`` (``dF_ds/dv`` at ``v = 0``) through implicit Euler of ``G_m``."""
    element = params[0]
    st = state[0]
    _step_constants(element, h)
    i_c, i_r = _currents_after(element, st)
    if qd != 0.0:
        c = map_force(law, table, qd, i_c, i_r) / qd
    else:
        c = map_slope(law, table, qd, i_c, i_r)
    if not element["lag"]:
        return 0.0, c
    divisor = element["lag_divisor"]
    return -st["force"] / divisor, element["lag_ratio"] * c / divisor


@numba.njit(cache=True)
def damper_commit(law, table, params, state, h, qd):
    """Currents and ``F_d`` advanced to ``t + h`` with the new strut velocity ``qd``."""
    element = params[0]
    st = state[0]
    _step_constants(element, h)
    i_c, i_r = _currents_after(element, st)
    st["current_c"] = i_c
    st["current_r"] = i_r
    f_s = map_force(law, table, qd, i_c, i_r)
    if element["lag"]:
        st["force"] = (st["force"] + element["lag_ratio"] * f_s) / element["lag_divisor"]
    else:
        st["force"] = f_s
    st["velocity"] = qd


@numba.njit(cache=True)
def state_finite(state):
    """True if every field of the element's state is finite."""
    st = state[0]
    return math.isfinite(st["current_c"] + st["current_r"] + st["force"] + st["velocity"]
                         + st["command_c"] + st["command_r"])
