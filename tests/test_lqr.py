"""The LQR built-ins (hybridsusp_mj.controllers.lqr): the gains against the continuous
algebraic Riccati equation (scipy) and python-control's ``lqr``, their optimality, a stabilising
gain of the right sign, the W_k filter, and both controllers in the rig."""

import control
import numpy as np
import pytest
from hybridsusp_mj.controllers.lqr import lqr_design_model, lqr_gain
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from hybridsusp_mj.control import Measurements, RigDescription, load_controller
from hybridsusp_mj.scenario import Scenario, run_scenario

RIG = RigDescription(
    sprung_mass=498.9, unsprung_mass=70.0, wheel_rate=33_170.0, tire_stiffness=2.7e5,
    transmission_ratio=0.631, static_wheel_load=5659.0, actuator_operating_point=0.043,
    actuator_stroke=0.0859, travel_limits=(-0.08, 0.08), control_period=0.001,
    damper_current_max=1.6, active_force_limit=4000.0,
)


def _still(**changes):
    values = dict(body_acc=0.0, wheel_acc=0.0, wheel_travel=0.0, strut_vel=0.0, actuator_pos=0.043,
                  cylinder_pressure=67e5, damper_currents=(0.6, 0.6), body_vel=0.0, wheel_vel=0.0)
    values.update(changes)
    return Measurements(**values)


DESIGNS = {
    "raw": {},
    "raw_damped": {"model_damping": 1500.0, "q_deflection": 500.0, "q_tire": 20.0},
    "wk4": {"weighting": "wk", "q_tire": 40.0, "q_deflection": 200.0},
    "wk6": {"weighting": "wk", "wk_order": 6, "q_acc_raw": 0.05},
}


def _problem(**design):
    settings = {"q_deflection": 2.0e3, "q_tire": 100.0, **design}
    return lqr_design_model(RIG, **settings)


@pytest.mark.parametrize("name", list(DESIGNS))
def test_lqr_gain_solves_the_riccati_equation(name):
    a, b, q, r, n = _problem(**DESIGNS[name])
    gain = lqr_gain(a, b, q, r, n)
    p = solve_continuous_are(a, b, q, r, s=n)
    residual = a.T @ p + p @ a - (p @ b + n) @ np.linalg.solve(r, b.T @ p + n.T) + q
    assert np.abs(residual).max() < 1e-8 * np.abs(q).max()
    np.testing.assert_allclose(gain, np.linalg.solve(r, b.T @ p + n.T)[0], rtol=1e-8)
    expected, _, poles = control.lqr(control.ss(a, b, np.eye(len(a)), 0), q, r, n)
    np.testing.assert_allclose(gain, np.asarray(expected)[0], rtol=1e-10)
    assert np.max(poles.real) < 0
    controller = load_controller("active-lqr", **DESIGNS[name])
    controller.reset(RIG)
    assert np.array_equal(controller.gain, gain)


def _closed_loop_cost(a, b, q, r, n, gain):
    """``trace P`` of the closed loop ``u = -K x``: the cost summed over unit initial states."""
    k = gain[None, :]
    closed = a - b @ k
    weight = q - n @ k - k.T @ n.T + k.T @ r @ k
    return np.trace(solve_continuous_lyapunov(closed.T, -weight))


@pytest.mark.parametrize("name", ["raw", "wk4"])
def test_lqr_gain_minimises_the_quadratic_cost(name):
    a, b, q, r, n = _problem(**DESIGNS[name])
    gain = lqr_gain(a, b, q, r, n)
    best = _closed_loop_cost(a, b, q, r, n, gain)
    rng = np.random.default_rng(3)
    for _ in range(20):
        perturbed = gain * (1.0 + 0.02 * rng.standard_normal(gain.size))
        assert _closed_loop_cost(a, b, q, r, n, perturbed) > best


def test_lqr_gain_stabilises_the_undamped_quarter_car():
    ctrl = load_controller("active-lqr")
    ctrl.reset(RIG)
    ms, mu, k, kt = RIG.sprung_mass, RIG.unsprung_mass, RIG.wheel_rate, RIG.tire_stiffness
    a = np.array([[0, 1, 0, -1], [-k / ms, 0, 0, 0], [0, 0, 0, 1], [k / mu, 0, -kt / mu, 0]])
    b = np.array([[0], [1 / ms], [0], [-1 / mu]])
    closed = a - b @ ctrl.gain[None, :]
    assert np.max(np.linalg.eigvals(closed).real) < -0.1
    # The open loop (no damper) is only marginally stable: the gain adds the damping.
    assert np.max(np.linalg.eigvals(a).real) == pytest.approx(0.0, abs=1e-9)


def test_lqr_pushes_a_rising_body_down():
    ctrl = load_controller("active-lqr")
    ctrl.reset(RIG)
    assert ctrl.update(0.0, _still(body_vel=0.1)).active_force < 0
    assert ctrl.update(0.0, _still()).active_force == pytest.approx(0.0, abs=1e-9)


