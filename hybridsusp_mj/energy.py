"""Energy accounting of the rig: stored energies, sampled powers, and the exact per-step
energy ledger that closes the balance (work in = dissipation + change of stored energy).

:class:`EnergyAccounting` is a mixin of :class:`hybridsusp_mj.simulator.Simulator`: it reads the
simulator's model, data and ids, and the step loop calls :meth:`EnergyAccounting._ledger_step`
when a ledger is running.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from hybridsusp_mj.rig import GRAVITY

_EQUALITY = int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)

__all__ = ["LEDGER_WORK", "LEDGER_DISSIPATION", "LEDGER_STORED", "EnergyLedger", "EnergyAccounting"]

LEDGER_WORK = ("W_ram", "W_cylinder", "W_active", "W_support", "W_servo")
"""Work (J) put into the rig by the ram, the cylinder, the active force, the parallel strut
support and the actuator servo (lock constraint), accumulated by :class:`EnergyLedger`."""

LEDGER_DISSIPATION = ("D_damper", "D_tire", "D_joints", "D_constraints", "D_integrator")
"""Energy (J) dissipated by the damper, the tire damping, the joint damping (rod friction and
pivots; an element's implicit damping is part of its own force), the soft constraints (loop
closures, joint limits; energy a limit holds while penetrated counts here too) and the
integrator itself (``D_integrator``: semi-implicit Euler's numerical dissipation, negative where
it creates energy; see :meth:`Simulator.energy_balance`)."""

LEDGER_STORED = ("E_kin", "E_grav", "E_spring", "E_tire")
"""Stored energies (J) of the rig without the ram: kinetic, gravity, primary spring outside its
dead band, tire spring while compressed."""


@dataclass
class EnergyLedger:
    """Work terms accumulated exactly per physics step (``Simulator(record_energy=True)`` or
    :meth:`Simulator.start_energy_ledger`).

    Each term is the work of a generalized force over the displacement MuJoCo integrated,
    ``W = F_eff . (q_{n+1} - q_n)`` on the rig's joints, with ``F_eff`` the force the
    ``implicitfast`` step actually applied: the force of ``mj_step2`` at ``qvel_n`` plus its
    implicit part ``D (qvel_{n+1} - qvel_n)`` for every velocity-linear term (joint damping,
    the elements' ``biasprm[2]`` damping, the tire damping while the tire carries load). The
    ram's work is the tire force times the prescribed ram displacement.
    ``stored0`` holds the stored energies when the ledger started; ``steps`` the physics steps
    accumulated. :meth:`Simulator.energy_balance` closes the balance.
    """

    work: dict[str, float]
    stored0: dict[str, float]
    time0: float
    steps: int = 0

    @classmethod
    def empty(cls, stored0: dict[str, float], time0: float) -> "EnergyLedger":
        return cls(work={k: 0.0 for k in LEDGER_WORK + LEDGER_DISSIPATION}, stored0=dict(stored0), time0=time0)

    def copy(self) -> "EnergyLedger":
        return EnergyLedger(work=dict(self.work), stored0=dict(self.stored0), time0=self.time0, steps=self.steps)


class EnergyAccounting:
    """Energy methods of the simulator (see the module docstring)."""

    def _energy_setup(self) -> None:
        m = self.model
        self._bodies = [b for b in range(1, m.nbody) if b != m.joint("ram").bodyid[0]]
        self._spring = int(m.tendon("primary_spring").id)
        self._tire = int(m.actuator("tire").id)
        self._act_dof = {
            name: int(m.jnt_dofadr[m.actuator_trnid[m.actuator(name).id, 0]])
            for name in ("cylinder", "damper", "active_force", "strut_support")
        }
        self._free_dofs = np.array([i for i in range(m.nv) if i != self._ram_dof])
        for j in range(m.njnt):
            if int(m.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                raise ValueError(f"joint {m.joint(j).name!r}: the rig has hinge and slide joints only")
        self._free_qpos = np.array([int(m.jnt_qposadr[m.dof_jntid[i]]) for i in self._free_dofs])
        # (ledger key, sign): the damper's work on the rig is minus what it dissipates.
        keys = {"cylinder": ("W_cylinder", 1.0), "damper": ("D_damper", -1.0),
                "active_force": ("W_active", 1.0), "strut_support": ("W_support", 1.0)}
        self._ledger_joint_actuators = []
        for name, (key, sign) in keys.items():
            a = m.actuator(name).id
            if int(m.actuator_gaintype[a]) != int(mujoco.mjtGain.mjGAIN_FIXED) or m.actuator_forcelimited[a]:
                raise ValueError(f"actuator {name!r}: the ledger expects a fixed gain and no force limit")
            self._ledger_joint_actuators.append(
                (key, sign, int(a), self._act_dof[name], float(m.actuator_gear[a, 0])))
        self._scratch = mujoco.MjData(m)
        self._ledger_mv = np.empty(m.nv)
        ten = self._spring
        if int(m.tendon_num[ten]) and int(m.wrap_type[m.tendon_adr[ten]]) != int(mujoco.mjtWrap.mjWRAP_JOINT):
            raise ValueError("primary_spring must be a fixed tendon")
        wraps = range(int(m.tendon_adr[ten]), int(m.tendon_adr[ten] + m.tendon_num[ten]))
        self._spring_dofs = np.array([int(m.jnt_dofadr[m.wrap_objid[i]]) for i in wraps])
        self._spring_coef = np.array([float(m.wrap_prm[i]) for i in wraps])
        self._spring_k = float(m.tendon_stiffness[ten])
        lo, hi = (float(x) for x in m.tendon_lengthspring[ten])
        self._spring_outside = lambda L: L < lo or L > hi
        self._sparse = bool(mujoco.mj_isSparse(m))

    # -- exact energy ledger -------------------------------------------------------------------
    def start_energy_ledger(self, record: bool = True) -> EnergyLedger:
        """Start (or restart) the exact per-step energy ledger from the current state; with
        ``record`` its cumulative terms are recorded at every control tick (see
        :meth:`ledger_signals`). Off by default: the hot path then pays one ``is None`` test."""
        self.energy_ledger = EnergyLedger.empty(self.stored_energies(), float(self.data.time))
        if record and self.ledger_signals not in self.signal_sources:
            self.signal_sources.append(self.ledger_signals)
        return self.energy_ledger

    def stored_energies(self) -> dict[str, float]:
        """Stored energies (J) of the rig (without the prescribed ram) in the current state,
        evaluated at the current ``qpos/qvel`` on a scratch MjData (the simulator's own data
        keeps the derived quantities of the last step)."""
        m, d = self.model, self.data
        s = self._scratch
        s.qpos[:] = d.qpos
        s.qvel[:] = d.qvel
        s.eq_active[:] = d.eq_active
        mujoco.mj_fwdPosition(m, s)
        v = s.qvel.copy()
        v[self._ram_dof] = 0.0
        mv = np.empty(m.nv)
        mujoco.mj_mulM(m, s, mv, v)
        kin = 0.5 * float(np.dot(v, mv))
        grav = GRAVITY * float(np.dot(m.body_mass[self._bodies], s.xipos[self._bodies, 2]))
        L = float(s.ten_length[self._spring])
        lo, hi = m.tendon_lengthspring[self._spring]
        stretch = L - lo if L < lo else (L - hi if L > hi else 0.0)
        spring = 0.5 * float(m.tendon_stiffness[self._spring]) * float(stretch) ** 2
        Lt = float(s.actuator_length[self._tire])
        kt = -float(m.actuator_biasprm[self._tire, 1])
        e_tire = 0.5 * kt * Lt * Lt if Lt < 0 else 0.0
        return {"E_kin": kin, "E_grav": grav, "E_spring": spring, "E_tire": e_tire}

    def _ledger_step(self, ledger: EnergyLedger, q0: np.ndarray, v0: np.ndarray) -> None:
        """Add one physics step to the ledger: ``q0, v0`` before ``mj_step2`` (ram on the
        road at t), ``qpos/qvel`` after it with the ram back on the road (at t + h); the
        forces, moments and constraint data are those ``mj_step2`` used."""
        m, d = self.model, self.data
        w = ledger.work
        q1, v1 = d.qpos, d.qvel
        free, fq = self._free_dofs, self._free_qpos
        dq = np.zeros(m.nv)
        dq[free] = q1[fq] - q0[fq]
        dz = q1.item(self._ram_qpos) - q0.item(self._ram_qpos)
        af = d.actuator_force
        b2 = m.actuator_biasprm[:, 2]
        # Joint damping: passive -d v0 plus implicit -d (v1 - v0) = -d v1.
        w["D_joints"] += float(np.dot(m.dof_damping[free] * v1[free], dq[free]))
        # Joint-transmission force actuators (affine bias, fixed gain).
        for key, sign, a, dof, gear in self._ledger_joint_actuators:
            f = af.item(a) + b2.item(a) * gear * (v1.item(dof) - v0.item(dof))
            w[key] += sign * f * gear * dq.item(dof)
        # Tire: site transmission on the rig dofs and the ram (sparse moment).
        t = self._tire
        adr, nnz = int(d.moment_rowadr[t]), int(d.moment_rownnz[t])
        cols = d.moment_colind[adr : adr + nnz]
        mom = d.actuator_moment[adr : adr + nnz]
        # MuJoCo keeps qDeriv within the sparsity of the mass matrix: the tire's damping
        # couples rig and ram across two kinematic trees and only its rig-rig part is
        # implicit (measured: the applied correction is b2 m_rig (m_rig . dv_rig), the ram's
        # velocity change in mj_step2 does not enter). The ram is then put back on the road.
        rig = cols != self._ram_dof
        dv = np.where(rig, v1[cols] - v0[cols], 0.0)
        ft = af.item(t)
        kt = -m.actuator_biasprm.item(t, 1)
        raw = m.actuator_biasprm.item(t, 1) * d.actuator_length.item(t) + b2.item(t) * d.actuator_velocity.item(t)
        lo, hi = m.actuator_forcerange[t]
        if lo <= raw <= hi:  # not clamped: the damping is integrated implicitly
            ft += b2.item(t) * float(np.dot(mom, dv))
        dl_rig = float(np.dot(mom[rig], dq[cols[rig]]))
        mom_ram = float(mom[~rig].sum())
        dl = dl_rig + mom_ram * dz
        lt = d.actuator_length.item(t)
        f_spring = -kt * lt if lt < 0.0 else 0.0
        w["W_ram"] += -ft * mom_ram * dz
        w["D_tire"] -= (ft - f_spring) * dl
        # Integrator: semi-implicit Euler's own energy error, exact per step for the quadratic
        # parts. The velocity update loses 0.5 dv' M dv (M of mj_step1, the one MuJoCo used);
        # a spring evaluated at q_n gains 0.5 k ds^2 over the step (-k s_n ds = -dE + 0.5 k ds^2).
        dvf = v1 - v0
        dvf[self._ram_dof] = 0.0
        mujoco.mj_mulM(m, d, self._ledger_mv, dvf)
        w["D_integrator"] += 0.5 * float(np.dot(dvf, self._ledger_mv))
        if lt < 0.0:
            w["D_integrator"] -= 0.5 * kt * dl * dl
        ten = self._spring
        if self._spring_outside(d.ten_length.item(ten)):
            ds = float(np.dot(self._spring_coef, dq[self._spring_dofs]))
            w["D_integrator"] -= 0.5 * self._spring_k * ds * ds
        # Constraints: all of qfrc_constraint; the lock's share is the servo's work.
        constraint = float(np.dot(d.qfrc_constraint[free], dq[free]))
        servo = 0.0
        if d.eq_active[self._lock]:
            n = d.nefc
            rows = np.flatnonzero((d.efc_id[:n] == self._lock) & (d.efc_type[:n] == _EQUALITY))
            for r in rows:
                if self._sparse:
                    a0, k = int(d.efc_J_rowadr[r]), int(d.efc_J_rownnz[r])
                    jdq = float(np.dot(d.efc_J[a0 : a0 + k], dq[d.efc_J_colind[a0 : a0 + k]]))
                else:
                    jdq = float(np.dot(d.efc_J[r * m.nv : (r + 1) * m.nv], dq))
                servo += d.efc_force.item(r) * jdq
        w["W_servo"] += servo
        w["D_constraints"] -= constraint - servo
        ledger.steps += 1

    def ledger_signals(self) -> dict[str, float]:
        """The ledger's cumulative work terms (J, since it started) and the stored energies
        now, as signals ``ledger_<term>`` (``ledger_W_ram``, ``ledger_E_kin``, ...): what
        :meth:`energy_balance` closes, at every control tick of a Recording."""
        if self.energy_ledger is None:
            return {}
        out = {f"ledger_{k}": v for k, v in self.energy_ledger.work.items()}
        out.update({f"ledger_{k}": v for k, v in self.stored_energies().items()})
        return out

    def energy_balance(self) -> dict[str, float]:
        """The ledger's balance since it started (J): ``work_in`` (sum of :data:`LEDGER_WORK`)
        ``= dissipated`` (:data:`LEDGER_DISSIPATION`) ``+ stored_change`` (of
        :data:`LEDGER_STORED`) ``+ residual``; also every term, and ``closure`` =
        ``residual / dissipated``. The residual is the integrator's own discretisation error
        (semi-implicit Euler's bounded energy oscillation), not a missing force."""
        ledger = self.energy_ledger
        if ledger is None:
            raise RuntimeError("no energy ledger: Simulator(record_energy=True) or start_energy_ledger()")
        stored = self.stored_energies()
        out = dict(ledger.work)
        out.update(stored)
        out["work_in"] = sum(ledger.work[k] for k in LEDGER_WORK)
        out["dissipated"] = sum(ledger.work[k] for k in LEDGER_DISSIPATION)
        out["stored_change"] = sum(stored[k] - ledger.stored0[k] for k in LEDGER_STORED)
        out["residual"] = out["work_in"] - out["dissipated"] - out["stored_change"]
        out["closure"] = out["residual"] / out["dissipated"] if out["dissipated"] else math.nan
        out["duration"] = float(self.data.time) - ledger.time0
        return out
