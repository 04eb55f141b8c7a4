"""The numba kernels of the damper (hybridsusp_mj.compiled.damper) against the Python classes.

Every comparison is bit for bit (same IEEE double, sign of zero included), not approximate.
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from hybridsusp_mj.compiled.damper import (
    N_PARAMS,
    N_STATE,
    P_A,
    P_E,
    P_H,
    P_I_MAX,
    P_LAG,
    P_OPA,
    S_F,
    S_I_C,
    S_I_R,
    S_V,
    damper_commit,
    damper_force,
    damper_inverse_currents,
    damper_prepare,
    damper_set_command,
    pack_damper,
    unpack_damper,
)
from hybridsusp_mj.damper import (
    ContinuouslyVariableDamper,
    DamperDynamicsParams,
    DamperMapParams,
    DigressiveCurve,
    ParametricDamperMap,
    TabulatedDamperMap,
)

H = 0.0005

# Non-default maps: scaled and linear in current; strongly curved with another i_max.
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
DYNAMICS = {
    "default": (DamperDynamicsParams(), True),
    "fast_lag": (DamperDynamicsParams(T_el=0.0007, T_mech=0.0003), True),
    "no_lag": (DamperDynamicsParams(T_el=0.03), False),
}


def bits(x: float) -> bytes:
    return struct.pack("<d", x)


def same(a: float, b: float) -> bool:
    """Bit-identical doubles (stricter than ==: tells -0.0 from 0.0, NaN equals NaN)."""
    return bits(float(a)) == bits(float(b))


def make(map_name: str = "default", dyn_name: str = "default") -> ContinuouslyVariableDamper:
    dyn, lag = DYNAMICS[dyn_name]
    return ContinuouslyVariableDamper(ParametricDamperMap(MAP_VARIANTS[map_name]), dyn, lag=lag)


def velocities() -> list[float]:
    mags = [5e-324, 1e-310, 1e-300, 1e-12, 1e-6, 0.003, 0.07, 0.15, 0.16, 0.5, 1.5, 3.0, 10.0,
            1e3, 1e9]
    return [0.0, -0.0, math.nan] + mags + [-x for x in mags]


def currents(i_max: float) -> list[float]:
    return [-5.0, -1e-300, -0.0, 0.0, 1e-300, 0.01, 0.3, 0.5 * i_max, math.nextafter(i_max, 0.0),
            i_max, math.nextafter(i_max, math.inf), i_max + 1.0, 1e6]


# --- pack / unpack ---------------------------------------------------------------------------


@pytest.mark.parametrize("dyn_name", DYNAMICS)
@pytest.mark.parametrize("map_name", MAP_VARIANTS)
def test_pack_layout(map_name: str, dyn_name: str) -> None:
    d = make(map_name, dyn_name)
    d.set_command(0.4, 1e9)
    d.prepare(0.0, H, 0.0, 0.2)
    d.commit(0.0, H, 0.0, 0.21)
    params, state = pack_damper(d, H)
    assert params.shape == (N_PARAMS,) and state.shape == (N_STATE,)
    assert params.dtype == state.dtype == np.float64
    assert params.flags.c_contiguous and state.flags.c_contiguous
    assert [bits(x) for x in state[:6]] == [bits(x) for x in d.get_state()]
    # the constants _set_step cached for this h (prepare above called it)
    assert [bits(params[k]) for k in (P_E, P_A, P_OPA)] == [bits(d._e), bits(d._a), bits(d._opa)]
    assert params[P_H] == H and params[P_I_MAX] == d.map.i_max
    assert params[P_LAG] == (1.0 if d.lag else 0.0)


def test_pack_unsupported_returns_none() -> None:
    sp = np.array([0.05, 0.2, 1.0])
    table = TabulatedDamperMap.sample(ParametricDamperMap(), sp, np.linspace(0.0, 1.6, 5))
    assert pack_damper(ContinuouslyVariableDamper(table), H) is None

    class Sub(ContinuouslyVariableDamper):
        pass

    assert pack_damper(Sub(ParametricDamperMap()), H) is None

    class SubMap(ParametricDamperMap):
        pass

    assert pack_damper(ContinuouslyVariableDamper(SubMap()), H) is None


@pytest.mark.parametrize("h", [0.0, -1e-3, 1.5, math.nan])
def test_pack_rejects_bad_step_like_python(h: float) -> None:
    d = make()
    with pytest.raises(ValueError, match="h must be in"):
        d.prepare(0.0, h, 0.0, 0.1)
    with pytest.raises(ValueError, match="h must be in"):
        pack_damper(d, h)


def test_pack_unpack_round_trip() -> None:
    rng = np.random.default_rng(7)
    ref, other = make("curved", "fast_lag"), make("curved", "fast_lag")
    ref.set_command(0.7, 2.0)
    for _ in range(50):
        v = float(rng.normal(0.0, 0.3))
        ref.prepare(0.0, H, 0.0, v)
        ref.commit(0.0, H, 0.0, v)
    params, state = pack_damper(ref, H)
    unpack_damper(other, state)
    assert [bits(x) for x in other.get_state()] == [bits(x) for x in ref.get_state()]
    assert pack_damper(other, H)[1].tobytes() == state.tobytes()
    # advance the kernels, unpack, and the object is where the Python path gets
    for _ in range(50):
        v = float(rng.normal(0.0, 0.3))
        damper_prepare(params, state, H, v)
        damper_commit(params, state, H, v)
        ref.prepare(0.0, H, 0.0, v)
        ref.commit(0.0, H, 0.0, v)
    unpack_damper(other, state)
    assert [bits(x) for x in other.get_state()] == [bits(x) for x in ref.get_state()]
    sig_o, sig_r = other.signals(), ref.signals()
    assert sig_o.keys() == sig_r.keys()
    assert all(same(sig_o[k], sig_r[k]) for k in sig_r)


def test_kernels_reject_another_step() -> None:
    params, state = pack_damper(make(), H)
    with pytest.raises(ValueError):
        damper_prepare(params, state, 2 * H, 0.1)
    with pytest.raises(ValueError):
        damper_commit(params, state, 2 * H, 0.1)


# --- static map ------------------------------------------------------------------------------


@pytest.mark.parametrize("map_name", MAP_VARIANTS)
def test_force_grid_bit_identical(map_name: str) -> None:
    d = make(map_name)
    m = d.map
    params, _ = pack_damper(d, H)
    cur = currents(m.i_max)
    n = 0
    for v in velocities():
        for i_c in cur:
            for i_r in cur:
                expect = m.force_scalar(v, i_c, i_r)
                assert same(damper_force(params, v, i_c, i_r), expect), (v, i_c, i_r)
                assert same(expect, d._force1(v, i_c, i_r))
                n += 1
    assert n == len(velocities()) * len(cur) ** 2


@pytest.mark.parametrize("map_name", MAP_VARIANTS)
def test_set_command_clipping(map_name: str) -> None:
    d = make(map_name)
    params, state = pack_damper(d, H)
    cur = currents(d.map.i_max)
    for i_c in cur:
        for i_r in cur[::-1]:
            d.set_command(i_c, i_r)
            damper_set_command(params, state, i_c, i_r)
            assert [bits(x) for x in state[:6]] == [bits(x) for x in d.get_state()]
    with pytest.raises(ValueError):
        damper_set_command(params, state, math.nan, 0.0)
    with pytest.raises(ValueError):
        damper_set_command(params, state, 0.0, math.inf)


@pytest.mark.parametrize("map_name", MAP_VARIANTS)
def test_inverse_currents_bit_identical(map_name: str) -> None:
    m = ParametricDamperMap(MAP_VARIANTS[map_name])
    params, _ = pack_damper(ContinuouslyVariableDamper(m), H)
    rng = np.random.default_rng(3)
    vs = np.concatenate([rng.normal(0.0, 0.5, 1500), rng.uniform(-1e-4, 1e-4, 200),
                         [0.0, -0.0, 5e-324, -5e-324, 1e-300, -1e-300, 30.0, -30.0]])
    hard = np.abs(m.force(vs, 0.0, 0.0))
    # demands around the feasible band: below soft, inside, above hard, both signs, zero
    scale = rng.uniform(-0.3, 1.5, len(vs))
    f_des = np.sign(vs) * rng.choice([-1.0, 1.0, 1.0, 1.0], len(vs)) * scale * hard
    f_des[::7] = rng.normal(0.0, 3000.0, len(f_des[::7]))
    f_des[::11] = 0.0
    reasons = set()
    cases = [(float(f), float(v)) for f, v in zip(f_des, vs)]
    cases += [(1000.0, 0.0), (-1000.0, -0.0), (0.0, 0.0), (5e-324, 1e-300), (-0.0, 0.2)]
    for f, v in cases:
        expect = m.inverse_currents(f, v)
        got = damper_inverse_currents(params, f, v)
        assert same(got[0], expect[0]) and same(got[1], expect[1]), (f, v)
        reasons.add(str(m.inverse(f, v).reason))
    assert reasons == {"ok", "wrong_sign", "too_hard", "too_soft", "zero_velocity"}
    for f, v in ((math.nan, 0.1), (1.0, math.inf)):
        with pytest.raises(ValueError):
            m.inverse_currents(f, v)
        with pytest.raises(ValueError):
            damper_inverse_currents(params, f, v)


# --- the element -----------------------------------------------------------------------------


@pytest.mark.parametrize(("map_name", "dyn_name"), [
    ("default", "default"), ("scaled_linear", "no_lag"), ("curved", "fast_lag"),
    ("scaled_linear", "default"),
])
def test_prepare_commit_sequence_bit_identical(map_name: str, dyn_name: str) -> None:
    rng = np.random.default_rng(11)
    d = make(map_name, dyn_name)
    params, state = pack_damper(d, H)
    i_max = d.map.i_max
    v = 0.0
    for step in range(3000):
        if step % 23 == 0:  # new commands, often out of range or exactly at the ends
            i_c, i_r = (float(x) for x in rng.uniform(-0.5 * i_max, 1.5 * i_max, 2))
            if step % 69 == 0:
                i_c, i_r = -0.0, i_max
            d.set_command(i_c, i_r)
            damper_set_command(params, state, i_c, i_r)
        q_d = v
        if step % 97 == 0:
            q_d = 0.0  # prepare's slope branch at rest
        elif step % 101 == 0:
            q_d = -0.0
        sf = d.prepare(step * H, H, 0.0, q_d)
        force, damping = damper_prepare(params, state, H, q_d)
        assert same(force, sf.force) and same(damping, sf.damping), step
        v = float(v + rng.normal(0.0, 0.05)) * 0.98
        if step % 89 == 0:
            v = 0.0
        if step % 211 == 0:
            v = float(rng.choice([-8.0, 8.0]))  # far beyond the knees
        d.commit(step * H, H, 0.0, v)
        damper_commit(params, state, H, v)
        assert [bits(x) for x in state[:6]] == [bits(x) for x in d.get_state()], step
    # F_ds of signals() from the kernel state
    assert same(damper_force(params, state[S_V], state[S_I_C], state[S_I_R]),
                d.signals()["F_ds"])
    assert same(state[S_F], d.signals()["F_d"])
