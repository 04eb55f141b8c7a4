"""Kernels of :class:`~hybridsusp_mj.hydraulics.HydraulicCylinder` and
:class:`~hybridsusp_mj.actuator_control.ActuatorPositionController` (conventions in
:mod:`hybridsusp_mj.compiled`).

Every expression repeats the class's operations in the class's order (Python evaluates
``a * b * c`` as ``(a * b) * c``; ``x if c else y`` forms keep their NaN behaviour), and every
constant the class caches is computed by the class itself in :func:`pack_cylinder` /
:func:`pack_position_controller`, so kernel and class agree to the bit.

Cylinder
--------
``params`` (constant for one physics step size ``h``; from ``HydraulicCylinder._step_constants``):
see the ``CP_*`` indices. ``state``: the first :data:`CYL_N_STATE` entries are exactly
``cyl.get_state()`` = ``(p_c, p_v, q_c, x_v, dx_v, u, x_r, dx_r)`` (``CS_P_C`` .. ``CS_DX_R``),
then the values :func:`cylinder_prepare` hands to :func:`cylinder_commit` (the class's
``_pending``: ``CS_PEND_P_C`` .. ``CS_PEND_QD``). Where no step is pending they are NaN, so a
commit without a prepare shows as NaN states instead of raising.

The cavitating branch walks the spool positions of the substeps again. The class keeps them
in a list; the kernel recomputes them from the committed ``x_v, dx_v, u`` with the same
operations, which gives the same values, so there is no scratch area and no limit on
``substeps``.

Position controller
-------------------
``params``: see ``PP_*``; ``state``: exactly ``pc.get_state()`` = ``(w_f, v_f, z, u,
bandwidth_hz)`` (``PS_*``). The low-pass coefficient ``_a`` is a parameter: a change of
``bandwidth_hz`` needs a new :func:`pack_position_controller`. Only ``update(w, x_r, p_c)`` with
``w_dot=None`` (as :class:`~hybridsusp_mj.configurations.Suspension` calls it) has a kernel.
"""

# The max/min are written as the ternaries their Python ``max(a, b)`` / ``min(a, b)`` /
# ``x if c else y`` evaluate to (NaN included: ``max(a, b)`` is ``b if b > a else a``), not as
# numba's max/min, whose NaN handling differs.
# ruff: noqa: FURB136

from __future__ import annotations

import math

import numba
import numpy as np

from hybridsusp_mj.actuator_control import ActuatorPositionController
from hybridsusp_mj.hydraulics import HydraulicCylinder

__all__ = [
    "cylinder_commit",
    "cylinder_prepare",
    "cylinder_set_u",
    "cylinder_valve_flow",
    "pack_cylinder",
    "pack_position_controller",
    "position_controller_update",
    "unpack_cylinder",
    "unpack_position_controller",
]

# --- cylinder params -------------------------------------------------------------------------
CP_H = 0  # physics step h (s) the constants are for
CP_N = 1  # substeps, as a float
CP_THETA_MIN = 2  # theta_min
CP_HS = 3  # h / substeps
CP_F11 = 4  # spool matrices over hs: phi11, phi12, phi21, phi22, gam1, gam2
CP_F12 = 5
CP_F21 = 6
CP_F22 = 7
CP_G1 = 8
CP_G2 = 9
CP_C = 10  # hs / C_h
CP_ELL = 11  # hs / L_h
CP_OM2_NUM = 12  # beta * A * A * h * h
CP_M_R = 13
CP_V0 = 14
CP_A = 15
CP_TM1 = 16  # 1 - theta_min
CP_HS_BETA = 17  # hs * beta
CP_K_SV = 18
CP_LAM2 = 19  # dp_lam * dp_lam
CP_P_V = 20  # supply pressure
CP_P_T = 21  # tank pressure
CP_P_CAV = 22  # cavitation floor
CP_U_MAX = 23  # valve voltage limit
CYL_N_PARAMS = 24

# --- cylinder state --------------------------------------------------------------------------
CS_P_C = 0
CS_P_V = 1
CS_Q_C = 2
CS_X_V = 3
CS_DX_V = 4
CS_U = 5
CS_X_R = 6
CS_DX_R = 7
CYL_N_STATE = 8  # entries that are get_state()
CS_PEND_P_C = 8  # pending (prepare -> commit): predicted p_c, p_v, q_c, x_v, dx_v ...
CS_PEND_P_V = 9
CS_PEND_Q_C = 10
CS_PEND_X_V = 11
CS_PEND_DX_V = 12
CS_PEND_S_PC = 13  # ... their sensitivities to qd_next ...
CS_PEND_S_PV = 14
CS_PEND_S_QC = 15
CS_PEND_QD = 16  # ... and the qd prepare was called with
CYL_STATE_SIZE = 17

