"""Transmission ratio, wheel rate and camber: Jacobian against finite differences, against an
independent planar loop-closure solve of the hardpoints, and against virtual work."""

import mujoco
import numpy as np
import pytest
from scipy.optimize import fsolve

from hybridsusp_mj.kinematics import (
    corner_kinematics,
    linkage_motion,
    pose_at_travel,
    travel_limits,
)

TRAVELS = [-0.07, -0.03, 0.0, 0.04, 0.075]


def _yz(data, site):
    return np.array(data.site(site).xpos[1:])


@pytest.fixture(scope="module")
def hardpoints(rig):
    """Hardpoints (y, z) at design height read off the MJCF."""
    d = pose_at_travel(rig, 0.0)
    names = {
        "LI": ("body", "lower_arm"),
        "UI": ("body", "upper_arm"),
        "T": ("site", "top_mount"),
        "LO": ("body", "upright"),
        "UO": ("site", "upper_ball_joint_arm"),
        "B": ("site", "bottom_mount_arm"),
        "W": ("site", "wheel_center"),
    }
    out = {}
    for key, (kind, name) in names.items():
        obj = d.body(name) if kind == "body" else d.site(name)
        out[key] = np.array(obj.xpos[1:])
    return out


def _rot(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


def _four_bar(hp, travel):
    """Independent planar solve: lower arm angle, upright and upper arm angles such that the
    upper ball joint closes and the wheel centre sits at the requested travel."""
    LI, LO, UI, UO, W, B, T = (hp[k] for k in ("LI", "LO", "UI", "UO", "W", "B", "T"))

    def residual(x):
        th, phi, psi = x
        lo = LI + _rot(th) @ (LO - LI)
        closure = lo + _rot(phi) @ (UO - LO) - (UI + _rot(psi) @ (UO - UI))
        w = lo + _rot(phi) @ (W - LO)
        return [closure[0], closure[1], w[1] - W[1] - travel]

    th, phi, _ = fsolve(residual, [travel / 0.5, 0.0, 0.0], xtol=1e-13)
    b = LI + _rot(th) @ (B - LI)
    return np.linalg.norm(b - T), phi


@pytest.mark.parametrize("travel", TRAVELS)
def test_jacobian_ratio_matches_finite_differences(rig, travel):
    d = pose_at_travel(rig, travel)
    strut_rate, wheel_rate = linkage_motion(rig, d)
    ratio = -strut_rate / wheel_rate
    h = 1e-5
    length = rig.model.tendon("strut_axis").id
    lengths = [float(pose_at_travel(rig, travel + s).ten_length[length]) for s in (-h, h)]
    fd = -(lengths[1] - lengths[0]) / (2 * h)
    assert ratio == pytest.approx(fd, rel=1e-6)


@pytest.mark.parametrize("travel", TRAVELS)
def test_ratio_and_camber_match_independent_loop_closure(rig, hardpoints, travel):
    h = 1e-5
    length_lo, _ = _four_bar(hardpoints, travel - h)
    length_hi, _ = _four_bar(hardpoints, travel + h)
    length, phi = _four_bar(hardpoints, travel)
    d = pose_at_travel(rig, travel)
    assert float(d.ten_length[rig.model.tendon("strut_axis").id]) == pytest.approx(length, abs=1e-7)
    strut_rate, wheel_rate = linkage_motion(rig, d)
    assert -strut_rate / wheel_rate == pytest.approx(-(length_hi - length_lo) / (2 * h), rel=1e-5)
    kin = corner_kinematics(rig, n=3, travel_range=(travel, travel + 1e-3))
    assert kin.camber_deg[0] == pytest.approx(-np.degrees(phi), abs=1e-5)


def test_ratio_plausible_and_progressive(rig):
    kin = corner_kinematics(rig)
    ratio = np.array(kin.transmission_ratio)
    design = np.interp(0.0, kin.wheel_travel_m, ratio)
    assert 0.6 <= design <= 0.7
    assert np.all(np.diff(ratio) > 0), "ratio should rise steadily into bump"
    assert 0.02 < (ratio.max() - ratio.min()) / design < 0.10, "a few percent over travel"


def test_travel_limits_are_the_bump_and_rebound_stops(rig):
    lo, hi = travel_limits(rig)
    assert lo == pytest.approx(-0.080, abs=1e-3)
    assert hi == pytest.approx(0.080, abs=1e-3)


def test_wheel_rate_is_ratio_squared_spring_rate_plus_preload_term(rig):
    """Finite differences of the spring's wheel-load share F_w = i F_s (virtual work) against
    the closed form i^2 k + F_s di/ds; the preload term is a small correction."""
    kin = corner_kinematics(rig, n=81)
    s = np.array(kin.wheel_travel_m)
    ratio = np.array(kin.transmission_ratio)
    force = np.array(kin.spring_force_N)
    rate = np.array(kin.wheel_rate_N_per_m)
    wheel_load = ratio * force
    compressed = force > 500.0
    interior = compressed & np.roll(compressed, 1) & np.roll(compressed, -1)
    interior[[0, -1]] = False
    fd = np.gradient(wheel_load, s)
    np.testing.assert_allclose(rate[interior], fd[interior], rtol=2e-3)
    k = rig.params.spring_rate
    design = np.interp(0.0, s, rate)
    # At design height the preload term F_s di/ds adds under 3 % to i^2 k.
    assert design == pytest.approx(np.interp(0.0, s, ratio) ** 2 * k, rel=0.03)
    assert 30e3 <= design <= 35e3


def test_virtual_work_strut_force_times_ratio_is_wheel_load_share(rig):
    """At rest: tire force = i * spring force + weight of the unsprung parts seen at the wheel
    (each link's weight times its vertical velocity per wheel velocity)."""
    m = rig.model
    d = rig.make_data()
    strut_rate, wheel_rate = linkage_motion(rig, d)
    ratio = -strut_rate / wheel_rate
    # Weight of the moving links projected on the wheel motion (virtual work of gravity).
    from scipy.linalg import null_space

    from hybridsusp_mj.kinematics import LINKAGE_JOINTS
    from hybridsusp_mj.rig import closure_jacobian

    dofs = [m.joint(j).dofadr[0] for j in LINKAGE_JOINTS]
    _, jac = closure_jacobian(m, d)
    n = null_space(jac[:, dofs])[:, 0]
    qvel = np.zeros(m.nv)
    qvel[dofs] = n
    weight_share = 0.0
    for body in ("lower_arm", "upright", "upper_arm", "strut_housing", "damper_tube", "actuator_rod"):
        jacp = np.zeros((3, m.nv))
        mujoco.mj_jacBodyCom(m, d, jacp, None, m.body(body).id)
        weight_share += m.body(body).mass[0] * 9.81 * (jacp[2] @ qvel) / wheel_rate
    strut_force = rig.static.spring_force + rig.static.strut_support
    assert rig.static.tire_force == pytest.approx(ratio * strut_force + weight_share, rel=1e-6)
    assert float(d.sensor("tire_force").data[0]) == pytest.approx(rig.static.tire_force, rel=1e-9)


def test_effective_unsprung_mass_near_70kg(rig):
    """Kinetic energy of the linkage per wheel velocity squared (the mass seen at the wheel)."""
    from hybridsusp_mj.kinematics import effective_unsprung_mass

    m_eff = effective_unsprung_mass(rig)
    assert 65.0 <= m_eff <= 75.0
    # Below the summed link masses: the arms and the strut tube move less than the wheel.
    links = sum(rig.model.body(b).mass[0] for b in ("upright", "lower_arm", "upper_arm", "damper_tube"))
    assert m_eff < links
