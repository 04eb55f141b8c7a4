"""The hydraulic series actuator of the hybrid suspension (report section 3) and its position control.

By concept:

* :mod:`~hybridsusp_mj.hydraulics.params`: the parameter dataclasses (report Table 1).
* :mod:`~hybridsusp_mj.hydraulics.valve`: the valve flow law (eq. 4), written once.
* :mod:`~hybridsusp_mj.hydraulics.reference`: the 7-state model ``f(t, x, u, ...)`` and its stiff
  (Radau) reference integration, the yardstick of the other models.
* :mod:`~hybridsusp_mj.hydraulics.cylinder`: valve, tube and cylinder as a force element on the
  rig's series-actuator joint (rod mass, spring, friction and gravity are MuJoCo's).
* :mod:`~hybridsusp_mj.hydraulics.servo`: the linear model of the controlled actuator (eq. 14-15).
* :mod:`~hybridsusp_mj.hydraulics.position_control`: the position controller (compensation,
  feedforward, PI, low-pass) and the validation's P controller.

Every law and element update is one numba kernel; the classes own the kernels' record arrays
(parameters and state by name) and call the kernels on them, as the compiled run loop does.
"""

from hybridsusp_mj.hydraulics.cylinder import HydraulicCylinder
from hybridsusp_mj.hydraulics.params import HydraulicParams, LinearSpringLoad
from hybridsusp_mj.hydraulics.position_control import (
    ActuatorControlParams,
    ActuatorPositionController,
    PController,
    compensation_comparison,
    compensation_factor,
)
from hybridsusp_mj.hydraulics.reference import (
    STATE_NAMES,
    ReferenceResult,
    actuator_jacobian,
    actuator_rhs,
    equilibrium_state,
    simulate_reference,
)
from hybridsusp_mj.hydraulics.servo import ClosedLoopActuatorModel
from hybridsusp_mj.hydraulics.valve import valve_flow

__all__ = [
    "STATE_NAMES",
    "ActuatorControlParams",
    "ActuatorPositionController",
    "ClosedLoopActuatorModel",
    "HydraulicCylinder",
    "HydraulicParams",
    "LinearSpringLoad",
    "PController",
    "ReferenceResult",
    "actuator_jacobian",
    "actuator_rhs",
    "compensation_comparison",
    "compensation_factor",
    "equilibrium_state",
    "simulate_reference",
    "valve_flow",
]
