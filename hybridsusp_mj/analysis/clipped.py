"""Clipped-optimal estimate of a damper controller: an LQ law on a design plant with the CVD
(:func:`hybridsusp_mj.linear.plants.quarter_car_plant`'s ``damper_force`` state, the force
through its lag), the damper's static target clipped to what the CVD can give at the current
strut velocity, by simulating the linear model.

The linear plant's damper force ``F_d`` (positive resisting extension, strut extension velocity
``v``) follows its target ``T_mech F_d' + F_d``: ``c v`` for the passive damper, ``c v - w`` with
the law's demand ``w`` (:func:`~hybridsusp_mj.linear.plants.add_damper_demand`). Here that target
is clipped to the CVD's static feasible set ``force_range(v)`` (0 A and ``i_max`` curves) before
the lag, as the real damper's valves bound it; every input follows the law unclipped (the series
actuator's stroke share is reported).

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


def simulate_clipped(plant: LinearPlant, gain: np.ndarray, force_range, intensity: float, seed: int = 0,
                     chains: int = 64, duration: float = 30.0, settle: float = 5.0,
                     dt: float | None = None) -> dict[str, float]:
    """RMS outputs of ``plant`` under ``u = -gain x`` with its damper's target clipped to
    ``force_range(v)``, the (lowest, highest) damper force at strut extension velocities ``v``
    (vectorised). Keys: the outputs, ``<output>_se`` (relative standard error of the RMS),
    ``damper_clipped_share``. The law is sampled once per step ``dt``: by default 0.5 ms or a
    tenth of the linear closed loop's fastest time constant if that is shorter (a law that leans
    on the rod's reaction closes loops at several thousand rad/s)."""
    if "damper_force" not in plant.states:
        raise ValueError("the plant has no damper to clip")
    n = plant.A.shape[0]
    k = plant.states.index("damper_force")
    newtons = plant.C["damper_force"][k]  # the state's unit in N
    A = plant.A - plant.B_control @ gain
    lag = -1.0 / A[k, k]
    target_row = newtons * (lag * A[k] + np.eye(n)[k])  # T F_d' + F_d of the linear closed loop, N
    A[k] = -np.eye(n)[k] / lag
    B = np.column_stack([plant.B_road, np.eye(n)[k] / (lag * newtons)])
    outputs = [name for name in OUTPUTS if name in plant.C]
    C = np.array([plant.C[name] - plant.D[name] @ gain for name in outputs])
    v_row = plant.C["strut_vel"]
    if dt is None:
        fastest = np.abs(np.linalg.eigvals(plant.A - plant.B_control @ gain)).max()
        dt = min(5e-4, 0.1 / fastest)
    Ad, Bd, *_ = cont2discrete((A, B, np.eye(n), np.zeros((n, 2))), dt, method="zoh")
    rng = np.random.default_rng(seed)
    x = np.zeros((n, chains))
    sums = np.zeros((len(outputs), chains))
    clipped = 0
    steps_settle, steps = int(round(settle / dt)), int(round((settle + duration) / dt))
    scale = math.sqrt(intensity / dt)
    for step in range(steps):
        target = target_row @ x
        lo, hi = force_range(v_row @ x)
        force = np.clip(target, lo, hi)
        if step >= steps_settle:
            y = C @ x
            sums += y * y
            clipped += int(np.count_nonzero(force != target))
        x = Ad @ x + Bd @ np.vstack([scale * rng.standard_normal(chains), force])
        if step % 1000 == 0 and not np.all(np.abs(x) < DIVERGED):
            raise ClippedDiverged(f"the clipped law diverged at t = {step * dt:.3f} s (a state past {DIVERGED:g})")
    per_chain = sums / (steps - steps_settle)
    mean = per_chain.mean(axis=1)
    se = per_chain.std(axis=1, ddof=1) / math.sqrt(chains)
    out = {name: float(math.sqrt(m)) for name, m in zip(outputs, mean)}
    out.update({f"{name}_se": float(0.5 * s / m) for name, s, m in zip(outputs, se, mean)})
    out["damper_clipped_share"] = clipped / ((steps - steps_settle) * chains)
    return out
