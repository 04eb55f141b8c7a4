"""The LQ built-ins (hybridsusp_mj.controllers.lqr) against mathematics: the gain against the
Riccati equation of an independently assembled quarter car, the kernel in closed loop with the
exact sampled linear plant against the continuous covariance of the bound's design, its model
states against the continuous filters, the clipped damper force inside the CVD's passive
feasible set, sampled-data stability, and one short rig run each."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.linalg import expm, solve_continuous_are, solve_continuous_lyapunov, solve_discrete_lyapunov
from scipy.signal import cont2discrete, lsim

from controllers.records import BUILTIN_STATE
from hybridsusp_mj.control import Measurements, load_controller
from hybridsusp_mj.damper import DamperMapParams, DigressiveCurve, ParametricDamperMap
from hybridsusp_mj.damper.law import STATE
from hybridsusp_mj.linear.plants import QuarterCar, road_velocity_intensity, wk_state_space
from hybridsusp_mj.metrics import weighted_acceleration
from hybridsusp_mj.scenario import Scenario
from hybridsusp_mj.suspension import Suspension
from tests.test_estimation import RIG  # the hand-written quarter car both suites design on

INTENSITY = road_velocity_intensity("C", 20.0)
NAMES = ("active-lqr", "slow-active-lq", "hybrid-lq", "hybrid-adaptive")


def _reset(name, rig=RIG, **params):
    controller = load_controller(name, **params)
    controller.reset(rig)
    return controller


def _measured(body_acc=0.0, wheel_acc=0.0, wheel_travel=0.0, strut_vel=0.0, body_vel=0.0, wheel_vel=0.0):
    return Measurements(body_acc, wheel_acc, wheel_travel, strut_vel, RIG.actuator_operating_point, 67e5,
                        (0.6, 0.6), body_vel, wheel_vel)


def test_the_description_is_the_rigs_quarter_car(rig):
    assert QuarterCar.from_description(Suspension(rig).description) == QuarterCar.from_rig(rig)


# --- the gain -----------------------------------------------------------------------------------

def _fully_active_plant(rig, damping, bandwidth_hz):
    """The quarter car with a strut damper through its force lag, the force actuator's lag and
    W_k, written out: x = [s, v_s, d, v_u, W_k (8), F_d / F_stat, F], wheel coordinates
    (s = z_u - z_s, d = z_r - z_u), F_d the damper's force resisting extension over the static
    wheel load, F the actuator's pushing apart."""
    m_s, m_u, i = rig.sprung_mass, rig.unsprung_mass, rig.transmission_ratio
    k, k_t, c_t, lag = rig.wheel_rate, rig.tire_stiffness, rig.tire_damping, rig.damper_force_lag
    load = rig.static_wheel_load
    omega = 2 * math.pi * bandwidth_hz
    wk = wk_state_space()
    body = np.zeros(14)  # a_s = body @ x
    body[0], body[12], body[13] = k / m_s, -i * load / m_s, i / m_s
    A = np.zeros((14, 14))
    A[0, [1, 3]] = -1.0, 1.0
    A[1] = body
    A[2, 3] = -1.0
    A[3, [0, 2, 3, 12, 13]] = -k / m_u, k_t / m_u, -c_t / m_u, i * load / m_u, -i / m_u
    A[4:12, 4:12] = wk.A
    A[4:12] += np.outer(wk.B[:, 0], body)
    # the strut's extension velocity is i (v_s - v_u)
    A[12, [1, 3, 12]] = damping * i / (lag * load), -damping * i / (lag * load), -1.0 / lag
    A[13, 13] = -omega
    B = np.zeros((14, 1))
    B[13, 0] = omega
    road = np.zeros(14)
    road[2], road[3] = 1.0, c_t / m_u
    outputs = {"a_w": np.concatenate([np.zeros(4), wk.C[0], [0.0, 0.0]]), "body_acc": body,
               "wheel_load": np.eye(14)[2] * k_t / rig.static_wheel_load, "travel": np.eye(14)[0]}
    return A, B, road, outputs