# --- position controller params ---------------------------------------------------------------
PP_A = 0  # low-pass coefficient exp(-2 pi bw dt), as the class computed it
PP_DT = 1
PP_K_F = 2
PP_K_P = 3
PP_K_I = 4
PP_U_MAX = 5
PP_P_V = 6
PP_P_T = 7
PP_P_0 = 8  # p_V - p_c0
PP_F_MIN = 9
PP_F_EQ_POS = 10  # _f_eq[0]
PP_F_EQ_NEG = 11  # _f_eq[1]
PP_ORIFICE = 12  # 0.0: "linear", 1.0: "orifice"
PC_N_PARAMS = 13

# --- position controller state ----------------------------------------------------------------
PS_W_F = 0
PS_V_F = 1
PS_Z = 2
PS_U = 3
PS_BW = 4
PC_STATE_SIZE = 5


# ============================================================================================
# Cylinder
# ============================================================================================


def pack_cylinder(cyl: HydraulicCylinder, h: float) -> tuple[np.ndarray, np.ndarray] | None:
    """``(params, state)`` of ``cyl`` for physics step ``h``; ``None`` for a subclass (whose
    methods may differ from the kernels')."""
    if type(cyl) is not HydraulicCylinder:
        return None
    (h_, par, n, tm, hs, (f11, f12, f21, f22, g1, g2), c, ell, om2_num, m_r, V0, A, tm1, hs_beta,
     k_sv, _, lam2, p_V, p_T, p_cav) = cyl._step_constants(float(h))
    params = np.empty(CYL_N_PARAMS)
    params[CP_H] = h_
    params[CP_N] = float(n)
    params[CP_THETA_MIN] = tm
    params[CP_HS] = hs
    params[CP_F11] = f11
    params[CP_F12] = f12
    params[CP_F21] = f21
    params[CP_F22] = f22
    params[CP_G1] = g1
    params[CP_G2] = g2
    params[CP_C] = c
    params[CP_ELL] = ell
    params[CP_OM2_NUM] = om2_num
    params[CP_M_R] = m_r
    params[CP_V0] = V0
    params[CP_A] = A
    params[CP_TM1] = tm1
    params[CP_HS_BETA] = hs_beta
    params[CP_K_SV] = k_sv
    params[CP_LAM2] = lam2
    params[CP_P_V] = p_V
    params[CP_P_T] = p_T
    params[CP_P_CAV] = p_cav
    params[CP_U_MAX] = par.u_max
    state = np.full(CYL_STATE_SIZE, np.nan)
    state[:CYL_N_STATE] = cyl.get_state()
    if cyl._pending is not None:
        state[CS_PEND_P_C:CYL_STATE_SIZE] = cyl._pending
    return params, state


def unpack_cylinder(cyl: HydraulicCylinder, state: np.ndarray) -> None:
    """Write the committed state back into ``cyl`` (and clear its pending step), as the Python
    path leaves it after :meth:`~hybridsusp_mj.hydraulics.HydraulicCylinder.commit`.

    Assigned directly rather than by ``set_state``, which would refuse the non-finite values a
    diverged run of the Python path keeps.
    """
    cyl._s = [float(v) for v in state[:CYL_N_STATE]]
    cyl._pending = None


@numba.njit(cache=True)
def _valve_flow_and_slope(x_v, p_v, k_sv, lam2, p_V, p_T):
    """``(q_v, dq_v/dp_v)``: the valve flow and its pressure slope, as ``HydraulicCylinder.prepare``
    inlines them and ``_valve_flow_and_slopes`` computes them (same operations, same bits)."""
    if x_v >= 0.0:
        d = p_V - p_v
        sd = d * d + lam2
        rs = math.sqrt(math.sqrt(sd))
        return k_sv * x_v * (d / rs), -k_sv * x_v * ((0.5 * d * d + lam2) / (sd * rs))
    d = p_v - p_T
    sd = d * d + lam2
    rs = math.sqrt(math.sqrt(sd))
    return k_sv * x_v * (d / rs), k_sv * x_v * ((0.5 * d * d + lam2) / (sd * rs))


