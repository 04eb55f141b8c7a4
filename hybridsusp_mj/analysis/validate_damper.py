"""Validation report of the damper model: the report's Fig. 6, 13 and 14 analogues plus checks.

Writes PNG figures and returns JSON-able numbers: forces at the assumed operating points,
passivity on a dense grid, the inverse's round-trip error, tabulated-vs-parametric error and the
time constants measured from simulated step responses next to the given ones.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hybridsusp_mj.atomic_files import save_figure  # noqa: E402
from hybridsusp_mj.damper import (  # noqa: E402
    ContinuouslyVariableDamper,
    DamperDynamicsParams,
    DamperMap,
    ParametricDamperMap,
    TabulatedDamperMap,
)

__all__ = ["run_damper_validation"]

_H = 5e-4  # physics step of the rig (s)
_SPEEDS = np.concatenate([np.geomspace(0.005, 0.2, 20, endpoint=False), np.linspace(0.2, 1.5, 20)])
_CURRENTS = np.linspace(0.0, 1.6, 17)
_LEVEL = 1.0 - math.exp(-1.0)


def _crossing_time(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First time ``y`` reaches ``level``, linearly interpolated between samples."""
    k = int(np.argmax(y >= level))
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (level - y[k - 1]) / (y[k] - y[k - 1]) * (t[k] - t[k - 1]))


def _step_responses(m: DamperMap, dyn: DamperDynamicsParams, n: int) -> dict[str, np.ndarray]:
    """Current step 0 -> i_max at rest; velocity step 0 -> 0.5 m/s at 0 A; current step then."""
    t = _H * np.arange(n + 1)
    cur = ContinuouslyVariableDamper(m, dyn)
    cur.set_command(m.i_max, m.i_max)
    vel = ContinuouslyVariableDamper(m, dyn)
    both = ContinuouslyVariableDamper(m, dyn)
    both.set_state((0.0, 0.0, float(m.force(0.5, 0.0, 0.0)), 0.5, m.i_max, m.i_max))
    out = {"t": t, "i_r": [0.0], "F_vel": [0.0], "F_cur": [both.signals()["F_d"]]}
    for k in range(n):
        for element, v, key in ((cur, 0.0, None), (vel, 0.5, "F_vel"), (both, 0.5, "F_cur")):
            element.prepare(t[k], _H, 0.0, v)
            element.commit(t[k], _H, 0.0, v)
            if key:
                out[key].append(element.signals()["F_d"])
        out["i_r"].append(cur.signals()["i_r"])
    return {k: np.asarray(v) for k, v in out.items()}


def _round_trip(m: DamperMap, v: np.ndarray, i: np.ndarray) -> dict[str, float]:
    f = m.force(v, i, i)
    cmd = m.inverse(f, v)
    err = np.abs(m.force(v, cmd.i_c, cmd.i_r) - f)
    rel = err / np.maximum(np.abs(f), 1.0)
    moving = np.abs(v) >= 0.01
    di = np.abs(np.where(v > 0, cmd.i_r, cmd.i_c) - i)[moving]
    return {
        "max_abs_N": float(err.max()),
        "rms_abs_N": float(np.sqrt(np.mean(err**2))),
        "max_rel": float(rel.max()),
        "rms_rel": float(np.sqrt(np.mean(rel**2))),
        "max_current_error_A_for_abs_v_ge_0p01": float(di.max()),
        "saturated_points": int(np.count_nonzero(cmd.saturated)),
    }


