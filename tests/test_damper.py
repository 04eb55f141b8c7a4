"""Tests of the continuously variable damper: static map, inverse, table, lags, MuJoCo coupling."""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridsusp_mj.damper import (
    ContinuouslyVariableDamper,
    DamperCommand,
    DamperDynamicsParams,
    DamperMap,
    DamperMapParams,
    DigressiveCurve,
    ParametricDamperMap,
    TabulatedDamperMap,
)
from hybridsusp_mj.forces import JointForceElement, StepForce
from hybridsusp_mj.validate_damper import run_damper_validation

PARAMETRIC = ParametricDamperMap()
SPEEDS = np.concatenate([np.geomspace(0.005, 0.2, 20, endpoint=False), np.linspace(0.2, 1.5, 20)])
CURRENTS = np.linspace(0.0, 1.6, 17)
TABLE = TabulatedDamperMap.sample(PARAMETRIC, SPEEDS, CURRENTS)
MAPS = {"parametric": PARAMETRIC, "tabulated": TABLE}

velocity = st.floats(-3.0, 3.0, allow_nan=False)
current = st.floats(0.0, 1.6)


# --- static map -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", MAPS)
def test_maps_implement_protocol(name: str) -> None:
    assert isinstance(MAPS[name], DamperMap)


@pytest.mark.parametrize("name", MAPS)
@settings(max_examples=300, deadline=None)
@given(v=velocity, i_c=current, i_r=current)
def test_passive_for_every_input(name: str, v: float, i_c: float, i_r: float) -> None:
    m = MAPS[name]
    f = float(m.force(v, i_c, i_r))
    assert f * v >= 0.0
    assert m.dforce_dv(v, i_c, i_r) >= 0.0


@pytest.mark.parametrize("name", MAPS)
def test_passive_on_dense_grid_and_zero_at_rest(name: str) -> None:
    m = MAPS[name]
    v, i_c, i_r = np.meshgrid(np.linspace(-3, 3, 601), np.linspace(0, 1.6, 33),
                              np.linspace(0, 1.6, 5))
    f = m.force(v, i_c, i_r)
    assert np.all(np.isfinite(f))
    assert np.count_nonzero(f * v < 0) == 0
    assert np.all(f[v == 0] == 0.0)


@pytest.mark.parametrize("name", MAPS)
@settings(max_examples=300, deadline=None)
@given(speed=st.floats(1e-4, 3.0), i=st.floats(0.0, 1.55), di=st.floats(0.01, 1.6),
       rebound=st.booleans())
def test_strictly_softer_with_current(name: str, speed: float, i: float, di: float,
                                      rebound: bool) -> None:
    m = MAPS[name]
    v = speed if rebound else -speed
    i2 = min(i + di, 1.6)
    assert abs(m.force(v, i, i)) > abs(m.force(v, i2, i2))


@pytest.mark.parametrize("name", MAPS)
@settings(max_examples=200, deadline=None)
@given(v1=velocity, dv=st.floats(1e-3, 2.0), i=current)
def test_monotone_in_velocity(name: str, v1: float, dv: float, i: float) -> None:
    m = MAPS[name]
    assert m.force(v1 + dv, i, i) >= m.force(v1, i, i)


@pytest.mark.parametrize("name", MAPS)
def test_zero_current_is_hardest_and_range_ends(name: str) -> None:
    m = MAPS[name]
    v = np.linspace(-2, 2, 401)
    lo, hi = m.force_range(v)
    hard = m.force(v, 0.0, 0.0)
    for i in np.linspace(0.05, 1.6, 32):
        f = m.force(v, i, i)
        assert np.all(np.abs(f) <= np.abs(hard))
        assert np.all((lo <= f) & (f <= hi))
    np.testing.assert_array_equal(np.where(v > 0, hi, lo), hard)


def test_assumed_operating_points() -> None:
    """physics.md section 3: 0.5 m/s rebound ~5 kN hard, ~0.8 kN soft; compression half."""
    assert PARAMETRIC.force(0.5, 0, 0) == pytest.approx(5000, rel=0.02)
    assert PARAMETRIC.force(0.5, 0, 1.6) == pytest.approx(800, rel=0.02)
    assert -PARAMETRIC.force(-0.5, 0, 0) == pytest.approx(2500, rel=0.02)
    assert -PARAMETRIC.force(-0.5, 1.6, 0) == pytest.approx(400, rel=0.02)


def test_analytic_slope_matches_finite_difference() -> None:
    v = np.concatenate([np.linspace(-2, -0.01, 50), np.linspace(0.01, 2, 50)])
    for i in (0.0, 0.7, 1.6):
        eps = 1e-6
        fd = (PARAMETRIC.force(v + eps, i, i) - PARAMETRIC.force(v - eps, i, i)) / (2 * eps)
        np.testing.assert_allclose(PARAMETRIC.dforce_dv(v, i, i), fd, rtol=1e-6)
    assert PARAMETRIC.dforce_dv(0.0, 0.0, 0.0) == 25_000.0  # larger one-sided slope


