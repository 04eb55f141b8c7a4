"""The servo valve's flow law (report eq. 4) with its laminar transition, written once.

``sqrt(|dp|)`` of eq. 4 has infinite slope at ``dp = 0``; it is replaced by the signed root
``dp / (dp^2 + dp_lam^2)^(1/4)``, which equals ``sign(dp) sqrt(|dp|)`` within
``(dp_lam/dp)^2 / 4`` for ``|dp| >> dp_lam`` (an assumption beyond the report). Because the root
is signed, flow reverses if ``p_v`` exceeds ``p_V`` or falls below ``p_T``; eq. 4 with ``|.|`` is
identical whenever ``p_T <= p_v <= p_V``.

:func:`valve_flow_and_slopes` is the one implementation: the reference model's right-hand side
and Jacobian, the in-rig cylinder element and its recorded flow all call it.
"""

from __future__ import annotations

import math

import numba

from hybridsusp_mj.hydraulics.params import HydraulicParams

__all__ = ["valve_flow", "valve_flow_and_slopes"]


@numba.njit(cache=True)
def valve_flow_and_slopes(x_v, p_v, k_sv, dp_lam, p_V, p_T):
    """``(q_v, dq_v/dp_v, dq_v/dx_v)``: flow out of the valve into the tube (m^3/s) and its slopes.

    ``x_v >= 0`` opens the supply edge (flow ``k_sv x_v root(p_V - p_v)``), ``x_v < 0`` the tank
    edge (flow ``k_sv x_v root(p_v - p_T)``); the ``x_v`` slope at 0 is the supply edge's.
    """
    lam2 = dp_lam * dp_lam
    if x_v >= 0.0:
        drop = p_V - p_v
        sq = drop * drop + lam2
        quartic_root = math.sqrt(math.sqrt(sq))
        root = drop / quartic_root
        root_slope = (0.5 * drop * drop + lam2) / (sq * quartic_root)
        return k_sv * x_v * root, -k_sv * x_v * root_slope, k_sv * root
    drop = p_v - p_T
    sq = drop * drop + lam2
    quartic_root = math.sqrt(math.sqrt(sq))
    root = drop / quartic_root
    root_slope = (0.5 * drop * drop + lam2) / (sq * quartic_root)
    return k_sv * x_v * root, k_sv * x_v * root_slope, k_sv * root


def valve_flow(x_v: float, p_v: float, params: HydraulicParams) -> float:
    """Flow out of the valve into the tube (m^3/s) at spool position ``x_v`` and valve-side
    pressure ``p_v`` (:func:`valve_flow_and_slopes` with the parameters of ``params``)."""
    flow, _, _ = valve_flow_and_slopes(float(x_v), float(p_v), params.k_sv, params.dp_lam, params.p_V, params.p_T)
    return float(flow)
