"""The environment's reward: the ride metrics of ``hybridsusp run`` as a cost per control period.

Per period ``[t_k, t_k+1]`` the true (noise-free) rig signals at its end give::

    cost = comfort * a_w^2 + wheel_load * ((F_t - F_static) / F_static)^2 + travel * excess^2
    reward = -cost

``a_w``: the body's mean acceleration over the period (its velocity sensor's change),
weighted by ISO 2631-1 W_k (:func:`hybridsusp_mj.metrics.iso2631_wk_filter` at the control rate,
run sample by sample from rest); ``F_t``: tire force; ``excess``: wheel travel beyond the limits
the metrics count as at a stop (m). These are the signals of the recorded rows (whose sensors
are the previous physics step's) one physics step later: on a road without impacts their RMS
over an episode are those of the episode's recording (``wheel_load_ratio_rms``, ``body_acc_rms``
and ``body_acc_wk_rms`` without the discarded start-up) within the shift; at an impact (a stop
hit) a one-step shift changes a period's mean acceleration much.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hybridsusp_mj.metrics import iso2631_wk_filter

__all__ = ["RewardWeights", "RideCost"]


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the cost terms (units make each term dimensionless per its signal's unit)."""

    comfort: float = 1.0
    """Per (m/s^2)^2 of W_k-weighted body acceleration."""
    wheel_load: float = 10.0
    """Per squared dynamic wheel load ratio (-)."""
    travel: float = 1.0e4
    """Per m^2 of wheel travel beyond the stops' limits (1 cm beyond costs 1)."""
    divergence: float = 1.0e3
    """Cost of the step at which the simulation diverged (the episode terminates)."""

    def __post_init__(self) -> None:
        for name in ("comfort", "wheel_load", "travel", "divergence"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value >= 0):
                raise ValueError(f"reward weight {name} must be a finite number >= 0, got {value!r}")


class RideCost:
    """The per-period cost of one episode (its W_k filter's state included)."""

    def __init__(self, weights: RewardWeights, control_period: float, static_wheel_load: float,
                 travel_limits: tuple[float, float]) -> None:
        self.weights = weights
        self.period = control_period
        self.static = static_wheel_load
        self.low, self.high = travel_limits
        self.sections = [tuple(float(x) for x in row) for row in iso2631_wk_filter(1.0 / control_period)]
        self.state = [[0.0, 0.0] for _ in self.sections]

    def weighted(self, a: float) -> float:
        """The next sample of the W_k-weighted acceleration (transposed direct form II)."""
        x = a
        for (b0, b1, b2, _, a1, a2), z in zip(self.sections, self.state):
            y = b0 * x + z[0]
            z[0] = b1 * x - a1 * y + z[1]
            z[1] = b2 * x - a2 * y
            x = y
        return x

    def terms(self, body_acc: float, tire_force: float, wheel_travel: float) -> tuple[float, float, float]:
        """``(a_w, wheel load ratio, travel excess)`` of a period."""
        excess = max(0.0, wheel_travel - self.high) + max(0.0, self.low - wheel_travel)
        return self.weighted(body_acc), (tire_force - self.static) / self.static, excess

    def cost(self, a_w: float, load: float, excess: float) -> float:
        w = self.weights
        return w.comfort * a_w * a_w + w.wheel_load * load * load + w.travel * excess * excess
