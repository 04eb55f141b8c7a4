"""The report's 7-state model of the hydraulic series actuator and its stiff reference integration.

:func:`actuator_rhs` is the model of docs/physics.md P8-P10 as a pure function ``f(t, x, u, ...)``
for ``solve_ivp``, with its analytic Jacobian :func:`actuator_jacobian`; :func:`simulate_reference`
integrates it with Radau. This is the reference every other model is measured against.

Cavitation (an assumption beyond the report): no pressure falls below ``p_cav``. While the net
flow would lower a pressure at the floor, it is held there and the missing volume is a vapour
cavity. The cavity volume is not tracked: it condenses as soon as the net flow turns positive
(the cavities that occur here are tiny and short). The in-rig element uses the same rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

from hybridsusp_mj.hydraulics.params import (
    HydraulicParams,
    LinearSpringLoad,
    check_positive,
)
from hybridsusp_mj.hydraulics.valve import valve_flow_and_slopes

__all__ = [
    "STATE_NAMES",
    "ReferenceResult",
    "actuator_jacobian",
    "actuator_rhs",
    "equilibrium_state",
    "simulate_reference",
]

STATE_NAMES = ("x_r", "dx_r", "p_c", "p_v", "q_c", "x_v", "dx_v")
"""Order of the reference model's states (report eq. 1)."""


def _stop_force(x_r: float, v: float, par: HydraulicParams) -> tuple[float, float, float]:
    """Penalty end-stop force on the rod and its x/v slopes (push-only spring-damper)."""
    if x_r < 0.0:
        f = -par.k_stop * x_r - par.d_stop * v
        return (f, -par.k_stop, -par.d_stop) if f > 0.0 else (0.0, 0.0, 0.0)
    if x_r > par.stroke:
        f = -par.k_stop * (x_r - par.stroke) - par.d_stop * v
        return (f, -par.k_stop, -par.d_stop) if f < 0.0 else (0.0, 0.0, 0.0)
    return 0.0, 0.0, 0.0


def _valve(x_v: float, p_v: float, par: HydraulicParams) -> tuple[float, float, float]:
    """:func:`valve_flow_and_slopes` with the valve law and constants of ``par``."""
    return valve_flow_and_slopes(x_v, p_v, par.k_sv, par.dp_lam, par.p_V, par.p_T, par.valve_law == "linear", par.p_0)


def actuator_rhs(
    t: float,
    x: np.ndarray,
    u: float,
    params: HydraulicParams,
    spring: LinearSpringLoad,
    g_axis: float = 0.0,
) -> np.ndarray:
    """Time derivative of the 7-state actuator model (docs/physics.md P8), for ``solve_ivp``.

    ``u`` is the valve voltage (clipped to ``+-u_max``); ``g_axis`` the gravity component along
    the rod's extension axis (m/s^2). End stops at 0 and ``stroke`` are stiff penalties
    (``k_stop``, ``d_stop``); pressures obey the cavitation floor (module docstring).
    """
    par = params
    x_r, v, p_c, p_v, q_c, x_v, dx_v = (float(s) for s in x)
    u = min(max(u, -par.u_max), par.u_max)
    f_stop = _stop_force(x_r, v, par)[0]
    acc = (par.A * p_c - spring.force(x_r) - par.d_r * v + f_stop) / par.m_r + g_axis
    net_c = q_c - par.A * v
    dp_c = 0.0 if (p_c <= par.p_cav and net_c < 0.0) else par.beta / par.volume(x_r) * net_c
    net_v = _valve(x_v, p_v, par)[0] - q_c
    dp_v = 0.0 if (p_v <= par.p_cav and net_v < 0.0) else net_v / par.C_h
    ddx_v = (par.K_v * u - x_v - 2.0 * par.d_v * par.T_v * dx_v) / par.T_v**2
    return np.array([v, acc, dp_c, dp_v, (p_v - p_c) / par.L_h, dx_v, ddx_v])


def actuator_jacobian(
    t: float,
    x: np.ndarray,
    u: float,
    params: HydraulicParams,
    spring: LinearSpringLoad,
    g_axis: float = 0.0,
) -> np.ndarray:
    """Analytic Jacobian ``d actuator_rhs / dx`` (7x7), same arguments as :func:`actuator_rhs`."""
    par = params
    x_r, v, p_c, p_v, q_c, x_v, _ = (float(s) for s in x)
    J = np.zeros((7, 7))
    _, ks, ds = _stop_force(x_r, v, par)
    J[0, 1] = 1.0
    J[1, 0] = (-spring.c_c + ks) / par.m_r
    J[1, 1] = (-par.d_r + ds) / par.m_r
    J[1, 2] = par.A / par.m_r
    net_c = q_c - par.A * v
    if not (p_c <= par.p_cav and net_c < 0.0):
        vol = par.volume(x_r)
        if x_r > 0.0:
            J[2, 0] = -par.beta * par.A / vol**2 * net_c
        J[2, 1] = -par.beta * par.A / vol
        J[2, 4] = par.beta / vol
    q_v, dq_dp, dq_dx = _valve(x_v, p_v, par)
    if not (p_v <= par.p_cav and q_v - q_c < 0.0):
        J[3, 3] = dq_dp / par.C_h
        J[3, 4] = -1.0 / par.C_h
        J[3, 5] = dq_dx / par.C_h
    J[4, 2] = -1.0 / par.L_h
    J[4, 3] = 1.0 / par.L_h
    J[5, 6] = 1.0
    J[6, 5] = -1.0 / par.T_v**2
    J[6, 6] = -2.0 * par.d_v / par.T_v
    return J


