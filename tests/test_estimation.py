"""The Kalman velocity estimator (hybridsusp_mj.estimation) against MuJoCo's true velocities and
the leaky integrator it replaces as the default, its stability, determinism with sensor noise,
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

import numpy as np
import pytest

from hybridsusp_mj.configurations import Suspension, SuspensionSettings
from hybridsusp_mj.estimation import KalmanEstimator, ROAD_VELOCITY_INTENSITY_C20
from hybridsusp_mj.roads import FadeIn
from hybridsusp_mj.scenario import ROAD_FADE_IN, Scenario
from hybridsusp_mj.simulator import Simulator

NOISE = {"body_acc": 0.05, "wheel_acc": 0.5, "wheel_travel": 5e-4, "strut_vel": 0.005,
         "actuator_pos": 1e-4, "cylinder_pressure": 1e5}
DURATION = 4.0


def make(configuration="passive", road="iso:C:20", **settings):
    scenario = Scenario(scene=configuration, road=road, duration=DURATION)
    rig = scenario.make_rig()
    suspension = Suspension(rig, SuspensionSettings(configuration=configuration, **settings))
    sim = Simulator(rig, road=FadeIn(scenario.make_road(), ROAD_FADE_IN), suspension=suspension)
    rows = []
    measure = suspension._measure

    def logged(s):
        y = measure(s)
        rows.append((y.body_vel, y.wheel_vel, float(s.sensor("body_vel")[2]), float(s.sensor("wheel_vel")[2])))
        return y

    suspension._measure = logged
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
