"""The rig's linear series model against the rig: the rod's transmission zero against its closed
form and the MuJoCo model's own inertia, and the frequency responses from the actuator reference
to body acceleration, tire force and extension against the simulated rig (servo and hydraulic
modes), coherence-gated, with and without the rod and the damper's force lag."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from hybridsusp_mj.analysis.plant_frf import measure_rig_frf, model_frf
from hybridsusp_mj.linear.actuator import IDENTIFIED_LOOPS, design_actuator
from hybridsusp_mj.linear.plants import QuarterCar, add_series_actuator, quarter_car_plant
from hybridsusp_mj.rig import build_rig

RIG = build_rig()
CAR = QuarterCar.from_rig(RIG)


def test_rod_mass_and_lever_are_the_mujoco_models_inertia_coupling():
    """The joint-space inertia between the chassis's vertical slide and the actuator's slide is
    ``-m_r cos(theta)``: the rod is the only body both move, along axes at ``theta``."""
    m, d = RIG.model, mujoco.MjData(RIG.model)
    from hybridsusp_mj.kinematics import pose_at_travel

    d = pose_at_travel(RIG, 0.0, d)
    mujoco.mj_forward(m, d)
    chassis = m.jnt_dofadr[m.body_jntadr[m.body("chassis").id]]
    column = np.zeros(m.nv)
    mujoco.mj_mulM(m, d, column, np.eye(m.nv)[m.joint("actuator").dofadr[0]])
    assert CAR.rod_mass == pytest.approx(9.8816)  # report Table 1, as the MJCF holds it
    assert column[chassis] == pytest.approx(-CAR.rod_mass * CAR.rod_lever, rel=1e-9)
    assert 0.9 < CAR.rod_lever < 1.0


def _body_force_per_stroke(car: QuarterCar, f_hz: np.ndarray) -> np.ndarray:
    """Force of the series actuator on the body per unit extension, from the plant's matrices."""
    plant = quarter_car_plant(car, 0.0)
    j = add_series_actuator(plant, car, *design_actuator("eq14", 5.0))
    act = [plant.states.index("actuator_filter"), plant.states.index("actuator_extension")]
    A, b = plant.A[np.ix_(act, act)], plant.B_control[act, j]
    out = []
    for s in 2j * np.pi * f_hz:
        x = np.linalg.solve(s * np.eye(2) - A, b)
        force = car.sprung_mass * (plant.A[1, act] @ x + plant.B_control[1, j])
        out.append(force / x[1])
    return np.array(out)


def test_the_rods_transmission_zero_is_where_its_inertia_cancels_the_spring():
    f = np.linspace(1.0, 30.0, 59)
    w = 2 * np.pi * f
    i, k = CAR.transmission_ratio, CAR.spring_rate
    closed_form = i * k - CAR.rod_mass * CAR.rod_lever * w**2
    np.testing.assert_allclose(_body_force_per_stroke(CAR, f), closed_form, rtol=1e-9, atol=1e-9 * i * k)
    zero_hz = math.sqrt(i * k / (CAR.rod_mass * CAR.rod_lever)) / (2 * math.pi)
    assert CAR.rod_zero_frequency / (2 * math.pi) == pytest.approx(zero_hz)
    assert 11.0 < zero_hz < 12.5
    # without the rod the push is the spring's alone, flat in frequency
    np.testing.assert_allclose(_body_force_per_stroke(dataclasses.replace(CAR, rod_mass=0.0), f), i * k, rtol=1e-9)


TOP_HZ = 30.0
COHERENCE = 0.9
# median / 90th percentile relative complex error |H_rig - H_model| / |H_model| over the coherent
# lines 0.5-30 Hz (measured: body 0.17 / 0.24 servo, 0.16 / 0.31 hydraulic; tire force 0.10 /
# 0.19, 0.14 / 0.25); what remains is the CVD's digressive map as one equivalent linear damper
# and a few degrees of phase above 10 Hz, and the identified loop's fit (hydraulic)
ERROR = {"body_acc": (0.22, 0.4), "tire_force": (0.2, 0.35), "stroke": {"servo": (0.02, 0.03),
                                                                       "hydraulic": (0.15, 0.3)}}


@pytest.fixture(scope="module", params=["servo", "hydraulic"])
def measured(request):
    return request.param, measure_rig_frf(request.param, duration=40.0)


def _errors(mode, measured_frf, car):
    f = measured_frf.frequency_hz
    model = model_frf(car, design_actuator(mode, 5.0), measured_frf.strut_vel_rms, f, 0.6)
    out = {}
    for name, h in model.items():
        keep = (f >= 0.5) & (f <= TOP_HZ) & (measured_frf.coherence[name] > COHERENCE)
        assert keep.sum() > 0.9 * ((f >= 0.5) & (f <= TOP_HZ)).sum()
        error = np.abs(measured_frf.response[name][keep] - h[keep]) / np.abs(h[keep])
        out[name] = (float(np.median(error)), float(np.quantile(error, 0.9)))
    return out


def test_the_linear_series_model_matches_the_rigs_frf(measured):
    mode, frf = measured
    errors = _errors(mode, frf, CAR)
    for name, (median, p90) in errors.items():
        limit = ERROR[name][mode] if name == "stroke" else ERROR[name]
        assert median < limit[0] and p90 < limit[1], (mode, name, median, p90)


def test_without_the_rod_the_body_response_is_far_off(measured):
    mode, frf = measured
    with_rod = _errors(mode, frf, CAR)["body_acc"][0]
    without = _errors(mode, frf, dataclasses.replace(CAR, rod_mass=0.0))["body_acc"][0]
    assert without > 5 * with_rod


def test_without_the_dampers_force_lag_the_tire_force_is_far_off(measured):
    """The CVD's 8 ms force lag (docs/physics.md P52) in the linear model: without it the tire
    force's median error is more than twice (measured 3.6 and 2.9 times) what it is with it."""
    mode, frf = measured
    with_lag = _errors(mode, frf, CAR)["tire_force"][0]
    without = _errors(mode, frf, dataclasses.replace(CAR, damper_force_lag=0.0))["tire_force"][0]
    assert without > 2 * with_lag


def test_eq14_alone_is_not_the_loaded_hydraulic_loop(measured):
    mode, frf = measured
    if mode != "hydraulic":
        pytest.skip("the servo mode is eq. 14 behind the lock's constraint dynamics")
    f = frf.frequency_hz
    keep = (f >= 0.5) & (f <= TOP_HZ)
    eq14 = model_frf(CAR, design_actuator("eq14", 5.0), frf.strut_vel_rms, f, 0.6)["stroke"]
    identified = IDENTIFIED_LOOPS["hydraulic"][1].frequency_response(f)
    measured_stroke = frf.response["stroke"]
    assert np.median(np.abs(measured_stroke - eq14)[keep] / np.abs(eq14[keep])) > 0.5
    assert np.median(np.abs(measured_stroke - identified)[keep] / np.abs(identified[keep])) < 0.15
