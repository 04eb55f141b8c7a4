"""Linear optimal bounds: covariance (H2) fronts of W_k comfort against dynamic wheel load.

Every concept of the report's Fig. 1 on the rig's linear quarter car
(:mod:`hybridsusp_mj.analysis.linear_models`) under white ISO 8608 road velocity. A figure of a
linear concept is a steady-state covariance, ``A P + P A' + W b b' = 0`` (python-control
``lyap``), so it holds exactly, with no road sample and no search noise:

* ``passive``: a linear strut damper swept over its coefficient;
* ``cvd``: the CVD at each fixed current, as the linear damper that dissipates the same mean
  power under Gaussian strut velocity (statistical linearisation: ``c = E[F(v) v] / E[v^2]``,
  iterated with the strut velocity RMS it gives). Its 0.6 A point is the passive reference.
  Travel figures are the dynamic travel about the mean; the asymmetric CVD also lowers the mean
  by ``i E[F] / K_w`` (``deflection_mean_m``), which a rig's RMS deflection adds in;
* ``active_ideal``: a strut force acting at once, full-state LQ (python-control ``lqr``);
* ``active_lag``: the scene's force actuator, a 25 Hz first-order lag designed with its state in
  the model, the CVD at the passive current in parallel; the share of time the force would pass
  the 4 kN limit is reported (Gaussian force);
* ``slow_active``: the series actuator through its report eq. 14 closed-loop model at 5 Hz, the CVD
  at its current in parallel; the share of time beyond the +-43 mm stroke is reported;
* ``hybrid_bound``: slow active plus a parallel force free in sign and acting at once, the
  hybrid's damper without its passivity constraint: an upper bound on the hybrid. A free
  parallel force is an ideal actuator, so this bound equals ``active_ideal``'s;
* ``hybrid_clipped``: the hybrid bound's LQ laws with the parallel force clipped to the CVD's
  feasible set at the current strut velocity (:mod:`hybridsusp_mj.analysis.clipped`, a
  simulation of the linear model: figures with standard errors, at their own wheel load and
  travel, not matched to the reference's).

An LQ front: the cost ``a_w^2 + 0.1 a^2 + q_t (F_dyn/F_stat)^2 + q_s s^2 + r (u/u_ref)^2``, each
output normalised by the passive reference's RMS, ``r`` small and fixed; for each ``q_t`` the
travel weight ``q_s`` is raised until the RMS travel is no worse than the passive reference's.
The unweighted body acceleration ``a`` in the cost keeps an ideal force from buying a_w with
body motion above W_k's band; each point carries ``a``'s RMS and its variance share below
0.5 Hz, so a slow float under W_k's 0.4 Hz band limit would show too.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Callable

import control
import numpy as np
from scipy.integrate import trapezoid
from scipy.optimize import brentq
from scipy.special import erfc

from hybridsusp_mj.analysis.clipped import simulate_clipped
from hybridsusp_mj.analysis.linear_models import (
    LinearPlant,
    QuarterCar,
    add_force,
    add_lagged_force,
    add_series_actuator,
    parse_iso_road,
    quarter_car_plant,
    road_velocity_intensity,
)
from hybridsusp_mj.versions import stack_versions

__all__ = ["CONCEPTS", "LqConcept", "ConceptDesigns", "concept_designs", "covariance", "lq_gain",
           "cvd_linearisation", "linear_bounds", "bounds_table"]

CONCEPTS = {
    "passive": "linear strut damper, swept",
    "cvd": "CVD at fixed currents (statistically linearised)",
    "active_ideal": "fully active, ideal force (LQ)",
    "active_lag": "fully active, 25 Hz lag actuator (LQ with the lag state)",
    "slow_active": "slow active, series actuator eq. 14 at 5 Hz (LQ)",
    "hybrid_bound": "hybrid upper bound: slow active + free parallel force (LQ)",
    "hybrid_clipped": "hybrid clipped-optimal: the bound's law, CVD force clipped (simulated)",
}

LOW_FREQUENCY_HZ = 0.5
"""Upper end of the band whose share of the body acceleration variance is reported."""
CONTROL_WEIGHT = 1e-6
"""LQ weight on each normalised input (force over static load, stroke over half stroke): small,
so that the fronts approach the ideal bounds, and large enough for a well-posed Riccati."""
PASSIVE_DAMPING_RANGE = (300.0, 30_000.0)
"""Strut damping (N s/m) of the passive sweep."""
WHEEL_LOAD_WEIGHTS = np.geomspace(1e-2, 1e2, 25)
"""Wheel-load weights q_t of an LQ front."""
BODY_ACC_WEIGHT = 0.1
"""LQ weight of the unweighted body acceleration next to a_w's 1 (both normalised): without it
the optimum shakes the body above W_k's band (an ideal force is free to), several times the
passive RMS body acceleration for a few per cent of a_w."""
_TRAVEL_WEIGHT_RANGE = (1e-4, 1e4)
"""Travel weights q_s searched for the travel constraint (normalised cost: order one)."""
CLIP_TABLE_SPEED = 3.0
"""Strut speed (m/s) up to which the CVD's feasible set is tabulated for the clipped runs (over
ten times the RMS strut velocity on class C at 20 m/s); beyond it the end forces hold."""
CLIPPED_FRONT_STRIDE = 3
"""Every third point of the hybrid bound's front is simulated clipped."""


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
            control_weight: float = CONTROL_WEIGHT) -> np.ndarray:
    """Full-state LQ gain for the cost ``sum_k weights[k] y_k^2 + control_weight sum (u_j /
    input_scale_j)^2`` over the named outputs (python-control ``lqr`` with the cross term)."""
    n, m = plant.A.shape[0], plant.inputs
    Q, N, R = np.zeros((n, n)), np.zeros((n, m)), np.diag(control_weight / np.asarray(input_scale) ** 2)
    for name, q in weights.items():
        c, d = plant.C[name], plant.D[name]
        Q += q * np.outer(c, c)
        N += q * np.outer(c, d)
        R += q * np.outer(d, d)
    gain, _, _ = control.lqr(plant.A, plant.B_control, Q, R, N)
    return np.asarray(gain)


