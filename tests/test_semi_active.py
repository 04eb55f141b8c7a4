"""Families that hold passive (controllers/damper_command.py, the semi-active clipped-optimal LQ,
the front search's passive corner): at the corner the rig run is passive's, the clipped law
stays inside the CVD's feasible set, and a search evaluates the corner first."""

import functools
import math
from concurrent.futures import Future

import numpy as np
import pytest

from hybridsusp_mj.analysis import front
from hybridsusp_mj.analysis.tuning import PASSIVE_EQUIVALENT, search_space
from hybridsusp_mj.control import Measurements, load_controller
from hybridsusp_mj.damper import DamperMapParams, ParametricDamperMap
from hybridsusp_mj.scenario import Scenario, run_scenario
from tests.test_estimation import RIG

ROAD = "iso:C:20,seed=101"
FIGURES = ("body_acc_wk_rms", "body_acc_rms", "wheel_load_ratio_rms", "deflection_rms", "deflection_mean",
           "deflection_peak", "damper_mean_power")


@functools.cache
def _metrics(configuration, controller=None, **params):
    return run_scenario(Scenario(scene=configuration, configuration=configuration, controller=controller,
                                 controller_params=params, road=ROAD, duration=4.0, discard=1.0),
                        out_root=None).metrics


@pytest.mark.parametrize("controller", ["skyhook", "semi-active-lq"])
def test_the_passive_corner_runs_as_passive(controller):
    """At ``passive_share = 1`` the semi-active laws command the passive current on both valves
    each tick: every figure is passive's on the same road within 1e-9 (the two runs differ in
    rounding only: 1e-14 measured)."""
    corner = _metrics("semi_active", controller, **PASSIVE_EQUIVALENT[controller])
    passive = _metrics("passive")
    for key in FIGURES:
        assert corner[key] == pytest.approx(passive[key], rel=1e-9), key


def test_the_fully_active_skyhooks_corner_runs_as_passive():
    """With no skyhook or groundhook gain the fully active force is zero and the CVD sits at the
    passive current: every figure is passive's (the actuator is locked in both)."""
    corner = _metrics("fully_active", "active-skyhook", **PASSIVE_EQUIVALENT["active-skyhook"])
    passive = _metrics("passive")
    for key in FIGURES:
        assert corner[key] == pytest.approx(passive[key], rel=1e-9), key


def test_the_semi_active_clipped_optimal_law_beats_passive_at_its_wheel_load():
    """The default weights (a point at passive's wheel load and travel on the rig): less a_w and
    less dynamic travel than passive at no more than 3 % more wheel load (4 s: -4.3 % a_w,
    +1.3 % wheel load, -4.4 % travel)."""
    law, passive = _metrics("semi_active", "semi-active-lq"), _metrics("passive")
    assert law["stop_share"] == 0.0
    assert law["body_acc_wk_rms"] < 0.99 * passive["body_acc_wk_rms"]
    assert law["deflection_rms"] < passive["deflection_rms"]
    assert law["wheel_load_ratio_rms"] < 1.03 * passive["wheel_load_ratio_rms"]


def test_the_clipped_law_commands_only_what_the_cvd_can_give():
    """Whatever it measures, the currents lie in [0, i_max] and the map's force at them has the
    sign of the strut velocity: the damper is never asked for power."""
    ctrl = load_controller("semi-active-lq")
    ctrl.reset(RIG)
    dmap = ParametricDamperMap(DamperMapParams())
    rng = np.random.default_rng(8)
    for _ in range(300):
        v = rng.normal(0.0, 0.3)
        y = Measurements(rng.normal(0, 2), rng.normal(0, 20), rng.normal(0, 0.01), v, RIG.actuator_operating_point,
                         67e5, (0.6, 0.6), rng.normal(0, 0.1), rng.normal(0, 0.3))
        i_c, i_r = ctrl.update(0.0, y).damper_currents
        assert 0.0 <= i_c <= dmap.params.i_max and 0.0 <= i_r <= dmap.params.i_max
        assert float(dmap.force(v, i_c, i_r)) * v >= 0.0


@pytest.mark.parametrize("controller", ["skyhook", "semi-active-lq"])
@pytest.mark.parametrize("share", [-0.1, 1.5, math.nan])
def test_a_passive_share_outside_0_1_is_refused(controller, share):
    with pytest.raises(ValueError, match="passive_share must lie in"):
        load_controller(controller, passive_share=share).reset(RIG)


class _Canned:
    """An executor that answers every evaluation with the same metrics."""

    def submit(self, fn, task):
        future = Future()
        future.set_result({"metrics": {"body_acc_wk_rms": 1.0, "body_acc_rms": 1.0, "wheel_load_ratio_rms": 0.2,
                                       "deflection_rms": 0.01, "stop_share": 0.0}})
        return future


@pytest.mark.parametrize("configuration, controller", [("semi_active", None), ("semi_active", "semi-active-lq"),
                                                       ("slow_active", None), ("fully_active", None)])
def test_a_front_search_evaluates_the_passive_corner_second(tmp_path, configuration, controller):
    """After the defaults the search asks the corner of the box where the law is passive (or
    the actuator held), the other parameters at their defaults."""
    settings = front.front_settings(configuration, controller, road="iso:C:20:seed=3", samples=2, duration=2.0)
    study = front.open_study(front.open_storage(f"sqlite:///{tmp_path / 'front.db'}"), settings)
    front.search(study, settings, 2, _Canned(), None)
    first, second = (t.params for t in study.get_trials()[:2])
    corner = PASSIVE_EQUIVALENT[settings.controller]
    assert set(second) == set(search_space(configuration, controller))
    for key, value in second.items():
        assert value == corner.get(key, first[key])


@pytest.mark.parametrize("name", ["skyhook", "groundhook", "semi-active-lq"])
def test_passive_share_outside_0_1_is_refused_when_built(name):
    with pytest.raises(ValueError, match=r"passive_share must lie in \[0, 1\], got 2.0"):
        load_controller(name, passive_share=2.0)


def test_semi_active_lq_refuses_a_gain_it_cannot_sample():
    """Near-cheap control closes the loop past the 1 kHz tick's Nyquist rate: refused at reset."""
    from tests.test_estimation import RIG

    with pytest.raises(ValueError, match="unstable sampled at the 1 ms control period"):
        load_controller("semi-active-lq", control_weight=1e-6).reset(RIG)
