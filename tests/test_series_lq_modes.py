"""Every series-actuator LQ built-in runs in both actuator modes: 10 s on a class C road without
divergence (the rig's loop-closure, energy and finiteness checks), inside the stops and with a_w
below passive's; and its design is stable sampled at the control period.

In servo mode the controllers refuse to run, at reset, with one line: the continuous LQ law on
the servo's identified loop (hybridsusp_mj.linear.actuator: eq. 14 behind the lock's 1 ms
constraint, fitted over 0.25-40 Hz, a pole pair at 592 and 5278 rad/s) puts gains of about
1.6e7 per metre on that loop's fast states (the hydraulic law: 2.6e5); sampled at the 1 ms
control period its closed loop on its own design plant has an eigenvalue of modulus 1.5 at
500 Hz, and on the rig the reference chatters between the stroke clips every tick until the
lock gives way (slow-active-lq at 7.2 s, hybrid-lq at 36 ms). The design checks its sampled
closed loop (``linear.design.sampled_spectral_radius``) and says so instead of diverging."""

import dataclasses
import functools

import numpy as np
import pytest
from scipy.signal import cont2discrete

from hybridsusp_mj.control import ControllerError, load_controller
from hybridsusp_mj.scenario import Scenario, run_scenario
from tests.test_estimation import RIG

SERIES_LQ = (("slow_active", "slow-active-lq"), ("hybrid", "hybrid-lq"), ("hybrid", "hybrid-adaptive"))
MODES = ("hydraulic",)
ROAD = "iso:C:20"
DURATION = 10.0


@functools.lru_cache(maxsize=None)
def _metrics(configuration, name, mode):
    scenario = Scenario(scene="hybrid", configuration=configuration, controller=name, road=ROAD,
                        duration=DURATION, actuator_mode=mode)
    return run_scenario(scenario, out_root=None).metrics  # SimulationDiverged on divergence


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("configuration, name", SERIES_LQ)
def test_series_lq_runs_in_each_actuator_mode(configuration, name, mode):
    metrics = _metrics(configuration, name, mode)
    assert metrics["stop_share"] == 0.0
    assert metrics["body_acc_wk_rms"] < _metrics("passive", None, "hydraulic")["body_acc_wk_rms"]


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", [name for _, name in SERIES_LQ])
def test_series_lq_design_is_stable_sampled(name, mode):
    rig = dataclasses.replace(RIG, actuator_mode=mode)
    ctrl = load_controller(name)
    ctrl.reset(rig)
    plant = ctrl.design.plant
    n, m = plant.A.shape[0], plant.inputs
    Ad, Bd, *_ = cont2discrete((plant.A, plant.B_control, np.eye(n), np.zeros((n, m))), rig.control_period,
                               method="zoh")
    assert np.max(np.abs(np.linalg.eigvals(Ad - Bd @ ctrl.gain))) < 1


@pytest.mark.parametrize("configuration, name", SERIES_LQ)
def test_series_lq_refuses_the_servo_loop_it_cannot_sample(configuration, name):
    """The refusal is the sampled design's own instability, said at reset, not a divergence later."""
    with pytest.raises((ValueError, ControllerError), match="unstable sampled at the 1 ms control period"):
        _metrics(configuration, name, "servo")
    ctrl = load_controller(name)
    with pytest.raises(ValueError, match=r"eigenvalue modulus 1\.[2-9]"):
        ctrl.reset(dataclasses.replace(RIG, actuator_mode="servo"))
