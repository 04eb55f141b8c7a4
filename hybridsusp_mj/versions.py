"""The software stack a result was made with, recorded in every published JSON (fronts,
comparisons, bounds) so that a figure can be traced to, and remade with, the exact versions
(``constraints/published.txt``, docs/reproducing.md)."""

from __future__ import annotations

import platform
from importlib.metadata import PackageNotFoundError, version

__all__ = ["STACK", "stack_versions"]

STACK = ("hybridsusp-mj", "mujoco", "numpy", "scipy", "numba", "control", "optuna", "matplotlib")
"""The distributions whose versions a result records (besides Python)."""


def stack_versions() -> dict[str, str]:
    """``{"python": "3.11.2", "mujoco": "3.3.7", ...}``; a distribution that is not installed
    reads ``"not installed"``."""
    found = {"python": platform.python_version()}
    for name in STACK:
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            found[name] = "not installed"
    return found
