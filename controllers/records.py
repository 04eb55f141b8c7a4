"""The records the built-in controllers' kernels run on.

One parameter record type (:data:`BUILTIN_PARAMS`) and one state record type
(:data:`BUILTIN_STATE`) serve every built-in controller, so that the compiled run loop takes any
of them with one signature; each controller fills the fields it uses and leaves the rest zero.
The rig's values come from the :class:`~hybridsusp_mj.control.RigDescription` (:func:`fill_rig`),
the gains from the controller's own fields, both when it is reset.
"""

from __future__ import annotations

import numpy as np

from hybridsusp_mj.control import RigDescription
from hybridsusp_mj.damper.law import ELEMENT, MAP, STATE

__all__ = ["BUILTIN_PARAMS", "BUILTIN_STATE", "MAX_MODEL_ORDER", "MAX_GAIN_SETS", "DAMPER_RANGE_POINTS", "fill_rig"]

MAX_MODEL_ORDER = 14
"""Most states an LQ controller runs itself (:mod:`hybridsusp_mj.controllers.lqr`): the W_k
filter's 8, the series actuator's identified loop's 5 (:mod:`hybridsusp_mj.linear.actuator`) and
the force actuator's lag state."""
MAX_GAIN_SETS = 5
"""Most LQ gain sets of a scheduled controller (``hybrid-adaptive``'s bank)."""
DAMPER_RANGE_POINTS = 161
"""Strut speeds at which a clipped-optimal controller tabulates the CVD's feasible forces."""

BUILTIN_PARAMS = np.dtype([
    # the rig (RigDescription), at the wheel unless said
    ("transmission_ratio", "f8"),
    ("spring_rate", "f8"),  # primary spring rate at the strut as wheel_rate / i^2 (N/m)
    ("actuator_operating_point", "f8"),
    ("actuator_stroke", "f8"),
    ("travel_rebound_limit", "f8"),  # wheel travel at the rebound stop (m, < 0)
    ("travel_bump_limit", "f8"),  # wheel travel at the bump stop (m, > 0)
    ("sprung_mass", "f8"),
    ("unsprung_mass", "f8"),
    ("tire_stiffness", "f8"),
    ("static_wheel_load", "f8"),
    ("control_period", "f8"),
    ("active_force_limit", "f8"),  # at the strut (N)
    ("passive_current", "f8"),  # both valves' current of the passive setting (A)
    # skyhook family
    ("c_sky", "f8"),
    ("c_ground", "f8"),
    ("k_comp", "f8"),
    ("margin", "f8"),
    ("c_sky_damper", "f8"),
    ("c_ground_comfort", "f8"),
    ("travel_threshold", "f8"),
    ("load_threshold", "f8"),
    ("passive_share", "f8"),  # semi-active: share of the way from the law's currents to passive's
    # LQ family: each command a linear function of the state [wheel travel, body velocity, tire
    # compression, wheel velocity, model states]; the model states advanced by the controller
    ("model_order", "i8"),
    ("model_transition", "f8", (MAX_MODEL_ORDER, MAX_MODEL_ORDER)),
    ("model_acc_input", "f8", (MAX_MODEL_ORDER,)),  # per measured body acceleration
    ("model_command_input", "f8", (MAX_MODEL_ORDER, 2)),  # per command as the rig applies it
    ("gain_sets", "i8"),
    ("feedback", "f8", (MAX_GAIN_SETS, 2, 4 + MAX_MODEL_ORDER)),  # -K: [set, input, state]
    ("release_rate", "f8"),  # hybrid-adaptive: per control period, of its schedule's fall
    # clipped-optimal damper: the linearised strut damping and the CVD's feasible forces
    ("damper_slope", "f8"),  # N s/m at the strut
    ("damper_range_speed", "f8", (DAMPER_RANGE_POINTS,)),  # strut extension speeds (m/s), rising
    ("damper_range_low", "f8", (DAMPER_RANGE_POINTS,)),  # lowest damper force there (N)
    ("damper_range_high", "f8", (DAMPER_RANGE_POINTS,)),  # highest damper force there (N)
    # damper-force observer (controllers/damper_observer.py): the CVD's map and lags, the scale of
    # the force it reads, and the model state it sets
    ("damper_observer", "?"),
    ("observer_force_state", "i8"),
    ("observer_map_scale", "f8"),
    ("damper_law", MAP),
    ("damper_element", ELEMENT),
], align=True)

BUILTIN_STATE = np.dtype([
    ("safety", "f8"),  # comfort (0) to safety (1): HybridSkyhook's blend, HybridAdaptive's schedule
    ("model", "f8", (MAX_MODEL_ORDER,)),  # the LQ controllers' model states
    ("damper", STATE),  # the damper-force observer's copy of the CVD element's state
], align=True)


def fill_rig(params: np.ndarray, rig: RigDescription) -> None:
    """The rig's fields of a :data:`BUILTIN_PARAMS` record from its description."""
    p = params[0]
    i = rig.transmission_ratio
    p["transmission_ratio"] = i
    p["spring_rate"] = rig.wheel_rate / i**2
    p["actuator_operating_point"] = rig.actuator_operating_point
    p["actuator_stroke"] = rig.actuator_stroke
    p["travel_rebound_limit"], p["travel_bump_limit"] = rig.travel_limits
    p["sprung_mass"] = rig.sprung_mass
    p["unsprung_mass"] = rig.unsprung_mass
    p["tire_stiffness"] = rig.tire_stiffness
    p["static_wheel_load"] = rig.static_wheel_load
    p["control_period"] = rig.control_period
    p["active_force_limit"] = rig.active_force_limit
    p["passive_current"] = rig.passive_current
