"""Figures people look at: kinematics curves and time histories (matplotlib, Agg backend)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_kinematics", "plot_time_histories"]


def plot_kinematics(kin, out: Path) -> None:
    """Transmission ratio, wheel rate and camber over wheel travel."""
    s = np.array(kin.wheel_travel_m) * 1e3
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
    axes[0].plot(s, kin.transmission_ratio)
    axes[0].set_ylabel("transmission ratio i = -dL/ds (-)")
    axes[1].plot(s, np.array(kin.wheel_rate_N_per_m) / 1e3)
    axes[1].set_ylabel("wheel rate (kN/m)")
    axes[2].plot(s, kin.camber_deg)
    axes[2].set_ylabel("camber change (deg)")
    for ax in axes:
        ax.set_xlabel("wheel travel, bump + (mm)")
        ax.grid(True, alpha=0.3)
    fig.suptitle("hybrid_corner kinematics (actuator at its operating point)")
    fig.savefig(out, dpi=110)
    plt.close(fig)


TIME_SIGNALS = (
    ("road", 1e3, "ram (mm)"),
    ("body_acc", 1.0, "body acc (m/s^2)"),
    ("tire_force", 1e-3, "tire force (kN)"),
    ("wheel_travel", 1e3, "wheel travel (mm)"),
    ("actuator_pos", 1e3, "actuator x_r (mm)"),
)


def plot_time_histories(recordings: Mapping[str, object], out: Path) -> None:
    """Road, body acceleration, tire force, wheel travel and actuator position, one line per run."""
    fig, axes = plt.subplots(len(TIME_SIGNALS), 1, figsize=(10, 9), sharex=True, constrained_layout=True)
    for label, rec in recordings.items():
        for ax, (name, scale, ylabel) in zip(axes, TIME_SIGNALS):
            if name in rec.signals:
                ax.plot(rec.time, rec[name] * scale, label=label, lw=0.8)
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.savefig(out, dpi=100)
    plt.close(fig)
