"""The simulator's health: the limits past which a run has diverged, the error that says when,
where and why, and the checks that find the culprit.

The run loop checks the whole state cheaply every control period
(:func:`hybridsusp_mj.compiled.loop.closure_violation` and the finite sums there); when that
fails, :meth:`HealthChecks.check_health` names what failed. :class:`HealthChecks` is a mixin of
:class:`hybridsusp_mj.simulator.Simulator`.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from hybridsusp_mj.compiled import loop
from hybridsusp_mj.recording import Recording

__all__ = ["EQUALITY_VIOLATION_LIMIT", "KINETIC_ENERGY_LIMIT", "INSTABILITY_WARNINGS", "SimulationDiverged",
           "HealthChecks"]

EQUALITY_VIOLATION_LIMIT = 1e-3
"""Loop-closure violation (m) beyond which a run is stopped as diverged."""

KINETIC_ENERGY_LIMIT = 5e4
"""Kinetic energy (J) of the rig without the prescribed ram beyond which a run is stopped as
diverged: the 500 kg body at 14 m/s, about ten times what the roughest road and the hardest
drop put in (a few kJ); a numerically exploding state passes it within a few steps."""

INSTABILITY_WARNINGS = tuple(int(w) for w in (
    mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADCTRL))
"""MuJoCo warnings that mean the state blew up (MuJoCo then resets the data)."""



class SimulationDiverged(RuntimeError):
    """Raised when the state stops being finite or physical; the message says when and where.

    ``time`` (s), ``element`` (joint, element or quantity) and ``values`` say what failed;
    ``recording`` holds the signals recorded up to the failure (set by :meth:`Simulator.run`).
    """

    def __init__(self, message: str, *, time: float = math.nan, element: str = "",
                 values: Any = None, recording: Recording | None = None) -> None:
        super().__init__(message)
        self.time = time
        self.element = element
        self.values = values
        self.recording = recording



class HealthChecks:
    """Health methods of the simulator (see the module docstring)."""

    # -- health ------------------------------------------------------------------------------
    def _instability_warnings(self) -> tuple[int, ...]:
        w = self.data.warning.number
        return tuple(int(w[i]) for i in INSTABILITY_WARNINGS)

    def kinetic_energy(self) -> float:
        """Kinetic energy (J) of the rig without the prescribed ram, from MuJoCo's last
        ``mj_energyVel`` (at the start of the last step, with the ram at its prescribed
        velocity)."""
        v = self._ram_v
        return float(self.data.energy[1]) - 0.5 * self._ram_mass * v * v

    def equality_violation(self) -> float:
        """Largest loop-closure position error (m) of the active equalities at the last
        ``mj_step1`` (the formula every control period's check uses)."""
        return float(loop.closure_violation(self.data.site_xpos, self._engine_config[1], self.data.eq_active,
                                            self._lock, self._loop_state[0]["lock_violation"]))

    def check_health(self) -> None:
        """Raise :class:`SimulationDiverged` if the state is not finite or a loop opens."""
        d = self.data
        t = float(d.time)
        counts = self._instability_warnings()
        if counts != self._warnings0:
            new = [i for i, a, b in zip(INSTABILITY_WARNINGS, counts, self._warnings0) if a != b]
            names = [mujoco.mjtWarning(i).name for i in new]
            where = ", ".join(f"{n} ({self._warning_subject(i)})" for n, i in zip(names, new))
            t = self.step_count * self._h  # MuJoCo's reset set data.time back to 0
            raise SimulationDiverged(
                f"t={t:.4f} s: MuJoCo reported {where}: a non-finite or huge value; MuJoCo reset "
                f"the state",
                time=t, element="MuJoCo", values=dict(zip(names, counts)),
            )
        for name, values in (("qpos", d.qpos), ("qvel", d.qvel), ("qacc", d.qacc)):
            if not np.all(np.isfinite(values)):
                bad = int(np.flatnonzero(~np.isfinite(values))[0])
                joint = self._dof_joint(bad)
                raise SimulationDiverged(
                    f"t={t:.4f} s: {name} of joint {joint!r} is {values[bad]} "
                    f"({name} = {np.array2string(values, precision=4)})",
                    time=t, element=joint, values={name: values.copy()},
                )
        for element, *_ in self._element_slots:
            name = f"{type(element).__name__} on joint {element.joint!r}"
            state = element.get_state()
            if not all(math.isfinite(v) for v in state):
                raise SimulationDiverged(
                    f"t={t:.4f} s: {name} state is not finite: {state}",
                    time=t, element=name, values={"state": state},
                )
            for key, value in element.signals().items():
                if not math.isfinite(value):
                    raise SimulationDiverged(
                        f"t={t:.4f} s: {name} signal {key!r} is {value}",
                        time=t, element=name, values={key: value},
                    )
        violation = self.equality_violation()
        if violation > EQUALITY_VIOLATION_LIMIT:
            raise SimulationDiverged(
                f"t={t:.4f} s: loop-closure violation {violation * 1e3:.2f} mm exceeds "
                f"{EQUALITY_VIOLATION_LIMIT * 1e3:.1f} mm (step too large or forces too stiff)",
                time=t, element="equality constraints", values={"violation": violation},
            )
        kin = self.kinetic_energy()
        if not kin <= KINETIC_ENERGY_LIMIT:
            fastest = int(np.argmax(np.abs(np.delete(d.qvel, self._ram_dof))))
            fastest += fastest >= self._ram_dof
            joint = self._dof_joint(fastest)
            raise SimulationDiverged(
                f"t={t:.4f} s: kinetic energy {kin:.4g} J exceeds {KINETIC_ENERGY_LIMIT:.4g} J "
                f"(energy growth; fastest joint {joint!r} at {d.qvel[fastest]:.4g})",
                time=t, element=joint, values={"kinetic_energy": kin, "qvel": d.qvel.copy()},
            )

    def _warning_subject(self, warning: int) -> str:
        """What an instability warning's ``lastinfo`` points at: a joint (qpos, qvel, qacc
        index) or an actuator (ctrl index)."""
        info = int(self.data.warning[warning].lastinfo)
        m = self.model
        if warning == int(mujoco.mjtWarning.mjWARN_BADCTRL):
            return f"actuator {m.actuator(info).name!r}" if 0 <= info < m.nu else f"ctrl #{info}"
        if warning == int(mujoco.mjtWarning.mjWARN_BADQPOS):
            joints = [j for j in range(m.njnt) if m.jnt_qposadr[j] <= info]
            return f"joint {m.joint(max(joints, key=lambda j: m.jnt_qposadr[j])).name!r}" if joints else f"qpos #{info}"
        return f"joint {self._dof_joint(info)!r}"

    def _dof_joint(self, index: int) -> str:
        if index >= self.model.nv:
            return f"#{index}"
        return self.model.joint(self.model.dof_jntid[index]).name

    def _bad_force(self, element, t: float, f: float, damping: float, qadr: int, dadr: int) -> None:
        qpos, qvel = self.data.qpos, self.data.qvel
        name = f"{type(element).__name__} on joint {element.joint!r}"
        raise SimulationDiverged(
            f"t={t:.4f} s: {name} returned force {f} N, damping {damping} N s/m "
            f"at q={qpos.item(qadr):.6g}, qd={qvel.item(dadr):.6g}",
            time=float(t), element=name, values={"force": f, "damping": damping},
        )