def test_active_gain_solves_the_riccati_equation_of_an_independent_plant():
    q_t, q_s, r = 1.3, 0.4, 0.05
    ctrl = _reset("active-lqr", wheel_load_weight=q_t, travel_weight=q_s, control_weight=r)
    A, B, road, out = _fully_active_plant(RIG, ctrl.damping, RIG.active_bandwidth_hz)
    passive = A[:13, :13]  # without the force
    P = solve_continuous_lyapunov(passive, -INTENSITY * np.outer(road[:13], road[:13]))
    ref = {name: math.sqrt(c[:13] @ P @ c[:13]) for name, c in out.items()}
    weights = {"a_w": 1.0, "body_acc": 0.1, "wheel_load": q_t, "travel": q_s}
    Q = sum(w / ref[name] ** 2 * np.outer(out[name], out[name]) for name, w in weights.items())
    R = np.array([[r / RIG.static_wheel_load**2]])
    X = solve_continuous_are(A, B, Q, R)
    np.testing.assert_allclose(ctrl.gain, np.linalg.solve(R, B.T @ X), rtol=1e-6, atol=1e-9 * np.abs(ctrl.gain).max())
    # and its closed loop is the design's covariance figure
    closed = A - B @ ctrl.gain
    P = solve_continuous_lyapunov(closed, -INTENSITY * np.outer(road, road))
    bound = ctrl.bound()
    assert math.sqrt(out["a_w"] @ P @ out["a_w"]) == pytest.approx(bound["body_acc_wk_rms"], rel=1e-6)
    load = out["wheel_load"]
    assert math.sqrt(load @ P @ load) == pytest.approx(bound["wheel_load_ratio_rms"], rel=1e-6)


def _design_cost(ctrl):
    """``(A, B, Q, R, N)`` of the controller's normalised cost on its design plant."""
    plant, ref = ctrl.design.plant, ctrl.design.reference
    weights = {"a_w": 1.0 / ref["a_w"] ** 2, "body_acc": 0.1 / ref["body_acc"] ** 2,
               "wheel_load": ctrl.wheel_load_weight / ref["wheel_load"] ** 2,
               "travel": ctrl.travel_weight / ref["travel"] ** 2}
    n, m = plant.A.shape[0], plant.inputs
    Q, N = np.zeros((n, n)), np.zeros((n, m))
    R = np.diag(np.broadcast_to(ctrl.design.control_weight, m) / np.asarray(ctrl.design.input_scale) ** 2)
    for name, w in weights.items():
        c, d = plant.C[name], plant.D[name]
        Q, N, R = Q + w * np.outer(c, c), N + w * np.outer(c, d), R + w * np.outer(d, d)
    return plant.A, plant.B_control, Q, R, N


@pytest.mark.parametrize("name", ["slow-active-lq", "hybrid-lq"])
def test_gain_is_optimal_for_its_cost(name):
    """Riccati: the gain is ``R^-1 (B' X + N')`` with ``X`` the stabilising solution, and every
    small perturbation of it costs more (trace of the closed loop's cost Gramian)."""
    ctrl = _reset(name)
    A, B, Q, R, N = _design_cost(ctrl)
    X = solve_continuous_are(A, B, Q, R, s=N)
    np.testing.assert_allclose(ctrl.gain, np.linalg.solve(R, B.T @ X + N.T), rtol=1e-6,
                               atol=1e-9 * np.abs(ctrl.gain).max())

    def cost(K):
        closed = A - B @ K
        return np.trace(solve_continuous_lyapunov(closed.T, -(Q - N @ K - K.T @ N.T + K.T @ R @ K)))

    best = cost(ctrl.gain)
    rng = np.random.default_rng(1)
    for _ in range(5):
        assert cost(ctrl.gain * (1 + 0.01 * rng.standard_normal(ctrl.gain.shape))) > best


# --- the kernel in closed loop with the linear plant -----------------------------------------------

OBSERVER_FORCE = (BUILTIN_STATE.fields["damper"][1] + STATE.fields["force"][1]) // 8
"""Index of the damper-force observer's force in a built-in's flat state."""


