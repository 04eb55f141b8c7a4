"""LQ and covariance design on the rig's linear plants (:mod:`hybridsusp_mj.linear.plants`).

A figure of a linear plant under white ISO 8608 road velocity is a steady-state covariance,
``A P + P A' + W b b' = 0`` (python-control ``lyap``), so it holds exactly, with no road sample
and no search noise. An LQ concept (:class:`LqConcept`) minimises the cost
``a_w^2 + 0.1 a^2 + q_t (F_dyn/F_stat)^2 + q_s s^2 + r (u/u_ref)^2``, each output normalised by the
passive reference's RMS; for each ``q_t`` the travel weight ``q_s`` is raised until the RMS travel
is no worse than the passive reference's. The bounds (:mod:`hybridsusp_mj.analysis.bounds`) and
the LQ controllers (:mod:`hybridsusp_mj.controllers.lqr`) both design on these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import control
import numpy as np
from scipy.integrate import trapezoid
from scipy.optimize import brentq
from scipy.signal import cont2discrete
from scipy.special import erfc

from hybridsusp_mj.linear.actuator import design_actuator
from hybridsusp_mj.linear.plants import (
    LinearPlant,
    QuarterCar,
    add_damper_demand,
    add_force,
    add_lagged_force,
    add_series_actuator,
    quarter_car_plant,
)

__all__ = ["BOUND_CONCEPTS", "LqConcept", "ConceptDesigns", "concept_designs", "covariance", "lq_gain",
           "cvd_linearisation", "sampled_spectral_radius",
           "cvd_equivalent_damping", "front_point", "gaussian_exceedance", "CONTROL_WEIGHT",
           "CONTROLLER_CONTROL_WEIGHT", "BODY_ACC_WEIGHT", "WHEEL_LOAD_WEIGHTS"]

LOW_FREQUENCY_HZ = 0.5
"""Upper end of the band whose share of the body acceleration variance is reported."""
CONTROL_WEIGHT = 1e-6
"""LQ weight on each normalised input (force over static load, stroke over half stroke): small,
so that the fronts approach the ideal bounds, and large enough for a well-posed Riccati."""
CONTROLLER_CONTROL_WEIGHT = 0.1
"""The LQ controllers' weight on each normalised input (the built-ins' ``control_weight``): the
bounds' 1e-6 asks for gains no sampled controller runs (the force lag closed at about 40 kHz; at a
1 kHz control rate the loop is unstable up to a weight near 0.02); 0.1 keeps the fully active
law's fastest pole at 125 Hz."""
WHEEL_LOAD_WEIGHTS = np.geomspace(1e-2, 1e2, 25)
"""Wheel-load weights q_t of an LQ front."""
BODY_ACC_WEIGHT = 0.1
"""LQ weight of the unweighted body acceleration next to a_w's 1 (both normalised): without it
the optimum shakes the body above W_k's band (an ideal force is free to), several times the
passive RMS body acceleration for a few per cent of a_w."""
WHEEL_LOAD_SEARCH = (1e-4, 1e2)
"""Wheel-load weights q_t searched for a point at a given wheel load."""
ROOT_XTOL = 1e-4
"""Tolerance (in the log weight) of the roots that meet the travel and wheel-load constraints."""
_TRAVEL_WEIGHT_RANGE = (1e-4, 1e4)
"""Travel weights q_s searched for the travel constraint (normalised cost: order one)."""


def covariance(plant: LinearPlant, intensity: float, gain: np.ndarray | None = None,
               low_share: bool = True) -> dict[str, float]:
    """RMS of every output of ``plant`` under white road velocity of ``intensity`` (m^2/s), with
    ``u = -gain x`` (none: open loop), and with ``low_share`` the body acceleration's variance
    share below :data:`LOW_FREQUENCY_HZ` (from its frequency response)."""
    A, C = plant.A, dict(plant.C)
    if gain is not None:
        A = A - plant.B_control @ gain
        C = {k: c - plant.D[k] @ gain for k, c in C.items()}
    if np.max(np.linalg.eigvals(A).real) >= 0:
        raise ValueError("closed loop is not stable")
    P = control.lyap(A, intensity * np.outer(plant.B_road, plant.B_road))
    out = {k: math.sqrt(max(float(c @ P @ c), 0.0)) for k, c in C.items()}
    if not low_share:
        return out
    f = np.linspace(0.0, LOW_FREQUENCY_HZ, 401)
    body = control.ss(A, plant.B_road[:, None], C["body_acc"][None, :], 0.0)
    h = control.frequency_response(body, 2 * np.pi * f).complex.ravel()
    low = 2 * intensity * trapezoid(np.abs(h) ** 2, f)
    out["body_acc_low_share"] = float(low) / out["body_acc"] ** 2
    return out


