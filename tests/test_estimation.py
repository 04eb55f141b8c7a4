"""The velocity estimators (hybridsusp_mj.estimation): the Kalman filter against its design
equations (zero-order hold, Van Loan, the discrete Riccati equation, python-control's ``dlqe``,
the predicted error covariance on a long linear run), the leaky integrator against its closed
form, and both in the rig against MuJoCo's true velocities; determinism with sensor noise,
checkpoint/resume and settings validation.

Errors are taken at the control tick, where the controller reads the estimate (the true
velocities are MuJoCo's ``body_vel``/``wheel_vel`` sensors at the same instant), after a 1 s
fade-in. Measured (passive rig, iso:C:20, 4 s, RMS error in m/s):

===========================  ===============  ===============
estimator                    body velocity    wheel velocity
===========================  ===============  ===============
leaky integrator (0.2 Hz)    0.0220           0.0185
Kalman, noise-free sensors   0.00060          0.0069
leaky integrator, NOISE      0.0223           0.0165
Kalman, NOISE                0.0016           0.0089
===========================  ===============  ===============

(true RMS: body 0.086, wheel 0.21 m/s): ratios 37 / 2.7 without noise, 14 / 1.85 with it. The
assertions ask for 10 / 2.0 and 5 / 1.4.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.linalg import expm

from hybridsusp_mj.control import RigDescription, load_controller
from hybridsusp_mj.estimation import (
    ROAD_VELOCITY_INTENSITY_C20,
    KalmanEstimator,
    LeakyIntegrator,
    discretise,
)
from hybridsusp_mj.roads import FadeIn
from hybridsusp_mj.scenario import ROAD_FADE_IN, Scenario
from hybridsusp_mj.simulator import Simulator
from hybridsusp_mj.suspension import CONFIGURATIONS, Suspension, SuspensionSettings

NOISE = {"body_acc": 0.05, "wheel_acc": 0.5, "wheel_travel": 5e-4, "strut_vel": 0.005,
         "actuator_pos": 1e-4, "cylinder_pressure": 1e5}
DURATION = 4.0


RIG = RigDescription(
    sprung_mass=498.9, unsprung_mass=70.0, wheel_rate=33_170.0, tire_stiffness=2.7e5,
    transmission_ratio=0.631, static_wheel_load=5659.0, actuator_operating_point=0.043,
    actuator_stroke=0.0859, travel_limits=(-0.08, 0.08), control_period=0.001,
    damper_current_max=1.6, active_force_limit=4000.0, spring_rate=82_000.0, tire_damping=100.0,
    passive_current=0.6, active_bandwidth_hz=25.0, actuator_bandwidth_hz=5.0, actuator_mode="hydraulic",
    actuator_rod_mass=9.88,
    actuator_rod_lever=0.956, damper_current_lag=0.012, damper_force_lag=0.008,
)


# --- the Kalman filter against its design equations ---------------------------------------------

def test_discretisation_is_the_exact_zero_order_hold_and_van_loans_noise():
    est = KalmanEstimator(RIG, dt=0.002)
    a, b, g = est.model.A, est.model.B, est.model.G
    dt = est.dt
    np.testing.assert_allclose(est.Ad, expm(a * dt), rtol=0, atol=1e-13)
    # B_d = A^-1 (A_d - I) B (A is invertible: tire and force states anchor every mode)
    np.testing.assert_allclose(est.Bd, np.linalg.solve(a, (est.Ad - np.eye(6)) @ b), rtol=1e-9, atol=1e-15)
    # Q_d = int_0^dt e^(A s) G Qc G^T e^(A^T s) ds by Simpson's rule
    qc = np.diag([ROAD_VELOCITY_INTENSITY_C20, 1e6, 1e6])
    s = np.linspace(0.0, dt, 201)
    values = np.array([expm(a * si) @ g @ qc @ g.T @ expm(a.T * si) for si in s])
    weights = np.ones(s.size)
    weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
    qd = np.tensordot(weights, values, axes=1) * (s[1] - s[0]) / 3.0
    np.testing.assert_allclose(est.Qd, qd, rtol=1e-8, atol=1e-12 * np.abs(qd).max())
    _, _, qd_again = discretise(est.model, dt, np.diag(qc))
    assert np.array_equal(qd_again, est.Qd)


@pytest.mark.parametrize("noise", [None, NOISE])
def test_kalman_gain_solves_the_discrete_riccati_equation_and_matches_dlqe(noise):
    est = KalmanEstimator(RIG, sensor_noise=noise)
    ad, c, qd, r, p, k = est.Ad, est.model.C, est.Qd, est.R, est.P, est.K
    s = c @ p @ c.T + r
    riccati = ad @ p @ ad.T - ad @ p @ c.T @ np.linalg.solve(s, c @ p @ ad.T) + qd
    np.testing.assert_allclose(riccati, p, rtol=0, atol=1e-9 * np.abs(p).max())
    np.testing.assert_allclose(k, p @ c.T @ np.linalg.inv(s), rtol=1e-12, atol=0)
    # python-control's predictor form: x[n+1] = A x[n] + L (y[n] - C x[n]), L = A_d K
    gain, covariance, _ = control.dlqe(ad, np.eye(6), c, qd, r)
    np.testing.assert_allclose(covariance, p, rtol=1e-6, atol=1e-9 * np.abs(p).max())
    np.testing.assert_allclose(gain, ad @ k, rtol=1e-6, atol=1e-9 * np.abs(gain).max())


def _gaussian(rng, covariance, size):
    """Samples of ``N(0, covariance)``, drawn through the correlation matrix (Q_d spans
    1e-13..1e3, its correlation matrix is well conditioned)."""
    scale = np.sqrt(np.diag(covariance))
    eigen, vectors = np.linalg.eigh(covariance / np.outer(scale, scale))
    return (rng.standard_normal((size, len(scale))) * np.sqrt(eigen) @ vectors.T) * scale


def test_estimation_error_covariance_is_the_predicted_steady_state_on_a_linear_run():
    """The filter on the very linear model it was designed for, driven by its own process and
    sensor noise, from an initial error drawn from the steady state: over an ensemble of runs
    the a-posteriori error covariance stays ``(I - K C) P``. (An ensemble, not one long run: one
    error mode decays with 0.99997 a tick, so one run's time averages converge slowly.)"""
    est = KalmanEstimator(RIG)
    predicted = est.design.posterior_covariance
    runs, ticks = 2000, 150
    rng = np.random.default_rng(12)
    c, d = est.model.C, est.model.D
    errors = np.empty((runs, ticks, 6))
    for r in range(runs):
        w = _gaussian(rng, est.Qd, ticks)
        v = rng.standard_normal((ticks, 3)) * np.sqrt(np.diag(est.R))
        u = rng.standard_normal((ticks, 2)) * [800.0, 0.004]
        x = _gaussian(rng, predicted, 1)[0]
        est.reset()
        for k in range(ticks):
            if k:
                x = est.Ad @ x + est.Bd @ u[k - 1] + w[k]
            y = c @ x + d @ u[k] + v[k]
            errors[r, k] = x - est.update(y.tolist(), u[k].tolist())
    sample = np.einsum("rki,rkj->ij", errors, errors) / (runs * ticks)
    for j in (0, 1, 2, 3):  # stroke, body velocity, tire deflection, wheel velocity
        assert sample[j, j] == pytest.approx(predicted[j, j], rel=0.1), j
    correlation = sample[1, 3] / np.sqrt(sample[1, 1] * sample[3, 3])
    assert correlation == pytest.approx(predicted[1, 3] / np.sqrt(predicted[1, 1] * predicted[3, 3]), abs=0.05)


# --- the leaky integrator against its closed form ------------------------------------------------

def test_leaky_integrator_is_the_sampled_first_order_high_pass_integrator():
    cutoff, dt = 0.2, 0.001
    integrator = LeakyIntegrator(cutoff, dt)
    decay = np.exp(-2 * np.pi * cutoff * dt)
    body = []
    for _ in range(3000):
        integrator.update(1.5, -4.0)
        body.append(integrator.body_vel)
    n = np.arange(1, 3001)
    np.testing.assert_allclose(body, 1.5 * dt * (1 - decay**n) / (1 - decay), rtol=1e-12)
    assert integrator.wheel_vel == pytest.approx(-4.0 * dt * (1 - decay**3000) / (1 - decay), rel=1e-12)
    # Its DC gain is the continuous filter's 1 / (2 pi f_c) up to the sampling's O(w dt).
    for _ in range(200_000):
        integrator.update(1.0, 0.0)
    assert integrator.body_vel == pytest.approx(1.0 / (2 * np.pi * cutoff), rel=1e-3)
    state = integrator.get_state()
    integrator.set_state((0.25, -0.5))
    assert (integrator.body_vel, integrator.wheel_vel) == (0.25, -0.5) and len(state) == 2


# --- both in the rig -----------------------------------------------------------------------------

class _Logged:
    """The configuration's controller, logging what it is given (``y.body_vel``, ``y.wheel_vel``)
    next to MuJoCo's true velocities at the same tick."""

    def __init__(self, name, rows):
        self.inner, self.rows, self.sim = load_controller(name), rows, None

    def reset(self, rig):
        self.inner.reset(rig)

    def get_state(self):
        return self.inner.get_state()

    def set_state(self, state):
        self.inner.set_state(state)

    def update(self, t, y):
        self.rows.append((y.body_vel, y.wheel_vel, float(self.sim.sensor("body_vel")[2]),
                          float(self.sim.sensor("wheel_vel")[2])))
        return self.inner.update(t, y)


def make(configuration="passive", road="iso:C:20", **settings):
    scenario = Scenario(scene=configuration, road=road, duration=DURATION)
    rig = scenario.make_rig()
    rows = []
    controller = _Logged(CONFIGURATIONS[configuration], rows)
    suspension = Suspension(rig, SuspensionSettings(configuration=configuration, **settings), controller=controller)
    sim = Simulator(rig, road=FadeIn(scenario.make_road(), ROAD_FADE_IN), suspension=suspension)
    controller.sim = sim
    return sim, suspension, rows


def rms_errors(**settings):
    sim, _, rows = make(**settings)
    sim.run(DURATION)
    r = np.array(rows)[1000:]
    return float(np.sqrt(np.mean((r[:, 0] - r[:, 2]) ** 2))), float(np.sqrt(np.mean((r[:, 1] - r[:, 3]) ** 2)))


_CACHE: dict = {}


def cached(estimator, noisy):
    key = (estimator, noisy)
    if key not in _CACHE:
        _CACHE[key] = rms_errors(estimator=estimator, sensor_noise=NOISE if noisy else None, noise_seed=3)
    return _CACHE[key]


@pytest.mark.parametrize("noisy, body_factor, wheel_factor", [(False, 10.0, 2.0), (True, 5.0, 1.4)])
def test_kalman_tracks_the_true_velocities_far_better_than_the_leaky_integrator(noisy, body_factor, wheel_factor):
    kb, kw = cached("kalman", noisy)
    ib, iw = cached("integrator", noisy)
    assert np.isfinite([kb, kw, ib, iw]).all()
    assert kb * body_factor < ib, (kb, ib)
    assert kw * wheel_factor < iw, (kw, iw)
    # Absolute sanity: a few per cent of the true RMS (0.086 / 0.21 m/s).
    assert kb < 0.01 and kw < 0.02


def test_kalman_gain_is_stable():
    suspension = Suspension(Scenario(scene="passive").make_rig(), SuspensionSettings(configuration="passive"))
    for noise in (None, NOISE):
        f = KalmanEstimator(suspension.description, sensor_noise=noise)
        eig = np.abs(np.linalg.eigvals(f.error_dynamics))
        assert eig.max() < 1.0, eig
        assert np.all(np.linalg.eigvalsh(f.P) > -1e-12)
        assert np.all(np.linalg.eigvalsh(f.design.posterior_covariance + f.design.posterior_covariance.T) > -1e-12)
    assert ROAD_VELOCITY_INTENSITY_C20 == pytest.approx(1.0106e-3, rel=1e-3)


def test_noise_is_deterministic_with_its_seed_and_changes_with_it():
    runs = {}
    for seed in (1, 1, 2):
        sim, _, rows = make(road="iso:C:20", sensor_noise=NOISE, noise_seed=seed)
        sim.run(0.6)
        runs.setdefault(seed, []).append(np.array(rows))
    a, b = runs[1]
    assert np.array_equal(a, b)
    assert not np.array_equal(a[:, :2], runs[2][0][:, :2])
    assert np.array_equal(a[:, 2:], runs[2][0][:, 2:])  # passive: noise does not reach the physics


def test_checkpoint_resume_with_noise_and_kalman_is_bit_identical():
    settings = dict(configuration="hybrid", sensor_noise=NOISE, noise_seed=5, actuator_mode="servo")
    sim, suspension, _ = make(**settings)
    sim.run(0.5)
    checkpoint = sim.get_checkpoint()
    a = sim.run(0.3)
    fresh, _, _ = make(**settings)
    fresh.set_checkpoint(checkpoint)
    b = fresh.run(0.3)
    for key in a.signals:
        assert np.array_equal(a[key], b[key], equal_nan=True), key
    assert fresh.suspension.get_state()["noise_rng"] == suspension.get_state()["noise_rng"]


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"estimator": "ekf"}, "estimator"),
        ({"estimator_damping": -1.0}, "estimator_damping"),
        ({"estimator_damping": float("nan")}, "estimator_damping"),
        ({"sensor_noise": {"body_acc": -0.1}}, "sensor_noise"),
        ({"sensor_noise": {"body_acc": float("inf")}}, "sensor_noise"),
        ({"sensor_noise": {"tire_force": 1.0}}, "sensor_noise"),
        ({"sensor_noise": [0.1]}, "sensor_noise"),
        ({"noise_seed": -1}, "noise_seed"),
        ({"noise_seed": 1.5}, "noise_seed"),
        ({"true_states": "yes"}, "true_states"),
    ],
)
def test_bad_estimator_settings_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        SuspensionSettings(**kwargs)


def test_estimates_and_true_states():
    sim, suspension, rows = make(estimator="kalman", true_states=True)
    sim.run(1.5)
    r = np.array(rows)
    assert np.array_equal(r[:, 0], r[:, 2]) and np.array_equal(r[:, 1], r[:, 3])
    est = suspension.estimates()
    assert set(est) == {"body_vel", "wheel_vel", "deflection", "tire_deflection", "dynamic_tire_force"}
    # The stroke estimate follows the measured wheel travel.
    assert est["deflection"] == pytest.approx(-sim.sensor_measurements()["wheel_travel"], abs=2e-3)
