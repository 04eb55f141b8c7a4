"""Figures people look at: kinematics curves, time histories, ISO road spectra (matplotlib, Agg
backend)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from hybridsusp_mj.atomic_files import save_figure  # noqa: E402
from hybridsusp_mj.figure_style import concept_colour  # noqa: E402
from hybridsusp_mj.roads import (  # noqa: E402
    ISO8608_BAND,
    ISO8608_N0,
    ISO8608_WAVINESS,
    IsoRoad,
    iso8608_class_bounds,
    iso8608_psd,
    road_psd,
)

__all__ = ["plot_kinematics", "plot_time_histories", "plot_iso_road_psd"]


def plot_kinematics(kin, out: Path) -> None:
    """Transmission ratio, wheel rate, strut length and camber over wheel travel, in the units of
    ``hybridsusp kinematics``'s table."""
    s = np.array(kin.wheel_travel_m) * 1e3
    curves = ((kin.transmission_ratio, 1.0, "transmission ratio i = -dL/ds (-)"),
              (kin.wheel_rate_N_per_m, 1e-3, "wheel rate (N/mm)"),
              (kin.strut_length_m, 1e3, "strut length (mm)"),
              (kin.camber_deg, 1.0, "camber change (deg)"))
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.6), constrained_layout=True)
    for ax, (values, scale, label) in zip(axes, curves):
        ax.plot(s, np.array(values) * scale, color=concept_colour("hybrid"))
        ax.set_ylabel(label)
        ax.set_xlabel("wheel travel, bump + (mm)")
        ax.grid(True, alpha=0.3)
    fig.suptitle("hybrid_corner kinematics (actuator at its operating point)")
    save_figure(fig, out, dpi=110)
    plt.close(fig)


TIME_SIGNALS = (
    # signal, scale to the unit shown, label, smallest span shown (so a flat signal looks flat)
    ("road", 1e3, "ram (mm)", 2.0),
    ("body_acc", 1.0, "body acc (m/s$^2$)", 0.5),
    ("tire_force", 1e-3, "tire force (kN)", 0.2),
    ("wheel_travel", 1e3, "wheel travel (mm)", 2.0),
    ("actuator_pos", 1e3, "actuator $x_r$ (mm)", 2.0),
)


def plot_time_histories(recordings: Mapping[str, object], out: Path, title: str = "") -> None:
    """Road, body acceleration, tire force, wheel travel and actuator position, one line per run
    (keyed by its scene, coloured by its concept); ``title`` names the scenario."""
    fig, axes = plt.subplots(len(TIME_SIGNALS), 1, figsize=(10, 9), sharex=True, constrained_layout=True)
    for ax, (name, scale, ylabel, span) in zip(axes, TIME_SIGNALS):
        shown = [rec[name] * scale for rec in recordings.values() if name in rec.signals]
        for label, rec in recordings.items():
            if name in rec.signals:
                ax.plot(rec.time, rec[name] * scale, label=label, lw=0.8, color=concept_colour(label))
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.ticklabel_format(axis="y", useOffset=False)
        if shown:
            lo, hi = min(float(np.min(v)) for v in shown), max(float(np.max(v)) for v in shown)
            if hi - lo < span:
                ax.set_ylim(0.5 * (lo + hi) - span, 0.5 * (lo + hi) + span)
    if len(recordings) > 1:
        axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    if title:
        fig.suptitle(title, fontsize=10)
    save_figure(fig, out, dpi=100)
    plt.close(fig)


def plot_iso_road_psd(road: IsoRoad, t_end: float | None = None, fs: float | None = None, ax=None):
    """Plot the generated road's spatial PSD Gd(n) against its ISO 8608 class band; returns the axes.

    Sampling defaults: the road's duration, 8 samples per shortest wavelength. Without ``ax`` a
    new matplotlib Figure is made (no pyplot state).
    """
    n_lo, n_hi = ISO8608_BAND
    fs = 8.0 * n_hi * road.speed if fs is None else fs
    t_end = road.duration if t_end is None else t_end
    nperseg = min(int(t_end * fs), int(8 * fs / (n_lo * road.speed)))  # 8 periods of n_lo
    f, p = road_psd(road, t_end, fs, nperseg=nperseg)
    n, gd = f[1:] / road.speed, p[1:] * road.speed
    if ax is None:
        ax = Figure(figsize=(6.0, 4.0)).add_subplot()
    lower, upper = iso8608_class_bounds(road.road_class)
    band = np.geomspace(n_lo, n_hi, 50)
    shape = (band / ISO8608_N0) ** -ISO8608_WAVINESS
    ax.fill_between(band, lower * shape, upper * shape, alpha=0.25,
                    label=f"class {road.road_class} band")
    ax.loglog(band, iso8608_psd(band, road.road_class), "k--", label="class mean Gd(n0) (n/n0)^-2")
    ax.loglog(n, gd, lw=0.8, label=f"generated, seed {road.seed}")
    ax.set(xlim=(0.5 * n_lo, 2 * n_hi), xlabel="spatial frequency n (cycles/m)",
           ylabel="Gd(n) (m^3)", title=f"ISO 8608 class {road.road_class} at {road.speed:g} m/s")
    ax.legend(loc="lower center", fontsize=8)  # under the falling spectrum, where it shows no data
    return ax
