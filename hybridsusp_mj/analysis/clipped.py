"""Clipped-optimal estimate of the hybrid: the hybrid bound's LQ law with its parallel force
clipped to what the CVD can give at the current strut velocity, by simulating the linear model.

The damper force is a strut force ``-F_d`` with ``F_d`` in the damper's sign convention (positive
resisting extension, strut extension velocity ``v``). The LQ law of
:func:`hybridsusp_mj.analysis.bounds.linear_bounds`' ``hybrid_bound`` asks for the damper's
linear part ``c v`` plus a free force ``u``; the CVD gives the demand ``c v - u`` clipped to its
static feasible set ``force_range(v)`` (0 A and ``i_max`` curves). The series actuator follows its
LQ reference unclipped (its stroke share is reported).

Independent runs ("chains") of white road velocity held over each step (``W / dt`` variance),
the linear part advanced by its exact zero-order-hold discretisation; the RMS figures are the
means over the chains, with their standard errors.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import cont2discrete

from hybridsusp_mj.linear.plants import LinearPlant

__all__ = ["simulate_clipped", "ClippedDiverged"]


class ClippedDiverged(RuntimeError):
    """The clipped law drove the linear model unstable (its states left every finite bound)."""

OUTPUTS = ("a_w", "body_acc", "wheel_load", "travel", "stroke")
DIVERGED = 1e6
"""A state past this (SI units; the road's are of order 0.01-10) counts as diverged."""


def simulate_clipped(plant: LinearPlant, gain: np.ndarray, damping: float, force_column: int,
                     force_range, intensity: float, seed: int = 0, chains: int = 64,
                     duration: float = 30.0, settle: float = 5.0, dt: float | None = None) -> dict[str, float]:
    """RMS outputs of ``plant`` under ``u = -gain x`` with input ``force_column`` (a free strut
    force on top of the linear strut damper ``damping`` N s/m that ``plant`` holds) replaced by
    the clipped CVD force. ``force_range(v)`` gives the (lowest, highest) damper force at strut
    extension velocities ``v`` (vectorised). Keys: the outputs, ``<output>_se`` (relative
    standard error of the RMS), ``damper_clipped_share``. The law is sampled once per step
    ``dt``: by default 0.5 ms or a tenth of the linear closed loop's fastest time constant if that
    is shorter (a law that leans on the rod's reaction closes loops at several thousand rad/s)."""
    n = plant.A.shape[0]
    others = [j for j in range(plant.inputs) if j != force_column]
    # the law's other inputs act through the loop; the damper force enters as an open input
    A = plant.A - plant.B_control[:, others] @ gain[others]
    B = np.column_stack([plant.B_road, plant.B_control[:, force_column]])
    outputs = [k for k in OUTPUTS if k in plant.C]
    C = np.array([plant.C[k] - plant.D[k][others] @ gain[others] for k in outputs])
    D_force = np.array([plant.D[k][force_column] for k in outputs])
    # the plant's linear damper leaves the loop: the CVD force replaces damper + free force
    v_row = plant.C["strut_vel"]
    A = A + np.outer(plant.strut_force, damping * v_row)
    C = C + np.outer(np.array([plant.body_acc_per_strut_force if k == "body_acc" else 0.0 for k in outputs]),
                     damping * v_row)
    if dt is None:
        fastest = np.abs(np.linalg.eigvals(plant.A - plant.B_control @ gain)).max()
        dt = min(5e-4, 0.1 / fastest)
    Ad, Bd, *_ = cont2discrete((A, B, np.eye(n), np.zeros((n, 2))), dt, method="zoh")
    demand_row = damping * v_row + gain[force_column]  # F_d demanded = c v - u, u = -gain x
    rng = np.random.default_rng(seed)
    x = np.zeros((n, chains))
    sums = np.zeros((len(outputs), chains))
    clipped = 0
    steps_settle, steps = int(round(settle / dt)), int(round((settle + duration) / dt))
    scale = math.sqrt(intensity / dt)
    for k in range(steps):
        v = v_row @ x
        demand = demand_row @ x
        lo, hi = force_range(v)
        force = np.clip(demand, lo, hi)
        strut = -force
        if k >= steps_settle:
            y = C @ x + np.outer(D_force, strut)
            sums += y * y
            clipped += int(np.count_nonzero(force != demand))
        x = Ad @ x + Bd @ np.vstack([scale * rng.standard_normal(chains), strut])
        if k % 1000 == 0 and not np.all(np.abs(x) < DIVERGED):
            raise ClippedDiverged(f"the clipped law diverged at t = {k * dt:.3f} s (a state past {DIVERGED:g})")
    per_chain = sums / (steps - steps_settle)
    mean = per_chain.mean(axis=1)
    se = per_chain.std(axis=1, ddof=1) / math.sqrt(chains)
    out = {k: float(math.sqrt(m)) for k, m in zip(outputs, mean)}
    out.update({f"{k}_se": float(0.5 * s / m) for k, s, m in zip(outputs, se, mean)})
    out["damper_clipped_share"] = clipped / ((steps - steps_settle) * chains)
    return out