def test_digressive() -> None:
    v = np.linspace(0.01, 2.0, 200)
    slope = PARAMETRIC.dforce_dv(v, 0.0, 0.0)
    assert np.all(np.diff(slope) < 0)
    assert slope[-1] < 0.2 * slope[0]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"i_max": 0.0}, "i_max"),
        ({"current_shape": -1.0}, "current_shape"),
        ({"rebound_soft": DigressiveCurve(30_000.0, 800.0, 0.15)}, "rebound_hard"),
    ],
)
def test_bad_map_params_rejected(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DamperMapParams(**kwargs)


def test_bad_curve_and_dynamics_rejected() -> None:
    with pytest.raises(ValueError, match="c_high"):
        DigressiveCurve(1000.0, 2000.0, 0.1)
    with pytest.raises(ValueError, match="v_knee"):
        DigressiveCurve(1000.0, 200.0, 0.0)
    with pytest.raises(ValueError, match="T_el"):
        DamperDynamicsParams(T_el=0.0)
    with pytest.raises(ValueError, match="T_mech"):
        DamperDynamicsParams(T_mech=float("nan"))


# --- inverse ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", MAPS)
def test_inverse_round_trip(name: str) -> None:
    """The inverses are exact algebraic inverses (closed form; linear blend between nodes), so
    only rounding remains: a few ulp of the force times the conditioning
    ``|F_hard| / (|F_hard| - |F_soft|) < 10``; 1e-9 relative leaves ample room."""
    m = MAPS[name]
    v, i = np.meshgrid(np.concatenate([-np.geomspace(2, 1e-3, 60), np.geomspace(1e-3, 2, 60)]),
                       np.linspace(0, 1.6, 41))
    f = m.force(v, i, i)
    cmd = m.inverse(f, v)
    assert not np.any(cmd.saturated)
    assert np.all(cmd.reason == "ok")
    np.testing.assert_allclose(cmd.force_achievable, f, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(m.force(v, cmd.i_c, cmd.i_r), f, rtol=1e-9, atol=1e-9)
    active = np.where(v > 0, cmd.i_r, cmd.i_c)
    inactive = np.where(v > 0, cmd.i_c, cmd.i_r)
    np.testing.assert_allclose(active[np.abs(v) >= 0.01], i[np.abs(v) >= 0.01], atol=1e-6)
    assert np.all(inactive == 1.6)


@pytest.mark.parametrize("name", MAPS)
def test_inverse_saturation(name: str) -> None:
    m = MAPS[name]
    soft_r, hard_r = float(m.force(0.3, 0, 1.6)), float(m.force(0.3, 0, 0))
    hard_c, soft_c = float(m.force(-0.3, 0, 0)), float(m.force(-0.3, 1.6, 0))
    cases = [
        # (F_des, v, reason, i_c, i_r, achievable)
        (-500.0, 0.3, "wrong_sign", 1.6, 1.6, soft_r),
        (500.0, -0.3, "wrong_sign", 1.6, 1.6, soft_c),
        (2 * hard_r, 0.3, "too_hard", 1.6, 0.0, hard_r),
        (2 * hard_c, -0.3, "too_hard", 0.0, 1.6, hard_c),
        (0.5 * soft_r, 0.3, "too_soft", 1.6, 1.6, soft_r),
        (0.0, -0.3, "too_soft", 1.6, 1.6, soft_c),
        (300.0, 0.0, "zero_velocity", 1.6, 1.6, 0.0),
    ]
    f_des, v = np.array([c[0] for c in cases]), np.array([c[1] for c in cases])
    cmd = m.inverse(f_des, v)
    assert list(cmd.reason) == [c[2] for c in cases]
    assert np.all(cmd.saturated)
    np.testing.assert_array_equal(cmd.i_c, [c[3] for c in cases])
    np.testing.assert_array_equal(cmd.i_r, [c[4] for c in cases])
    np.testing.assert_allclose(cmd.force_achievable, [c[5] for c in cases], rtol=1e-12)
    rest = m.inverse(0.0, 0.0)
    assert rest.reason == "ok" and not rest.saturated and rest.force_achievable == 0.0
    with pytest.raises(ValueError, match="finite"):
        m.inverse(np.nan, 0.1)


# --- tabulated map and CSV ----------------------------------------------------------------------


def test_table_reproduces_parametric() -> None:
    v_nodes, i_nodes = np.meshgrid(np.concatenate([-SPEEDS, SPEEDS]), CURRENTS)
    np.testing.assert_allclose(TABLE.force(v_nodes, i_nodes, i_nodes),
                               PARAMETRIC.force(v_nodes, i_nodes, i_nodes), rtol=1e-12)
    v, i = np.meshgrid(np.linspace(-1.6, 1.6, 641), np.linspace(0, 1.6, 81))
    hard = np.abs(PARAMETRIC.force(v, 0, 0))
    err = np.abs(TABLE.force(v, i, i) - PARAMETRIC.force(v, i, i))
    # 40 x 17 grid: linear-in-current error ~ (0.1 A)^2/8 * F'' < 0.5 % of the hard force
    assert np.all(err <= 0.005 * np.maximum(hard, 1.0))
    assert np.all(np.abs(TABLE.dforce_dv(v, i, i) - PARAMETRIC.dforce_dv(v, i, i))
                  <= 0.05 * PARAMETRIC.dforce_dv(v, 0, 0))


def test_csv_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "map.csv"
    TABLE.to_csv(path)
    assert path.read_text().splitlines()[1] == "velocity_mps,current_A,force_N"
    back = TabulatedDamperMap.from_csv(path)
    for a, b in zip(TABLE.rows(), back.rows()):
        np.testing.assert_array_equal(a, b)
    v = np.linspace(-2, 2, 101)
    np.testing.assert_array_equal(back.force(v, 0.3, 1.1), TABLE.force(v, 0.3, 1.1))
    assert back.i_max == 1.6


def _write(tmp_path: Path, rows: list[str]) -> Path:
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(["velocity_mps,current_A,force_N", *rows]) + "\n")
    return path


GOOD = ["-0.5,0,-2000", "-0.5,1.6,-400", "0.5,0,5000", "0.5,1.6,800",
        "1.0,0,6000", "1.0,1.6,1200", "-1.0,0,-3000", "-1.0,1.6,-600"]


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda r: r[:2] + ["0.5,0,-5000"] + r[3:], r"line 4 .*not passive"),
        (lambda r: r[:3] + ["0.5,1.6,5000"] + r[4:], r"line 5 .*decrease strictly with current"),
        (lambda r: r[:4] + ["1.0,0,4000"] + r[5:], r"line 6 .*decreases with speed"),
        (lambda r: r[:-1], r"grid incomplete.*\|v\|=1.0 m/s at i=1.6 A"),
        (lambda r: r + ["0,0,10"], r"line 10 .*0 N at v = 0"),
        (lambda r: r + ["0.5,0,5000"], r"line 10 .*duplicates"),
        (lambda r: r[:1] + ["-0.5,abc,-400"] + r[2:], r"line 3: not a number"),
        (lambda r: r[:1] + ["-0.5,1.6,nan"] + r[2:], r"line 3 .*finite"),
        (lambda r: [x.replace(",0,", ",0.2,") for x in r], r"currents must start at 0 A"),
        (lambda r: [x for x in r if x.startswith("-")], r"no rebound"),
    ],
)
def test_invalid_csv_rejected(tmp_path: Path, edit, match: str) -> None:
    TabulatedDamperMap.from_csv(_write(tmp_path, GOOD))  # the unedited table is valid
    with pytest.raises(ValueError, match=match):
        TabulatedDamperMap.from_csv(_write(tmp_path, edit(GOOD)))


