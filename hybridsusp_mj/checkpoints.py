"""Checkpoints of a simulator: everything a fresh simulator of the same scenario needs to carry on
a run exactly (:class:`Checkpoints` is a mixin of :class:`hybridsusp_mj.simulator.Simulator`)."""

from __future__ import annotations

import copy
from typing import Any

import mujoco
import numpy as np

__all__ = ["CHECKPOINT_STATE", "Checkpoints"]

CHECKPOINT_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
"""What a checkpoint takes with ``mj_getState``: ``mjSTATE_FULLPHYSICS`` (time, qpos, qvel, act,
history, plugin and plastic state) plus the solver warm start (without it a resumed run differs
at the 1e-12 level), ctrl, eq_active and the applied forces."""


class Checkpoints:
    """Checkpoint methods of the simulator (see the module docstring)."""

    def get_checkpoint(self) -> dict[str, Any]:
        """Everything a fresh simulator of the same scenario needs to continue this run exactly:
        MuJoCo's full physics state, the model/data fields the simulator mutates, the sensor
        values and derived data of the last step, the elements' and the controller's states."""
        m, d = self.model, self.data
        spec = CHECKPOINT_STATE
        physics = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, physics, spec)
        self.check_health()
        suspension = None
        if self.suspension is not None:
            suspension = copy.deepcopy(self.suspension.get_state())
        return {
            "step_count": self.step_count,
            "physics": physics,
            "ctrl": d.ctrl.copy(),
            "eq_active": d.eq_active.copy(),
            "qacc": d.qacc.copy(),
            "sensordata": d.sensordata.copy(),
            "energy": d.energy.copy(),
            "biasprm": m.actuator_biasprm[self._element_actuators, 2].copy(),
            "eq_data": m.eq_data[self._lock].copy(),
            "elements": [tuple(e.get_state()) for e in self.elements],
            "suspension": suspension,
            "road_buf": copy.deepcopy(self._road_buf),
            "loop_state": self._loop_state.copy(),
            "row": (float(d.time), self.measurements()),
            "ledger": self.energy_ledger.copy() if self.energy_ledger is not None else None,
        }

    def set_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Restore a :meth:`get_checkpoint` of a simulator built from the same scenario (also
        after a run that stopped inside a step)."""
        m, d = self.model, self.data
        spec = CHECKPOINT_STATE
        physics = np.asarray(checkpoint["physics"], dtype=float)
        if physics.size != mujoco.mj_stateSize(m, spec):
            raise ValueError("checkpoint was taken from a different model")
        mujoco.mj_setState(m, d, physics, spec)
        d.ctrl[:] = checkpoint["ctrl"]
        d.eq_active[:] = checkpoint["eq_active"]
        d.qacc[:] = checkpoint["qacc"]
        d.sensordata[:] = checkpoint["sensordata"]
        d.energy[:] = checkpoint["energy"]
        m.actuator_biasprm[self._element_actuators, 2] = checkpoint["biasprm"]
        m.eq_data[self._lock] = checkpoint["eq_data"]
        if len(checkpoint["elements"]) != len(self.elements):
            raise ValueError("checkpoint has a different number of force elements")
        for element, state in zip(self.elements, checkpoint["elements"]):
            element.set_state(state)
        if (checkpoint["suspension"] is None) != (self.suspension is None):
            raise ValueError("checkpoint is from a simulator with a different suspension")
        if self.suspension is not None:
            self.suspension.set_state(copy.deepcopy(checkpoint["suspension"]))
        self.step_count = int(checkpoint["step_count"])
        self._road_buf = copy.deepcopy(checkpoint["road_buf"])
        self._loop_state[:] = checkpoint["loop_state"]
        if checkpoint.get("ledger") is not None:
            self.energy_ledger = checkpoint["ledger"].copy()
        self._stopped_mid_step = ""
        self._step_plan = None
        t, row = checkpoint["row"]
        self._pending_row = (self.step_count, t, dict(row))

