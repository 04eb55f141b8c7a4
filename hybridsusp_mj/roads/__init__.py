"""Road-ram inputs: vertical displacement of the ram plate against time (m, s).

Every road is a frozen dataclass with vectorised ``displacement(t)`` and ``velocity(t)``. Closed
forms give exact derivatives; generated and measured profiles are stored as splines and their
velocity is the derivative of the same interpolant, so integrating ``velocity`` reproduces
``displacement``. ``describe()`` returns a JSON-ready dict holding a ``spec`` string that
:func:`parse_road_spec` turns back into an equal road, so a scenario can be stored and replayed.

Modules: ``base`` (the interface, the fade-in), ``profiles`` (deterministic kinds), ``spectral``
(white noise, PSD), ``iso8608`` (ISO 8608 roads), ``measured`` (CSV profiles), ``registry`` (the
kinds by spec name, each with its grammar; the spec parser; ``road_spec_help()`` lists them).
"""

# ruff: noqa: I001 - the kinds register in import order, the order their help lists them in
from hybridsusp_mj.roads.base import FadeIn, Road
from hybridsusp_mj.roads.profiles import (
    CosineBump,
    Pothole,
    Sine,
    SineSweep,
    Step,
    StepSequence,
    ZeroRoad,
)
from hybridsusp_mj.roads.spectral import BandLimitedWhiteNoise, road_psd
from hybridsusp_mj.roads.iso8608 import (
    ISO8608_BAND,
    ISO8608_CLASSES,
    ISO8608_N0,
    ISO8608_WAVINESS,
    IsoRoad,
    iso8608_class_bounds,
    iso8608_psd,
)
from hybridsusp_mj.roads.measured import ProfileRoad
from hybridsusp_mj.roads.registry import ROAD_KINDS, parse_road_spec, road_spec_help

__all__ = [
    "Road",
    "FadeIn",
    "ZeroRoad",
    "Step",
    "StepSequence",
    "CosineBump",
    "Pothole",
    "Sine",
    "SineSweep",
    "BandLimitedWhiteNoise",
    "IsoRoad",
    "ProfileRoad",
    "ISO8608_N0",
    "ISO8608_WAVINESS",
    "ISO8608_BAND",
    "ISO8608_CLASSES",
    "iso8608_psd",
    "iso8608_class_bounds",
    "road_psd",
    "ROAD_KINDS",
    "parse_road_spec",
    "road_spec_help",
]