def test_bad_header_rejected(tmp_path: Path) -> None:
    path = tmp_path / "h.csv"
    path.write_text("v,i,F\n0.5,0,100\n")
    with pytest.raises(ValueError, match="line 1: header must be velocity_mps,current_A,force_N"):
        TabulatedDamperMap.from_csv(path)


def test_crossing_interpolants_rejected() -> None:
    """Ordered nodes whose PCHIP curves cross between nodes are caught on load."""
    v = [0.1, 0.2, 1.0, 0.1, 0.2, 1.0, -1.0, -1.0]
    i = [0.0, 0.0, 0.0, 1.6, 1.6, 1.6, 0.0, 1.6]
    f = [10.0, 20.0, 5000.0, 9.0, 4000.0, 4001.0, -100.0, -50.0]
    with pytest.raises(ValueError, match="decrease strictly|cross"):
        TabulatedDamperMap(v, i, f)
    f = [100.0, 200.0, 5000.0, 10.0, 190.0, 4999.0, -100.0, -50.0]
    with pytest.raises(ValueError, match="cross near"):
        TabulatedDamperMap(v, i, f)


# --- dynamics ---------------------------------------------------------------------------------


H = 5e-4


def _drive(d: ContinuouslyVariableDamper, v: float, n: int) -> list[dict[str, float]]:
    out = []
    for k in range(n):
        d.prepare(k * H, H, 0.0, v)
        d.commit(k * H, H, 0.0, v)
        out.append(d.signals())
    return out


def test_current_step_reaches_63_percent_at_T_el() -> None:
    d = ContinuouslyVariableDamper(PARAMETRIC)
    d.set_command(5.0, 1.6)  # clipped to i_max
    n = round(0.012 / H)
    sig = _drive(d, 0.0, 2 * n)
    assert sig[n - 1]["i_c"] == pytest.approx(1.6 * (1 - math.exp(-1)), rel=1e-12)
    assert sig[2 * n - 1]["i_r"] == pytest.approx(1.6 * (1 - math.exp(-2)), rel=1e-12)
    assert sig[0]["i_c_cmd"] == 1.6


