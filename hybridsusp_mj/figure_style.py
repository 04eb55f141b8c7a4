"""One look for every figure: a colour per suspension concept, a marker per controller (named as
the command line names them, :func:`hybridsusp_mj.control.controller_label`), and labels placed so
that they do not overlap.

A reader who has learnt that the hybrid is red and the hybrid skyhook a diamond in one figure
reads every other figure the same way.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = [
    "CONCEPT_COLOURS",
    "CONTROLLER_MARKERS",
    "concept_colour",
    "controller_marker",
    "label_points",
]

CONCEPT_COLOURS = {
    "passive": "#222222",
    "semi_active": "#9467bd",
    "slow_active": "#2ca02c",
    "hybrid": "#d62728",
    "fully_active": "#ff7f0e",
}
"""Colour of each configuration of the report's Fig. 1 (passive near black, the hybrid red), the
answer figure's (:data:`hybridsusp_mj.analysis.answer.COLOURS`) in matplotlib's own hex."""

CONTROLLER_MARKERS = {
    "passive": "o",
    "skyhook": "s",
    "groundhook": "p",
    "actuator-skyhook": "^",
    "hybrid-skyhook": "D",
    "active-skyhook": "v",
    "active-lqr": "P",
    "slow-active-lq": "X",
    "hybrid-lq": "*",
    "hybrid-adaptive": "h",
}
"""Marker of each built-in controller, by its command-line name."""

OTHER_COLOUR = "#8c564b"
OTHER_MARKER = "d"


def concept_colour(configuration: str) -> str:
    """The configuration's colour (one for any configuration not of the report's five)."""
    return CONCEPT_COLOURS.get(configuration, OTHER_COLOUR)


def controller_marker(controller: str) -> str:
    """The controller's marker (one for any plug-in)."""
    return CONTROLLER_MARKERS.get(controller, OTHER_MARKER)


def label_points(ax, points: Sequence[tuple[float, float, str]], fontsize: float = 8.0,
                 min_gap: float = 0.045) -> None:
    """Write each ``(x, y, text)`` label to the right of its point, moved apart vertically so that
    no two are closer than ``min_gap`` of the axes' height, with a thin line back to the point
    when a label had to move."""
    if not points:
        return
    to_axes = ax.transData + ax.transAxes.inverted()
    placed = sorted(((*to_axes.transform((x, y)), text, (x, y)) for x, y, text in points), key=lambda p: p[1])
    heights: list[float] = []
    for _, ya, _, _ in placed:
        heights.append(ya if not heights else max(ya, heights[-1] + min_gap))
    overshoot = heights[-1] - 0.97
    if overshoot > 0:  # pushed off the top: shift the stack down, keeping the gaps
        heights = [h - overshoot for h in heights]
        for k in range(len(heights) - 2, -1, -1):
            heights[k] = min(heights[k], heights[k + 1] - min_gap)
    for (xa, ya, text, xy), h in zip(placed, heights):
        moved = abs(h - ya) > 1e-3
        ax.annotate(text, xy=xy, xytext=(xa + 0.02, h), textcoords="axes fraction", fontsize=fontsize,
                    va="center", ha="left",
                    arrowprops=dict(arrowstyle="-", lw=0.5, color="0.5", shrinkA=0, shrinkB=3) if moved else None)
