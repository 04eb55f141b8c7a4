"""The comparison's answer (hybridsusp_mj.analysis.answer): which front point counts as "at
passive's wheel load and travel", the paired standard error of its improvement, the table and
the figure, on a small front.json made here."""

import math

import numpy as np
import pytest

from hybridsusp_mj.analysis.answer import answer_table, best_at_passive, concept_table, plot_answer

SEEDS = [1000, 1001, 1002, 1003]


def _point(configuration, controller, samples, wheel_load, deflection, power=0.0, params=None):
    samples = list(map(float, samples))
    return {"configuration": configuration, "controller": controller, "controller_params": params or {},
            "body_acc_wk_rms": float(np.mean(samples)),
            "body_acc_wk_rms_se": float(np.std(samples, ddof=1) / math.sqrt(len(samples))),
            "body_acc_rms": 1.0, "wheel_load_ratio_rms": wheel_load, "deflection_rms": deflection,
            "mean_power_W": power,
            "front": {"label": f"{configuration} ({controller})", "seeds": SEEDS,
                      "samples_body_acc_wk_rms": samples}}


def _front():
    passive = _point("passive", "passive", [1.20, 1.30, 1.25, 1.35], 0.170, 0.0120)
    # a common road factor on every sample: the candidate is 10 % better on each, exactly
    better = _point("hybrid", "hybrid-lq", [1.08, 1.17, 1.125, 1.215], 0.169, 0.0119, power=300.0, params={"q": 1})
    lower_aw_more_load = _point("hybrid", "hybrid-lq", [0.9, 1.0, 0.95, 1.0], 0.180, 0.0110, power=400.0)
    more_travel = _point("hybrid", "hybrid-lq", [0.9, 1.0, 0.95, 1.0], 0.160, 0.0125)
    none_admissible = _point("semi_active", "skyhook", [1.0, 1.1, 1.05, 1.1], 0.25, 0.0100)
    studies = {p["front"]["label"]: {"configuration": p["configuration"], "controller": p["controller"],
                                     "evaluated": 16} for p in (passive, better, none_admissible)}
    return {"road": "iso:C:20", "samples": 4, "duration": 20.0, "studies": studies,
            "points": [passive, better, lower_aw_more_load, more_travel, none_admissible]}


def test_the_best_point_at_passive_is_the_lowest_a_w_with_wheel_load_and_travel_no_worse():
    front = _front()
    best = best_at_passive(front, "hybrid (hybrid-lq)")
    assert best is front["points"][1]
    assert best_at_passive(front, "semi_active (skyhook)") is None


def test_the_improvement_is_paired_over_the_common_samples():
    rows = {r["label"]: r for r in concept_table(_front())}
    hybrid = rows["hybrid (hybrid-lq)"]
    # -10 % on every sample: the paired change is exact, its standard error zero, while each
    # a_w's own standard error is large (the samples differ by the road's roughness)
    assert hybrid["change_pct"] == pytest.approx(-10.0, abs=1e-12)
    assert hybrid["change_se_pct"] == pytest.approx(0.0, abs=1e-12)
    assert hybrid["body_acc_wk_rms_se"] > 0.02
    assert rows["semi_active (skyhook)"]["point"] is None


def test_points_on_other_samples_are_refused():
    front = _front()
    front["points"][1]["front"]["seeds"] = [0, 1, 2, 3]
    with pytest.raises(ValueError, match="different road samples"):
        concept_table(front)


def test_table_and_figure(tmp_path):
    front = _front()
    bounds = {"road": "iso:C:20",
              "reference": {"body_acc_wk_rms": 1.2, "wheel_load_ratio_rms": 0.2, "deflection_rms": 0.01},
              "control_weight": 1e-6,
              "concepts": {name: {"description": name, "body_acc_wk_improvement_pct": 17.0,
                                  "kind": "achieved" if name in ("cvd", "hybrid_clipped") else "bound",
                                  "front": [{"body_acc_wk_rms": 1.0, "wheel_load_ratio_rms": 0.2, "deflection_rms": 0.01},
                                            {"body_acc_wk_rms": 0.9, "wheel_load_ratio_rms": 0.25,
                                             "deflection_rms": 0.01}]}
                           for name in ("cvd", "hybrid_bound", "hybrid_clipped")}}
    table = answer_table(front, bounds)
    assert ("| hybrid, hybrid-lq | 1.147 ± 0.029 | -10.0 ± 0.0 % | -17.0 % (hybrid_bound, bound), "
            "-17.0 % (hybrid_clipped, achieved)") in table
    assert "| semi_active, skyhook | no point at passive's wheel load and travel within the constraints (16 evaluated) | - | - |" in table
    assert "| passive, passive | 1.275 ± 0.032 | - | - | 17.0 % | 12.00 | 0 |" in table
    plot_answer(front, bounds, tmp_path / "answer.png")
    assert (tmp_path / "answer.png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="the front is on iso:C:20, the bounds on iso:D:20"):
        plot_answer(front, {**bounds, "road": "iso:D:20"}, tmp_path / "other.png")


def test_a_point_that_breaks_a_constraint_on_the_held_out_samples_does_not_count():
    front = _front()
    front["points"][1]["front"]["constraints"] = {"stop_share": 1e-3, "deflection_rms": -0.01}
    assert best_at_passive(front, "hybrid (hybrid-lq)") is None


def test_a_bound_that_does_not_reach_passive_is_left_out():
    bounds = {"concepts": {"hybrid_bound": {"body_acc_wk_improvement_pct": None},
                           "hybrid_clipped": {"body_acc_wk_improvement_pct": 16.0}}}
    rows = {r["label"]: r for r in concept_table(_front(), bounds)}
    assert rows["hybrid (hybrid-lq)"]["bounds_pct"] == {"hybrid_clipped": -16.0}


def test_the_linear_figure_is_read_at_the_controllers_weight_with_the_bounds_beside():
    bounds = {"control_weight": 1e-6,
              "concepts": {"hybrid_bound": {"kind": "bound", "body_acc_wk_improvement_pct": 17.6,
                                            "body_acc_wk_improvement_controller_weight_pct": 16.2},
                           "hybrid_clipped": {"kind": "achieved", "body_acc_wk_improvement_pct": 14.8}}}
    rows = {r["label"]: r for r in concept_table(_front(), bounds)}
    assert rows["hybrid (hybrid-lq)"]["bounds_pct"] == {"hybrid_bound": -16.2, "hybrid_clipped": -14.8}
    assert "-16.2 % (hybrid_bound, bound; -17.6 % at 1e-06), -14.8 % (hybrid_clipped, achieved)" in \
        answer_table(_front(), bounds)
    bounds["hybrid_bracket"] = {"achieved_pct": 14.8, "achieved_by": "hybrid_clipped", "bound_pct": 17.6}
    assert "| bracket -14.8 % (hybrid_clipped, achieved) .. -17.6 % (bound); -16.2 % (hybrid_bound" in \
        answer_table(_front(), bounds)