def test_force_lag_reaches_63_percent_at_T_mech() -> None:
    d = ContinuouslyVariableDamper(PARAMETRIC)  # 0 A: hardest
    f_s = float(PARAMETRIC.force(0.5, 0, 0))
    sig = _drive(d, 0.5, 40)
    a = H / 0.008
    for k in (1, 16, 40):  # implicit Euler, closed form
        assert sig[k - 1]["F_d"] == pytest.approx(f_s * (1 - (1 + a) ** -k), rel=1e-12)
    f = np.array([s["F_d"] for s in sig]) / f_s
    n63 = int(np.argmax(f >= 1 - math.exp(-1))) + 1
    assert 0.008 <= n63 * H <= 0.008 + H + 1e-12  # 63 % within one step after T_mech
    assert sig[-1]["F_ds"] == pytest.approx(f_s)
    assert sig[-1]["P_diss"] == pytest.approx(sig[-1]["F_d"] * 0.5)


def test_static_damper_follows_map_at_once() -> None:
    d = ContinuouslyVariableDamper(PARAMETRIC, lag=False)
    sig = _drive(d, -0.4, 1)
    assert sig[0]["F_d"] == pytest.approx(float(PARAMETRIC.force(-0.4, 0, 0)))


def test_element_protocol_state_and_step_force() -> None:
    d = ContinuouslyVariableDamper(TABLE, joint="strut")
    assert isinstance(d, JointForceElement)
    d.set_command(0.4, 0.9)
    _drive(d, 0.3, 7)
    state = d.get_state()
    sf = d.prepare(0.0, H, 0.0, 0.35)
    assert sf.damping >= 0
    other = ContinuouslyVariableDamper(TABLE)
    other.set_state(state)
    assert other.signals() == d.signals()
    assert other.prepare(0.0, H, 0.0, 0.35) == sf
    # applied force over the step equals the committed force for the linearised velocity
    d.commit(0.0, H, 0.0, 0.35)
    assert -(sf.force - sf.damping * 0.35) == pytest.approx(d.signals()["F_d"], rel=1e-12)
    with pytest.raises(ValueError, match="state"):
        other.set_state((1.0, 2.0))
    with pytest.raises(ValueError, match="finite"):
        d.set_command(float("nan"), 0.0)
    with pytest.raises(ValueError, match="h must be"):
        d.prepare(0.0, 0.0, 0.0, 0.1)


# --- MuJoCo coupling --------------------------------------------------------------------------

MASS, STIFF, G = 9.0, 78_000.0, 9.81  # a 9 kg rod on a ~ 33 kN/m / 0.65^2 strut spring
MJCF = f"""
<mujoco model="damper_test">
  <option timestep="{H}" integrator="Euler" gravity="0 0 -{G}"/>
  <worldbody>
    <body name="rod">
      <joint name="strut" type="slide" axis="0 0 1" stiffness="{STIFF}" springref="0"/>
      <geom type="sphere" size="0.05" mass="{MASS}" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>
"""


def _free_decay(element: ContinuouslyVariableDamper, v0: float, n: int) -> np.ndarray:
    """Mechanical energy (J) per step of the rod released at equilibrium with speed ``v0``.

    Order per step: reset the extra damping, mj_step1 (which computes the passive damper force
    with dof_damping), prepare, then add the extra damping to dof_damping for the implicit
    factor in mj_step2 and its explicit part ``-damping * qvel`` to qfrc_applied (mj_step1 has
    already computed qfrc_passive without it), mj_step2, commit.
    """
    model = mujoco.MjModel.from_xml_string(MJCF)
    data = mujoco.MjData(model)
    dof = model.jnt_dofadr[model.joint(element.joint).id]
    base = float(model.dof_damping[dof])
    q_eq = -MASS * G / STIFF
    data.qpos[0], data.qvel[0] = q_eq, v0
    energy = []
    for _ in range(n):
        model.dof_damping[dof] = base
        mujoco.mj_step1(model, data)
        t, q, qd = data.time, float(data.qpos[0]), float(data.qvel[0])
        sf = element.prepare(t, H, q, qd)
        model.dof_damping[dof] = base + sf.damping
        data.qfrc_applied[dof] = sf.force - sf.damping * qd
        mujoco.mj_step2(model, data)
        element.commit(t, H, float(data.qpos[0]), float(data.qvel[0]))
        energy.append(0.5 * MASS * data.qvel[0] ** 2 + 0.5 * STIFF * (data.qpos[0] - q_eq) ** 2)
    return np.array(energy)


