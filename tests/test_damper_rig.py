"""The damper in the full rig: a free decay at the hardest setting (0 A) is passive and settles.

The chassis is released from the static keyframe with 0.3 m/s upward heave (the whole corner
moves rigidly, so the loop closures hold). Energy above the static keyframe::

    E = kinetic + gravity + primary spring (MuJoCo's mj_energyPos/mj_energyVel, which count
        tendon springs with their dead band)
        + tire elastic 0.5 k_t c^2 (c = compression; the tire stays in contact throughout)
        - F_support q_strut - F_cylinder q_actuator (the two constant actuator forces)

evaluated on a scratch MjData with the ram at its prescribed position and velocity (the
simulator re-prescribes the ram at the start of every step, so its state after ``mj_step2`` is
not part of the mechanics). Dissipated work per step ``h P(v+)`` with the end-of-step
velocities that implicit Euler applies the forces with: the damper ``F_d v`` (its own
``P_diss``), tire damping ``d_t v_t^2``, the pivots' joint damping ``1 N m s/rad * w^2`` and the
locked actuator's joint damping (its lock is an equality constraint, nearly rigid).

Tolerances (measured at h = 0.5 ms: growth 6e-5 E0, balance error 2.6e-3 E0, both halving at
h = 0.25 ms, so they are the O(h) error of the semi-implicit Euler step and not a modelling
gap): the mechanical energy may rise a little after a velocity reversal because the damper's
force lag T_mech gives back the energy it stores (Maxwell element, ``int max(0, -F_d v) dt``
~ 1.6e-4 E0 here) and because the discrete energy of a symplectic Euler step oscillates by
O(h w) about the conserved shadow energy; 2e-4 E0 bounds both. The balance
``E0 - E - W_damper - W_other`` allows 5e-3 E0 for the same O(h) error plus the lag's stored
energy and the soft loop-closure constraints (solref 1 ms), whose deflection under the static
load also makes the true rest state lie ~1e-4 E0 below the keyframe's energy.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hybridsusp_mj.damper import ContinuouslyVariableDamper, ParametricDamperMap
from hybridsusp_mj.rig import build_rig
from hybridsusp_mj.simulator import Simulator

V0 = 0.3
"""Initial heave velocity (m/s)."""
DURATION = 2.5
PIVOTS = ("lower_arm_pivot", "lower_ball_joint", "upper_arm_pivot", "strut_top_mount")


@pytest.fixture(scope="module")
def decay() -> dict[str, np.ndarray | float]:
    rig = build_rig()
    p = rig.params
    damper = ContinuouslyVariableDamper(ParametricDamperMap(), joint="strut")
    damper.set_command(0.0, 0.0)  # hardest, also the unpowered default
    sim = Simulator(rig, elements=[damper])
    m, d = sim.model, sim.data
    assert m.opt.timestep == 0.0005
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    jnt = {name: m.joint(name) for name in (*PIVOTS, "heave", "strut", "actuator", "ram")}
    dof = {name: int(j.dofadr[0]) for name, j in jnt.items()}
    qadr = {name: int(j.qposadr[0]) for name, j in jnt.items()}
    tire = m.actuator("tire").id
    f_support = float(d.ctrl[m.actuator("strut_support").id])
    f_cylinder = float(d.ctrl[m.actuator("cylinder").id])
    assert f_support > 0 and f_cylinder > 0
    pivot_damping = [(dof[n], float(m.dof_damping[dof[n]])) for n in PIVOTS]
    assert all(c == 1.0 for _, c in pivot_damping)
    actuator_damping = float(m.dof_damping[dof["actuator"]])
    assert m.dof_damping[dof["strut"]] == 0.0  # replaced by the damper element
    scratch = mujoco.MjData(m)

    def evaluate() -> tuple[float, float, float]:
        """(energy, power of the other dissipators, tire compression) of the state in d."""
        scratch.qpos[:], scratch.qvel[:] = d.qpos, d.qvel
        scratch.qpos[qadr["ram"]] = sim.road.displacement(sim.time)
        scratch.qvel[dof["ram"]] = sim.road.velocity(sim.time)
        scratch.ctrl[:] = d.ctrl
        mujoco.mj_forward(m, scratch)
        compression = -float(scratch.actuator_length[tire])
        energy = (scratch.energy[0] + scratch.energy[1]
                  + 0.5 * p.tire_stiffness * max(compression, 0.0) ** 2
                  - f_support * scratch.qpos[qadr["strut"]]
                  - f_cylinder * scratch.qpos[qadr["actuator"]])
        power = (p.tire_damping * float(scratch.actuator_velocity[tire]) ** 2
                 + sum(c * float(scratch.qvel[i]) ** 2 for i, c in pivot_damping)
                 + actuator_damping * float(scratch.qvel[dof["actuator"]]) ** 2)
        return float(energy), power, compression

    e_static = evaluate()[0]
    d.qvel[dof["heave"]] = V0
    e0 = evaluate()[0] - e_static
    h = sim.timestep
    n = int(round(DURATION / h))
    energy, p_damper, p_other, compression, speed = (np.empty(n) for _ in range(5))
    moving = [i for i in range(m.nv) if i != dof["ram"]]
    for k in range(n):
        sim.step()
        e, p_o, c = evaluate()
        energy[k], p_other[k], compression[k] = e - e_static, p_o, c
        p_damper[k] = damper.signals()["P_diss"]
        speed[k] = float(np.max(np.abs(d.qvel[moving])))
    sim.check_health()
    return {
        "e0": e0, "h": h, "energy": energy, "speed": speed, "compression": compression,
        "w_damper": np.cumsum(p_damper) * h, "w_other": np.cumsum(p_other) * h,
        "w_returned": np.cumsum(np.maximum(-p_damper, 0.0)) * h,
    }


def test_initial_energy_is_the_heave_kinetic_energy(decay) -> None:
    rig = build_rig()
    moving_mass = float(sum(rig.model.body_mass[1:-1]))  # everything but world and ram
    assert decay["e0"] == pytest.approx(0.5 * moving_mass * V0**2, rel=1e-6)


def test_tire_stays_in_contact(decay) -> None:
    """So the tire's elastic energy is 0.5 k_t c^2 and its force limit never acts."""
    assert np.min(decay["compression"]) > 0.005


def test_energy_never_grows(decay) -> None:
    e0, e = decay["e0"], decay["energy"]
    assert np.max(e) < e0
    growth = e - np.minimum.accumulate(np.concatenate([[e0], e]))[1:]
    assert np.max(growth) <= 2e-4 * e0
    assert decay["w_returned"][-1] <= 2e-4 * e0  # what the lag gives back is small


def test_motion_settles(decay) -> None:
    h, speed, e0 = decay["h"], decay["speed"], decay["e0"]
    assert np.all(speed[int(2.0 / h):] < 1e-3)  # m/s and rad/s, after 2 s
    assert abs(decay["energy"][-1]) <= 5e-4 * e0  # back at the static keyframe


def test_dissipation_accounts_for_the_energy_lost(decay) -> None:
    e0, e = decay["e0"], decay["energy"]
    w_damper, w_other = decay["w_damper"], decay["w_other"]
    assert np.min(w_damper) > -1e-6 * e0  # int F_d v dt never negative
    assert w_damper[-1] > 0.9 * e0  # the hard damper takes almost everything
    assert 0.0 < w_other[-1] < 0.05 * e0
    balance = e0 - e - w_damper - w_other
    assert np.max(np.abs(balance)) <= 5e-3 * e0
    assert abs(balance[-1]) <= 2e-3 * e0