def cvd_linearisation(car: QuarterCar, intensity: float, current: float, damper_map=None,
                      tol: float = 1e-6) -> tuple[float, float]:
    """Linear strut damping (N s/m) equivalent to the CVD at ``current`` (both valves) on this
    road, ``E[F(v) v] / E[v^2]`` under Gaussian strut velocity whose RMS the equivalent damper
    itself gives (fixed point), and the mean
    damper force ``E[F(v)]`` (N; > 0 when rebound is the stiffer side) that shifts the mean
    travel of an asymmetric damper."""
    from hybridsusp_mj.damper import DamperMapParams, ParametricDamperMap

    dmap = damper_map or ParametricDamperMap(DamperMapParams())
    # standard normal on a grid with a node at v = 0, where the map has its kink: trapezoidal
    # sums then converge as h^2 on each smooth side
    z = np.linspace(-8.0, 8.0, 4001)
    density = np.exp(-0.5 * z**2) / math.sqrt(2 * math.pi)
    damping = float(dmap.dforce_dv(1e-3, current, current))
    for _ in range(200):
        sigma = covariance(quarter_car_plant(car, damping), intensity, low_share=False)["strut_vel"]
        v = sigma * z
        force = dmap.force(v, np.full_like(v, current), np.full_like(v, current))
        new = float(trapezoid(force * v * density, z)) / sigma**2
        if abs(new - damping) <= tol * damping:
            return new, float(trapezoid(force * density, z))
        damping = new
    raise RuntimeError(f"CVD linearisation at {current} A did not converge")


def _point(rms: dict[str, float], **design) -> dict:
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


def _gaussian_exceedance(rms: float, limit: float) -> float:
    """Share of time a zero-mean Gaussian signal of ``rms`` spends beyond +-``limit``."""
    return float(erfc(limit / (math.sqrt(2.0) * rms))) if rms > 0 else 0.0


