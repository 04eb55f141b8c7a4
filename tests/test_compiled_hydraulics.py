"""Kernels of the hydraulic cylinder and the actuator position controller
(hybridsusp_mj.compiled.hydraulics) against their Python classes, to the bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridsusp_mj.actuator_control import (
    ActuatorControlParams,
    ActuatorPositionController,
)
from hybridsusp_mj.compiled import hydraulics as ch
from hybridsusp_mj.hydraulics import HydraulicCylinder, HydraulicParams

PAR = HydraulicParams()
H = 0.0005  # the rig's physics step
X0 = 0.5 * PAR.stroke  # the rig's actuator operating point
LOAD = 66.8e5 * PAR.A  # about the rig's static cylinder pressure


def _bits(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).view(np.uint64)


def _same(a, b) -> bool:
    """Bit-identical (so -0.0 != 0.0 and NaN == NaN of the same payload)."""
    return np.array_equal(_bits(a), _bits(b))


def _cylinder(substeps: int = 1, theta_min: float = 0.55, x0: float = X0) -> HydraulicCylinder:
    # As Suspension builds it: HydraulicCylinder.equilibrium(x0, load, p.hydraulics).
    return HydraulicCylinder.equilibrium(x0, LOAD, PAR, substeps=substeps, theta_min=theta_min)


class _Pair:
    """A Python cylinder and its kernel twin, stepped together and compared after each call."""

    def __init__(self, cyl: HydraulicCylinder) -> None:
        self.cyl = cyl
        self.params, self.state = ch.pack_cylinder(cyl, H)
        self.t = 0.0
        self.cavitating_steps = 0
        self.clamped_steps = 0

    def set_u(self, u: float) -> None:
        self.cyl.u = u
        ch.cylinder_set_u(self.params, self.state, u)
        assert _same(self.state[: ch.CYL_N_STATE], self.cyl.get_state())

    def step(self, q: float, qd: float, q1: float, qd1: float) -> None:
        sf = self.cyl.prepare(self.t, H, q, qd)
        force, damping = ch.cylinder_prepare(self.params, self.state, q, qd)
        assert _same((force, damping), (sf.force, sf.damping))
        assert _same(self.state[ch.CS_PEND_P_C:], self.cyl._pending)
        if damping == 0.0:
            assert force == PAR.A * PAR.p_cav
            self.cavitating_steps += 1
        predicted = self.state[ch.CS_PEND_P_C]
        self.cyl.commit(self.t, H, q1, qd1)
        ch.cylinder_commit(self.params, self.state, q1, qd1)
        assert _same(self.state[: ch.CYL_N_STATE], self.cyl.get_state())
        assert self.cyl._pending is None and np.isnan(self.state[ch.CS_PEND_P_C:]).all()
        if damping != 0.0 and predicted > PAR.p_cav and self.state[ch.CS_P_C] == PAR.p_cav:
            self.clamped_steps += 1
        assert _same(ch.cylinder_valve_flow(self.params, self.state), self.cyl.valve_flow())
        self.t += H


def _rod_motion(rng: np.random.Generator, n: int, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Rod positions and velocities: one slow sweep over the stroke and ``margin`` beyond both
    ends, with random jitter, occasional fast strokes and velocities that only roughly match
    the positions (as MuJoCo's differ from the element's prediction)."""
    t = H * np.arange(n + 1)
    amp = X0 + margin
    q = X0 + amp * np.sin(2.0 * np.pi * t / (H * n)) + np.cumsum(3e-6 * rng.standard_normal(n + 1))
    qd = np.gradient(q, H) + 0.02 * rng.standard_normal(n + 1)
    fast = rng.random(n + 1) < 0.02
    qd[fast] += rng.uniform(-0.6, 0.6, fast.sum())
    return q, qd