def test_coupling_matches_implicit_step() -> None:
    """One step through MuJoCo equals ``m (v+ - v) / h = -k q + f - d v+`` solved by hand."""
    d = ContinuouslyVariableDamper(PARAMETRIC)
    d.set_state((0.0, 0.0, 1500.0, 0.8, 0.0, 0.0))
    probe = ContinuouslyVariableDamper(PARAMETRIC)
    probe.set_state(d.get_state())
    sf = probe.prepare(0.0, H, -MASS * G / STIFF, 0.8)
    v_ref = (0.8 + H * sf.force / MASS) / (1 + H * sf.damping / MASS)
    e = _free_decay(d, 0.8, 1)
    assert e[0] == pytest.approx(0.5 * MASS * v_ref**2 + 0.5 * STIFF * (H * v_ref) ** 2, rel=1e-12)


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_static_damper_energy_never_grows(scale: float) -> None:
    m = ParametricDamperMap(DamperMapParams().scaled(scale))
    e = _free_decay(ContinuouslyVariableDamper(m, lag=False), 1.0, 2000)
    assert np.all(np.diff(e) <= 1e-12 * e[0])
    assert np.all(e <= 0.5 * MASS)
    if scale == 1.0:
        assert e[-1] < 1e-6 * e[0]  # settled
    else:  # so hard that the rod creeps back at k q / c: settles in velocity, slowly in position
        assert e[-1] < e[0]


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_lagged_damper_stable_and_settles(scale: float) -> None:
    """The lag stores energy (Maxwell-like), so the mechanical energy may rise briefly after a
    velocity reversal, but never above its start and the decay settles."""
    m = ParametricDamperMap(DamperMapParams().scaled(scale))
    d = ContinuouslyVariableDamper(m)
    e = _free_decay(d, 1.0, 4000)
    assert np.all(np.isfinite(e))
    assert np.max(e) <= 0.5 * MASS * 1.0**2
    assert abs(d.signals()["v"]) < 1e-3
    if scale == 1.0:
        assert e[-1] < 1e-6 * e[0]


# --- validation report ------------------------------------------------------------------------


def test_validation_report(tmp_path: Path) -> None:
    r = run_damper_validation(tmp_path)
    assert r["figures"] == ["damper_force_velocity.png", "damper_inverse_error.png",
                            "damper_step_response.png", "damper_surface.png"]
    assert all((tmp_path / f).stat().st_size > 10_000 for f in r["figures"])
    assert r["passivity_violations"]["parametric"] == 0
    assert r["passivity_violations"]["tabulated"] == 0
    assert r["inverse_round_trip"]["parametric"]["max_rel"] < 1e-9
    assert r["tabulated_vs_parametric"]["max_rel_to_hard_force"] < 0.005
    tc = r["time_constants_s"]
    assert tc["T_el_measured"] == pytest.approx(tc["T_el_given"], rel=1e-6)  # exact ZOH
    # implicit Euler lags by about h/2 at h = 0.5 ms
    assert tc["T_mech_given"] < tc["T_mech_measured"] < tc["T_mech_given"] + 0.6 * tc["h"]
    json.dumps(r)


# --- scalar fast path -------------------------------------------------------------------------

SCALAR_MAPS = {**MAPS, "parametric_linear_weight":
               ParametricDamperMap(DamperMapParams(current_shape=0.0))}


