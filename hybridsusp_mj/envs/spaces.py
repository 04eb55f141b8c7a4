"""What the environment observes and commands: the controller's measurements (observation) and
the configuration's commands with their hardware limits (action), both float64 in SI units."""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from hybridsusp_mj.control import Commands, Measurements, RigDescription

__all__ = ["OBSERVATION", "observation_space", "observation", "measurements_of", "action_names", "action_space",
           "commands_of"]

INF = math.inf

OBSERVATION = (
    # name, unit, what
    ("body_acc", "m/s^2", "body accelerometer sample at the tick, without g"),
    ("wheel_acc", "m/s^2", "wheel accelerometer sample at the tick, without g"),
    ("wheel_travel", "m", "wheel travel from design height, positive in bump"),
    ("strut_vel", "m/s", "strut (damper) velocity, positive in extension"),
    ("actuator_pos", "m", "series actuator rod position"),
    ("cylinder_pressure", "Pa", "series cylinder pressure (the static one without a cylinder)"),
    ("damper_current_c", "A", "compression valve current, 0 .. damper_current_max"),
    ("damper_current_r", "A", "rebound valve current, 0 .. damper_current_max"),
    ("body_vel", "m/s", "body velocity estimate (the configured estimator)"),
    ("wheel_vel", "m/s", "wheel velocity estimate (the configured estimator)"),
)
"""The observation's entries, in order: :class:`~hybridsusp_mj.control.Measurements`, what a
controller plug-in is given (sensor noise and estimates included)."""


def observation_space(rig: RigDescription) -> spaces.Box:
    """Valve currents within their hardware range, everything else unbounded (a diverging or
    stop-hitting rig is not clipped)."""
    low = np.full(len(OBSERVATION), -INF)
    high = np.full(len(OBSERVATION), INF)
    low[6:8], high[6:8] = 0.0, rig.damper_current_max
    return spaces.Box(low, high, dtype=np.float64)


def observation(y: Measurements) -> np.ndarray:
    i_c, i_r = y.damper_currents
    return np.array((y.body_acc, y.wheel_acc, y.wheel_travel, y.strut_vel, y.actuator_pos, y.cylinder_pressure,
                     i_c, i_r, y.body_vel, y.wheel_vel))


def measurements_of(obs: np.ndarray) -> Measurements:
    """The :class:`Measurements` an observation holds (for a controller evaluated through the
    environment)."""
    v = obs.tolist()
    return Measurements(v[0], v[1], v[2], v[3], v[4], v[5], (v[6], v[7]), v[8], v[9])


def action_names(configuration: str) -> tuple[str, ...]:
    """The commands of a configuration's hardware, in the action's order."""
    return {
        "passive": (),
        "semi_active": ("damper_current_c", "damper_current_r"),
        "slow_active": ("actuator_reference",),
        "hybrid": ("damper_current_c", "damper_current_r", "actuator_reference"),
        "fully_active": ("active_force",),
    }[configuration]


def action_space(configuration: str, rig: RigDescription) -> spaces.Box:
    """Valve currents 0 .. damper_current_max (A), actuator reference 0 .. stroke (m), parallel
    force -limit .. limit (N); the passive configuration commands nothing (an empty box)."""
    limits = {"damper_current_c": (0.0, rig.damper_current_max), "damper_current_r": (0.0, rig.damper_current_max),
              "actuator_reference": (0.0, rig.actuator_stroke),
              "active_force": (-rig.active_force_limit, rig.active_force_limit)}
    names = action_names(configuration)
    low = np.array([limits[n][0] for n in names], dtype=np.float64)
    high = np.array([limits[n][1] for n in names], dtype=np.float64)
    return spaces.Box(low, high, dtype=np.float64)


def commands_of(configuration: str, a: list[float]) -> Commands:
    """The :class:`Commands` of an action's values already clipped to the action space."""
    if configuration == "semi_active":
        return Commands(damper_currents=(a[0], a[1]))
    if configuration == "slow_active":
        return Commands(actuator_reference=a[0])
    if configuration == "hybrid":
        return Commands(damper_currents=(a[0], a[1]), actuator_reference=a[2])
    if configuration == "fully_active":
        return Commands(active_force=a[0])
    return Commands()