class LqConcept:
    """One LQ concept: its plant, input scales and the travel-constrained solve. Outputs in the
    cost are normalised by the passive reference's RMS values, so the weights are of order one:
    ``gain(q_t, q_s)`` is the law of the front point with wheel-load weight ``q_t`` and travel
    weight ``q_s`` (the built-in LQ controllers run these gains)."""

    def __init__(self, plant: LinearPlant, input_scale: list[float], intensity: float,
                 limits: dict[str, float], reference: dict[str, float],
                 control_weight: float = CONTROL_WEIGHT) -> None:
        self.plant, self.input_scale, self.intensity, self.limits = plant, input_scale, intensity, limits
        self.reference, self.control_weight = reference, control_weight

    def with_control_weight(self, control_weight: float) -> "LqConcept":
        """The same concept with another weight on its normalised inputs."""
        return LqConcept(self.plant, self.input_scale, self.intensity, self.limits, self.reference, control_weight)

    def gain(self, q_t: float, q_s: float) -> np.ndarray:
        """The LQ gain ``K`` (``u = -K x``, one row per input) of the normalised cost."""
        ref = self.reference
        weights = {"a_w": 1.0 / ref["a_w"] ** 2, "body_acc": BODY_ACC_WEIGHT / ref["body_acc"] ** 2,
                   "wheel_load": q_t / ref["wheel_load"] ** 2, "travel": q_s / ref["travel"] ** 2}
        return lq_gain(self.plant, weights, self.input_scale, self.control_weight)

    def evaluate(self, q_t: float, q_s: float, low_share: bool = False) -> dict[str, float]:
        return covariance(self.plant, self.intensity, self.gain(q_t, q_s), low_share)

    def at_travel(self, q_t: float, travel: float) -> tuple[float, dict[str, float]] | None:
        """The smallest travel weight whose RMS travel is at most ``travel``; None if none is."""
        lo, hi = (math.log(q) for q in _TRAVEL_WEIGHT_RANGE)
        rms = self.evaluate(q_t, math.exp(lo))
        if rms["travel"] <= travel:
            return math.exp(lo), rms
        if self.evaluate(q_t, math.exp(hi))["travel"] > travel:
            return None
        log_q = brentq(lambda x: self.evaluate(q_t, math.exp(x))["travel"] - travel, lo, hi, xtol=1e-4)
        q_s = math.exp(log_q)
        return q_s, self.evaluate(q_t, q_s)

    def point(self, q_t: float, q_s: float) -> dict:
        rms = self.evaluate(q_t, q_s, low_share=True)
        extra = {}
        if "force" in rms:
            extra["force_limit_share"] = _gaussian_exceedance(rms["force"], self.limits["force"])
        if "stroke" in rms:
            extra["stroke_limit_share"] = _gaussian_exceedance(rms["stroke"], self.limits["stroke"])
        return _point(rms, wheel_load_weight=q_t, travel_weight=q_s, **extra)

    def front(self, travel: float) -> list[dict]:
        points = []
        for q_t in WHEEL_LOAD_WEIGHTS:
            solved = self.at_travel(float(q_t), travel)
            if solved is not None:
                points.append(self.point(float(q_t), solved[0]))
        return points

    def at_wheel_load(self, wheel_load: float, travel: float) -> dict | None:
        """The point of the front at RMS wheel load ``wheel_load`` and travel at most ``travel``."""

        def excess(log_q: float) -> float:
            solved = self.at_travel(math.exp(log_q), travel)
            return (solved[1]["wheel_load"] if solved else math.inf) - wheel_load

        lo, hi = math.log(WHEEL_LOAD_WEIGHTS[0]), math.log(WHEEL_LOAD_WEIGHTS[-1])
        if not (excess(lo) > 0 > excess(hi)):
            return None
        log_q = brentq(excess, lo, hi, xtol=1e-4)
        q_s, _ = self.at_travel(math.exp(log_q), travel)
        return self.point(math.exp(log_q), q_s)


@dataclass
class ConceptDesigns:
    """The LQ concepts on one road: the passive reference they are normalised by (the CVD at its
    current as a linear strut damper, which also acts in parallel in every concept but the ideal
    one) and each concept's :class:`LqConcept`."""

    damping: float
    """The reference's linear strut damping (N s/m)."""
    reference: dict[str, float]
    """RMS outputs of the passive reference (:func:`covariance`)."""
    limits: dict[str, float]
    """The force limit (N) and the half stroke (m) the concepts report their shares against."""
    concepts: dict[str, LqConcept]
    """``active_ideal``, ``active_lag``, ``slow_active``, ``hybrid_bound``."""


