"""Linear optimal bounds: covariance (H2) fronts of W_k comfort against dynamic wheel load.

Every concept of the report's Fig. 1 on the rig's linear quarter car
(:mod:`hybridsusp_mj.linear.plants`, designed by :mod:`hybridsusp_mj.linear.design`) under white
ISO 8608 road velocity. A figure of a linear concept is a steady-state covariance,
``A P + P A' + W b b' = 0`` (python-control ``lyap``), so it holds exactly, with no road sample
and no search noise:

* ``passive``: a linear strut damper through the CVD's force lag, swept over its coefficient;
* ``cvd``: the CVD at each fixed current, as the linear damper that dissipates the same mean
  power under Gaussian strut velocity (statistical linearisation: ``c = E[F(v) v] / E[v^2]``,
  iterated with the strut velocity RMS it gives), its force through the lag ``T_mech`` (report
  eq. 17: at 8 ms, 27 degrees at the wheel hop; without it the linear model misses the rig's
  response to the series actuator by a median 26 % instead of 16 %, tests/test_plant_frf.py).
  Its 0.6 A point is the passive reference.
  Travel figures are the dynamic travel about the mean; the asymmetric CVD also lowers the mean
  by ``i E[F] / K_w`` (``deflection_mean_m``), which a rig's RMS deflection adds in;
* ``active_ideal``: a strut force acting at once, full-state LQ (python-control ``lqr``);
* ``active_lag``: the scene's force actuator, a 25 Hz first-order lag designed with its state in
  the model, the CVD at the passive current in parallel; the share of time the force would pass
  the 4 kN limit is reported (Gaussian force);
* ``slow_active``: the series actuator through its loop identified on the rig
  (:mod:`hybridsusp_mj.linear.actuator`), its rod reacting on the body, the CVD at its current in
  parallel; the share of time beyond the +-43 mm stroke is reported;
* ``hybrid_bound``: slow active plus a parallel force free in sign and acting at once, the
  hybrid's damper without its passivity constraint: an upper bound on the hybrid. With the rod in,
  a free force that cancels the spring leaves the rod's reaction to move the body alone, so this
  bound lies far beyond ``active_ideal``'s (and, at the bounds' tiny control weight, with a
  stroke that drifts past the actuator's ends: a loose bound, marked in the table);
* ``hybrid_clipped``: ``hybrid-lq``'s LQ laws (its design plant: the damper's demand through the
  current and force lags) at the controllers' control weight with the damper's target clipped to
  the CVD's feasible set at the current strut velocity (:mod:`hybridsusp_mj.analysis.clipped`, a
  simulation of the linear model: figures with standard errors, at their own wheel load and
  travel; a law that diverges is listed, not drawn).

Each concept carries its kind (:data:`KINDS`), each LQ figure is given at the bounds' control
weight and at the controllers' own, and the hybrid's optimum is bracketed
(:func:`hybrid_bracket`). Travel is the dynamic travel, RMS about the mean, throughout.

An LQ front: the cost ``a_w^2 + 0.1 a^2 + q_t (F_dyn/F_stat)^2 + q_s s^2 + r (u/u_ref)^2``, each
output normalised by the passive reference's RMS, ``r`` small and fixed; for each ``q_t`` the
travel weight ``q_s`` is raised until the RMS travel is no worse than the passive reference's.
The unweighted body acceleration ``a`` in the cost keeps an ideal force from buying a_w with
body motion above W_k's band; each point carries ``a``'s RMS and its variance share below
0.5 Hz, so a slow float under W_k's 0.4 Hz band limit would show too.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Callable

import numpy as np

from hybridsusp_mj.analysis.clipped import ClippedDiverged, simulate_clipped
from hybridsusp_mj.linear.design import (
    BOUND_CONCEPTS,
    CONTROL_WEIGHT,
    CONTROLLER_CONTROL_WEIGHT,
    concept_designs,
    covariance,
    cvd_linearisation,
    front_point,
    gaussian_exceedance,
)
from hybridsusp_mj.linear.plants import QuarterCar, parse_iso_road, quarter_car_plant, road_velocity_intensity
from hybridsusp_mj.versions import stack_versions

__all__ = ["CONCEPTS", "KINDS", "linear_bounds", "hybrid_bracket", "bounds_table"]

CONCEPTS = {
    "passive": "linear strut damper, swept",
    "cvd": "CVD at fixed currents (statistically linearised)",
    "active_ideal": "fully active, ideal force (LQ)",
    "active_lag": "fully active, 25 Hz lag actuator (LQ with the lag state)",
    "slow_active": "slow active, series actuator's identified loop and rod (LQ)",
    "hybrid_bound": "hybrid upper bound: slow active + free parallel force (LQ)",
    "hybrid_clipped": "hybrid clipped: hybrid-lq's laws (damper through its lags), CVD force clipped (simulated)",
}

KINDS = {"passive": "achieved", "cvd": "achieved", "active_ideal": "bound", "active_lag": "bound",
         "slow_active": "bound", "hybrid_bound": "bound", "hybrid_clipped": "achieved"}
"""What each concept's figure is: ``bound``, no controller of the concept does better on the
linear model (the LQ optimum of a linear Gaussian problem, whose constraints the weights hold);
``achieved``, what one policy gives on the linear model (a fixed damper, the clipped law)."""

PASSIVE_DAMPING_RANGE = (300.0, 30_000.0)
"""Strut damping (N s/m) of the passive sweep."""
CLIP_TABLE_SPEED = 3.0
"""Strut speed (m/s) up to which the CVD's feasible set is tabulated for the clipped runs (over
ten times the RMS strut velocity on class C at 20 m/s); beyond it the end forces hold."""
STROKE_SHARE_NOTED = 0.01
"""A figure whose Gaussian stroke would pass the actuator's ends more often than this is marked:
the LQ cost holds the stroke only through the control weight, so such a bound is loose."""
CLIPPED_FRONT_STRIDE = 3
"""Every third point of the hybrid design plant's front is simulated clipped."""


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
        return damping, rms, front_point(rms, damping_Ns_per_m=damping, current_A=current, deflection_mean_m=offset)

    _, _, reference = cvd_point(current)
    travel, wheel_load = reference["deflection_rms"], reference["wheel_load_ratio_rms"]
    fronts = {
        "passive": [front_point(covariance(quarter_car_plant(car, c), intensity), damping_Ns_per_m=float(c))
                    for c in np.geomspace(*PASSIVE_DAMPING_RANGE, 41)],
        "cvd": [cvd_point(float(i))[2] for i in np.linspace(0.0, dmap.i_max, 9)],
    }

    stroke = rig.params.hydraulics.stroke
    x0 = rig.params.actuator_operating_point
    designs = concept_designs(car, intensity, current, active_bandwidth_hz=settings.active_bandwidth_hz,
                              actuator_bandwidth_hz=settings.actuator_bandwidth_hz,
                              force_limit=settings.active_force_limit, stroke_limit=min(x0, stroke - x0),
                              damper_map=dmap, actuator_model=settings.actuator_mode)
    concepts, limits = designs.concepts, designs.limits

    at_reference = {"passive": reference, "cvd": reference}
    at_controller_weight = {}
    for name in BOUND_CONCEPTS:
        concept = concepts[name]
        say(name)
        fronts[name] = concept.front(travel)
        at_reference[name] = concept.at_wheel_load(wheel_load, travel)
        at_controller_weight[name] = concept.with_control_weight(CONTROLLER_CONTROL_WEIGHT).at_wheel_load(
            wheel_load, travel)

    say("hybrid_clipped")
    speeds = np.linspace(-CLIP_TABLE_SPEED, CLIP_TABLE_SPEED, 4001)
    lowest, highest = dmap.force_range(speeds)
    hybrid = concepts["hybrid"].with_control_weight(CONTROLLER_CONTROL_WEIGHT)

    def clipped(point: dict) -> dict:
        q_t, q_s = point["wheel_load_weight"], point["travel_weight"]
        rms = simulate_clipped(hybrid.plant, hybrid.gain(q_t, q_s),
                               lambda v: (np.interp(v, speeds, lowest), np.interp(v, speeds, highest)),
                               intensity)
        return front_point(rms, body_acc_wk_rms_se=rms["a_w_se"] * rms["a_w"],
                           stroke_limit_share=gaussian_exceedance(rms["stroke"], limits["stroke"]),
                           damper_clipped_share=rms["damper_clipped_share"], wheel_load_weight=q_t,
                           travel_weight=q_s)

    fronts["hybrid_clipped"], diverged = [], []
    for point in hybrid.front(travel)[::CLIPPED_FRONT_STRIDE]:
        try:
            fronts["hybrid_clipped"].append(clipped(point))
        except ClippedDiverged:  # a law the CVD cannot follow: no policy, no point
            diverged.append({"wheel_load_weight": point["wheel_load_weight"], "travel_weight": point["travel_weight"]})
    # the clipped law's best simulated point at the reference's wheel load and travel or less
    at_reference["hybrid_clipped"] = min(
        (p for p in fronts["hybrid_clipped"]
         if p["wheel_load_ratio_rms"] <= wheel_load and p["deflection_rms"] <= travel),
        key=lambda p: p["body_acc_wk_rms"], default=None)

    def improvement(point: dict | None) -> float | None:
        return None if point is None else 100.0 * (1.0 - point["body_acc_wk_rms"] / reference["body_acc_wk_rms"])

    result = {
        "road": road,
        "road_velocity_intensity_m2_per_s": intensity,
        "quarter_car": asdict(car),
        "passive_current_A": current,
        "actuator_model": settings.actuator_mode,
        "travel": "dynamic: RMS about the mean (deflection_mean_m is the mean offset)",
        "control_weight": CONTROL_WEIGHT,
        "controller_control_weight": CONTROLLER_CONTROL_WEIGHT,
        "reference": reference,
        "concepts": {},
        "versions": stack_versions(),
    }
    for name, description in CONCEPTS.items():
        entry = {"description": description, "kind": KINDS[name], "front": fronts[name],
                 "at_reference": at_reference[name],
                 "body_acc_wk_improvement_pct": improvement(at_reference[name])}
        if name == "hybrid_clipped":
            entry["diverged_laws"] = diverged
        if name in at_controller_weight:
            entry["at_reference_controller_weight"] = at_controller_weight[name]
            entry["body_acc_wk_improvement_controller_weight_pct"] = improvement(at_controller_weight[name])
        result["concepts"][name] = entry
    result["hybrid_bracket"] = hybrid_bracket(result)
    return result


