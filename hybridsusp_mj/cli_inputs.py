"""Inputs the command line reads and checks before any computation: ``--set NAME=VALUE``, the
``--fronts`` file of ``bounds`` (a front.json of the road, every figure finite) and the folder
of an output file (there, a folder, writable)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

__all__ = ["parse_setting", "read_front", "check_output_file"]


def parse_setting(item: str) -> tuple[str, float | None]:
    """``NAME=VALUE`` of ``--set`` (``none`` for None)."""
    name, sep, text = item.partition("=")
    if not sep or not name:
        raise ValueError(f"--set {item!r}: expected NAME=VALUE, e.g. spring_rate=90000")
    if text.lower() == "none":
        return name, None
    try:
        return name, float(text)
    except ValueError:
        raise ValueError(f"--set {item!r}: {text!r} is not a number") from None


def check_output_file(option: str, path: Path, suffix: str) -> None:
    """ValueError unless ``path`` ends in ``suffix`` and its folder exists, is a folder and is
    writable (checked before the work that leads to it)."""
    if path.suffix.lower() != suffix:
        raise ValueError(f"{option} {path} must end in {suffix}")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"{option} {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {path}: the folder {folder} is not writable")
    if path.is_dir():
        raise ValueError(f"{option} {path} is a folder")


def _first_non_finite(value: Any, where: str) -> str | None:
    """Where in ``value`` (nested dicts and lists) the first non-finite number is, or None."""
    if isinstance(value, float) and not math.isfinite(value):
        return f"{where} is {value}"
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, list):
        items = ((str(k), v) for k, v in enumerate(value))
    else:
        return None
    for key, item in items:
        found = _first_non_finite(item, f"{where}.{key}" if where else str(key))
        if found is not None:
            return found
    return None


def read_front(path: Path, road: str) -> dict:
    """A front.json of ``road`` whose points' figures are all finite (one clear error if not)."""
    from hybridsusp_mj.analysis.answer import same_road_spectrum
    from hybridsusp_mj.safe_read import ReadError, read_text

    try:
        front = json.loads(read_text(path, "--fronts"))
    except ReadError as exc:
        raise ValueError(f"--fronts {path}: cannot read it ({exc.reason})") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"--fronts {path}: not JSON ({exc.msg}, line {exc.lineno})") from None
    if not (isinstance(front, dict) and isinstance(front.get("points"), list) and "studies" in front
            and all(isinstance(p, dict) for p in front["points"])
            and any(p.get("configuration") == "passive" for p in front["points"])):
        raise ValueError(f"--fronts {path}: not a front.json of hybridsusp front (no passive point and studies)")
    on = front.get("road")
    if not (isinstance(on, str) and on.startswith("iso") and same_road_spectrum(on, road)):
        raise ValueError(f"--fronts {path} is on road {front.get('road')!r}, the bounds on {road!r} (give --road)")
    for k, point in enumerate(front["points"]):
        bad = _first_non_finite(point, "")
        if bad is not None:
            raise ValueError(f"--fronts {path}: point {k} ({point.get('configuration')}): {bad}, not a number")
    return front
