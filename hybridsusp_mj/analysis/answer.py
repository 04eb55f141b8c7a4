"""The comparison's answer: the rig's Pareto fronts (``hybridsusp front``) beside the linear
bounds of the same road (``hybridsusp bounds``), each relative to its own passive reference.

The rig and the linear quarter car do not share a passive point (the CVD is digressive and
asymmetric, the linear model's damper is its statistical linearisation), so the figure and the
table put every concept relative to its own passive: a_w in percent of passive's a_w against RMS
dynamic wheel load as a multiple of passive's. A concept's figure "at passive's wheel load and
travel" is its best held-out front point with wheel load and RMS travel no worse than passive's
on the same held-out samples. Its improvement's standard error comes from the per-sample
differences to passive (common random numbers: both ran on the same road samples), which is
much smaller than the standard error of either a_w.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from hybridsusp_mj.analysis.bounds_plot import within_travel
from hybridsusp_mj.atomic_files import save_figure

__all__ = ["BOUND_OF", "answer_table", "best_at_passive", "concept_table", "plot_answer", "same_road_spectrum"]

BOUND_OF = {
    "passive": ("cvd",),
    "semi_active": (),
    "slow_active": ("slow_active",),
    "hybrid": ("hybrid_bound", "hybrid_clipped"),
    "fully_active": ("active_ideal", "active_lag"),
}
"""The linear bounds (concepts of :func:`~hybridsusp_mj.analysis.bounds.linear_bounds`) that each
rig configuration is held against (passive: the CVD's fixed-current family, drawn only). A
semi-active damper has no linear bound of its own."""

COLOURS = {"passive": "black", "semi_active": "C4", "slow_active": "C2", "hybrid": "C3", "fully_active": "C1"}


def same_road_spectrum(a: str, b: str) -> bool:
    """Whether two ISO 8608 road specs have the same class and speed (seed and length aside)."""
    from hybridsusp_mj.linear.plants import parse_iso_road

    x, y = parse_iso_road(a), parse_iso_road(b)
    return (x.road_class, x.speed) == (y.road_class, y.speed)


def parse_road_title(spec: str) -> str:
    """``class C at 20 m/s`` of an ISO 8608 road spec."""
    from hybridsusp_mj.linear.plants import parse_iso_road

    road = parse_iso_road(spec)
    return f"class {road.road_class} at {road.speed:g} m/s"


def _passive(front: dict[str, Any]) -> dict[str, Any]:
    (point,) = [p for p in front["points"] if p["configuration"] == "passive"]
    return point


def _paired_improvement(point: dict[str, Any], passive: dict[str, Any]) -> tuple[float, float]:
    """Mean per-sample relative a_w change to passive (%) and its standard error (%)."""
    a = np.asarray(point["front"]["samples_body_acc_wk_rms"], float)
    p = np.asarray(passive["front"]["samples_body_acc_wk_rms"], float)
    if point["front"]["seeds"] != passive["front"]["seeds"]:
        raise ValueError("the point and passive ran on different road samples")
    change = 100.0 * (a / p - 1.0)
    return float(change.mean()), float(change.std(ddof=1) / math.sqrt(len(change)))


def best_at_passive(front: dict[str, Any], label: str) -> dict[str, Any] | None:
    """The study ``label``'s held-out front point with the lowest a_w among those whose RMS
    wheel load and travel are no worse than passive's and that keep the search's constraints on
    the held-out samples too (no time at the stops, the actuator off its ends, the force off its
    limit); None if it has none."""
    passive = _passive(front)
    admissible = [p for p in front["points"] if p["front"]["label"] == label
                  and p["wheel_load_ratio_rms"] <= passive["wheel_load_ratio_rms"]
                  and p["deflection_rms"] <= passive["deflection_rms"]
                  and all(v <= 0.0 for v in p["front"].get("constraints", {}).values())]
    return min(admissible, key=lambda p: p["body_acc_wk_rms"], default=None)


def concept_table(front: dict[str, Any], bounds: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """One row per study of ``front``: its best point at passive's wheel load and travel (None
    figures where it has none), the change to passive with its paired standard error, its mean
    power, and the linear bound's improvement at passive's wheel load and travel where ``bounds``
    (the same road's :func:`~hybridsusp_mj.analysis.bounds.linear_bounds`) is given."""
    passive = _passive(front)
    rows = []
    for label, study in front["studies"].items():
        point = passive if study["configuration"] == "passive" else best_at_passive(front, label)
        row: dict[str, Any] = {"label": label, "configuration": study["configuration"],
                               "controller": study["controller"], "evaluated": study["evaluated"],
                               "point": point}
        if point is not None:
            change, change_se = _paired_improvement(point, passive)
            row.update(body_acc_wk_rms=point["body_acc_wk_rms"], body_acc_wk_rms_se=point["body_acc_wk_rms_se"],
                       change_pct=change, change_se_pct=change_se, wheel_load_ratio_rms=point["wheel_load_ratio_rms"],
                       deflection_rms=point["deflection_rms"], mean_power_W=point["mean_power_W"],
                       controller_params=point["controller_params"])
        if bounds is not None and study["configuration"] != "passive":
            concepts = {name: bounds["concepts"][name] for name in BOUND_OF[study["configuration"]]
                        if name in bounds["concepts"] and bounds["concepts"][name]["body_acc_wk_improvement_pct"] is not None}
            # at the controllers' own control weight where the bounds give it, the bounds' own beside
            row["bounds_pct"] = {name: -c.get("body_acc_wk_improvement_controller_weight_pct")
                                 if c.get("body_acc_wk_improvement_controller_weight_pct") is not None
                                 else -c["body_acc_wk_improvement_pct"] for name, c in concepts.items()}
            row["bounds_kind"] = {name: c.get("kind", "bound") for name, c in concepts.items()}
            bracket = bounds.get("hybrid_bracket")
            if study["configuration"] == "hybrid" and bracket and bracket["achieved_pct"] is not None:
                row["bracket_pct"] = (-bracket["achieved_pct"], bracket["achieved_by"],
                                      None if bracket["bound_pct"] is None else -bracket["bound_pct"])
            row["bounds_low_weight_pct"] = {name: -c["body_acc_wk_improvement_pct"] for name, c in concepts.items()
                                            if c.get("body_acc_wk_improvement_controller_weight_pct") is not None}
        rows.append(row)
    return rows


def _number(value: float | None, form: str) -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, form)


