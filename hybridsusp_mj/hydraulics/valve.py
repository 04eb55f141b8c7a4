"""The servo valve's flow law, written once: the orifice law (report eq. 4) with its laminar
transition, or the report's linearised flow (eq. 9).

Orifice (``valve_law = "orifice"``, the default): ``sqrt(|dp|)`` of eq. 4 has infinite slope at
``dp = 0``; it is replaced by the signed root ``dp / (dp^2 + dp_lam^2)^(1/4)``, which equals
``sign(dp) sqrt(|dp|)`` within ``(dp_lam/dp)^2 / 4`` for ``|dp| >> dp_lam`` (an assumption beyond
the report). Because the root is signed, flow reverses if ``p_v`` exceeds ``p_V`` or falls below
``p_T``; eq. 4 with ``|.|`` is identical whenever ``p_T <= p_v <= p_V``.

Linear (``valve_law = "linear"``): eq. 9, ``q = (dp/p_0 + 1) u c``, read as the flow of the open
edge proportional to its pressure drop, ``q = k_sv x_v drop / sqrt(p_0)``: the secant of the
orifice law through the equilibrium's supply drop ``p_0 = p_V - p_c0`` (eq. 5), so both laws give
the same flow there. The tank edge's drop is ``p_v - p_T`` (the report neglects ``p_T``: 2 of
67 bar). At ``p_c0`` the tank edge passes ``(p_c0 - p_T)/p_0 = 0.49`` of the supply edge's flow,
against ``sqrt(0.49) = 0.70`` with the orifice law; the report measured 8.9/18.2 = 0.49.

:func:`valve_flow_and_slopes` is the one implementation: the reference model's right-hand side
and Jacobian, the in-rig cylinder element and its recorded flow all call it.
"""

from __future__ import annotations

import math

import numba

from hybridsusp_mj.hydraulics.params import HydraulicParams

__all__ = ["valve_flow", "valve_flow_and_slopes"]


@numba.njit(cache=True)
def valve_flow_and_slopes(x_v, p_v, k_sv, dp_lam, p_V, p_T, linear, p_0):
    """``(q_v, dq_v/dp_v, dq_v/dx_v)``: flow out of the valve into the tube (m^3/s) and its slopes.

    ``x_v >= 0`` opens the supply edge (drop ``p_V - p_v``), ``x_v < 0`` the tank edge (drop
    ``p_v - p_T``); the ``x_v`` slope at 0 is the supply edge's. ``linear`` selects eq. 9's flow
    ``k_sv x_v drop / sqrt(p_0)``, else the orifice's ``k_sv x_v root(drop)`` (module docstring).
    """
    supply = x_v >= 0.0
    drop = p_V - p_v if supply else p_v - p_T
    sign = -1.0 if supply else 1.0
    if linear:
        gain = k_sv / math.sqrt(p_0)
        return gain * x_v * drop, sign * gain * x_v, gain * drop
    lam2 = dp_lam * dp_lam
    sq = drop * drop + lam2
    quartic_root = math.sqrt(math.sqrt(sq))
    root = drop / quartic_root
    root_slope = (0.5 * drop * drop + lam2) / (sq * quartic_root)
    return k_sv * x_v * root, sign * k_sv * x_v * root_slope, k_sv * root


def valve_flow(x_v: float, p_v: float, params: HydraulicParams) -> float:
    """Flow out of the valve into the tube (m^3/s) at spool position ``x_v`` and valve-side
    pressure ``p_v`` (:func:`valve_flow_and_slopes` with the parameters of ``params``)."""
    flow, _, _ = valve_flow_and_slopes(float(x_v), float(p_v), params.k_sv, params.dp_lam, params.p_V,
                                       params.p_T, params.valve_law == "linear", params.p_0)
    return float(flow)