@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("theta_min", [0.55, 0.8])
def test_cylinder_random_sequences_bit_identical(substeps, theta_min):
    rng = np.random.default_rng(1000 * substeps + int(100 * theta_min))
    pair = _Pair(_cylinder(substeps, theta_min))
    n = 2500
    q, qd = _rod_motion(rng, n, 0.003)
    for k in range(n):
        if k % 2 == 0:  # a control tick every 1 ms
            r = rng.random()
            u = 0.0 if r < 0.1 else (rng.uniform(-14.0, 14.0) if r < 0.3 else rng.normal(0.0, 1.5))
            pair.set_u(u)
        pair.step(q[k], qd[k], q[k + 1], qd[k + 1])
    s = pair.cyl.get_state()
    assert all(math.isfinite(v) for v in s)
    assert (q < 0.0).any() and (q > PAR.stroke).any() and (qd < 0).any() and (qd > 0).any()
    # The Python object after unpack is the one the Python path produced.
    fresh = _cylinder(substeps, theta_min)
    fresh.prepare(0.0, H, X0, 0.0)  # a stale pending step that unpack must drop
    ch.unpack_cylinder(fresh, pair.state)
    assert _same(fresh.get_state(), s) and fresh._pending is None
    assert fresh.signals() == pair.cyl.signals()


@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("u", [0.0, -10.0])
def test_cylinder_cavitation_and_back(substeps, u):
    pair = _Pair(_cylinder(substeps))
    pair.set_u(u)
    q = X0
    hit_floor = False
    for k in range(400):
        # Fast extension (volume grows, p_c falls to the floor), then compression back.
        v = 0.8 if k < 60 else (-0.3 if k < 260 else 0.0)
        q1 = q + H * v
        pair.step(q, v, q1, v)
        hit_floor = hit_floor or pair.state[ch.CS_P_C] == PAR.p_cav
        q = q1
        if k == 260:
            pair.set_u(2.0)
    assert hit_floor and pair.cavitating_steps > 0
    assert pair.state[ch.CS_P_C] > 10 * PAR.p_cav  # recovered


@pytest.mark.parametrize("substeps", [1, 3])
def test_cylinder_commit_clamp_and_nan(substeps):
    pair = _Pair(_cylinder(substeps))
    # The prediction misses: prepared at rest, committed with a fast extension.
    pair.step(X0, 0.0, X0, 80.0)
    assert pair.clamped_steps == 1 and pair.state[ch.CS_P_C] == PAR.p_cav
    # NaN velocity: the clamp keeps NaN as the Python expression does.
    pair = _Pair(_cylinder(substeps))
    pair.cyl.prepare(0.0, H, X0, 0.0)
    ch.cylinder_prepare(pair.params, pair.state, X0, 0.0)
    pair.cyl.commit(0.0, H, X0, math.nan)
    ch.cylinder_commit(pair.params, pair.state, X0, math.nan)
    assert math.isnan(pair.state[ch.CS_P_C])
    assert _same(pair.state[: ch.CYL_N_STATE], pair.cyl.get_state())


def test_cylinder_set_u_clips_like_the_setter():
    cyl = _cylinder()
    params, state = ch.pack_cylinder(cyl, H)
    for u in (-20.0, -10.0, -3.3, -0.0, 0.0, 1e-300, 5.0, 10.0, 10.000001, 1e9, math.inf, -math.inf):
        cyl.u = u
        ch.cylinder_set_u(params, state, u)
        assert _same(state[ch.CS_U], cyl.u)


def test_cylinder_valve_flow_all_branches():
    cyl = _cylinder()
    for x_v in (0.3, 1e-9, 0.0, -0.0, -1e-9, -0.4):
        for p_v in (PAR.p_cav, 1.5e5, PAR.p_T, 67e5, PAR.p_V - 1.0, PAR.p_V, 250e5):
            cyl.set_state((67e5, p_v, 1e-6, x_v, 0.1, 0.0, X0, 0.0))
            params, state = ch.pack_cylinder(cyl, H)
            assert _same(ch.cylinder_valve_flow(params, state), cyl.valve_flow())


