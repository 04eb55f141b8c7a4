"""Kinematics of the corner over its wheel travel: transmission ratio, wheel rate, camber.

Conventions (defined once, here):

* wheel travel ``s``: vertical displacement of the wheel centre relative to the chassis from
  design height, positive in bump (wheel towards the body);
* transmission ratio ``i = -dL/ds``: strut compression velocity per relative velocity of wheel
  and body (the report's definition, strut over wheel; > 0, about 0.63 here). Some tools quote its
  inverse ("motion ratio" wheel over spring): this project never does;
* wheel rate ``K_w = dF_w/ds`` with ``F_w = i F_s`` the wheel-load share of the primary spring at
  a fixed actuator position: ``K_w = i^2 k + F_s di/ds`` while the spring is compressed (it goes
  slack near full rebound in the report's load case, see models/README.md);
* camber: rotation of the upright about the driving direction from design, negative when the
  top of the wheel leans inboard (the corner sits at +y).

The ratio comes from MuJoCo's loop-closure constraint Jacobian: its null space on the linkage
joints is the one motion the corner allows, and the strut tendon and wheel-centre Jacobians map
that motion to strut and wheel velocities. No finite differences.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import mujoco
import numpy as np
from scipy.linalg import null_space

from hybridsusp_mj.rig import Rig, closure_jacobian

__all__ = ["LINKAGE_JOINTS", "CornerKinematics", "DesignPoint", "design_point", "pose_at_travel", "linkage_motion",
           "corner_kinematics", "travel_limits", "tendon_jacobian", "effective_unsprung_mass"]

LINKAGE_JOINTS = ("lower_arm_pivot", "lower_ball_joint", "upper_arm_pivot", "strut_top_mount", "strut")
"""Joints that move when the wheel travels relative to the chassis (chassis and actuator fixed)."""


@dataclass(frozen=True)
class CornerKinematics:
    """Kinematic curves over wheel travel (SI units; lists for JSON)."""

    wheel_travel_m: list[float]
    transmission_ratio: list[float]
    wheel_rate_N_per_m: list[float]
    strut_length_m: list[float]
    spring_force_N: list[float]
    camber_deg: list[float]
    wheel_centre_lateral_m: list[float]

    def to_dict(self) -> dict[str, list[float]]:
        return asdict(self)


def _dofs(rig: Rig) -> np.ndarray:
    return np.array([rig.model.joint(j).dofadr[0] for j in LINKAGE_JOINTS])


def _qadr(rig: Rig) -> np.ndarray:
    return np.array([rig.model.joint(j).qposadr[0] for j in LINKAGE_JOINTS])


def tendon_jacobian(model: mujoco.MjModel, data: mujoco.MjData, tendon: str) -> np.ndarray:
    """Dense row (nv) of a tendon's length Jacobian (MuJoCo stores it sparse)."""
    t = model.tendon(tendon).id
    adr, nnz = model.ten_J_rowadr[t], model.ten_J_rownnz[t]
    row = np.zeros(model.nv)
    row[model.ten_J_colind[adr : adr + nnz]] = data.ten_J[adr : adr + nnz]
    return row


def _wheel_z_jacobian(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    jac = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jac, None, model.site("wheel_center").id)
    return jac[2]


def pose_at_travel(rig: Rig, travel: float, data: mujoco.MjData | None = None) -> mujoco.MjData:
    """Static pose of the linkage at a wheel travel (chassis at design height, actuator at its
    operating point), solved by Gauss-Newton on the closure residuals and the travel."""
    return _close_loops(rig, data, travel=travel)


def _close_loops(
    rig: Rig, data: mujoco.MjData | None, travel: float | None = None, arm_angle: float | None = None
) -> mujoco.MjData:
    """Gauss-Newton on the closure residuals plus one driver: the wheel travel or the lower-arm
    angle (exactly one of the two is given)."""
    m = rig.model
    d = data or mujoco.MjData(m)
    d.qpos[:] = rig.qpos_static
    d.qvel[:] = 0
    dofs, qadr = _dofs(rig), _qadr(rig)
    for _ in range(50):
        mujoco.mj_forward(m, d)
        residual, jac = closure_jacobian(m, d)
        if travel is not None:
            z = d.site("wheel_center").xpos[2] - d.body("chassis").xpos[2]
            driver = z - rig.design_wheel_height - travel
            driver_jac = _wheel_z_jacobian(m, d)[dofs]
        else:
            driver = d.qpos[qadr[0]] - arm_angle
            driver_jac = np.eye(len(dofs))[0]
        r = np.concatenate([residual, [driver]])
        if np.max(np.abs(r)) < 1e-12:
            return d
        step = np.linalg.lstsq(np.vstack([jac[:, dofs], driver_jac]), -r, rcond=None)[0]
        d.qpos[qadr] += step
    raise RuntimeError(f"linkage pose (travel={travel}, arm angle={arm_angle}) did not converge")