@numba.njit(cache=True)
def _cylinder_cavitating(params, state, qd):
    """``HydraulicCylinder._cavitating``: tube only, ``p_c`` held at the floor. The substeps'
    spool positions are recomputed from the committed spool state (same operations as in
    :func:`cylinder_prepare`, so the same values)."""
    n = int(params[CP_N])
    f11 = params[CP_F11]
    f12 = params[CP_F12]
    f21 = params[CP_F21]
    f22 = params[CP_F22]
    g1 = params[CP_G1]
    g2 = params[CP_G2]
    c = params[CP_C]
    ell = params[CP_ELL]
    A = params[CP_A]
    k_sv = params[CP_K_SV]
    lam2 = params[CP_LAM2]
    p_V = params[CP_P_V]
    p_T = params[CP_P_T]
    p_cav = params[CP_P_CAV]
    p_v = state[CS_P_V]
    q_c = state[CS_Q_C]
    x_v = state[CS_X_V]
    dx_v = state[CS_DX_V]
    u = state[CS_U]
    for _ in range(n):
        x_v, dx_v = f11 * x_v + f12 * dx_v + g1 * u, f21 * x_v + f22 * dx_v + g2 * u
        q_v, dq_dp = _valve_flow_and_slope(x_v, p_v, k_sv, lam2, p_V, p_T)  # _valve_flow_and_slopes[:2]
        gam = c / (1.0 - c * dq_dp)
        pv_star = p_v + gam * q_v
        q_c = (q_c + ell * (pv_star - p_cav)) / (1.0 + ell * gam)
        p_v = pv_star - gam * q_c
    state[CS_PEND_P_C] = p_cav
    state[CS_PEND_P_V] = p_v
    state[CS_PEND_Q_C] = q_c
    state[CS_PEND_X_V] = x_v
    state[CS_PEND_DX_V] = dx_v
    state[CS_PEND_S_PC] = 0.0
    state[CS_PEND_S_PV] = 0.0
    state[CS_PEND_S_QC] = 0.0
    state[CS_PEND_QD] = qd
    return A * p_cav, 0.0