def _linear_observer(ctrl):
    """The controller's damper-force observer on a linear CVD whose hardest curve (0 A, where
    :func:`_kernel_maps` starts each call) is its design's damping ``c v``: its force is then the
    force lag's implicit Euler step on ``c v``, a linear filter, and the kernel a linear map."""
    hard = DigressiveCurve(c_low=ctrl.damping, c_high=ctrl.damping, v_knee=0.1)
    soft = DigressiveCurve(c_low=0.5 * ctrl.damping, c_high=0.5 * ctrl.damping, v_knee=0.1)
    linear = DamperMapParams(rebound_hard=hard, rebound_soft=soft, compression_hard=hard, compression_soft=soft)
    ctrl.params["damper_law"] = ParametricDamperMap(linear).law[0]


def _kernel_maps(ctrl, channels):
    """The controller's kernel as the linear map it is (within its clips): its input, next
    model states and next observer force per unit measurement channel, model state and observer
    force."""
    n_z = ctrl.model_state.size
    rows = []
    for k in range(len(channels) + n_z + 1):
        state = np.zeros(len(ctrl.get_state()))
        if k >= len(channels):  # the state record: safety, the model, the observer
            state[1 + k - len(channels) if k < len(channels) + n_z else OBSERVER_FORCE] = 1e-6
        ctrl.set_state(state)
        values = {name: (1e-6 if j == k else 0.0) for j, name in enumerate(channels)}
        cmd = ctrl.update(0.0, _measured(**values))
        u = cmd.active_force if cmd.active_force is not None else cmd.actuator_reference - RIG.actuator_operating_point
        rows.append(np.concatenate([[u], ctrl.model_state, [ctrl.get_state()[OBSERVER_FORCE]]]) / 1e-6)
    maps = np.array(rows).T
    return maps[:1, : len(channels)], maps[:1, len(channels):], maps[1:, : len(channels)], maps[1:, len(channels):]


SAMPLED_TOLERANCE = {"active-lqr": 0.02, "slow-active-lq": 0.08}
"""The sampled loop against the continuous design, both at the weights (0.86, 0.28); the
full-state law sampled at 1 kHz is within 0.05 % of it for both. The slow law's kernel, whose
hydraulic design loop is resonant near 28 Hz, where the 1 kHz hold's half-period delay is 5
degrees, gives 6.7 % more wheel load than the design (6.9 % with its observer: the observer's
implicit Euler step of the 8 ms force lag costs 0.2 %)."""


@pytest.mark.parametrize("name", ["active-lqr", "slow-active-lq"])
def test_the_kernel_on_the_sampled_plant_gives_the_designs_covariance(name):
    """The kernel at 1 kHz, on measurements of the exact zero-order-hold plant (stiff tire, so
    that ``m_s a_s + m_u a_u`` is the tire's force), its damper-force observer on a linear CVD
    (:func:`_linear_observer`), gives the continuous design's RMS figures within
    :data:`SAMPLED_TOLERANCE` (discrete Lyapunov equation, noise by Van Loan's integral)."""
    rig = dataclasses.replace(RIG, tire_damping=0.0)
    ctrl = _reset(name, rig, wheel_load_weight=0.86, travel_weight=0.28)
    _linear_observer(ctrl)
    plant = ctrl.design.plant
    channels = ("wheel_travel", "body_vel", "wheel_vel", "body_acc", "wheel_acc", "strut_vel")
    index = {"wheel_travel": 0, "body_vel": 1, "wheel_vel": 3}
    n, dt = plant.A.shape[0], rig.control_period
    assert np.all(plant.D["body_acc"] == 0) and np.all(plant.B_control[3] == 0)  # the inputs act through states
    rows = {"body_acc": plant.C["body_acc"], "wheel_acc": plant.A[3], "strut_vel": plant.C["strut_vel"]}
    M = np.array([np.eye(n)[index[c]] if c in index else rows[c] for c in channels])
    u_y, u_z, z_y, z_z = _kernel_maps(ctrl, channels)
    Ad, Bd, *_ = cont2discrete((plant.A, plant.B_control, np.eye(n), np.zeros((n, 1))), dt, method="zoh")
    n_z = z_z.shape[0]
    closed = np.block([[Ad + Bd @ u_y @ M, Bd @ u_z], [z_y @ M, z_z]])
    van_loan = expm(np.block([[-plant.A, INTENSITY * np.outer(plant.B_road, plant.B_road)],
                              [np.zeros((n, n)), plant.A.T]]) * dt)
    noise = np.zeros((n + n_z, n + n_z))
    noise[:n, :n] = van_loan[n:, n:].T @ van_loan[:n, n:]
    assert np.max(np.abs(np.linalg.eigvals(closed))) < 1
    P = solve_discrete_lyapunov(closed, noise)[:n, :n]
    bound = ctrl.bound()
    figures = (("a_w", "body_acc_wk_rms"), ("wheel_load", "wheel_load_ratio_rms"), ("travel", "deflection_rms"))
    for output, key in figures:
        c = plant.C[output]
        assert math.sqrt(c @ P @ c) == pytest.approx(bound[key], rel=SAMPLED_TOLERANCE[name]), output


