"""Continuously variable damper (report 2.2, 3.3): static map, its inverse, the lagged element.

* :mod:`~hybridsusp_mj.damper.params` - the curves, map and lag parameters, an inverse's result;
* :mod:`~hybridsusp_mj.damper.law` - the laws as numba kernels (the one implementation);
* :mod:`~hybridsusp_mj.damper.maps` - the map protocol and the parametric map;
* :mod:`~hybridsusp_mj.damper.table` - the tabulated map and its CSV format;
* :mod:`~hybridsusp_mj.damper.element` - the in-rig element.

Sign convention, used throughout: the strut velocity ``v > 0`` is extension (rebound), ``v < 0``
compression. The damper force ``F_d > 0`` resists extension, so a passive damper has
``F_d * v >= 0``. The compression valve current ``i_c`` acts for ``v < 0``, the rebound valve
current ``i_r`` for ``v > 0``; zero current is the hardest characteristic (the fail-safe), more
current is softer.
"""

from hybridsusp_mj.damper.element import ContinuouslyVariableDamper
from hybridsusp_mj.damper.maps import DamperMap, ParametricDamperMap
from hybridsusp_mj.damper.params import (
    DamperCommand,
    DamperDynamicsParams,
    DamperMapParams,
    DigressiveCurve,
)
from hybridsusp_mj.damper.table import TabulatedDamperMap

__all__ = [
    "ContinuouslyVariableDamper",
    "DamperCommand",
    "DamperDynamicsParams",
    "DamperMap",
    "DamperMapParams",
    "DigressiveCurve",
    "ParametricDamperMap",
    "TabulatedDamperMap",
]