def lq_gain(plant: LinearPlant, weights: dict[str, float], input_scale: list[float],
            control_weight: float | tuple[float, ...] = CONTROL_WEIGHT) -> np.ndarray:
    """Full-state LQ gain for the cost ``sum_k weights[k] y_k^2 + sum_j r_j (u_j /
    input_scale_j)^2`` over the named outputs (python-control ``lqr`` with the cross term);
    ``control_weight`` is every ``r_j`` or one per input."""
    # solved in the scaled inputs u / input_scale, whose weights are all of one order
    scale = np.asarray(input_scale, dtype=float)
    n, m = plant.A.shape[0], plant.inputs
    Q, N, R = np.zeros((n, n)), np.zeros((n, m)), np.diag(np.broadcast_to(control_weight, (m,)).astype(float))
    for name, q in weights.items():
        c, d = plant.C[name], plant.D[name] * scale
        Q += q * np.outer(c, c)
        N += q * np.outer(c, d)
        R += q * np.outer(d, d)
    gain, _, _ = control.lqr(plant.A, plant.B_control * scale, Q, R, N)
    return np.asarray(gain) * scale[:, None]


def _standard_normal_grid() -> tuple[np.ndarray, np.ndarray]:
    """Standard normal nodes and density on a grid with a node at 0, where the CVD's map has its
    kink: trapezoidal sums then converge as h^2 on each smooth side."""
    z = np.linspace(-8.0, 8.0, 4001)
    return z, np.exp(-0.5 * z**2) / math.sqrt(2 * math.pi)


def _default_map(damper_map):
    from hybridsusp_mj.damper import DamperMapParams, ParametricDamperMap

    return damper_map or ParametricDamperMap(DamperMapParams())


def cvd_equivalent_damping(strut_vel_rms: float, current: float, damper_map=None) -> float:
    """Linear strut damping (N s/m) that dissipates the CVD's mean power at ``current`` (both
    valves) under Gaussian strut velocity of ``strut_vel_rms``: ``E[F(v) v] / E[v^2]``."""
    dmap = _default_map(damper_map)
    z, density = _standard_normal_grid()
    v = strut_vel_rms * z
    force = dmap.force(v, np.full_like(v, current), np.full_like(v, current))
    return float(trapezoid(force * v * density, z)) / strut_vel_rms**2


def cvd_linearisation(car: QuarterCar, intensity: float, current: float, damper_map=None,
                      tol: float = 1e-6) -> tuple[float, float]:
    """Linear strut damping (N s/m) equivalent to the CVD at ``current`` on this road
    (:func:`cvd_equivalent_damping` at the strut velocity RMS the equivalent damper itself gives,
    a fixed point), and the mean damper force ``E[F(v)]`` (N; > 0 when rebound is the stiffer
    side) that shifts the mean travel of an asymmetric damper."""
    dmap = _default_map(damper_map)
    damping = float(dmap.dforce_dv(1e-3, current, current))
    for _ in range(200):
        sigma = covariance(quarter_car_plant(car, damping), intensity, low_share=False)["strut_vel"]
        new = cvd_equivalent_damping(sigma, current, dmap)
        if abs(new - damping) <= tol * damping:
            z, density = _standard_normal_grid()
            v = sigma * z
            mean_force = float(trapezoid(dmap.force(v, np.full_like(v, current), np.full_like(v, current))
                                         * density, z))
            return new, mean_force
        damping = new
    raise RuntimeError(f"CVD linearisation at {current} A did not converge")


def front_point(rms: dict[str, float], **design) -> dict:
    """A front point in the project's metric names (SI units)."""
    point = {
        "body_acc_wk_rms": rms["a_w"],
        "body_acc_rms": rms["body_acc"],
        "body_acc_below_0_5Hz_share": rms.get("body_acc_low_share"),
        "wheel_load_ratio_rms": rms["wheel_load"],
        "deflection_rms": rms["travel"],
    }
    if "force" in rms:
        point["force_rms_N"] = rms["force"]
    if "stroke" in rms:
        point["stroke_rms_m"] = rms["stroke"]
    point.update(design)
    return point


def gaussian_exceedance(rms: float, limit: float) -> float:
    """Share of time a zero-mean Gaussian signal of ``rms`` spends beyond +-``limit``."""
    return float(erfc(limit / (math.sqrt(2.0) * rms))) if rms > 0 else 0.0


