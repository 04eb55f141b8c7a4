"""Force elements: Python-side models that act on one joint of the rig each physics step.

The simulator steps MuJoCo as ``mj_step1`` -> force elements -> ``mj_step2`` (no global
``mjcb_*`` callbacks), so every simulator instance owns its elements and several simulations can
run in one process.

A stiff force computed in Python is invisible to MuJoCo's implicit integrator and would make an
explicit coupling unstable (the hydraulic column near ``x_r = 0``, the hardest damper setting).
Each element therefore linearises its force in the joint velocity over the coming step and hands
MuJoCo two numbers::

    generalized force on the joint during the step  =  force - damping * qvel_next

The simulator writes ``force`` into the ``ctrl`` of the MuJoCo force actuator on that joint and
``-damping`` (N s/m, damping >= 0) into its affine bias ``biasprm[2]``; ``implicitfast``
differentiates the actuator force in velocity and so integrates the damping implicitly, in the
same ``mj_step2`` that applies the force. After ``mj_step2`` the element is told the new joint
position and velocity and commits its internal states consistently with them (an
implicit-Euler coupling).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

__all__ = ["StepForce", "JointForceElement"]


@dataclass(frozen=True)
class StepForce:
    """Force an element applies over one physics step: ``force - damping * qvel_next``."""

    force: float
    """Generalized force on the joint (N for a slide joint), the actuator's ``ctrl``."""
    damping: float = 0.0
    """Extra viscous coefficient (N s/m, >= 0) MuJoCo integrates implicitly for this step."""


@runtime_checkable
class JointForceElement(Protocol):
    """Protocol of a Python force element acting on one joint of the rig."""

    joint: str
    """Name of the MJCF joint the element acts on."""

    def prepare(self, t: float, h: float, q: float, qd: float) -> StepForce:
        """Linearised force for the step from ``t`` to ``t + h`` given joint position/velocity."""

    def commit(self, t: float, h: float, q: float, qd: float) -> None:
        """Advance the element's internal states to ``t + h`` with the new joint state."""

    def signals(self) -> dict[str, float]:
        """Named internal signals (SI units) at the last committed time, for logging."""

    def get_state(self) -> tuple[float, ...]:
        """Internal states, for checkpoints."""

    def set_state(self, state: tuple[float, ...]) -> None:
        """Restore internal states saved by :meth:`get_state`."""