def test_lqr_runs_in_the_fully_active_rig_within_the_force_limit():
    result = run_scenario(
        Scenario(scene="fully_active", controller="active-lqr", road="iso:C:20", duration=2.0),
        out_root=None,
    )
    force = result.recording["active_force"]
    assert np.all(np.isfinite(force)) and np.max(np.abs(force)) <= 4000.0 + 1e-9
    assert np.max(np.abs(force)) > 10.0


def test_hybrid_lqr_sends_slow_force_to_the_actuator_and_fast_force_to_the_damper():
    ctrl = load_controller("hybrid-lqr")
    ctrl.reset(RIG)
    y = _still(body_vel=0.02)
    first = ctrl.update(0.0, y)
    # A sudden demand goes to the damper first ...
    wheel_force = -ctrl.gain[1] * y.body_vel  # the only non-zero state
    assert abs(first.damper_force) > 0.9 * abs(wheel_force) / RIG.transmission_ratio
    for k in range(3000):  # 3 s at 1 kHz, far beyond the 2 Hz split
        last = ctrl.update(k * 1e-3, y)
    # ... and a lasting one to the actuator, within its stroke.
    assert abs(last.damper_force) < 1e-3 * abs(first.damper_force)
    assert ctrl.margin <= last.actuator_reference <= RIG.actuator_stroke - ctrl.margin
    assert last.actuator_reference != RIG.actuator_operating_point


# --- W_k-weighted LQR (weighting="wk") -----------------------------------------------------------

def _response(a, b, c, d, f):
    return np.array([(c @ np.linalg.solve(2j * np.pi * fi * np.eye(len(a)) - a, b) + d)[0, 0] for fi in f])


@pytest.mark.parametrize("order, bound, bound_above_1hz", [(4, 0.19, 0.015), (6, 0.002, 0.002)])
def test_wk_state_space_fits_the_iso_weighting_over_the_ride_band(order, bound, bound_above_1hz):
    from hybridsusp_mj.controllers.builtin import wk_state_space

    from hybridsusp_mj.metrics import wk_analog_response

    f = np.geomspace(0.5, 20.0, 300)
    a, b, c, d = wk_state_space(order)
    assert a.shape == (order, order)
    assert np.max(np.linalg.eigvals(a).real) < 0
    error = np.abs(np.abs(_response(a, b, c, d, f)) / np.abs(wk_analog_response(f)) - 1.0)
    assert np.max(error) < bound
    assert np.max(error[f >= 1.0]) < bound_above_1hz


@pytest.mark.parametrize("order", [4, 6])
def test_wk_lqr_stabilises_the_augmented_quarter_car(order):
    ctrl = load_controller("active-lqr", weighting="wk", wk_order=order, q_tire=40.0, q_deflection=200.0)
    ctrl.reset(RIG)
    a, b, q, r, n = ctrl.design_model(RIG)
    assert a.shape == (4 + order, 4 + order) and ctrl.gain.shape == (4 + order,)
    assert np.max(np.linalg.eigvals(a - b @ ctrl.gain[None, :]).real) < -0.1
    # The quarter-car part alone, with the filter states as known inputs, is also damped.
    assert np.max(np.linalg.eigvals(a[:4, :4] - b[:4] @ ctrl.gain[None, :4]).real) < 0
    # Same sign as the raw design: a rising body is pushed down (filter states at rest).
    assert ctrl.update(0.0, _still(body_vel=0.1)).active_force < 0


def test_wk_lqr_filter_tracks_the_continuous_filter_on_the_measured_acceleration():
    from hybridsusp_mj.controllers.builtin import wk_state_space
    from scipy.signal import lsim

    ctrl = load_controller("active-lqr", weighting="wk")
    ctrl.reset(RIG)
    t = np.arange(2000) * RIG.control_period
    acc = np.sin(2 * np.pi * 4.0 * t)
    states = []
    for ti, ai in zip(t, acc):
        states.append(ctrl.filter_state)
        ctrl.update(ti, _still(body_acc=ai))
    a, b, c, d = wk_state_space(4)
    _, _, x = lsim((a, b, c, d), acc, t, interp=False)
    assert np.allclose(np.array(states), x, rtol=1e-6, atol=1e-9 * np.max(np.abs(x)))


def test_weighting_is_checked():
    with pytest.raises(ValueError, match="weighting"):
        load_controller("active-lqr", weighting="iso").reset(RIG)
    with pytest.raises(ValueError, match="q_acc_raw"):
        load_controller("active-lqr", weighting="wk", q_acc_raw=0.0).reset(RIG)


@pytest.mark.parametrize("scene, name", [("fully_active", "active-lqr"), ("hybrid", "hybrid-lqr")])
def test_wk_lqr_runs_in_the_rig_within_the_force_limit(scene, name):
    params = {"weighting": "wk", "q_deflection": 200.0, "q_tire": 40.0, "q_acc_raw": 0.05}
    result = run_scenario(
        Scenario(scene=scene, controller=name, road="iso:C:20", duration=2.0, controller_params=params),
        out_root=None,
    )
    assert np.isfinite(result.metrics["body_acc_wk_rms"]) and result.metrics["stop_share"] == 0.0
    if scene == "fully_active":
        force = result.recording["active_force"]
        assert np.all(np.isfinite(force)) and np.max(np.abs(force)) <= 4000.0 + 1e-9
        assert np.max(np.abs(force)) > 10.0
