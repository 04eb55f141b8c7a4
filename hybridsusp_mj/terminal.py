"""What the commands show on a terminal: progress bars (tqdm, on stderr and only when it is a
terminal), numbers with significant digits, and a run's headline metrics."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping

__all__ = ["RESOLUTION", "demo_table", "headline_metrics", "progress_counter", "progress_fraction", "significant"]


def _showing(quiet: bool) -> bool:
    return not quiet and sys.stderr.isatty()


def progress_fraction(label: str, quiet: bool = False) -> Callable[[float], None] | None:
    """A bar for work reported as the fraction done (0..1), with elapsed and remaining time;
    None off a terminal or with ``quiet``. The bar closes at 1."""
    if not _showing(quiet):
        return None
    from tqdm import tqdm

    bar = tqdm(total=1000, desc=label, unit="", file=sys.stderr, leave=True,
               bar_format="{desc:<12} {percentage:5.1f}% |{bar}| {elapsed}<{remaining}")

    def show(fraction: float) -> None:
        bar.update(round(1000 * min(max(fraction, 0.0), 1.0)) - bar.n)
        if fraction >= 1.0:
            bar.close()

    return show


def progress_counter(label: str, total: int, unit: str, quiet: bool = False) -> Callable[[int], None] | None:
    """A bar over ``total`` items (``unit``) showing items per second and the time left, for a
    callback given the index of the item just done; None off a terminal or with ``quiet``."""
    if not _showing(quiet):
        return None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=label, unit=unit, file=sys.stderr, leave=True)

    def show(index: int) -> None:
        bar.update(index + 1 - bar.n)
        if index + 1 >= total:
            bar.close()

    return show


def significant(value: float | None, digits: int = 3, resolution: float | None = None) -> str:
    """``value`` with ``digits`` significant digits (0.45 W stays 0.45, not 0); '-' for None.

    ``resolution`` is the smallest step the quantity is read to: a value below half of it prints
    as zero at that step (a locked actuator's 7e-05 mm of stroke is ``0.00`` at 0.01 mm).
    """
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if resolution is not None and abs(value) < resolution / 2:
        return f"{0.0:.{max(0, -math.floor(math.log10(resolution)))}f}"
    return f"{value:.0f}" if abs(value) >= 10 ** digits else f"{value:.{digits}g}"


RESOLUTION = {"m/s^2": 1e-4, "% static": 0.01, "mm": 0.01, "% of time": 0.01, "W": 0.01}
"""The smallest step each unit the commands print is read to (see :func:`significant`)."""


HEADLINE_METRICS = (
    ("body_acc_wk_rms", "body acc W_k RMS (a_w)", "m/s^2", 1.0),
    ("body_acc_rms", "body acc RMS", "m/s^2", 1.0),
    ("wheel_load_ratio_rms", "dyn. wheel load RMS", "% static", 100.0),
    ("deflection_rms", "dynamic travel RMS", "mm", 1e3),
    ("deflection_mean", "travel mean offset", "mm", 1e3),
    ("deflection_peak", "wheel travel peak", "mm", 1e3),
    ("lift_off_share", "wheel lift-off", "% of time", 100.0),
    ("actuator_stroke_used", "actuator stroke used", "mm", 1e3),
    ("supply_mean_power", "supply power", "W", 1.0),
    ("hydraulic_mean_power", "series supply power", "W", 1.0),
    ("active_supply_mean_power", "active supply power", "W", 1.0),
    ("rod_mean_power", "rod power (positive)", "W", 1.0),
    ("rod_net_power", "rod power (net)", "W", 1.0),
    ("active_mean_power", "active power (positive)", "W", 1.0),
    ("active_net_power", "active power (net)", "W", 1.0),
    ("damper_mean_power", "damper dissipation", "W", 1.0),
)
"""Metric key, label, unit shown and scale to it: what ``run`` prints."""


def headline_metrics(metrics: Mapping[str, float]) -> str:
    """The headline metrics present in ``metrics``, one per line with its unit."""
    return "\n".join(f"{label:<26} {significant(metrics[key] * scale, resolution=RESOLUTION.get(unit)):>10} {unit}"
                     for key, label, unit, scale in HEADLINE_METRICS if key in metrics)


DEMO_METRICS = tuple(next(m for m in HEADLINE_METRICS if m[0] == key) for key in (
    "body_acc_wk_rms", "wheel_load_ratio_rms", "deflection_rms", "body_acc_rms", "actuator_stroke_used",
    "hydraulic_mean_power"))
"""The rows of the demo's table: comfort beside the wheel load and travel it costs, then the rest
of ``run``'s headline metrics without the peak and lift-off."""


def demo_table(hybrid: Mapping[str, float], passive: Mapping[str, float]) -> str:
    """The demo's table: each metric of both runs and the hybrid's change to passive, and why a_w
    alone does not rank them."""
    lines = [f"{'metric':<32} {'unit':<9} {'hybrid':>10} {'passive':>10} {'change':>8}"]
    for key, label, unit, scale in DEMO_METRICS:
        row = [hybrid.get(key), passive.get(key)]
        cells = [f"{significant(v * scale if v is not None else None, resolution=RESOLUTION.get(unit)):>10}"
                 for v in row]
        shown = None not in row and row[1] * scale >= RESOLUTION.get(unit, 0.0) > 0
        change = f"{100 * (row[0] / row[1] - 1):+.0f} %" if shown else "-"
        lines.append(f"{label:<32} {unit:<9} {cells[0]} {cells[1]} {change:>8}")
    lines += ["Each default controller trades wheel load for comfort, so a_w alone does not rank them;",
              "the concepts at equal wheel load and travel: README.md, 'The answer' (docs/comparison.md)."]
    return "\n".join(lines)
