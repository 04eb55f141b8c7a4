"""Plot of the linear bounds: a_w against RMS dynamic wheel load, one front per concept."""

from __future__ import annotations

import math
from pathlib import Path

from hybridsusp_mj.atomic_files import save_figure

__all__ = ["plot_bounds", "within_travel"]


def within_travel(point: dict, reference: dict) -> bool:
    """Whether a front point's dynamic travel is no more than the reference's: the LQ fronts meet
    it by construction (their travel roots are stepped to the feasible side), so only a passive
    family's points with more travel fail."""
    return point["deflection_rms"] <= reference["deflection_rms"]


def plot_bounds(result: dict, path: Path) -> None:
    """a_w against RMS dynamic wheel load: one front per concept, the passive reference marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ref = result["reference"]
    car = result["quarter_car"]
    fig, ax = plt.subplots(figsize=(11, 5.2))
    for name, concept in result["concepts"].items():
        front = concept["front"]
        feasible = [p for p in front if within_travel(p, ref) or name == "hybrid_clipped"]  # at its own travel
        style = {"passive": dict(color="0.45"), "cvd": dict(marker="o", ms=4, color="0.1"),
                 "active_ideal": dict(color="C0", lw=3), "active_lag": dict(color="C1"),
                 "slow_active": dict(color="C2"), "hybrid_bound": dict(color="C3", ls="--"),
                 "hybrid_clipped": dict(color="C3", marker="s", ms=5, ls="-", lw=1)}[name]
        if len(feasible) < len(front):  # a passive family: the part with more travel dotted
            ax.plot([100 * p["wheel_load_ratio_rms"] for p in front], [p["body_acc_wk_rms"] for p in front],
                    **{**style, "ls": ":", "lw": 1.0})
        if feasible:
            ax.plot([100 * p["wheel_load_ratio_rms"] for p in feasible], [p["body_acc_wk_rms"] for p in feasible],
                    label=f"{concept['kind']}: {concept['description']}", **style)
    ax.plot([100 * ref["wheel_load_ratio_rms"]], [ref["body_acc_wk_rms"]], "k*", ms=14,
            label=f"passive: CVD at {result['passive_current_A']:g} A (RMS travel {1e3 * ref['deflection_rms']:.1f} mm)")
    ax.set_xlabel("RMS dynamic wheel load / static load (%)")
    ax.set_ylabel("W_k-weighted RMS body acceleration a_w (m/s$^2$)")
    ax.set_title(
        f"Linear covariance bounds, road {result['road']} as white road velocity\n"
        f"quarter car of the rig: {car['sprung_mass']:.0f} kg / {car['unsprung_mass']:.1f} kg, wheel rate "
        f"{car['wheel_rate'] / 1e3:.1f} kN/m, tire {car['tire_stiffness'] / 1e3:.0f} kN/m\n"
        "fronts at RMS travel <= passive's (dotted: more travel)", fontsize=9)
    xr = 100 * ref["wheel_load_ratio_rms"]
    ax.set_xlim(0.5 * xr, 1.8 * xr)
    # down to the lowest front (the hybrid's free-force bound leans on the rod's reaction)
    lowest = min((p["body_acc_wk_rms"] for c in result["concepts"].values() for p in c["front"]
                  if math.isfinite(p["body_acc_wk_rms"])), default=ref["body_acc_wk_rms"])
    ax.set_ylim(min(0.6 * ref["body_acc_wk_rms"], 0.9 * lowest), 1.6 * ref["body_acc_wk_rms"])
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