def test_the_model_states_are_the_continuous_filters_on_the_samples():
    """W_k on the measured body acceleration and the force lag on the commands, against lsim of
    the continuous systems with the samples held (zero-order hold)."""
    ctrl = _reset("active-lqr")
    t = np.arange(1500) * RIG.control_period
    acc = 2.0 * np.sin(2 * np.pi * 4.0 * t) + np.sin(2 * np.pi * 11.0 * t)
    states, forces = [], []
    for ti, ai in zip(t, acc):
        states.append(ctrl.model_state)
        forces.append(ctrl.update(ti, _measured(body_acc=ai, body_vel=0.01 * ai)).active_force)
    states = np.array(states)
    wk = wk_state_space()
    _, _, x = lsim((wk.A, wk.B, wk.C, wk.D), acc, t, interp=False)
    np.testing.assert_allclose(states[:, :8], x, rtol=0, atol=1e-9 * np.abs(x).max())
    omega = 2 * np.pi * RIG.active_bandwidth_hz
    _, _, lag = lsim(([[-omega]], [[omega]], [[1.0]], [[0.0]]), np.array(forces), t, interp=False)
    force = ctrl.design.plant.states.index("force") - 4
    np.testing.assert_allclose(states[:, force], lag.ravel(), rtol=0, atol=1e-9 * np.abs(lag).max())


# --- the clipped damper ---------------------------------------------------------------------------

def test_the_hybrids_damper_demand_is_clipped_to_the_cvds_feasible_set():
    """Whatever it measures, the hybrid commands valve currents in [0, i_max]; where its demand
    leaves the CVD's feasible set at the measured strut velocity (the map's 0 A and i_max
    curves) the currents sit at an end, and it does so sometimes, not always. Any currents give
    a passive force, ``F v >= 0``: the hybrid never asks the damper for power."""
    ctrl = _reset("hybrid-lq", passive_share=0.0)
    dmap = ParametricDamperMap(DamperMapParams())
    rng = np.random.default_rng(4)
    at_end = 0
    for _ in range(400):
        v = rng.normal(0.0, 0.3)
        y = _measured(body_acc=rng.normal(0, 2), wheel_acc=rng.normal(0, 20), wheel_travel=rng.normal(0, 0.01),
                      strut_vel=v, body_vel=rng.normal(0, 0.1), wheel_vel=rng.normal(0, 0.3))
        i_c, i_r = ctrl.update(0.0, y).damper_currents
        assert 0.0 <= i_c <= dmap.i_max and 0.0 <= i_r <= dmap.i_max
        force = float(dmap.force(np.array([v]), np.array([i_c]), np.array([i_r]))[0])
        assert force * v >= 0.0
        valve = i_r if v > 0 else i_c
        at_end += min(valve, dmap.i_max - valve) <= 1e-9
    assert 0 < at_end < 400