@numba.njit(cache=True)
def cylinder_prepare(params, state, q, qd):
    """``HydraulicCylinder.prepare(t, h, q, qd)`` -> ``(force, damping)``; stores the pending
    step in ``state[CS_PEND_P_C:]``."""
    n = int(params[CP_N])
    tm = params[CP_THETA_MIN]
    hs = params[CP_HS]
    f11 = params[CP_F11]
    f12 = params[CP_F12]
    f21 = params[CP_F21]
    f22 = params[CP_F22]
    g1 = params[CP_G1]
    g2 = params[CP_G2]
    c = params[CP_C]
    ell = params[CP_ELL]
    om2_num = params[CP_OM2_NUM]
    m_r = params[CP_M_R]
    V0 = params[CP_V0]
    A = params[CP_A]
    tm1 = params[CP_TM1]
    hs_beta = params[CP_HS_BETA]
    k_sv = params[CP_K_SV]
    lam2 = params[CP_LAM2]
    p_V = params[CP_P_V]
    p_T = params[CP_P_T]
    p_cav = params[CP_P_CAV]
    p_c = state[CS_P_C]
    p_v = state[CS_P_V]
    q_c = state[CS_Q_C]
    x_v = state[CS_X_V]
    dx_v = state[CS_DX_V]
    u = state[CS_U]
    om2 = om2_num / (m_r * (V0 + A * (0.0 if 0.0 > q else q)))
    th = tm + tm1 * om2 / (1.0 + om2)
    th1 = 1.0 - th
    if n == 1:
        q_n = _valve_flow_and_slope(x_v, p_v, k_sv, lam2, p_V, p_T)[0]
        x_v, dx_v = f11 * x_v + f12 * dx_v + g1 * u, f21 * x_v + f22 * dx_v + g2 * u
        q_v, dq_dp = _valve_flow_and_slope(x_v, p_v, k_sv, lam2, p_V, p_T)
        ha = hs_beta / (V0 + A * (q if q > 0.0 else 0.0))
        w = c / (1.0 - c * th * dq_dp)
        gam = th * w
        den = 1.0 + ell * th * (gam + th * ha)
        pv_star = p_v + w * (th1 * (q_n - q_c) + th * q_v)
        pc_star = p_c + ha * th1 * q_c
        f_sum = 0.0 + th1 * p_c
        ell_th_ha_A = ell * th * ha * A
        q_c = (q_c + ell * (th1 * (p_v - p_c) + th * (pv_star - pc_star)) + ell_th_ha_A * qd) / den
        p_c = pc_star + ha * (th * q_c - A * qd)
        p_v = pv_star - gam * q_c
        s_qc = (0.0 + ell_th_ha_A) / den
        s_pc = 0.0 + ha * (th * s_qc - A)
        s_pv = 0.0 - gam * s_qc
        f_sum += th * p_c
        s_sum = 0.0 + th * s_pc
        if p_c >= p_cav:
            state[CS_PEND_P_C] = p_c
            state[CS_PEND_P_V] = p_v
            state[CS_PEND_Q_C] = q_c
            state[CS_PEND_X_V] = x_v
            state[CS_PEND_DX_V] = dx_v
            state[CS_PEND_S_PC] = s_pc
            state[CS_PEND_S_PV] = s_pv
            state[CS_PEND_S_QC] = s_qc
            state[CS_PEND_QD] = qd
            return A * (f_sum - s_sum * qd), -A * s_sum
        return _cylinder_cavitating(params, state, qd)
    s_pc = 0.0
    s_pv = 0.0
    s_qc = 0.0
    f_sum = 0.0
    s_sum = 0.0
    x = q
    for _ in range(n):
        q_n, dq_n = _valve_flow_and_slope(x_v, p_v, k_sv, lam2, p_V, p_T)
        x_v, dx_v = f11 * x_v + f12 * dx_v + g1 * u, f21 * x_v + f22 * dx_v + g2 * u
        q_v, dq_dp = _valve_flow_and_slope(x_v, p_v, k_sv, lam2, p_V, p_T)
        ha = hs_beta / (V0 + A * (x if x > 0.0 else 0.0))
        w = c / (1.0 - c * th * dq_dp)
        gam = th * w
        den = 1.0 + ell * th * (gam + th * ha)
        pv_star = p_v + w * (th1 * (q_n - q_c) + th * q_v)
        pc_star = p_c + ha * th1 * q_c
        s_pvs = s_pv + w * th1 * (dq_n * s_pv - s_qc)
        s_pcs = s_pc + ha * th1 * s_qc
        f_sum += th1 * p_c
        s_sum += th1 * s_pc
        q_c = (
            q_c + ell * (th1 * (p_v - p_c) + th * (pv_star - pc_star)) + ell * th * ha * A * qd
        ) / den
        p_c = pc_star + ha * (th * q_c - A * qd)
        p_v = pv_star - gam * q_c
        s_qc = (s_qc + ell * (th1 * (s_pv - s_pc) + th * (s_pvs - s_pcs)) + ell * th * ha * A) / den
        s_pc = s_pcs + ha * (th * s_qc - A)
        s_pv = s_pvs - gam * s_qc
        f_sum += th * p_c
        s_sum += th * s_pc
        x += hs * qd
    if p_c >= p_cav:
        state[CS_PEND_P_C] = p_c
        state[CS_PEND_P_V] = p_v
        state[CS_PEND_Q_C] = q_c
        state[CS_PEND_X_V] = x_v
        state[CS_PEND_DX_V] = dx_v
        state[CS_PEND_S_PC] = s_pc
        state[CS_PEND_S_PV] = s_pv
        state[CS_PEND_S_QC] = s_qc
        state[CS_PEND_QD] = qd
        nf = params[CP_N]  # Python's float / int converts the int exactly
        f_sum /= nf
        s_sum /= nf
        return A * (f_sum - s_sum * qd), -A * s_sum
    return _cylinder_cavitating(params, state, qd)


@numba.njit(cache=True)
def cylinder_commit(params, state, q, qd):
    """``HydraulicCylinder.commit(t, h, q, qd)``; marks the pending step used (NaN)."""
    p_c = state[CS_PEND_P_C]
    p_v = state[CS_PEND_P_V]
    q_c = state[CS_PEND_Q_C]
    x_v = state[CS_PEND_X_V]
    dx_v = state[CS_PEND_DX_V]
    s_pc = state[CS_PEND_S_PC]
    s_pv = state[CS_PEND_S_PV]
    s_qc = state[CS_PEND_S_QC]
    qd0 = state[CS_PEND_QD]
    dv = qd - qd0
    floor = params[CP_P_CAV]
    p_c = p_c + s_pc * dv
    p_v = p_v + s_pv * dv
    state[CS_P_C] = floor if floor > p_c else p_c
    state[CS_P_V] = floor if floor > p_v else p_v
    state[CS_Q_C] = q_c + s_qc * dv
    state[CS_X_V] = x_v
    state[CS_DX_V] = dx_v
    state[CS_X_R] = q
    state[CS_DX_R] = qd
    for i in range(CS_PEND_P_C, CYL_STATE_SIZE):
        state[i] = np.nan


