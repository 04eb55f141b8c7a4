"""The fully active LQR reference: a stabilising gain of the right sign, and it runs in the rig."""

import numpy as np
import pytest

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
    assert abs(first.damper_force) > 0.9 * abs(ctrl.wheel_force(y)) / RIG.transmission_ratio
    for k in range(3000):  # 3 s at 1 kHz, far beyond the 2 Hz split
        last = ctrl.update(k * 1e-3, y)
    # ... and a lasting one to the actuator, within its stroke.
    assert abs(last.damper_force) < 1e-3 * abs(first.damper_force)
    assert ctrl.margin <= last.actuator_reference <= RIG.actuator_stroke - ctrl.margin
    assert last.actuator_reference != RIG.actuator_operating_point