def _seeded_samples(n: int = 3000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random velocities (with exact zeros, table nodes and beyond the last node) and currents
    (some outside [0, i_max], to exercise the clipping)."""
    rng = np.random.default_rng(20240611)
    v = rng.uniform(-3.0, 3.0, n)
    v[:50] = 0.0
    v[50:150] = rng.choice(np.concatenate([-SPEEDS, SPEEDS]), 100)
    v[150:200] = rng.uniform(-1e-4, 1e-4, 50)
    i_c, i_r = rng.uniform(-0.2, 1.8, n), rng.uniform(-0.2, 1.8, n)
    i_c[200:260], i_r[260:320] = rng.choice(CURRENTS, 60), rng.choice(CURRENTS, 60)
    return v, i_c, i_r


@pytest.mark.parametrize("name", SCALAR_MAPS)
def test_scalar_path_matches_array_path(name: str) -> None:
    """The float path follows the array code operation by operation; only ``math`` vs numpy
    rounding of tanh/expm1 in the last bit may differ (the tabulated map is bitwise equal)."""
    m = SCALAR_MAPS[name]
    v, i_c, i_r = _seeded_samples()
    f_arr, s_arr = m.force(v, i_c, i_r), m.dforce_dv(v, i_c, i_r)
    f_sc = np.array([m.force_scalar(*x) for x in zip(v.tolist(), i_c.tolist(), i_r.tolist())])
    s_sc = np.array([m.dforce_dv_scalar(*x) for x in zip(v.tolist(), i_c.tolist(), i_r.tolist())])
    np.testing.assert_allclose(f_sc, f_arr, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(s_sc, s_arr, rtol=1e-12, atol=0.0)
    assert np.all(f_sc[v == 0] == 0.0)
    # the public API on scalars takes the fast path and still returns numpy scalars
    f_pub = m.force(float(v[7]), float(i_c[7]), float(i_r[7]))
    assert isinstance(f_pub, np.float64) and f_pub == f_sc[7]
    assert m.dforce_dv(float(v[7]), float(i_c[7]), float(i_r[7])) == s_sc[7]
    assert math.isnan(m.force_scalar(math.nan, 0.5, 0.5))
    if name == "tabulated":
        np.testing.assert_array_equal(f_sc, f_arr)
        np.testing.assert_array_equal(s_sc, s_arr)


@pytest.mark.parametrize("name", SCALAR_MAPS)
def test_scalar_inverse_matches_array_inverse(name: str) -> None:
    """Every reason occurs; currents agree to 1e-12 (relative, or of i_max near 0 A where the
    relative error of a tiny current is meaningless), forces to 1e-12 relative."""
    m = SCALAR_MAPS[name]
    v, i_c, i_r = _seeded_samples()
    rng = np.random.default_rng(7)
    f = m.force(v, i_c, i_r) * rng.uniform(-0.3, 1.5, v.size)
    f[:25] = 0.0  # at rest: "ok"; the other zero-velocity rows ask for force: "zero_velocity"
    f[25:50] = rng.uniform(-500, 500, 25)
    f[320:400] = m.force(v[320:400], 0.0, 0.0) * 3.0  # too hard
    arr = m.inverse(f, v)
    scal = [m.inverse(a, b) for a, b in zip(f.tolist(), v.tolist())]
    assert {c.reason for c in scal} == {"ok", "wrong_sign", "too_hard", "too_soft",
                                        "zero_velocity"}
    assert [c.reason for c in scal] == arr.reason.tolist()
    assert [bool(c.saturated) for c in scal] == arr.saturated.tolist()
    for field in ("i_c", "i_r"):
        np.testing.assert_allclose([getattr(c, field) for c in scal], getattr(arr, field),
                                   rtol=1e-12, atol=1e-12 * m.i_max)
    np.testing.assert_allclose([c.force_achievable for c in scal], arr.force_achievable,
                               rtol=1e-12, atol=1e-9)
    assert isinstance(scal[0].i_c, float) and isinstance(scal[0].reason, str)
    with pytest.raises(ValueError, match="finite"):
        m.inverse(math.inf, 0.1)


@settings(max_examples=200, deadline=None)
@given(v=velocity, i_c=st.floats(-1.0, 3.0), i_r=st.floats(-1.0, 3.0),
       scale=st.floats(-0.5, 2.0))
def test_scalar_path_matches_array_path_hypothesis(v: float, i_c: float, i_r: float,
                                                   scale: float) -> None:
    for m in SCALAR_MAPS.values():
        f_arr = float(m.force(np.array([v]), np.array([i_c]), np.array([i_r]))[0])
        assert m.force_scalar(v, i_c, i_r) == pytest.approx(f_arr, rel=1e-12, abs=0.0)
        s_arr = float(m.dforce_dv(np.array([v]), np.array([i_c]), np.array([i_r]))[0])
        assert m.dforce_dv_scalar(v, i_c, i_r) == pytest.approx(s_arr, rel=1e-12, abs=0.0)
        f_des = scale * f_arr
        a, s = m.inverse(np.array([f_des]), np.array([v])), m.inverse(f_des, v)
        assert s.reason == a.reason[0] and s.saturated == a.saturated[0]
        assert s.i_c == pytest.approx(a.i_c[0], rel=1e-12, abs=1e-12 * m.i_max)
        assert s.i_r == pytest.approx(a.i_r[0], rel=1e-12, abs=1e-12 * m.i_max)


class _ArrayOnlyMap:
    """A DamperMap without the scalar methods: the element must fall back to numpy."""

    def __init__(self, inner: DamperMap) -> None:
        self.inner, self.i_max = inner, inner.i_max

    def force(self, v, i_c, i_r):
        return self.inner.force(np.asarray(v), np.asarray(i_c), np.asarray(i_r))

    def dforce_dv(self, v, i_c, i_r):
        return self.inner.dforce_dv(np.asarray(v), np.asarray(i_c), np.asarray(i_r))

    def force_range(self, v):
        return self.inner.force_range(v)

    def inverse(self, force_des, v_est):
        return self.inner.inverse(np.asarray(force_des), np.asarray(v_est))


@pytest.mark.parametrize("name", MAPS)
def test_element_fast_path_matches_array_map(name: str) -> None:
    """The element on the scalar path steps like the same element on an array-only map."""
    inner = MAPS[name]
    fast, slow = ContinuouslyVariableDamper(inner), ContinuouslyVariableDamper(_ArrayOnlyMap(inner))
    assert isinstance(slow.map, DamperMap)
    rng = np.random.default_rng(3)
    for k in range(400):
        if k % 40 == 0:
            cmd = rng.uniform(-0.2, 1.8, 2).tolist()
            fast.set_command(*cmd)
            slow.set_command(*cmd)
        v = 0.0 if k % 97 == 0 else float(rng.uniform(-1.5, 1.5))
        a, b = fast.prepare(k * H, H, 0.0, v), slow.prepare(k * H, H, 0.0, v)
        assert a.force == pytest.approx(b.force, rel=1e-12, abs=1e-9)
        assert a.damping == pytest.approx(b.damping, rel=1e-12)
        fast.commit(k * H, H, 0.0, v)
        slow.commit(k * H, H, 0.0, v)
    for key, value in slow.signals().items():
        assert fast.signals()[key] == pytest.approx(value, rel=1e-12, abs=1e-9), key
    assert all(type(x) is float for x in fast.get_state())


# --- hot-path caches: bit-identical to the uncached formulas -----------------------------------


def _bits(x: float) -> bytes:
    return np.float64(x).tobytes()


@pytest.mark.parametrize("name", SCALAR_MAPS)
def test_inverse_currents_equals_inverse_exactly(name: str) -> None:
    """``inverse_currents`` is ``inverse()``'s (i_c, i_r), bit for bit, for every reason."""
    m = SCALAR_MAPS[name]
    v, i_c, i_r = _seeded_samples()
    rng = np.random.default_rng(11)
    f = m.force(v, i_c, i_r) * rng.uniform(-0.3, 1.5, v.size)
    f[:25] = 0.0
    f[25:50] = rng.uniform(-500, 500, 25)
    f[320:400] = m.force(v[320:400], 0.0, 0.0) * 3.0
    reasons = set()
    for a, b in zip(f.tolist(), v.tolist()):
        cmd = m.inverse(a, b)
        reasons.add(cmd.reason)
        fast = m.inverse_currents(a, b)
        assert type(fast) is tuple and len(fast) == 2
        assert type(fast[0]) is float and type(fast[1]) is float
        assert (_bits(fast[0]), _bits(fast[1])) == (_bits(cmd.i_c), _bits(cmd.i_r))
    assert reasons == {"ok", "wrong_sign", "too_hard", "too_soft", "zero_velocity"}
    # numpy / int scalars convert like inverse(); arrays give inverse()'s arrays
    assert m.inverse_currents(np.float64(f[400]), np.float64(v[400])) == m.inverse_currents(
        float(f[400]), float(v[400]))
    assert m.inverse_currents(0, 0) == (m.i_max, m.i_max)
    ic, ir = m.inverse_currents(f, v)
    arr = m.inverse(f, v)
    np.testing.assert_array_equal(ic, arr.i_c)
    np.testing.assert_array_equal(ir, arr.i_r)
    with pytest.raises(ValueError, match="finite"):
        m.inverse_currents(math.nan, 0.1)
    with pytest.raises(ValueError, match="finite"):
        m.inverse_currents(100.0, math.inf)


@pytest.mark.parametrize("name", SCALAR_MAPS)
def test_fast_command_and_step_force_are_ordinary_instances(name: str) -> None:
    m = SCALAR_MAPS[name]
    cmd = m.inverse(800.0, 0.13)
    assert type(cmd) is DamperCommand
    assert cmd == DamperCommand(i_c=cmd.i_c, i_r=cmd.i_r, force_achievable=cmd.force_achievable,
                                saturated=cmd.saturated, reason=cmd.reason)
    with pytest.raises(AttributeError):
        cmd.i_c = 0.0  # still frozen
    d = ContinuouslyVariableDamper(m)
    sf = d.prepare(0.0, H, 0.0, 0.2)
    assert type(sf) is StepForce and sf == StepForce(force=sf.force, damping=sf.damping)
    assert hash(sf) == hash(StepForce(force=sf.force, damping=sf.damping))
    with pytest.raises(AttributeError):
        sf.force = 1.0


def test_fused_parametric_scalar_path_equals_unfused() -> None:
    """The fused ``force_scalar`` / ``dforce_dv_scalar`` (with the weight memo) give exactly
    the generic per-direction composition, and a new ``params`` drops the memo."""
    for m in (PARAMETRIC, SCALAR_MAPS["parametric_linear_weight"]):
        v, i_c, i_r = _seeded_samples()
        for a, b, c in zip(v.tolist(), i_c.tolist(), i_r.tolist()):
            for _ in range(2):  # second time through the memo
                ref = m._signed1(a, m._clip1(b), m._clip1(c))
                assert _bits(m.force_scalar(a, b, c)) == _bits(ref)
                cc, rr = m._clip1(b), m._clip1(c)
                if a > 0:
                    s_ref = m._magnitude_slope1(True, a, rr)
                elif a < 0:
                    s_ref = m._magnitude_slope1(False, -a, cc)
                else:
                    s_ref = max(m._magnitude_slope1(True, 0.0, rr),
                                m._magnitude_slope1(False, 0.0, cc))
                assert _bits(m.dforce_dv_scalar(a, b, c)) == _bits(s_ref)
    m = ParametricDamperMap()
    before = m.force_scalar(0.3, 0.5, 0.5)
    m.params = DamperMapParams().scaled(2.0)
    assert m.force_scalar(0.3, 0.5, 0.5) == ParametricDamperMap(
        DamperMapParams().scaled(2.0)).force_scalar(0.3, 0.5, 0.5) != before


class _ReferenceElement:
    """The element's step written out without any cache (the formulas of the class docstring,
    every constant recomputed, the map's generic unfused scalar path)."""

    def __init__(self, m, dynamics: DamperDynamicsParams, lag: bool) -> None:
        self.m, self.dyn, self.lag = m, dynamics, lag
        self.i_c = self.i_r = self.cmd_c = self.cmd_r = self.f = self.v = 0.0

    def _force(self, v: float, i_c: float, i_r: float) -> float:
        m = self.m
        return m._signed1(v, m._clip1(i_c), m._clip1(i_r))

    def _currents(self, h: float) -> tuple[float, float]:
        e = math.exp(-h / self.dyn.T_el)
        c, r = self.cmd_c, self.cmd_r
        return c + (self.i_c - c) * e, r + (self.i_r - r) * e

    def prepare(self, h: float, qd: float) -> tuple[float, float]:
        i_c, i_r = self._currents(h)
        c = self._force(qd, i_c, i_r) / qd if qd != 0.0 else self.m.dforce_dv_scalar(qd, i_c, i_r)
        if not self.lag:
            return 0.0, c
        a = h / self.dyn.T_mech
        return -self.f / (1.0 + a), a * c / (1.0 + a)

    def commit(self, h: float, qd: float) -> None:
        self.i_c, self.i_r = i_c, i_r = self._currents(h)
        f_s = self._force(qd, i_c, i_r)
        if self.lag:
            a = h / self.dyn.T_mech
            self.f = (self.f + a * f_s) / (1.0 + a)
        else:
            self.f = f_s
        self.v = qd


@pytest.mark.parametrize("lag", [True, False])
@pytest.mark.parametrize("name", SCALAR_MAPS)
def test_element_caches_are_bit_identical(name: str, lag: bool) -> None:
    """Cached step constants and weights change no bit: changing and held commands (currents
    settling exactly), zero velocity, sign changes within a step, a change of ``h`` and of
    ``dynamics`` mid-run."""
    m = SCALAR_MAPS[name]
    dyn = DamperDynamicsParams()
    d, ref = ContinuouslyVariableDamper(m, dyn, lag=lag), _ReferenceElement(m, dyn, lag)
    rng = np.random.default_rng(5)
    for k in range(6000):
        if k % 2 == 0:
            held = (k // 1000) % 2 or k >= 3500  # the last 2500 steps settle
            cmd = [0.6, 0.6] if held else rng.uniform(-0.2, 1.8, 2).tolist()
            d.set_command(*cmd)
            ref.cmd_c, ref.cmd_r = (min(max(x, 0.0), m.i_max) for x in cmd)
        h = (H, 2.5e-4, 1e-3)[(k // 700) % 3]
        if k == 3000:
            d.dynamics = ref.dyn = DamperDynamicsParams(T_el=0.02, T_mech=0.005)
        v = 0.0 if k % 97 == 0 else float(rng.uniform(-1.5, 1.5))
        sf = d.prepare(k * H, h, 0.0, v)
        f, damping = ref.prepare(h, v)
        assert (_bits(sf.force), _bits(sf.damping)) == (_bits(f), _bits(damping))
        v2 = -v if k % 11 == 0 else v + float(rng.uniform(-0.01, 0.01))
        d.commit(k * H, h, 0.0, v2)
        ref.commit(h, v2)
        state = (ref.i_c, ref.i_r, ref.f, ref.v, ref.cmd_c, ref.cmd_r)
        assert [_bits(x) for x in d.get_state()] == [_bits(x) for x in state]
    # A held command: the currents reach a fixed point (the command or an ulp from it, where
    # ``c + (i - c) e`` rounds back to ``i``), so the weight memo also hits across steps.
    before = d.get_state()[:2]
    d.prepare(0.0, h, 0.0, 0.1)
    d.commit(0.0, h, 0.0, 0.1)
    assert d.get_state()[:2] == before
    assert before == pytest.approx((0.6, 0.6), abs=1e-12)


def test_cached_step_size_still_validated() -> None:
    d = ContinuouslyVariableDamper(PARAMETRIC)
    d.prepare(0.0, H, 0.0, 0.1)
    d.commit(0.0, H, 0.0, 0.1)
    for bad in (math.nan, 0.0, -H, 2.0):
        with pytest.raises(ValueError, match="h must be"):
            d.prepare(0.0, bad, 0.0, 0.1)
        with pytest.raises(ValueError, match="h must be"):
            d.commit(0.0, bad, 0.0, 0.1)
    d.prepare(0.0, H, 0.0, 0.1)  # the good step size still works after the failures