def hybrid_bracket(result: dict) -> dict:
    """The hybrid's optimum on the linear model lies between what its policies achieve and its
    bound: ``achieved``, the better of slow active's optimum (the CVD held at its passive current
    is a hybrid policy) and the clipped law's best point at the reference's wheel load and
    travel; ``bound``, the free parallel force's (a_w improvements over passive, %)."""
    concepts = result["concepts"]
    candidates = {name: concepts[name]["body_acc_wk_improvement_pct"] for name in ("slow_active", "hybrid_clipped")
                  if concepts[name]["body_acc_wk_improvement_pct"] is not None}
    best = max(candidates, key=candidates.get, default=None)
    return {"achieved_pct": candidates.get(best), "achieved_by": best,
            "bound_pct": concepts["hybrid_bound"]["body_acc_wk_improvement_pct"]}


def bounds_table(result: dict) -> str:
    """Each concept at the passive reference's wheel load and dynamic travel, as a text table:
    its kind, its a_w change at the bounds' control weight and at the controllers' own, and the
    hybrid's bracket."""
    ref = result["reference"]
    weight, own = result["control_weight"], result["controller_control_weight"]
    lines = [
        f"road {result['road']}: passive reference = CVD at {result['passive_current_A']:g} A "
        f"(linear {ref['damping_Ns_per_m']:.0f} N s/m at the strut): a_w {ref['body_acc_wk_rms']:.3f} m/s^2, "
        f"wheel load {100 * ref['wheel_load_ratio_rms']:.1f} %, dynamic travel {1e3 * ref['deflection_rms']:.2f} mm "
        f"RMS about a mean {1e3 * ref['deflection_mean_m']:.1f} mm in bump (the CVD's asymmetry); series actuator: "
        f"{result['actuator_model']} loop with its rod",
        f"{'concept':<14} {'kind':>8} {'a_w m/s^2':>10} {'vs passive':>10} {f'r={own:g}':>8} {'load %':>7} "
        f"{'travel mm':>9} {'body acc':>9} {'<0.5Hz %':>8} {'force N':>8} {'>limit':>8} {'stroke mm':>9} "
        f"{'>stroke':>8}",
    ]
    columns = (("body_acc_wk_rms", 1.0, "10.3f"), ("improvement", 1.0, "+10.1f"), ("own", 1.0, "+8.1f"),
               ("wheel_load_ratio_rms", 100.0, "7.1f"), ("deflection_rms", 1e3, "9.2f"),
               ("body_acc_rms", 1.0, "9.3f"), ("body_acc_below_0_5Hz_share", 100.0, "8.2f"),
               ("force_rms_N", 1.0, "8.0f"), ("force_limit_share", 1.0, "8.1e"),
               ("stroke_rms_m", 1e3, "9.2f"), ("stroke_limit_share", 1.0, "8.1e"))
    for name, concept in result["concepts"].items():
        if name in ("passive", "cvd"):
            continue
        p = concept["at_reference"]
        if p is None:
            lines.append(f"{name:<14} {concept['kind']:>8} not reached at the reference wheel load and travel")
            continue
        own_gain = concept.get("body_acc_wk_improvement_controller_weight_pct")
        p = {**p, "improvement": -concept["body_acc_wk_improvement_pct"],
             "own": None if own_gain is None else -own_gain}
        cells = [format(p[key] * scale, fmt) if p.get(key) is not None
                 else format("-", ">" + fmt.lstrip("+").split(".")[0]) for key, scale, fmt in columns]
        note = "" if p.get("wheel_load_binding", True) else "  (wheel load below the reference's at the lowest weight)"
        if (p.get("stroke_limit_share") or 0.0) > STROKE_SHARE_NOTED:
            note += f"  (stroke past its ends {100 * p['stroke_limit_share']:.0f} % of the time: a loose bound)"
        lines.append(f"{name:<14} {concept['kind']:>8} " + " ".join(cells) + note)
    bracket = result["hybrid_bracket"]

    def pct(value: float | None) -> str:
        return "-" if value is None else f"{-value:+.1f} %"

    lines.append(f"hybrid bracket: achieved {pct(bracket['achieved_pct'])} ({bracket['achieved_by']}) .. "
                 f"bound {pct(bracket['bound_pct'])} (free parallel force); 'vs passive' at control weight "
                 f"{weight:g}, 'r={own:g}' at the LQ controllers' own")
    return "\n".join(lines)