class LqConcept:
    """One LQ concept: its plant, input scales and the travel-constrained solve. Outputs in the
    cost are normalised by the passive reference's RMS values, so the weights are of order one:
    ``gain(q_t, q_s)`` is the law of the front point with wheel-load weight ``q_t`` and travel
    weight ``q_s`` (the built-in LQ controllers run these gains)."""

    def __init__(self, plant: LinearPlant, input_scale: list[float], intensity: float,
                 limits: dict[str, float], reference: dict[str, float],
                 control_weight: float | tuple[float, ...] = CONTROL_WEIGHT) -> None:
        self.plant, self.input_scale, self.intensity, self.limits = plant, input_scale, intensity, limits
        self.reference, self.control_weight = reference, control_weight

    def with_control_weight(self, control_weight: float | tuple[float, ...]) -> "LqConcept":
        """The same concept with another weight on its normalised inputs (one, or one each)."""
        return LqConcept(self.plant, self.input_scale, self.intensity, self.limits, self.reference, control_weight)

    def gain(self, q_t: float, q_s: float) -> np.ndarray:
        """The LQ gain ``K`` (``u = -K x``, one row per input) of the normalised cost."""
        ref = self.reference
        weights = {"a_w": 1.0 / ref["a_w"] ** 2, "body_acc": BODY_ACC_WEIGHT / ref["body_acc"] ** 2,
                   "wheel_load": q_t / ref["wheel_load"] ** 2, "travel": q_s / ref["travel"] ** 2}
        return lq_gain(self.plant, weights, self.input_scale, self.control_weight)

    def evaluate(self, q_t: float, q_s: float, low_share: bool = False) -> dict[str, float]:
        return covariance(self.plant, self.intensity, self.gain(q_t, q_s), low_share)

    def at_travel(self, q_t: float, travel: float, xtol: float = ROOT_XTOL) -> tuple[float, dict[str, float]] | None:
        """The smallest travel weight whose RMS travel is at most ``travel`` (to ``xtol`` in
        ``log q_s``, always on the feasible side); None if none is."""
        lo, hi = (math.log(q) for q in _TRAVEL_WEIGHT_RANGE)
        rms = self.evaluate(q_t, math.exp(lo))
        if rms["travel"] <= travel:
            return math.exp(lo), rms
        if self.evaluate(q_t, math.exp(hi))["travel"] > travel:
            return None
        log_q = _feasible_root(lambda x: self.evaluate(q_t, math.exp(x))["travel"] - travel, lo, hi, xtol)
        return math.exp(log_q), self.evaluate(q_t, math.exp(log_q))

    def point(self, q_t: float, q_s: float) -> dict:
        rms = self.evaluate(q_t, q_s, low_share=True)
        extra = {}
        if "force" in rms:
            extra["force_limit_share"] = gaussian_exceedance(rms["force"], self.limits["force"])
        if "stroke" in rms:
            extra["stroke_limit_share"] = gaussian_exceedance(rms["stroke"], self.limits["stroke"])
        return front_point(rms, wheel_load_weight=q_t, travel_weight=q_s, **extra)

    def front(self, travel: float) -> list[dict]:
        points = []
        for q_t in WHEEL_LOAD_WEIGHTS:
            solved = self.at_travel(float(q_t), travel)
            if solved is not None:
                points.append(self.point(float(q_t), solved[0]))
        return points

    def at_wheel_load(self, wheel_load: float, travel: float, xtol: float = ROOT_XTOL) -> dict | None:
        """The lowest-a_w point of the front with RMS wheel load at most ``wheel_load`` and travel
        at most ``travel`` (both roots to ``xtol`` in the log weight, on the feasible side): where
        the wheel-load constraint binds, or the lowest wheel-load weight searched where even it
        meets the constraint (``wheel_load_binding`` False); None if no weight reaches it."""

        def excess(log_q: float) -> float:
            solved = self.at_travel(math.exp(log_q), travel, xtol)
            return (solved[1]["wheel_load"] if solved else math.inf) - wheel_load

        lo, hi = (math.log(q) for q in WHEEL_LOAD_SEARCH)
        if excess(lo) <= 0:
            log_q, binding = lo, False
        elif excess(hi) > 0:
            return None
        else:
            log_q, binding = _feasible_root(excess, lo, hi, xtol), True
        q_s, _ = self.at_travel(math.exp(log_q), travel, xtol)
        return {**self.point(math.exp(log_q), q_s), "wheel_load_binding": binding}


def _feasible_root(excess: Callable[[float], float], lo: float, hi: float, xtol: float) -> float:
    """The root of ``excess`` (positive at ``lo``, falling to negative at ``hi``) to ``xtol``
    (brentq), then stepped to its feasible side ``excess <= 0``: brentq's answer lies within
    ``xtol`` of the root on either side."""
    x = brentq(excess, lo, hi, xtol=xtol)
    while excess(x) > 0 and x < hi:
        x = min(x + xtol, hi)
    return x