def concept_designs(car: QuarterCar, intensity: float, current: float, *, active_bandwidth_hz: float,
                    actuator_bandwidth_hz: float, force_limit: float, stroke_limit: float,
                    damper_map=None, damper_time_constant: float = 0.0) -> ConceptDesigns:
    """The LQ concepts of :data:`CONCEPTS` on ``car`` under road velocity of ``intensity``, the
    CVD at ``current`` (A) linearised on that road (:func:`cvd_linearisation`): the fully active
    force through a first-order lag of ``active_bandwidth_hz``, the series actuator through its
    eq. 14 model at ``actuator_bandwidth_hz``. Inputs are scaled by the static wheel load (forces)
    and ``stroke_limit`` (the series actuator's reference). With ``damper_time_constant`` (s) > 0
    the hybrid's parallel force acts through a first-order lag of it, as a CVD's valve and force
    dynamics do: a design plant for a controller of the real damper, no longer the bound."""
    from hybridsusp_mj.hydraulics import ClosedLoopActuatorModel

    damping, _ = cvd_linearisation(car, intensity, current, damper_map)
    reference = covariance(quarter_car_plant(car, damping), intensity)
    limits = {"force": force_limit, "stroke": stroke_limit}
    servo = ClosedLoopActuatorModel(bandwidth_hz=actuator_bandwidth_hz)
    force_scale = car.static_wheel_load

    def concept(plant: LinearPlant, input_scale: list[float]) -> LqConcept:
        return LqConcept(plant, input_scale, intensity, limits, reference)

    ideal = quarter_car_plant(car, 0.0)
    add_force(ideal)
    lag = quarter_car_plant(car, damping)
    add_lagged_force(lag, active_bandwidth_hz)
    slow = quarter_car_plant(car, damping)
    add_series_actuator(slow, car, *servo.matrices())
    hybrid = quarter_car_plant(car, damping)
    add_series_actuator(hybrid, car, *servo.matrices())
    if damper_time_constant > 0:
        add_lagged_force(hybrid, 1.0 / (2 * math.pi * damper_time_constant))
    else:
        add_force(hybrid)
    return ConceptDesigns(damping, reference, limits, {
        "active_ideal": concept(ideal, [force_scale]),
        "active_lag": concept(lag, [force_scale]),
        "slow_active": concept(slow, [stroke_limit]),
        "hybrid_bound": concept(hybrid, [stroke_limit, force_scale]),
    })


def linear_bounds(road: str = "iso:C:20", rig=None, passive_current: float | None = None,
                  progress: Callable[[str], None] | None = None) -> dict:
    """Fronts of every concept of :data:`CONCEPTS` on ``road`` (an ISO 8608 spec), their points
    at the passive reference's wheel load and travel, and the improvement of a_w over it (%)."""
    from hybridsusp_mj.damper import DamperMapParams, ParametricDamperMap
    from hybridsusp_mj.rig import build_rig
    from hybridsusp_mj.suspension import SuspensionSettings

    iso = parse_iso_road(road)
    rig = rig or build_rig()
    settings = SuspensionSettings()
    current = settings.passive_current if passive_current is None else passive_current
    car = QuarterCar.from_rig(rig)
    intensity = road_velocity_intensity(iso.road_class, iso.speed)
    say = progress or (lambda _: None)
    dmap = ParametricDamperMap(DamperMapParams())

    say("passive and CVD")

    def cvd_point(current: float) -> tuple[float, dict, dict]:
        damping, mean_force = cvd_linearisation(car, intensity, current, dmap)
        rms = covariance(quarter_car_plant(car, damping), intensity)
        # the mean damper force against the wheel rate: the body sits lower by this travel
        offset = car.transmission_ratio * mean_force / car.wheel_rate
        return damping, rms, _point(rms, damping_Ns_per_m=damping, current_A=current, deflection_mean_m=offset)

    c_ref, _, reference = cvd_point(current)
    travel, wheel_load = reference["deflection_rms"], reference["wheel_load_ratio_rms"]
    fronts = {
        "passive": [_point(covariance(quarter_car_plant(car, c), intensity), damping_Ns_per_m=float(c))
                    for c in np.geomspace(*PASSIVE_DAMPING_RANGE, 41)],
        "cvd": [cvd_point(float(i))[2] for i in np.linspace(0.0, dmap.i_max, 9)],
    }

    stroke = rig.params.hydraulics.stroke
    x0 = rig.params.actuator_operating_point
    designs = concept_designs(car, intensity, current, active_bandwidth_hz=settings.active_bandwidth_hz,
                              actuator_bandwidth_hz=settings.actuator_bandwidth_hz,
                              force_limit=settings.active_force_limit, stroke_limit=min(x0, stroke - x0),
                              damper_map=dmap)
    concepts, limits = designs.concepts, designs.limits

    at_reference = {"passive": reference, "cvd": reference}
    for name, concept in concepts.items():
        say(name)
        fronts[name] = concept.front(travel)
        at_reference[name] = concept.at_wheel_load(wheel_load, travel)

    say("hybrid_clipped")
    speeds = np.linspace(-CLIP_TABLE_SPEED, CLIP_TABLE_SPEED, 4001)
    lowest, highest = dmap.force_range(speeds)
    hybrid = concepts["hybrid_bound"]

    def clipped(point: dict) -> dict:
        q_t, q_s = point["wheel_load_weight"], point["travel_weight"]
        rms = simulate_clipped(hybrid.plant, hybrid.gain(q_t, q_s), c_ref, 1,
                               lambda v: (np.interp(v, speeds, lowest), np.interp(v, speeds, highest)),
                               intensity)
        return _point(rms, body_acc_wk_rms_se=rms["a_w_se"] * rms["a_w"],
                      stroke_limit_share=_gaussian_exceedance(rms["stroke"], limits["stroke"]),
                      damper_clipped_share=rms["damper_clipped_share"], wheel_load_weight=q_t, travel_weight=q_s)

    fronts["hybrid_clipped"] = [clipped(p) for p in fronts["hybrid_bound"][::CLIPPED_FRONT_STRIDE]]
    bound = at_reference["hybrid_bound"]
    at_reference["hybrid_clipped"] = clipped(bound) if bound is not None else None

    result = {
        "road": road,
        "road_velocity_intensity_m2_per_s": intensity,
        "quarter_car": asdict(car),
        "passive_current_A": current,
        "reference": reference,
        "concepts": {},
        "versions": stack_versions(),
    }
    for name, description in CONCEPTS.items():
        point = at_reference[name]
        improvement = None
        if point is not None:
            improvement = 100.0 * (1.0 - point["body_acc_wk_rms"] / reference["body_acc_wk_rms"])
        result["concepts"][name] = {
            "description": description,
            "front": fronts[name],
            "at_reference": point,
            "body_acc_wk_improvement_pct": improvement,
        }
    return result