def test_pack_cylinder_layout():
    cyl = _cylinder(3, 0.7)
    params, state = ch.pack_cylinder(cyl, H)
    assert params.shape == (ch.CYL_N_PARAMS,) and state.shape == (ch.CYL_STATE_SIZE,)
    assert tuple(state[: ch.CYL_N_STATE]) == cyl.get_state()
    assert np.isnan(state[ch.CS_PEND_P_C:]).all()
    assert params[ch.CP_N] == 3.0 and params[ch.CP_HS] == H / 3 and params[ch.CP_U_MAX] == PAR.u_max
    k = cyl._step_constants(H)
    assert tuple(params[ch.CP_F11:ch.CP_G2 + 1]) == k[5]
    # A pending step travels with the state.
    cyl.prepare(0.0, H, X0, 0.01)
    _, state = ch.pack_cylinder(cyl, H)
    assert tuple(state[ch.CS_PEND_P_C:]) == cyl._pending

    class Sub(HydraulicCylinder):
        pass

    assert ch.pack_cylinder(Sub(PAR), H) is None


@pytest.mark.parametrize("compensation", ["linear", "orifice"])
@pytest.mark.parametrize("bandwidth_hz, dt", [(5.0, 1e-3), (17.0, 5e-4)])
def test_position_controller_random_sequences_bit_identical(compensation, bandwidth_hz, dt):
    rng = np.random.default_rng(7 if compensation == "linear" else 8)
    cp = ActuatorControlParams.from_hydraulics(PAR, bandwidth_hz=bandwidth_hz, compensation=compensation)
    pc = ActuatorPositionController(cp, dt=dt)
    pc.reset(X0)
    params, state = ch.pack_position_controller(pc)
    assert tuple(state) == pc.get_state()
    w, x_r = X0, X0
    saturated = frozen = 0
    for k in range(3000):
        if rng.random() < 0.01:
            w = X0 + rng.uniform(-0.04, 0.04)  # steps that saturate the valve
        else:
            w += 1e-4 * rng.standard_normal()
        x_r += 0.05 * (w - x_r) + 2e-4 * rng.standard_normal()
        r = rng.random()
        p_c = rng.uniform(1e5, 230e5) if r < 0.2 else 67e5 + 10e5 * rng.standard_normal()
        z_old = pc.get_state()[2]
        u = pc.update(w, x_r, p_c)
        u_k = ch.position_controller_update(params, state, w, x_r, p_c)
        assert _same(u_k, u)
        assert _same(state, pc.get_state())
        if abs(u) == cp.u_max:
            saturated += 1
            frozen += pc.get_state()[2] == z_old
    assert saturated > 20 and frozen > 5
    fresh = ActuatorPositionController(cp, dt=dt)
    ch.unpack_position_controller(fresh, state)
    assert _same(fresh.get_state(), pc.get_state()) and fresh._a == pc._a


def test_position_controller_compensation_edges():
    """Pressures beyond the supply / below the tank (factor below f_min, orifice drop < 0)."""
    for compensation in ("linear", "orifice"):
        cp = ActuatorControlParams.from_hydraulics(PAR, compensation=compensation)
        for p_c in (-1e5, 0.0, 1e5, PAR.p_T, 67e5, 190e5, PAR.p_V, 210e5):
            for w, x_r in ((X0 + 0.002, X0), (X0 - 0.002, X0), (X0 + 0.05, X0), (X0, X0)):
                pc = ActuatorPositionController(cp, dt=1e-3)
                pc.reset(X0)
                params, state = ch.pack_position_controller(pc)
                for _ in range(3):
                    assert _same(ch.position_controller_update(params, state, w, x_r, p_c),
                                 pc.update(w, x_r, p_c))
                    assert _same(state, pc.get_state())

    class Sub(ActuatorPositionController):
        pass

    assert ch.pack_position_controller(Sub()) is None
