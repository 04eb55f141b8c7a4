"""The hybrid LQ's damper-force observer (controllers/damper_observer.py): against a stiff
integration of the report's two-lag damper model, against the CVD element's force in the rig,
and the hybrid LQ on it against passive with its damper model off."""

import functools

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hybridsusp_mj.control import load_controller
from hybridsusp_mj.controllers.damper_observer import observed_damper_force
from hybridsusp_mj.damper import DamperDynamicsParams, DamperMapParams, ParametricDamperMap
from hybridsusp_mj.damper.law import damper_set_command
from hybridsusp_mj.scenario import Scenario, run_scenario
from tests.test_estimation import RIG

LAGS = DamperDynamicsParams()


def test_the_observer_is_the_two_lag_model_under_held_currents():
    """A current step (0 A, the element's start, to 0.6 A) at a 2 Hz strut velocity: the observer
    at 1 kHz follows ``i' = (i* - i) / T_el``, ``F' = (F_ds(v, i) - F) / T_mech`` integrated
    stiffly (Radau) within 1 % of the force's range (implicit Euler at h/T_mech = 1/8: its first
    order error, 0.5 % measured)."""
    ctrl = load_controller("hybrid-lq")
    ctrl.reset(RIG)
    dmap = ParametricDamperMap(DamperMapParams())
    for name in ("current_c", "current_r"):  # from the unpowered element's 0 A
        ctrl.state["damper"][name] = 0.0
    damper_set_command(ctrl.params["damper_law"], ctrl.state["damper"], 0.6, 0.6)
    h = RIG.control_period
    t = h * np.arange(1, 501)
    v = 0.2 * np.sin(2 * np.pi * 2.0 * t)
    observed = np.array([observed_damper_force(ctrl.params, ctrl.state, vk) for vk in v])

    def rhs(time, x):
        vel = 0.2 * np.sin(2 * np.pi * 2.0 * time)
        f_s = float(dmap.force(vel, x[0], x[0]))
        return [(0.6 - x[0]) / LAGS.T_el, (f_s - x[1]) / LAGS.T_mech]

    exact = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0], method="Radau", t_eval=t, rtol=1e-9, atol=1e-9).y[1]
    assert np.max(np.abs(observed - exact)) < 0.01 * np.ptp(exact)


def _observer_and_element(duration):
    """The observer's force and the CVD element's at each control tick of a hybrid-lq run on
    iso:C:20 (seed 101), the first second left out."""
    sim = Scenario(scene="hybrid", configuration="hybrid", controller="hybrid-lq", road="iso:C:20,seed=101",
                   duration=duration).make_simulator()
    ctrl, period = sim.suspension.controller, sim.suspension.control_period
    element, observer = [], []
    for _ in range(int(round(duration / period))):
        element.append(sim.suspension.damper.get_state()[2])  # F_d at this tick
        sim.run(period)  # the tick (the observer committed to it), then its physics steps
        observer.append(float(ctrl.state["damper"]["force"][0]))
    keep = slice(int(round(1.0 / period)), None)
    return np.array(observer)[keep], np.array(element)[keep]


def test_the_observer_follows_the_elements_force_in_the_rig():
    """On a class C road the observer (1 ms steps, the measured strut velocity held over each)
    tracks the element (0.5 ms steps) within 3 % RMS of the force's RMS (1.1 % measured: about
    10 N against 940 N)."""
    observer, element = _observer_and_element(5.0)
    rms = np.sqrt(np.mean(element**2))
    assert rms > 300.0
    assert np.sqrt(np.mean((observer - element) ** 2)) < 0.03 * rms


@functools.cache
def _passive():
    return _figures("passive")


def _figures(configuration, controller=None, **params):
    metrics = run_scenario(Scenario(scene="hybrid", configuration=configuration, controller=controller,
                                    controller_params=params, road="iso:C:20,seed=5", duration=5.0,
                                    discard=1.0), out_root=None).metrics
    return metrics["body_acc_wk_rms"], metrics["wheel_load_ratio_rms"], metrics["stop_share"]


@pytest.mark.parametrize("params", [
    {"observer_map_scale": 0.9}, {"observer_map_scale": 1.1},
    {"observer_current_lag": 0.5 * LAGS.T_el, "observer_force_lag": 0.5 * LAGS.T_mech},
    {"observer_current_lag": 2.0 * LAGS.T_el, "observer_force_lag": 2.0 * LAGS.T_mech},
], ids=["map-10%", "map+10%", "lags-halved", "lags-doubled"])
def test_the_hybrid_lq_beats_passive_with_its_damper_model_off(params):
    """With the observer's map 10 % off or its lags halved or doubled, hybrid-lq still gives at
    least 5 % less a_w than passive at no more than 3 % more wheel load, inside the stops
    (held-out means over seeds 101-103, 30 s: -8.8 to -14.1 % a_w at -1.1 to +0.4 % wheel
    load, docs/physics.md P48)."""
    passive = _passive()
    a_w, load, stops = _figures("hybrid", "hybrid-lq", **params)
    assert stops == 0.0
    assert a_w < 0.95 * passive[0]
    assert load < 1.03 * passive[1]