def answer_table(front: dict[str, Any], bounds: dict[str, Any] | None = None) -> str:
    """:func:`concept_table` as a Markdown table (the README's)."""
    head = ("| configuration, controller | a_w (m/s^2) | vs passive | linear figure (kind) | wheel load (RMS) "
            "| travel (mm RMS) | power (W) |\n|---|---|---|---|---|---|---|")
    lines = [head]
    for row in concept_table(front, bounds):
        name = f"{row['configuration']}, {row['controller']}"
        low = row.get("bounds_low_weight_pct", {})
        bound = ", ".join(f"{v:+.1f} % ({k}, {row['bounds_kind'][k]}"
                          + (f"; {low[k]:+.1f} % at {bounds.get('control_weight', 1e-6):g})" if k in low else ")")
                          for k, v in row.get("bounds_pct", {}).items()) or "-"
        if "bracket_pct" in row:
            achieved, by, top = row["bracket_pct"]
            bound = f"bracket {achieved:+.1f} % ({by}, achieved) .. {_number(top, '+.1f')} % (bound); " + bound
        if row["point"] is None:
            lines.append(f"| {name} | no point at passive's wheel load and travel within the constraints ({row['evaluated']} evaluated) "
                         f"| - | {bound} | - | - | - |")
            continue
        change = "-" if row["configuration"] == "passive" else (
            f"{row['change_pct']:+.1f} ± {row['change_se_pct']:.1f} %")
        lines.append(f"| {name} | {row['body_acc_wk_rms']:.3f} ± {row['body_acc_wk_rms_se']:.3f} | {change} "
                     f"| {bound} | {100 * row['wheel_load_ratio_rms']:.1f} % | {1e3 * row['deflection_rms']:.2f} "
                     f"| {_number(row['mean_power_W'], '.3g')} |")
    return "\n".join(lines)