def bounds_table(result: dict) -> str:
    """Each concept at the passive reference's wheel load and travel, as a text table."""
    ref = result["reference"]
    lines = [
        f"road {result['road']}: passive reference = CVD at {result['passive_current_A']:g} A "
        f"(linear {ref['damping_Ns_per_m']:.0f} N s/m at the strut): a_w {ref['body_acc_wk_rms']:.3f} m/s^2, "
        f"wheel load {100 * ref['wheel_load_ratio_rms']:.1f} %, travel {1e3 * ref['deflection_rms']:.2f} mm RMS "
        f"about a mean {1e3 * ref['deflection_mean_m']:.1f} mm in bump (the CVD's asymmetry)",
        f"{'concept':<14} {'a_w':>10} {'vs passive':>10} {'wheel load':>10} {'travel':>9} "
        f"{'body acc':>9} {'<0.5 Hz':>8} {'force':>8} {'>limit':>8} {'stroke':>9} {'>stroke':>8}",
        f"{'':<14} {'m/s^2':>10} {'%':>10} {'% static':>10} {'mm RMS':>9} "
        f"{'m/s^2 RMS':>9} {'% power':>8} {'N RMS':>8} {'share':>8} {'mm RMS':>9} {'share':>8}",
    ]
    columns = (("body_acc_wk_rms", 1.0, "10.3f"), ("improvement", 1.0, "+10.1f"),
               ("wheel_load_ratio_rms", 100.0, "10.1f"), ("deflection_rms", 1e3, "9.2f"),
               ("body_acc_rms", 1.0, "9.3f"), ("body_acc_below_0_5Hz_share", 100.0, "8.2f"),
               ("force_rms_N", 1.0, "8.0f"), ("force_limit_share", 1.0, "8.1e"),
               ("stroke_rms_m", 1e3, "9.2f"), ("stroke_limit_share", 1.0, "8.1e"))
    for name, concept in result["concepts"].items():
        if name in ("passive", "cvd"):
            continue
        p = concept["at_reference"]
        if p is None:
            lines.append(f"{name:<14} not reached at the reference wheel load and travel")
            continue
        p = {**p, "improvement": -concept["body_acc_wk_improvement_pct"]}
        cells = [format(p[key] * scale, fmt) if p.get(key) is not None
                 else format("-", ">" + fmt.lstrip("+").split(".")[0]) for key, scale, fmt in columns]
        lines.append(f"{name:<14} " + " ".join(cells))
    return "\n".join(lines)