BOUND_CONCEPTS = ("active_ideal", "active_lag", "slow_active", "hybrid_bound")
"""The concepts whose LQ optimum is a bound on the linear model."""


@dataclass
class ConceptDesigns:
    """The LQ concepts on one road: the passive reference they are normalised by (the CVD at its
    current as a linear strut damper through its force lag, which also acts in parallel in every
    concept but the ideal one) and each concept's :class:`LqConcept`."""

    damping: float
    """The reference's linear strut damping (N s/m)."""
    reference: dict[str, float]
    """RMS outputs of the passive reference (:func:`covariance`)."""
    limits: dict[str, float]
    """The force limit (N) and the half stroke (m) the concepts report their shares against."""
    concepts: dict[str, LqConcept]
    """The bounds' (:data:`BOUND_CONCEPTS`) and the damper controllers' design plants:
    ``semi_active`` (the CVD's controllable part, :func:`~hybridsusp_mj.linear.plants.add_damper_demand`)
    and ``hybrid`` (slow active with it)."""


def concept_designs(car: QuarterCar, intensity: float, current: float, *, active_bandwidth_hz: float,
                    actuator_bandwidth_hz: float, force_limit: float, stroke_limit: float,
                    damper_map=None, actuator_model: str = "hydraulic") -> ConceptDesigns:
    """The LQ concepts on ``car`` under road velocity of ``intensity``, the CVD at ``current`` (A)
    linearised on that road (:func:`cvd_linearisation`) and acting through its force lag: the fully
    active force through a first-order lag of ``active_bandwidth_hz`` (``active_lag``; without the
    damper and acting at once, ``active_ideal``), the series actuator through its
    ``actuator_model`` (:func:`~hybridsusp_mj.linear.actuator.design_actuator`) at
    ``actuator_bandwidth_hz``, its rod reacting on the body (``slow_active``), plus a free parallel
    force acting at once (``hybrid_bound``: the hybrid's damper without its passivity constraint
    or its lags, a bound) or realised by the damper through its current and force lags
    (``hybrid``; alone, ``semi_active``: the design plants of controllers of the real damper).
    Inputs are scaled by the static wheel load (forces) and ``stroke_limit`` (the series
    actuator's reference)."""
    damping, _ = cvd_linearisation(car, intensity, current, damper_map)
    reference = covariance(quarter_car_plant(car, damping), intensity)
    limits = {"force": force_limit, "stroke": stroke_limit}
    actuator = design_actuator(actuator_model, actuator_bandwidth_hz)
    force_scale = car.static_wheel_load

    def concept(plant: LinearPlant, input_scale: list[float]) -> LqConcept:
        return LqConcept(plant, input_scale, intensity, limits, reference)

    ideal = quarter_car_plant(car, 0.0)
    add_force(ideal)
    lag = quarter_car_plant(car, damping)
    add_lagged_force(lag, active_bandwidth_hz)
    slow = quarter_car_plant(car, damping)
    add_series_actuator(slow, car, *actuator)
    bound = quarter_car_plant(car, damping)
    add_series_actuator(bound, car, *actuator)
    add_force(bound)
    semi = quarter_car_plant(car, damping)
    add_damper_demand(semi, car)
    hybrid = quarter_car_plant(car, damping)
    add_series_actuator(hybrid, car, *actuator)
    add_damper_demand(hybrid, car)
    return ConceptDesigns(damping, reference, limits, {
        "active_ideal": concept(ideal, [force_scale]),
        "active_lag": concept(lag, [force_scale]),
        "slow_active": concept(slow, [stroke_limit]),
        "hybrid_bound": concept(bound, [stroke_limit, force_scale]),
        "semi_active": concept(semi, [force_scale]),
        "hybrid": concept(hybrid, [stroke_limit, force_scale]),
    })


def sampled_spectral_radius(plant: LinearPlant, gain: np.ndarray, period: float) -> float:
    """Largest eigenvalue modulus of ``u = -K x`` on ``plant`` held over each control ``period``
    (zero-order hold, the rig's 1 kHz tick): below 1 the sampled law is stable on its design plant.
    A continuous LQ gain can place poles past the tick's Nyquist rate, where sampling destabilises
    it while the continuous design looks fine."""
    n, m = plant.A.shape[0], plant.B_control.shape[1]
    a_d, b_d, *_ = cont2discrete((plant.A, plant.B_control, np.eye(n), np.zeros((n, m))), period, method="zoh")
    return float(np.max(np.abs(np.linalg.eigvals(a_d - b_d @ gain))))