def equilibrium_state(x_r: float, load_force: float, params: HydraulicParams) -> np.ndarray:
    """Reference state at rest at ``x_r``: valve closed, ``p_c = p_v = load_force / A``, no flow.

    ``load_force`` is everything the oil column carries (spring plus rod weight along the axis).
    """
    p = load_force / params.A
    if not params.p_cav <= p:
        raise ValueError(f"load_force gives p_c = {p:.6g} Pa below the cavitation floor {params.p_cav}")
    return np.array([x_r, 0.0, p, p, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class ReferenceResult:
    """Trajectory of :func:`simulate_reference`."""

    t: np.ndarray
    """Sample times (s), shape (n,)."""
    x: np.ndarray
    """States at ``t`` in :data:`STATE_NAMES` order, shape (n, 7)."""
    u: np.ndarray
    """Valve voltage applied from each ``t`` on (clipped), shape (n,)."""


def simulate_reference(
    x0: np.ndarray,
    t_end: float,
    u: Callable[[float, np.ndarray], float],
    *,
    params: HydraulicParams = HydraulicParams(),
    spring: LinearSpringLoad,
    g_axis: float = 0.0,
    control_period: float | None = None,
    output_period: float = 1e-3,
    rtol: float = 1e-8,
    method: str = "Radau",
) -> ReferenceResult:
    """Integrate the 7-state model stiffly with ``solve_ivp`` and the analytic Jacobian.

    ``u(t, x)`` gives the valve voltage. With ``control_period`` it is a sampled controller:
    called once at each ``k * control_period`` with the state there, held constant (zero-order
    hold) and the ODE integrated piecewise between samples; outputs are at the samples.
    Without it ``u`` is evaluated inside the right-hand side and outputs are every
    ``output_period``. Absolute tolerances are ``rtol`` times each state's natural scale.
    """
    par = params
    check_positive("t_end", t_end)
    q_scale = par.k_sv * par.x_v_max * math.sqrt(par.p_V)
    atol = rtol * np.array(
        [par.stroke, 1.0, par.p_V, par.p_V, q_scale, par.x_v_max, par.x_v_max / par.T_v]
    )
    args = (par, spring, g_axis)
    x = np.asarray(x0, dtype=float).copy()
    if control_period is None:
        check_positive("output_period", output_period)
        t_eval = np.arange(0.0, t_end + 0.5 * output_period, output_period)
        sol = solve_ivp(
            lambda t, y: actuator_rhs(t, y, u(t, y), *args),
            (0.0, t_eval[-1]), x, method=method, t_eval=t_eval, rtol=rtol, atol=atol,
            jac=lambda t, y: actuator_jacobian(t, y, u(t, y), *args),
        )
        if not sol.success:
            raise RuntimeError(f"reference integration failed: {sol.message}")
        us = np.array([min(max(u(ti, xi), -par.u_max), par.u_max) for ti, xi in zip(sol.t, sol.y.T)])
        return ReferenceResult(t=sol.t, x=sol.y.T.copy(), u=us)
    check_positive("control_period", control_period)
    n = int(round(t_end / control_period))
    ts = np.arange(n + 1) * control_period
    xs = np.empty((n + 1, 7))
    us = np.empty(n + 1)
    first_step = None
    for k in range(n + 1):
        xs[k] = x
        uk = min(max(float(u(ts[k], x)), -par.u_max), par.u_max)
        us[k] = uk
        if k == n:
            break
        sol = solve_ivp(
            actuator_rhs, (ts[k], ts[k + 1]), x, method=method, args=(uk, *args), rtol=rtol,
            atol=atol, jac=actuator_jacobian, first_step=first_step,
        )
        if not sol.success:
            raise RuntimeError(f"reference integration failed at t={ts[k]:.6g}: {sol.message}")
        x = sol.y[:, -1]
        first_step = min(float(sol.t[-1] - sol.t[-2]), control_period)
    return ReferenceResult(t=ts, x=xs, u=us)
