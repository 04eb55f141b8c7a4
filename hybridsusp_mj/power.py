"""Power on one basis for every concept: the supply model of the fully active actuator.

Each actuator's mechanical power is recorded in the run (``docs/power.md``): the series rod's
``A p_c dx_r`` (the cylinder's force on the rod times the stroke velocity), the parallel force's
``F_a v`` (times the strut velocity), the CVD's dissipated ``F_d v``. The series hydraulics'
supply power is its own model's, ``p_V max(q_v, 0)`` (the valve's flow from the constant-pressure
supply; flow to the tank is not credited). The rig's fully active actuator is an ideal force
with a lag and no supply; :class:`ActiveActuatorSupply` gives it one on the same footing: a
valve-controlled double-acting hydraulic cylinder on the series actuator's constant-pressure
supply, whatever the sign of its power drawing the flow ``A |v|`` into the chamber that grows,

    P_supply = p_s A |v|,   A = F_max / (p_s - p_T)

(the smallest cylinder that reaches the force limit with the whole pressure drop across it), so
its losses ``P_supply - F_a v >= (p_s A - |F_a|) |v| >= 0`` are the valve's throttling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hybridsusp_mj.hydraulics.params import HydraulicParams

__all__ = ["ActiveActuatorSupply"]


@dataclass(frozen=True)
class ActiveActuatorSupply:
    """A valve-controlled hydraulic cylinder for the fully active force on a constant-pressure
    supply (module docstring).

    Source: an assumption of this project (the report gives the fully active concept no
    hardware); the pressures are the series actuator's supply and tank (report Table 1), the
    force limit the rig's parallel force limit (``SuspensionSettings.active_force_limit``)."""

    supply_pressure: float = HydraulicParams().p_V
    """``p_s`` (Pa)."""
    tank_pressure: float = HydraulicParams().p_T
    """``p_T`` (Pa)."""
    force_limit: float = 4000.0
    """``F_max`` (N) the cylinder gives with the whole pressure drop across it."""

    def __post_init__(self) -> None:
        values = (self.supply_pressure, self.tank_pressure, self.force_limit)
        if not (all(math.isfinite(v) for v in values) and 0 <= self.tank_pressure < self.supply_pressure
                and self.force_limit > 0):
            raise ValueError(f"active actuator supply needs 0 <= p_T < p_s and F_max > 0, got {values}")

    @property
    def area(self) -> float:
        """Piston area ``A = F_max / (p_s - p_T)`` (m^2)."""
        return self.force_limit / (self.supply_pressure - self.tank_pressure)

    def supply_power(self, strut_vel: np.ndarray) -> np.ndarray:
        """``p_s A |v|`` (W) at the strut velocity ``v`` (m/s)."""
        return self.supply_pressure * self.area * np.abs(np.asarray(strut_vel, dtype=float))
