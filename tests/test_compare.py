"""Configuration comparison, controller tuning and the passive rig against the linear quarter car."""

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from hybridsusp_mj.analysis.compare import (
    measured_frequency_response,
    passive_linearisation,
    run_comparison,
    write_comparison,
)
from hybridsusp_mj.analysis.tuning import (
    FAILED_OBJECTIVE,
    EvalTask,
    evaluate,
    is_feasible,
    objective,
    tune,
)
from hybridsusp_mj.metrics import quarter_car_response
from hybridsusp_mj.suspension import CONFIGURATIONS

ROAD = "iso:C:20"
SHORT = 1.5


PROGRESS: list[float] = []
"""What the comparison fixture's run reported as its progress."""


@pytest.fixture(scope="module")
def comparison():
    with ThreadPoolExecutor(2) as ex:
        return run_comparison((ROAD,), duration=SHORT, executor=ex, frequency_road=None, progress=PROGRESS.append)


@pytest.mark.slow
def test_comparison_reports_its_progress_run_by_run(comparison):
    runs = len(CONFIGURATIONS)
    assert PROGRESS == [k / runs for k in range(1, runs + 1)]


@pytest.mark.slow
def test_comparison_has_all_configurations_with_finite_metrics(comparison, tmp_path):
    assert [c for c in comparison if not c.startswith("_")] == list(CONFIGURATIONS)
    for c in CONFIGURATIONS:
        m = comparison[c][ROAD]
        for key in ("body_acc_wk_rms", "wheel_load_ratio_rms", "deflection_rms", "stop_share"):
            assert math.isfinite(m[key]), (c, key)
    assert "hydraulic_mean_power" in comparison["hybrid"][ROAD]
    assert comparison["fully_active"][ROAD]["active_mean_power"] > 0
    paths = write_comparison(comparison, tmp_path)
    for name in ("comparison.json", "comparison.md", "time_histories.png", "tradeoff.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert "hybrid" in paths["md"].read_text()


@pytest.mark.slow
def test_comparison_same_seed_same_metrics(comparison):
    with ThreadPoolExecutor(2) as ex:
        again = run_comparison((ROAD,), duration=SHORT, executor=ex, frequency_road=None,
                               configurations=("passive", "hybrid"))
    for c in ("passive", "hybrid"):
        assert again[c][ROAD] == comparison[c][ROAD]


@pytest.mark.slow
def test_tuning_reproducible_with_seed(comparison):
    passive = comparison["passive"][ROAD]
    runs, progress = [], []
    for _ in range(2):
        with ThreadPoolExecutor(2) as ex:
            runs.append(tune("semi_active", road=ROAD, duration=SHORT, budget=3, seed=3, executor=ex,
                             passive_metrics=passive, progress=progress.append))
    a, b = runs
    assert progress == [1 / 3, 2 / 3, 1.0] * 2, "one step per evaluation, the passive reference given"
    assert len(a.history) == 3 and a.seed == 3
    assert a.history[0].stage == "default"
    assert [e.params for e in a.history] == [e.params for e in b.history]
    assert a.params == b.params and a.metrics == b.metrics
    for e in a.history:  # the recorded verdicts follow the documented rules
        assert e.feasible == is_feasible(e.metrics, passive)
        assert e.objective == pytest.approx(objective(e.metrics, passive))
    best = min(a.history, key=lambda e: (not e.feasible, e.objective))
    assert a.params == best.params
    a.to_dict()  # JSON-able form builds


def test_constraint_penalties():
    passive = {"body_acc_wk_rms": 1.0, "wheel_load_ratio_rms": 0.2, "stop_share": 0.0}
    good = {"body_acc_wk_rms": 0.8, "wheel_load_ratio_rms": 0.2, "stop_share": 0.0}
    unsafe = {"body_acc_wk_rms": 0.5, "wheel_load_ratio_rms": 0.22, "stop_share": 0.0}
    at_stop = {"body_acc_wk_rms": 0.5, "wheel_load_ratio_rms": 0.1, "stop_share": 0.01}
    assert is_feasible(good, passive) and objective(good, passive) == pytest.approx(0.8)
    assert not is_feasible(unsafe, passive)
    assert objective(unsafe, passive) == pytest.approx(0.5 + 20 * 0.1)  # penalised above `good`
    assert not is_feasible(at_stop, passive) and objective(at_stop, passive) == pytest.approx(10.5)
    assert not is_feasible(None, passive) and objective(None, passive) == FAILED_OBJECTIVE
    # A candidate that cannot even run is scored as failed, not raised.
    out = evaluate(EvalTask("semi_active", ROAD, 0.5, {"no_such_parameter": 1.0}))
    assert "error" in out


@pytest.fixture(scope="module")
def passive_frf():
    from hybridsusp_mj.scenario import Scenario, run_scenario

    res = run_scenario(Scenario(scene="passive", road="noise:rms=0.002,fmax=25", duration=20.0),
                       out_root=None)
    fr = measured_frequency_response(res.recording)
    qc = passive_linearisation()
    ana = quarter_car_response(fr["f"], qc["ms"], qc["mu"], qc["ks"], qc["cs"], qc["kt"], qc["ct"])
    errors = {}
    for name in ("body_acc", "tire_force", "deflection"):
        sel = (fr["f"] >= 0.5) & (fr["f"] <= 15.0) & (fr["coherence"][name] > 0.9)
        errors[name] = np.abs(fr[name][sel]) / np.abs(getattr(ana, name)[sel]) - 1.0
    return errors


@pytest.mark.slow
def test_passive_frequency_response_near_linear_quarter_car(passive_frf):
    """Measured magnitude vs the linearised quarter car over the coherent part of 0.5-15 Hz.

    Tolerance: the damper is 2:1 asymmetric (rebound/compression slope) and digressive, so a
    single equivalent linear damping (mean slope, see ``passive_linearisation``) can only match in
    the median; measured at rms 0.5 and 2 mm the median error is 10-21 % and the worst bins
    (above 12 Hz, above wheel hop) 35-110 %. The bounds below catch gross errors (masses,
    rates, a factor 2 in damping or ratio^2) without claiming more than the model gives.
    """
    for name, errs in passive_frf.items():
        assert errs.size >= 30, name  # coherent over most of 3-15 Hz
        assert np.median(np.abs(errs)) < 0.3, name
    assert np.max(np.abs(passive_frf["body_acc"])) < 0.8


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known gap: above wheel hop (>12 Hz) the rig's body acc and "
                   "deflection exceed the linear quarter car by 30-100 %, at 0.5 mm rms as at 2 mm")
def test_passive_frequency_response_within_15_percent(passive_frf):
    for errs in passive_frf.values():
        assert np.max(np.abs(errs)) < 0.15