def plot_answer(front: dict[str, Any], bounds: dict[str, Any], path: Path | str) -> None:
    """a_w relative to passive (%) against RMS dynamic wheel load relative to passive: the rig's
    held-out fronts (markers, one standard error of the paired change) over the linear bounds
    (lines) of the same road, each relative to its own passive reference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not same_road_spectrum(front["road"], bounds["road"]):
        raise ValueError(f"the front is on {front['road']}, the bounds on {bounds['road']}")
    ref = bounds["reference"]
    passive = _passive(front)
    fig, ax = plt.subplots(figsize=(10.0, 8.2))
    drawn = set()
    lowest = -35.0
    for configuration, names in BOUND_OF.items():
        for name in names:
            if name in drawn or name not in bounds["concepts"]:
                continue
            drawn.add(name)
            concept = bounds["concepts"][name]
            points = [p for p in concept["front"] if name == "hybrid_clipped" or within_travel(p, ref)]
            if not points:
                continue
            style = {"ls": "--" if name in ("active_ideal", "hybrid_bound") else "-", "lw": 1.2, "alpha": 0.8}
            if name in ("cvd", "hybrid_clipped"):
                style.update(marker=".", ms=4)
            changes = [100 * (p["body_acc_wk_rms"] / ref["body_acc_wk_rms"] - 1) for p in points]
            lowest = min([lowest, *(c - 5.0 for c in changes if math.isfinite(c))])
            ax.plot([p["wheel_load_ratio_rms"] / ref["wheel_load_ratio_rms"] for p in points], changes,
                    color=COLOURS["passive" if name == "cvd" else configuration],
                    label=f"{concept['kind']}: {concept['description']}", **style)
    for label, study in front["studies"].items():
        if study["configuration"] == "passive":
            continue
        points = sorted((p for p in front["points"] if p["front"]["label"] == label),
                        key=lambda p: p["wheel_load_ratio_rms"])
        if not points:
            continue
        changes = [_paired_improvement(p, passive) for p in points]
        marker = "s" if study["controller"].endswith(("-lq", "-lqr")) else "^" if "adaptive" in study["controller"] else "o"
        ax.errorbar([p["wheel_load_ratio_rms"] / passive["wheel_load_ratio_rms"] for p in points],
                    [c for c, _ in changes], yerr=[se for _, se in changes], fmt=marker, ms=6, capsize=2,
                    color=COLOURS[study["configuration"]], mec="white", mew=0.6,
                    label=f"rig: {study['configuration']} ({study['controller']}), {len(points)} front "
                          f"point{'s' if len(points) > 1 else ''}")
    ax.plot([1.0], [0.0], "k*", ms=15, label="passive (each its own: rig CVD at 0.6 A, linearised CVD)", zorder=6)
    ax.axvline(1.0, color="0.6", lw=0.8)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlim(0.6, 1.8)
    ax.set_ylim(lowest, 40)
    ax.set_xlabel("RMS dynamic wheel load relative to passive's (1 = passive)")
    ax.set_ylabel("a_w change relative to passive (%)")
    road = parse_road_title(front["road"])
    ax.set_title(f"Does the hybrid come close to fully active? ISO 8608 {road}\n"
                 f"rig (markers): held-out fronts, {front['samples']} samples of {front['duration']:g} s; passive "
                 f"a_w {passive['body_acc_wk_rms']:.3f} m/s² at wheel load {100 * passive['wheel_load_ratio_rms']:.1f} %; "
                 f"bars: paired standard error\n"
                 f"linear bounds (lines) at RMS travel <= passive's; passive a_w {ref['body_acc_wk_rms']:.3f} m/s² "
                 f"at wheel load {100 * ref['wheel_load_ratio_rms']:.1f} %", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