# --- stability ------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_closed_loops_are_stable_continuous_and_sampled(name):
    ctrl = _reset(name)
    plant = ctrl.design.plant
    closed = plant.A - plant.B_control @ ctrl.gain
    assert np.max(np.linalg.eigvals(closed).real) < -0.5
    n = plant.A.shape[0]
    Ad, Bd, *_ = cont2discrete((plant.A, plant.B_control, np.eye(n), np.zeros((n, plant.inputs))),
                               RIG.control_period, method="zoh")
    assert np.max(np.abs(np.linalg.eigvals(Ad - Bd @ ctrl.gain))) < 1


def test_the_bounds_control_weight_gives_a_gain_no_1_khz_controller_runs():
    """The bound's near-cheap control (weight 1e-6) closes the force lag far beyond the control
    rate: sampled at 1 kHz that loop is unstable, which is why the controllers weigh 0.1, and the
    controller refuses it at reset instead of diverging in the run."""
    ctrl = load_controller("active-lqr", control_weight=1e-6)
    with pytest.raises(ValueError, match="unstable sampled at the 1 ms control period"):
        ctrl.reset(RIG)
    plant = ctrl.design.plant
    gain = ctrl.design.gain(ctrl.wheel_load_weight, ctrl.travel_weight)
    assert np.max(np.linalg.eigvals(plant.A - plant.B_control @ gain).real) < 0
    n = plant.A.shape[0]
    Ad, Bd, *_ = cont2discrete((plant.A, plant.B_control, np.eye(n), np.zeros((n, 1))), RIG.control_period,
                               method="zoh")
    assert np.max(np.abs(np.linalg.eigvals(Ad - Bd @ gain))) > 1


@pytest.mark.parametrize("params, match", [
    ({"wheel_load_weight": 0.0}, r"ActiveLQR.wheel_load_weight must lie in \(0, inf\), got 0.0"),
    ({"travel_weight": math.inf}, r"ActiveLQR.travel_weight must lie in \(0, inf\), got inf"),
    ({"control_weight": -1.0}, r"ActiveLQR.control_weight must lie in \(0, inf\), got -1.0"),
    ({"design_road": "step:0.05"}, "ISO 8608 random road"),
])
def test_design_parameters_are_checked(params, match):
    with pytest.raises(ValueError, match=match):
        _reset("active-lqr", **params)


@pytest.mark.parametrize("params, match", [({"damper_control_weight": 0.0}, "damper_control_weight"),
                                           ({"passive_share": 1.5}, "passive_share")])
def test_the_hybrids_damper_parameters_are_checked(params, match):
    with pytest.raises(ValueError, match=match):
        _reset("hybrid-lq", **params)


# --- the adaptive hybrid --------------------------------------------------------------------------

def _load(share):
    """A wheel acceleration whose dynamic wheel load ``m_s a_s + m_u a_u`` is ``share`` of the static."""
    return share * RIG.static_wheel_load / RIG.unsprung_mass


def test_the_adaptive_bank_ends_and_middle_are_the_hybrid_laws_of_their_weights():
    """Schedule 0: the comfort law; 1: the safety law; 0.5 of three: the law of the geometric
    mean weights (the bank's middle), each a HybridLQ of those weights."""
    comfort, safety = (0.6, 0.28), (1.5, 1.0)
    middle = tuple(math.sqrt(a * b) for a, b in zip(comfort, safety))
    threshold = 0.3
    for share, weights in ((0.0, comfort), (0.5, middle), (1.0, safety)):
        adaptive = _reset("hybrid-adaptive", load_threshold=threshold)
        fixed = _reset("hybrid-lq", wheel_load_weight=weights[0], travel_weight=weights[1])
        load = threshold + share * (1 - threshold) if share > 0 else 0.1
        y = _measured(wheel_acc=_load(load), wheel_travel=0.004, strut_vel=0.1, body_vel=0.05, wheel_vel=-0.1)
        got, want = adaptive.update(0.0, y), fixed.update(0.0, y)
        assert adaptive.safety == pytest.approx(share, abs=1e-12)
        assert got.actuator_reference == pytest.approx(want.actuator_reference, rel=1e-9)
        assert got.damper_currents == pytest.approx(want.damper_currents, rel=1e-9)


