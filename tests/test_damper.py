"""Tests of the continuously variable damper against mathematics: the closed-form map, passivity,
the inverse, the table, the lags' closed-form step responses, MuJoCo coupling."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridsusp_mj.analysis.validate_damper import run_damper_validation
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
from hybridsusp_mj.forces import JointForceElement

PARAMETRIC = ParametricDamperMap()
SPEEDS = np.concatenate([np.geomspace(0.005, 0.2, 20, endpoint=False), np.linspace(0.2, 1.5, 20)])
CURRENTS = np.linspace(0.0, 1.6, 17)
TABLE = TabulatedDamperMap.sample(PARAMETRIC, SPEEDS, CURRENTS)
MAPS = {"parametric": PARAMETRIC, "tabulated": TABLE}

# Parametric maps away from the defaults: scaled and linear in current; strongly curved, with
# zero high-speed slopes and another i_max.
MAP_VARIANTS = {
    "default": DamperMapParams(),
    "scaled_linear": DamperMapParams(current_shape=0.0).scaled(37.0),
    "curved": DamperMapParams(
        i_max=2.3, current_shape=20.0,
        rebound_hard=DigressiveCurve(c_low=40_000.0, c_high=0.0, v_knee=0.07),
        rebound_soft=DigressiveCurve(c_low=1_000.0, c_high=0.0, v_knee=0.07),
        compression_hard=DigressiveCurve(c_low=9_000.0, c_high=2_000.0, v_knee=2.0),
        compression_soft=DigressiveCurve(c_low=8_999.0, c_high=2_000.0, v_knee=0.001)),
}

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
    """docs/physics.md section 12: 0.5 m/s rebound ~5 kN hard, ~0.8 kN soft; compression half."""
    assert PARAMETRIC.force(0.5, 0, 0) == pytest.approx(5000, rel=0.02)
    assert PARAMETRIC.force(0.5, 0, 1.6) == pytest.approx(800, rel=0.02)
    assert -PARAMETRIC.force(-0.5, 0, 0) == pytest.approx(2500, rel=0.02)
    assert -PARAMETRIC.force(-0.5, 1.6, 0) == pytest.approx(400, rel=0.02)


def _closed_form(p: DamperMapParams, v: np.ndarray, i_c: np.ndarray, i_r: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(F_ds, dF_ds/dv) written out from the documented formulas (DigressiveCurve and
    DamperMapParams docstrings), with ``exp`` where the kernels use ``expm1``."""
    def curve(c: DigressiveCurve, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        th = np.tanh(s / c.v_knee)
        return (c.c_high * s + (c.c_low - c.c_high) * c.v_knee * th,
                c.c_high + (c.c_low - c.c_high) * (1 - th**2))

    def weight(i: np.ndarray) -> np.ndarray:
        x = np.clip(i, 0.0, p.i_max) / p.i_max
        k = p.current_shape
        return 1 - x if k == 0 else (np.exp(-k * x) - np.exp(-k)) / (1 - np.exp(-k))

    s = np.abs(v)
    (mrh, srh), (mrs, srs) = curve(p.rebound_hard, s), curve(p.rebound_soft, s)
    (mch, sch), (mcs, scs) = curve(p.compression_hard, s), curve(p.compression_soft, s)
    w_r, w_c = weight(i_r), weight(i_c)
    force = np.where(v > 0, mrs + w_r * (mrh - mrs), -(mcs + w_c * (mch - mcs)))
    slope = np.where(v > 0, srs + w_r * (srh - srs), scs + w_c * (sch - scs))
    return np.where(v == 0, 0.0, force), slope


@pytest.mark.parametrize("variant", MAP_VARIANTS)
def test_parametric_map_is_the_closed_form(variant: str) -> None:
    """Force and slope equal the documented blend of the two digressive curves, for currents
    inside and outside [0, i_max] (clipped), at 0 A and i_max exactly the curves themselves."""
    p = MAP_VARIANTS[variant]
    m = ParametricDamperMap(p)
    rng = np.random.default_rng(1)
    v = np.concatenate([rng.uniform(-3, 3, 4000), np.geomspace(1e-6, 10, 50), -np.geomspace(1e-6, 10, 50)])
    i_c, i_r = rng.uniform(-0.5, p.i_max + 0.5, v.size), rng.uniform(-0.5, p.i_max + 0.5, v.size)
    force, slope = _closed_form(p, v, i_c, i_r)
    scale = np.abs(_closed_form(p, v, np.zeros_like(v), np.zeros_like(v))[0])
    np.testing.assert_allclose(m.force(v, i_c, i_r), force, rtol=1e-12, atol=1e-12 * scale.max())
    # the slope's terms are of the size c_low, so its rounding is too (where c_high = 0 it
    # tends to 0 and a relative bound alone is meaningless)
    c_low = max(p.rebound_hard.c_low, p.compression_hard.c_low)
    np.testing.assert_allclose(m.dforce_dv(v, i_c, i_r), slope, rtol=1e-12, atol=1e-14 * c_low)
    s = np.geomspace(1e-4, 5.0, 200)
    np.testing.assert_allclose(m.force(s, 0.0, 0.0), p.rebound_hard.magnitude(s), rtol=1e-13)
    np.testing.assert_allclose(m.force(s, 0.0, p.i_max), p.rebound_soft.magnitude(s), rtol=1e-13)
    np.testing.assert_allclose(-m.force(-s, 0.0, 0.0), p.compression_hard.magnitude(s), rtol=1e-13)
    np.testing.assert_allclose(-m.force(-s, p.i_max, 0.0), p.compression_soft.magnitude(s),
                               rtol=1e-13)
    np.testing.assert_allclose(m.dforce_dv(s, 0.0, 0.0), p.rebound_hard.slope(s), rtol=1e-13,
                               atol=1e-14 * c_low)


@pytest.mark.parametrize("name", MAPS)
def test_edge_inputs(name: str) -> None:
    """0 N (not -0 N) at v = +-0, NaN stays NaN, currents beyond the range act clipped, huge
    and tiny speeds stay finite and passive; scalars give numpy scalars, shapes broadcast."""
    m = MAPS[name]
    assert math.copysign(1.0, m.force(-0.0, 0.3, 0.3)) == 1.0 and m.force(0.0, 0.3, 0.3) == 0.0
    assert math.isnan(m.force(math.nan, 0.5, 0.5))
    for v in (0.3, -0.3):
        assert m.force(v, -5.0, -5.0) == m.force(v, 0.0, 0.0)
        assert m.force(v, 1e6, 1e6) == m.force(v, m.i_max, m.i_max)
    v = np.array([5e-324, 1e-300, 1e-12, 1e3, 1e9])
    for sign in (1.0, -1.0):
        f = m.force(sign * v, 0.0, 0.0)
        assert np.all(np.isfinite(f)) and np.all(f * sign >= 0)
    assert isinstance(m.force(0.1, 0.0, 0.0), np.float64)
    assert m.force(np.zeros((3, 1)), np.zeros(4), 0.0).shape == (3, 4)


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


ROUND_TRIP_MAPS = {**MAPS, "scaled_linear": ParametricDamperMap(MAP_VARIANTS["scaled_linear"])}


@pytest.mark.parametrize("name", ROUND_TRIP_MAPS)
def test_inverse_round_trip(name: str) -> None:
    """The inverses are exact algebraic inverses (closed form; linear blend between nodes), so
    only rounding remains: a few ulp of the force times the conditioning
    ``|F_hard| / (|F_hard| - |F_soft|) < 10``; 1e-9 relative leaves ample room."""
    m = ROUND_TRIP_MAPS[name]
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
    one = m.inverse(float(f[3, 70]), float(v[3, 70]))
    assert (one.i_c, one.i_r) == m.inverse_currents(float(f[3, 70]), float(v[3, 70]))
    assert isinstance(one, DamperCommand) and isinstance(one.i_c, float)
    assert one.reason == "ok" and one.saturated is False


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


def test_table_is_linear_in_current_and_beyond_the_last_node() -> None:
    """Between current nodes the force blends linearly; beyond the last speed node each curve
    continues with its end slope (the documented extension), so the slope there is constant."""
    c0, c1 = CURRENTS[3], CURRENTS[4]
    for v in (0.37, -0.81):
        f0, f1 = TABLE.force(v, c0, c0), TABLE.force(v, c1, c1)
        for t in (0.25, 0.5, 0.9):
            i = c0 + t * (c1 - c0)
            assert TABLE.force(v, i, i) == pytest.approx(f0 + t * (f1 - f0), rel=1e-12)
    s_end = SPEEDS[-1]
    for i in (0.0, 0.65, 1.6):
        end_slope = TABLE.dforce_dv(s_end + 0.5, i, i)
        assert TABLE.dforce_dv(s_end + 3.0, i, i) == end_slope > 0
        for dv in (0.1, 1.0):
            assert TABLE.force(s_end + dv, i, i) == pytest.approx(
                TABLE.force(s_end, i, i) + dv * end_slope, rel=1e-12)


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


def test_current_step_is_the_exact_first_order_response() -> None:
    """``G_el``: after a command step the currents are ``i* (1 - exp(-t / T_el))`` at every
    step, also across changes of the step size (the zero-order hold is exact)."""
    d = ContinuouslyVariableDamper(PARAMETRIC)
    d.set_command(5.0, 1.6)  # clipped to i_max
    assert d.get_state()[4:] == (1.6, 1.6)
    t, times, currents = 0.0, [], []
    for k in range(300):
        h = (H, 2.5e-4, 1e-3)[(k // 50) % 3]
        d.prepare(t, h, 0.0, 0.0)
        d.commit(t, h, 0.0, 0.0)
        t += h
        times.append(t)
        currents.append(d.get_state()[:2])
    expected = 1.6 * -np.expm1(-np.array(times) / 0.012)
    np.testing.assert_allclose(np.array(currents), np.stack([expected, expected], axis=1),
                               rtol=1e-12)


def test_force_lag_step_response() -> None:
    """``G_m`` by implicit Euler: ``F_k = F_s (1 - (1 + a)^-k)`` exactly, which stays within
    ``a / (2e)`` (its largest gap, at t = T_mech) of the continuous ``F_s (1 - exp(-t / T_mech))``
    and crosses 63 % within one step after T_mech."""
    d = ContinuouslyVariableDamper(PARAMETRIC)  # 0 A: hardest
    f_s = float(PARAMETRIC.force(0.5, 0, 0))
    sig = _drive(d, 0.5, 200)
    a = H / 0.008
    k = np.arange(1, 201)
    f = np.array([s["F_d"] for s in sig]) / f_s
    np.testing.assert_allclose(f, 1 - (1 + a) ** -k, rtol=1e-12)
    gap = np.abs(f - (1 - np.exp(-k * H / 0.008)))
    assert gap.max() <= 1.05 * a / (2 * math.e)
    assert gap.max() > 0.9 * a / (2 * math.e)  # and the bound is the actual gap
    n63 = int(np.argmax(f >= 1 - math.exp(-1))) + 1
    assert 0.008 <= n63 * H <= 0.008 + H + 1e-12
    assert sig[-1]["F_ds"] == pytest.approx(f_s, rel=1e-12)
    assert sig[-1]["P_diss"] == sig[-1]["F_d"] * 0.5


@pytest.mark.parametrize("name", MAPS)
def test_step_force_is_the_passive_secant(name: str) -> None:
    """Without the lag, the joint force over a step is ``-c v+`` with the secant
    ``c = F_ds(v) / v >= 0``: through the static map at ``v+ = v`` and passive for every end
    velocity ``v+``, also one that reverses within the step. The tangent line would not be: a
    digressive curve's tangent has an intercept of the sign of ``v``."""
    m = MAPS[name]
    d = ContinuouslyVariableDamper(m, lag=False)
    v_next = np.linspace(-2.0, 2.0, 81)
    for v in np.concatenate([np.linspace(-2.0, 2.0, 41), [1e-6, -1e-6]]):
        for i in (0.0, 0.7, 1.6):
            d.set_state((i, i, 0.0, 0.0, i, i))
            sf = d.prepare(0.0, H, 0.0, float(v))
            assert sf.force == 0.0 and sf.damping >= 0.0
            damper_force = sf.damping * v_next  # F_d = -(joint force) = -(force - damping v+)
            assert np.all(damper_force * v_next >= 0.0)
            if v != 0.0:
                assert sf.damping * v == pytest.approx(float(m.force(v, i, i)), rel=1e-12)
            else:
                assert sf.damping == float(m.dforce_dv(0.0, i, i))
    v = 0.5
    tangent = float(m.dforce_dv(v, 0.0, 0.0))
    intercept = float(m.force(v, 0.0, 0.0)) - tangent * v
    assert intercept > 0.0  # so at v+ = -0.01 the tangent gives F_d > 0 while v+ < 0
    assert (intercept + tangent * -0.01) * -0.01 < 0.0


def test_set_command_clips_to_the_current_range() -> None:
    m = ParametricDamperMap(MAP_VARIANTS["curved"])
    d = ContinuouslyVariableDamper(m)
    for i_c, i_r in ((-5.0, 1e6), (-0.0, 2.3), (1.1, math.nextafter(2.3, 3.0)), (2.29, 0.01)):
        d.set_command(i_c, i_r)
        assert d.get_state()[4:] == (min(max(i_c, 0.0), 2.3), min(max(i_r, 0.0), 2.3))
    with pytest.raises(ValueError, match="finite"):
        d.set_command(math.nan, 0.0)
    with pytest.raises(ValueError, match="finite"):
        d.set_command(0.0, math.inf)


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
    for bad in (math.nan, 0.0, -H, 2.0):
        with pytest.raises(ValueError, match="h must be"):
            d.prepare(0.0, bad, 0.0, 0.1)
        with pytest.raises(ValueError, match="h must be"):
            d.commit(0.0, bad, 0.0, 0.1)
    d.prepare(0.0, H, 0.0, 0.1)  # the good step size still works after the failures
    with pytest.raises(TypeError, match="no kernel law"):
        ContinuouslyVariableDamper(object())
    # the element's own arrays are what the compiled loop advances
    law, table, params, state = d.kernel_arrays()
    assert law is TABLE.law and table is TABLE.table and params is d.params and state is d.state
    state[0]["force"] = 123.0
    assert d.signals()["F_d"] == 123.0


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


# --- the same source without numba -------------------------------------------------------------


def test_kernels_run_as_plain_python() -> None:
    """``NUMBA_DISABLE_JIT=1`` runs the kernels' source as Python: the closed-form values and
    the lag's closed-form step response hold there too."""
    script = """
import math
import numpy as np
from hybridsusp_mj.damper import ContinuouslyVariableDamper, ParametricDamperMap, TabulatedDamperMap
from hybridsusp_mj.damper.law import map_force
assert map_force.__class__.__name__ == "function"  # not a numba dispatcher
m = ParametricDamperMap()
p = m.params
s = 0.3
hard, soft = p.rebound_hard.magnitude(s), p.rebound_soft.magnitude(s)
w = (math.exp(-0.5) - math.exp(-1.0)) / (1 - math.exp(-1.0))
assert abs(m.force(s, 0.0, 0.8) - (soft + w * (hard - soft))) < 1e-9
t = TabulatedDamperMap.sample(m, [0.1, 0.3, 1.0], [0.0, 0.8, 1.6])
assert abs(t.force(-0.3, 0.8, 0.0) - m.force(-0.3, 0.8, 0.0)) < 1e-9
cmd = m.inverse(m.force(0.2, 0.0, 0.4), 0.2)
assert cmd.reason == "ok" and abs(cmd.i_r - 0.4) < 1e-9
d = ContinuouslyVariableDamper(m)
d.set_command(1.6, 1.6)
for _ in range(24):
    d.prepare(0.0, 5e-4, 0.0, 0.0)
    d.commit(0.0, 5e-4, 0.0, 0.0)
assert abs(d.get_state()[0] - 1.6 * (1 - math.exp(-1.0))) < 1e-12
"""
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    subprocess.run([sys.executable, "-c", script], check=True, env=env, timeout=120)
