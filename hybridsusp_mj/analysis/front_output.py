"""What ``hybridsusp front`` writes: ``front.json`` (every configuration's front on one road,
passive first), ``front.csv`` (one row per point) and ``front.png`` (a_w against RMS dynamic wheel
load, held-out figures with their standard errors, passive marked), and the table it prints."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

from hybridsusp_mj.atomic_files import atomic_paths, make_folder, save_figure
from hybridsusp_mj.figure_style import concept_colour, controller_marker
from hybridsusp_mj.versions import stack_versions

__all__ = ["write_front", "front_table", "CSV_COLUMNS"]

CSV_COLUMNS = ("configuration", "controller", "body_acc_wk_rms", "body_acc_wk_rms_se", "body_acc_rms",
               "wheel_load_ratio_rms", "wheel_load_ratio_rms_se", "deflection_rms", "deflection_mean", "mean_power_W",
               "rod_mean_power", "active_mean_power", "damper_mean_power",
               "search_body_acc_wk_rms", "search_wheel_load_ratio_rms", "trial", "controller_params")
"""Columns of ``front.csv``: the held-out figures (SI units; ratios in 1), the same candidate's
figures on the search samples, its trial number and its parameters as JSON."""


def _row(point: dict[str, Any]) -> dict[str, Any]:
    row = {k: point[k] for k in CSV_COLUMNS if k in point}
    row["search_body_acc_wk_rms"] = point["front"]["search"]["body_acc_wk_rms"]
    row["search_wheel_load_ratio_rms"] = point["front"]["search"]["wheel_load_ratio_rms"]
    row["trial"] = point["front"]["trial"]
    row["controller_params"] = json.dumps(point["controller_params"], sort_keys=True)
    return row


def _labels(result: dict[str, Any]) -> list[str]:
    return list(dict.fromkeys(p["front"]["label"] for p in result["points"]))


def plot_front(result: dict[str, Any], path: Path) -> None:
    """a_w (m/s^2) against RMS dynamic wheel load (% of static), one line per configuration and
    controller, error bars of one standard error, passive as a star."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 6.0))
    for label in _labels(result):
        points = sorted((p for p in result["points"] if p["front"]["label"] == label),
                        key=lambda p: p["wheel_load_ratio_rms"])
        x = [100 * p["wheel_load_ratio_rms"] for p in points]
        y = [p["body_acc_wk_rms"] for p in points]
        if points[0]["configuration"] == "passive":
            ax.errorbar(x, y, xerr=[100 * p["wheel_load_ratio_rms_se"] for p in points],
                        yerr=[p["body_acc_wk_rms_se"] for p in points], fmt="*", color="black",
                        markersize=16, capsize=3, label="passive (reference)", zorder=5)
            continue
        ax.errorbar(x, y, xerr=[100 * p["wheel_load_ratio_rms_se"] for p in points],
                    yerr=[p["body_acc_wk_rms_se"] for p in points], fmt="-",
                    marker=controller_marker(points[0]["controller"]),
                    color=concept_colour(points[0]["configuration"]), markersize=6, capsize=2,
                    label=f"{points[0]['configuration']} ({points[0]['controller']}, {len(points)} "
                          f"point{'s' if len(points) > 1 else ''})")
    ax.set_xlabel("RMS dynamic wheel load (% of the static wheel load)")
    ax.set_ylabel("W_k-weighted RMS body acceleration a_w (m/s²)")
    studies = result["studies"].values()
    empty = [f"{s['configuration']} ({s['controller']}, {s['evaluated']} evaluated)" for s in studies
             if s["front"] - s["failed_held_out"] == 0]
    if empty:
        ax.text(0.01, 0.01, "no feasible candidate: " + ", ".join(empty), transform=ax.transAxes, fontsize=8,
                color="firebrick", va="bottom")
    road = result["road"].split(",seed=")[0].split(",duration=")[0]  # each sample has its own seed and length
    seeds, held = result["seeds"], result["held_out_seeds"]
    ax.set_title(f"Pareto fronts on the rig, road {road}: {result['samples']} samples of {result['duration']:g} s\n"
                 f"searched on seeds {seeds[0]}..{seeds[-1]}, shown held out on seeds {held[0]}..{held[-1]}; "
                 f"bars: one standard error", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def write_front(result: dict[str, Any], folder: Path | str, name: str = "front") -> dict[str, Path]:
    """``NAME.json``, ``NAME.csv`` and ``NAME.png`` in ``folder``; returns their paths."""
    folder = make_folder(folder)
    paths = {"json": folder / f"{name}.json", "csv": folder / f"{name}.csv", "png": folder / f"{name}.png"}
    with atomic_paths() as stage:  # the three land together: a failed write leaves the old set
        published = {**result, "versions": stack_versions()}
        stage(paths["json"]).write_text(json.dumps(published, indent=1) + "\n", encoding="utf-8")
        with open(stage(paths["csv"]), "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=CSV_COLUMNS)
            writer.writeheader()
            writer.writerows(_row(p) for p in result["points"])
        plot_front(result, stage(paths["png"]))
    return paths


def _number(value: float, scale: float = 1.0) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value * scale:.4g}"


def front_table(result: dict[str, Any]) -> str:
    """The points, one line each: held-out a_w and wheel load with standard errors, dynamic travel
    and its mean offset, power."""
    lines = [f"road {result['road']}: {result['samples']} samples of {result['duration']:g} s, "
             f"held-out seeds {result['held_out_seeds'][0]}..{result['held_out_seeds'][-1]}",
             f"{'configuration':<28} {'a_w m/s^2':>17} {'wheel load %':>15} {'travel mm':>10} {'mean mm':>8} "
             f"{'power W':>9}"]
    for p in result["points"]:
        a_w = f"{_number(p['body_acc_wk_rms'])} ± {_number(p['body_acc_wk_rms_se'])}"
        load = f"{_number(p['wheel_load_ratio_rms'], 100)} ± {_number(p['wheel_load_ratio_rms_se'], 100)}"
        lines.append(f"{p['front']['label']:<28} {a_w:>17} {load:>15} {_number(p['deflection_rms'], 1e3):>10} "
                     f"{_number(p.get('deflection_mean'), 1e3):>8} {_number(p['mean_power_W']):>9}")
    for label, s in result["studies"].items():
        lines.append(f"{label}: {s['evaluated']} evaluated, {s['feasible']} feasible, {s['failed']} failed, "
                     f"{s['front']} on the front")
    return "\n".join(lines)
