"""Figures of an identification in the style of the report's validation figures (its Figs. 9
and 14): measured against simulated, the residuals, and the parameters' confidence."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hybridsusp_mj.identification.fit import FitResult  # noqa: E402

__all__ = ["plot_confidence", "plot_fit"]


def plot_fit(path: Path, time: np.ndarray, channels: list[tuple[str, float, np.ndarray, np.ndarray]],
             fit_mask: np.ndarray, holdout_mask: np.ndarray, title: str) -> None:
    """Per channel ``(label with unit, display factor, measured, simulated)``: measurement (grey)
    and simulation (black) over time, then the residuals; the held-out part shaded."""
    fig, axes = plt.subplots(2 * len(channels), 1, sharex=True, figsize=(9, 2.2 + 2.3 * len(channels)),
                             gridspec_kw={"height_ratios": [2, 1] * len(channels)})
    held = np.nonzero(holdout_mask)[0]
    for i, (label, factor, measured, simulated) in enumerate(channels):
        ax, axr = axes[2 * i], axes[2 * i + 1]
        sim = np.where(fit_mask | holdout_mask, simulated, np.nan) * factor
        ax.plot(time, measured * factor, color="0.6", lw=0.8, label="measured")
        ax.plot(time, sim, "k", lw=0.8, label="simulated (identified)")
        axr.plot(time, sim - measured * factor, "C3", lw=0.6)
        axr.axhline(0.0, color="0.5", lw=0.6)
        ax.set_ylabel(label)
        unit = label.rpartition("(")[2].rstrip(")") if "(" in label else ""
        axr.set_ylabel(f"residual ({unit})" if unit else "residual")
        for a in (ax, axr):
            if held.size:
                a.axvspan(time[held[0]], time[held[-1]], color="C0", alpha=0.08, lw=0)
            a.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    if held.size:
        axes[0].text(time[held[0]], axes[0].get_ylim()[1], " held out", va="top", fontsize=8, color="C0")
    axes[-1].set_xlabel("t (s)")
    axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_confidence(path: Path, fit: FitResult, truth: dict[str, float] | None = None) -> None:
    """Each parameter as its change from the start value (%) with its 2-sigma interval; refused
    ones at 0 in grey (kept at the start); ``truth`` (synthetic data) as red marks."""
    names = list(fit.parameters)
    fig, ax = plt.subplots(figsize=(7, 0.9 + 0.45 * len(names)))
    for k, name in enumerate(names):
        start = fit.parameters[name].start
        norm = start / 100.0 if start != 0 else 0.01
        if name in fit.names:
            i = fit.names.index(name)
            ax.errorbar(fit.values[i] / norm - 100.0, k, xerr=2 * fit.se[i] / abs(norm), fmt="ko", capsize=3, ms=4)
        else:
            ax.plot(0.0, k, "o", color="0.7", ms=6)
            ax.text(0.0, k + 0.25, "not identified", fontsize=7, color="0.4", ha="center")
        if truth and name in truth:
            ax.plot(truth[name] / norm - 100.0, k, "r|", ms=14, mew=2)
    ax.axvline(0.0, color="0.6", lw=0.8, ls=":")
    ax.set_yticks(range(len(names)), names)
    ax.set_ylim(-0.7, len(names) - 0.3)
    ax.set_xlabel("change from the start value (%); black: fitted +- 2 sigma" + (", red: true" if truth else ""))
    ax.set_title("Identified parameters and their confidence", fontsize=9)
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
