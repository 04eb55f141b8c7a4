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

__all__ = ["BUILTIN_PARAMS", "BUILTIN_STATE", "MAX_FILTER_ORDER", "fill_rig"]

MAX_FILTER_ORDER = 6
"""Most states of the W_k filter an LQR carries (:func:`~hybridsusp_mj.controllers.lqr.wk_state_space`)."""

BUILTIN_PARAMS = np.dtype([
    # the rig (RigDescription), at the wheel unless said
    ("transmission_ratio", "f8"),
    ("spring_rate", "f8"),  # primary spring rate at the strut, wheel_rate / i^2 (N/m)
    ("actuator_operating_point", "f8"),
    ("actuator_stroke", "f8"),
    ("travel_rebound_limit", "f8"),  # wheel travel at the rebound stop (m, < 0)
    ("travel_bump_limit", "f8"),  # wheel travel at the bump stop (m, > 0)
    ("sprung_mass", "f8"),
    ("unsprung_mass", "f8"),
    ("tire_stiffness", "f8"),
    ("static_wheel_load", "f8"),
    ("control_period", "f8"),
    # skyhook family
    ("c_sky", "f8"),
    ("c_ground", "f8"),
    ("k_comp", "f8"),
    ("margin", "f8"),
    ("c_sky_damper", "f8"),
    ("c_ground_comfort", "f8"),
    ("travel_threshold", "f8"),
    ("load_threshold", "f8"),
    # LQR: state feedback on [stroke, body velocity, tire deflection, wheel velocity, W_k filter]
    ("filter_order", "i8"),
    ("gain", "f8", (4 + MAX_FILTER_ORDER,)),
    ("filter_transition", "f8", (MAX_FILTER_ORDER, MAX_FILTER_ORDER)),
    ("filter_input", "f8", (MAX_FILTER_ORDER,)),
    ("split_decay", "f8"),  # HybridLQR: exp(-2 pi f_split T) of the actuator/damper split
], align=True)

BUILTIN_STATE = np.dtype([
    ("safety", "f8"),  # HybridSkyhook's comfort (0) to safety (1) blend
    ("low_force", "f8"),  # HybridLQR's low-passed wheel force (N)
    ("filter", "f8", (MAX_FILTER_ORDER,)),  # the LQR's W_k filter states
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