def test_the_adaptive_schedule_rises_at_once_and_falls_with_its_time_constant():
    adaptive = _reset("hybrid-adaptive", load_threshold=0.3, release_time=0.2)
    adaptive.update(0.0, _measured(wheel_acc=_load(1.5)))
    assert adaptive.safety == 1.0
    ticks = 150
    for _ in range(ticks):
        adaptive.update(0.0, _measured())
    assert adaptive.safety == pytest.approx(math.exp(-ticks * RIG.control_period / 0.2), rel=1e-9)


@pytest.mark.parametrize("params, match", [({"gain_sets": 1}, "gain_sets"), ({"gain_sets": 2.0}, "gain_sets"),
                                           ({"load_threshold": 1.0}, "load_threshold"),
                                           ({"release_time": 0.0}, "release_time")])
def test_adaptive_parameters_are_checked(params, match):
    with pytest.raises(ValueError, match=match):
        _reset("hybrid-adaptive", **params)


# --- the rig --------------------------------------------------------------------------------------

def _rig_run(configuration, controller, road, duration, params=None):
    """a_w from the chassis velocity change over each control period (the period's mean
    acceleration: the recorded accelerometer sample aliases what the series actuator's steps
    at the control rate put into the body), the RMS wheel load ratio and the stop share."""
    scenario = Scenario(scene="hybrid", configuration=configuration, controller=controller, road=road,
                        duration=duration, controller_params=params or {})
    sim = scenario.make_simulator()
    heave = sim.model.joint("heave").dofadr[0]
    period = sim.suspension.control_period
    ticks = int(round(duration / period))
    velocity, load, travel = np.empty(ticks), np.empty(ticks), np.empty(ticks)
    for k in range(ticks):
        rec = sim.run(period)
        velocity[k], load[k], travel[k] = sim.data.qvel[heave], rec["tire_force"][-1], rec["wheel_travel"][-1]
    keep = slice(int(1.0 / period), None)
    acc = np.diff(velocity, prepend=velocity[0]) / period
    lo, hi = sim.suspension.description.travel_limits
    return (np.std(weighted_acceleration(acc, 1.0 / period)[keep]), np.std(load[keep]) / sim.rig.static.tire_force,
            np.mean((travel[keep] <= lo + 1e-3) | (travel[keep] >= hi - 1e-3)))


@pytest.mark.parametrize("configuration, name, gain", [
    ("fully_active", "active-lqr", 0.15), ("slow_active", "slow-active-lq", 0.10), ("hybrid", "hybrid-lq", 0.15),
    ("hybrid", "hybrid-adaptive", 0.12),
])
def test_each_lq_controller_beats_passive_in_the_rig(configuration, name, gain):
    """The default design on a class C road, hydraulic actuator: healthy, inside the stops, a_w
    at least ``gain`` below passive's on the same road at no more wheel load (4 s, measured:
    -21.4, -13.6, -19.2, -17.5 % a_w at 3.7, 1.5, 3.1, 4.0 % less wheel load)."""
    road = "iso:C:20:seed=5"
    passive, lq = _rig_run("passive", None, road, 4.0), _rig_run(configuration, name, road, 4.0)
    assert lq[2] == 0.0
    assert lq[0] < (1 - gain) * passive[0]
    assert lq[1] < passive[1]


def test_the_hybrid_family_holds_the_slow_active_law():
    """``hybrid-lq`` with a damper weight far above its other weights and its currents at
    passive's (``passive_share`` 1) is ``slow-active-lq`` of the same weights on the rig: the
    hybrid's front can never lose to slow active's (docs/physics.md section 17)."""
    weights = {"wheel_load_weight": 0.6, "travel_weight": 0.05}
    road = "iso:C:20:seed=5"
    slow = _rig_run("slow_active", "slow-active-lq", road, 4.0)
    hybrid = _rig_run("hybrid", "hybrid-lq", road, 4.0,
                      {**weights, "damper_control_weight": 1e4, "passive_share": 1.0})
    assert hybrid[0] == pytest.approx(slow[0], rel=2e-3)
    assert hybrid[1] == pytest.approx(slow[1], rel=2e-3)