def run_damper_validation(outdir: Path) -> dict:
    """Write the damper figures into ``outdir`` and return the validation numbers."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    par = ParametricDamperMap()
    tab = TabulatedDamperMap.sample(par, _SPEEDS, _CURRENTS)
    tab.to_csv(outdir / "damper_map.csv")
    dyn = DamperDynamicsParams()
    maps: dict[str, DamperMap] = {"parametric": par, "tabulated": tab}

    # Fig. 6 analogue: force-velocity curves per current
    v = np.linspace(-1.2, 1.2, 961)
    fig, ax = plt.subplots(figsize=(7, 5))
    for i in np.linspace(0.0, par.i_max, 9):
        ax.plot(v, par.force(v, i, i) / 1e3, label=f"{i:.1f} A")
    ax.axhline(0, color="0.6", lw=0.5)
    ax.axvline(0, color="0.6", lw=0.5)
    ax.set(xlabel="strut velocity v (m/s), > 0 rebound", ylabel="damper force F_ds (kN)",
           title="Damper characteristics (assumed map), i_c for v<0, i_r for v>0")
    ax.legend(title="valve current", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, outdir / "damper_force_velocity.png", dpi=120)
    plt.close(fig)

    # Fig. 13 analogue: surface force(v, current)
    vs, cs = np.meshgrid(np.linspace(-1.2, 1.2, 121), np.linspace(0.0, par.i_max, 33))
    fig = plt.figure(figsize=(7, 5.5))
    ax3 = fig.add_subplot(projection="3d")
    ax3.plot_surface(vs, cs, par.force(vs, cs, cs) / 1e3, cmap="viridis", linewidth=0)
    ax3.view_init(elev=25, azim=-125)
    ax3.set(xlabel="v (m/s)", ylabel="valve current (A)", zlabel="F_ds (kN)",
            title="Static damper map F_ds(v, i)")
    fig.tight_layout()
    save_figure(fig, outdir / "damper_surface.png", dpi=120)
    plt.close(fig)

    # Fig. 14 analogue: step responses with 63 % marks
    n = round(0.1 / _H)
    s = _step_responses(par, dyn, n)
    t = s["t"]
    i_norm = s["i_r"] / par.i_max
    f_s = float(par.force(0.5, 0.0, 0.0))
    f_norm = s["F_vel"] / f_s
    t_el = _crossing_time(t, i_norm, _LEVEL)
    t_mech = _crossing_time(t, f_norm, _LEVEL)
    f_soft = float(par.force(0.5, par.i_max, par.i_max))
    c_norm = (f_s - s["F_cur"]) / (f_s - f_soft)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(t * 1e3, i_norm, label="valve current i_r / i_max (command step 0 -> 1.6 A)")
    ax.plot(t * 1e3, f_norm, label="F_d / F_ds, velocity step 0 -> 0.5 m/s at 0 A")
    ax.plot(t * 1e3, c_norm, label="force change, current step 0 -> 1.6 A at 0.5 m/s")
    ax.axhline(_LEVEL, color="0.5", ls=":", lw=1)
    for tc, name, dy in ((t_el, "T_el", -30), (t_mech, "T_mech", 10)):
        ax.axvline(tc * 1e3, color="0.5", ls="--", lw=1)
        ax.annotate(f"{name} = {tc * 1e3:.2f} ms", (tc * 1e3, _LEVEL), xytext=(5, dy),
                    textcoords="offset points", fontsize=8)
    ax.set(xlabel="time (ms)", ylabel="normalised response (-)",
           title=f"Damper step responses (h = {_H * 1e3:.1f} ms), 63 % marks")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, outdir / "damper_step_response.png", dpi=120)
    plt.close(fig)

    # inverse round trip over a (v, i) grid
    vg, ig = np.meshgrid(np.concatenate([-np.geomspace(2, 1e-3, 100), np.geomspace(1e-3, 2, 100)]),
                         np.linspace(0.0, par.i_max, 81))
    round_trip = {name: _round_trip(m, vg, ig) for name, m in maps.items()}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=True, layout="constrained")
    for ax, (name, m) in zip(axes, maps.items()):
        f = m.force(vg, ig, ig)
        cmd = m.inverse(f, vg)
        err = np.abs(m.force(vg, cmd.i_c, cmd.i_r) - f)
        im = ax.pcolormesh(vg, ig, np.log10(np.maximum(err, 1e-16)), shading="auto",
                           vmin=-16, vmax=-8)
        ax.set_xscale("symlog", linthresh=1e-3, linscale=0.5)
        ax.set_xticks([-1, -1e-2, 0, 1e-2, 1], labels=["-1", "-0.01", "0", "0.01", "1"])
        ax.set(xlabel="strut velocity v (m/s), symmetric log scale", title=f"{name} map")
    axes[0].set_ylabel("valve current (A)")
    fig.colorbar(im, ax=axes, label="log10 |F(inverse(F)) - F| (N)")
    fig.suptitle("Damper inverse map round trip: force error of the current found for each (v, i)")
    save_figure(fig, outdir / "damper_inverse_error.png", dpi=120)
    plt.close(fig)

    # passivity on a dense grid, both valves varied independently
    vp, icp, irp = np.meshgrid(np.linspace(-3, 3, 1201), np.linspace(0, par.i_max, 33),
                               np.linspace(0, par.i_max, 9))
    passivity = {name: int(np.count_nonzero(m.force(vp, icp, irp) * vp < 0))
                 for name, m in maps.items()}

    vd, idd = np.meshgrid(np.linspace(-1.6, 1.6, 641), np.linspace(0.0, par.i_max, 161))
    dev = np.abs(tab.force(vd, idd, idd) - par.force(vd, idd, idd))
    hard = np.maximum(np.abs(par.force(vd, 0.0, 0.0)), 1.0)

    return {
        "force_at_0p5_mps_N": {
            "rebound_hard_0A": float(par.force(0.5, 0.0, 0.0)),
            "rebound_soft_1p6A": float(par.force(0.5, 0.0, par.i_max)),
            "compression_hard_0A": float(par.force(-0.5, 0.0, 0.0)),
            "compression_soft_1p6A": float(par.force(-0.5, par.i_max, 0.0)),
        },
        "passivity_violations": {**passivity, "points_per_map": int(vp.size)},
        "inverse_round_trip": {**round_trip, "points": int(vg.size)},
        "tabulated_vs_parametric": {
            "grid": f"{len(_SPEEDS)} speeds x {len(_CURRENTS)} currents per direction",
            "max_abs_N": float(dev.max()),
            "max_rel_to_hard_force": float((dev / hard).max()),
        },
        "time_constants_s": {
            "h": _H,
            "T_el_given": dyn.T_el,
            "T_el_measured": t_el,
            "T_mech_given": dyn.T_mech,
            "T_mech_measured": t_mech,
        },
        "figures": sorted(p.name for p in outdir.glob("damper_*.png")),
    }


if __name__ == "__main__":
    print(json.dumps(run_damper_validation(Path(sys.argv[1] if len(sys.argv) > 1 else "out")),
                     indent=2))