@numba.njit(cache=True)
def cylinder_set_u(params, state, u):
    """The ``HydraulicCylinder.u`` setter, ``min(max(u, -u_max), u_max)`` (``u`` not NaN)."""
    u_max = params[CP_U_MAX]
    lo = -u_max
    v = lo if lo > u else u  # max(u, -u_max)
    state[CS_U] = u_max if u_max < v else v  # min(v, u_max)


@numba.njit(cache=True)
def cylinder_valve_flow(params, state):
    """``HydraulicCylinder.valve_flow()``: flow through the valve at the committed state."""
    x_v = state[CS_X_V]
    p_v = state[CS_P_V]
    if x_v > 0.0:
        dp = params[CP_P_V] - p_v
        return params[CP_K_SV] * x_v * (dp / math.sqrt(math.sqrt(dp * dp + params[CP_LAM2])))
    if x_v < 0.0:
        dp = p_v - params[CP_P_T]
        return params[CP_K_SV] * x_v * (dp / math.sqrt(math.sqrt(dp * dp + params[CP_LAM2])))
    return 0.0


# ============================================================================================
# Position controller
# ============================================================================================


def pack_position_controller(pc: ActuatorPositionController) -> tuple[np.ndarray, np.ndarray] | None:
    """``(params, state)`` of ``pc``; ``None`` for a subclass."""
    if type(pc) is not ActuatorPositionController:
        return None
    par = pc.params
    params = np.empty(PC_N_PARAMS)
    params[PP_A] = pc._a
    params[PP_DT] = pc.dt
    params[PP_K_F] = par.k_f
    params[PP_K_P] = par.k_p
    params[PP_K_I] = par.k_i
    params[PP_U_MAX] = par.u_max
    params[PP_P_V] = par.p_V
    params[PP_P_T] = par.p_T
    params[PP_P_0] = par.p_0
    params[PP_F_MIN] = par.f_min
    params[PP_F_EQ_POS] = pc._f_eq[0]
    params[PP_F_EQ_NEG] = pc._f_eq[1]
    params[PP_ORIFICE] = 1.0 if par.compensation == "orifice" else 0.0
    state = np.array(pc.get_state(), dtype=np.float64)
    return params, state


def unpack_position_controller(pc: ActuatorPositionController, state: np.ndarray) -> None:
    """Write the state back into ``pc`` (the bandwidth, and with it ``_a``, only if it differs)."""
    pc._w_f, pc._v_f, pc._z, pc._u = (float(v) for v in state[:PS_BW])
    bw = float(state[PS_BW])
    if bw != pc._bw:
        pc.bandwidth_hz = bw


@numba.njit(cache=True)
def _position_controller_output(params, ff, fb, z, p_c):
    """``ActuatorPositionController._output`` -> ``(u, saturated)``."""
    integral = params[PP_K_I] * z
    positive = ff + fb + integral >= 0.0
    p_0 = params[PP_P_0]
    if params[PP_ORIFICE] == 0.0:
        f = (params[PP_P_V] - p_c) / p_0 if positive else p_c / p_0
    else:
        drop = params[PP_P_V] - p_c if positive else p_c - params[PP_P_T]
        f = math.sqrt((0.0 if 0.0 > drop else drop) / p_0)  # max(drop, 0.0)
    f_min = params[PP_F_MIN]
    f = f_min if f_min > f else f  # max(f, f_min)
    u = ff / f + fb / (params[PP_F_EQ_POS] if positive else params[PP_F_EQ_NEG]) + integral
    u_max = params[PP_U_MAX]
    if u > u_max:
        return u_max, True
    if u < -u_max:
        return -u_max, True
    return u, False


@numba.njit(cache=True)
def position_controller_update(params, state, w, x_r, p_c):
    """``ActuatorPositionController.update(w, x_r, p_c)`` (``w_dot=None``) -> valve voltage."""
    a = params[PP_A]
    dt = params[PP_DT]
    w_f_old = state[PS_W_F]
    w_f = a * w_f_old + (1.0 - a) * w
    state[PS_W_F] = w_f
    v_f = (w_f - w_f_old) / dt
    state[PS_V_F] = v_f
    e = w_f - x_r
    ff = params[PP_K_F] * v_f
    fb = params[PP_K_P] * e
    z = state[PS_Z]
    z_new = z + e * dt
    u, sat = _position_controller_output(params, ff, fb, z_new, p_c)
    if sat and e * u > 0.0:
        u, _ = _position_controller_output(params, ff, fb, z, p_c)
    else:
        state[PS_Z] = z_new
    state[PS_U] = u
    return u