def linkage_motion(rig: Rig, data: mujoco.MjData) -> tuple[float, float]:
    """Strut length rate and wheel-centre vertical rate along the corner's one free motion
    (unit-norm joint velocity in the closure null space), at the pose in ``data``."""
    m = rig.model
    dofs = _dofs(rig)
    _, jac = closure_jacobian(m, data)
    basis = null_space(jac[:, dofs], rcond=1e-9)
    if basis.shape[1] != 1:
        raise RuntimeError(f"corner linkage should have one free motion, found {basis.shape[1]}")
    qvel = np.zeros(m.nv)
    qvel[dofs] = basis[:, 0]
    strut_rate = float(tendon_jacobian(m, data, "strut_axis") @ qvel)
    wheel_rate = float(_wheel_z_jacobian(m, data) @ qvel)
    return strut_rate, wheel_rate


def effective_unsprung_mass(rig: Rig) -> float:
    """Mass seen at the wheel centre (kg): kinetic energy of the linkage's free motion per
    wheel-centre vertical velocity squared, at the static keyframe (chassis and actuator fixed)."""
    m = rig.model
    data = rig.make_data()
    dofs = _dofs(rig)
    _, jac = closure_jacobian(m, data)
    qvel = np.zeros(m.nv)
    qvel[dofs] = null_space(jac[:, dofs], rcond=1e-9)[:, 0]
    mass = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, data, mass)
    _, wheel_rate = linkage_motion(rig, data)
    return float(qvel @ mass @ qvel / wheel_rate**2)


def _camber_deg(data: mujoco.MjData) -> float:
    r = data.body("upright").xmat.reshape(3, 3)
    return -float(np.degrees(np.arctan2(r[2, 1], r[1, 1])))


def corner_kinematics(rig: Rig, n: int = 33, travel_range: tuple[float, float] | None = None) -> CornerKinematics:
    """Kinematic curves from rebound to bump stop (default) at ``n`` evenly spaced travels."""
    lo, hi = travel_range or travel_limits(rig)
    travels = np.linspace(lo, hi, n)
    m = rig.model
    data = mujoco.MjData(m)
    k = rig.params.spring_rate
    springlength = float(m.tendon_lengthspring[m.tendon("primary_spring").id][0])
    ratio, length, force, camber, lateral = [], [], [], [], []
    for s in travels:
        pose_at_travel(rig, float(s), data)
        strut_rate, wheel_rate = linkage_motion(rig, data)
        ratio.append(-strut_rate / wheel_rate)
        length.append(float(data.ten_length[m.tendon("strut_axis").id]))
        compression = springlength - float(data.ten_length[m.tendon("primary_spring").id])
        force.append(k * max(compression, 0.0))
        camber.append(_camber_deg(data))
        lateral.append(float(data.site("wheel_center").xpos[1]))
    ratio_a, force_a = np.array(ratio), np.array(force)
    in_contact = force_a > 0
    wheel_rate_curve = (ratio_a**2 * k) * in_contact + force_a * np.gradient(ratio_a, travels)
    return CornerKinematics(
        wheel_travel_m=travels.tolist(),
        transmission_ratio=ratio,
        wheel_rate_N_per_m=wheel_rate_curve.tolist(),
        strut_length_m=length,
        spring_force_N=force,
        camber_deg=camber,
        wheel_centre_lateral_m=lateral,
    )


def travel_limits(rig: Rig) -> tuple[float, float]:
    """Wheel travel (m) at the rebound and bump stops (the lower-arm pivot's joint range)."""
    data = mujoco.MjData(rig.model)
    limits = []
    for angle in rig.model.joint("lower_arm_pivot").range:
        _close_loops(rig, data, arm_angle=float(angle))
        z = data.site("wheel_center").xpos[2] - data.body("chassis").xpos[2]
        limits.append(float(z - rig.design_wheel_height))
    return limits[0], limits[1]


@dataclass(frozen=True)
class DesignPoint:
    """The rig as a quarter car at design height: what controllers, estimators and the linear
    analyses take from it."""

    sprung_mass: float
    """kg"""
    unsprung_mass: float
    """Effective unsprung mass at the wheel centre (kg, :func:`effective_unsprung_mass`)."""
    wheel_rate: float
    """N/m at the wheel."""
    transmission_ratio: float
    """Strut over wheel travel (-)."""
    rod_mass: float
    """Series actuator's moving mass: rod, piston and upper spring seat (kg, the MJCF body
    ``actuator_rod``). It is part of ``sprung_mass``; extending the actuator moves it against the
    chassis."""
    rod_lever: float
    """Downward travel of the rod per unit actuator extension, ``cos(theta)`` of the strut axis to
    the vertical at design height (-): the rod's inertia reacts on the chassis with
    ``rod_mass * rod_lever * x_r''``."""


def design_point(rig: Rig) -> DesignPoint:
    """:class:`DesignPoint` of ``rig`` (kinematics evaluated within +-1 mm of design height)."""
    kin = corner_kinematics(rig, n=3, travel_range=(-1e-3, 1e-3))
    data = pose_at_travel(rig, 0.0)
    rod_axis = data.xaxis[rig.model.joint("actuator").id]
    return DesignPoint(rig.sprung_mass, effective_unsprung_mass(rig), float(kin.wheel_rate_N_per_m[1]),
                       float(kin.transmission_ratio[1]), float(rig.model.body("actuator_rod").mass[0]),
                       float(-rod_axis[2]))
