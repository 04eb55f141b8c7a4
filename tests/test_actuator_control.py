"""Tests of the actuator position controller (hybridsusp_mj.hydraulics.position_control)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hybridsusp_mj.analysis.validate_actuator import (
    bench_spring,
    controlled_reference_run,
    measure_static_gains,
)
from hybridsusp_mj.hydraulics import (
    ActuatorControlParams,
    ActuatorPositionController,
    HydraulicParams,
    PController,
    compensation_comparison,
    compensation_factor,
)

PAR = HydraulicParams()
CP = ActuatorControlParams.from_hydraulics(PAR)


def test_compensation_factors_at_equilibrium_eq11():
    assert compensation_factor(PAR.p_c0, True, CP) == pytest.approx(1.0)
    assert compensation_factor(PAR.p_c0, False, CP) == pytest.approx(0.504, abs=5e-4)  # 67/133
    orf = ActuatorControlParams.from_hydraulics(PAR, compensation="orifice")
    assert compensation_factor(PAR.p_c0, True, orf) == pytest.approx(1.0)
    assert compensation_factor(PAR.p_c0, False, orf) == pytest.approx(math.sqrt(65 / 133))
    comp = compensation_comparison(CP, np.array([PAR.p_c0, 100e5]))
    assert comp["linear_pos"][1] == pytest.approx(100 / 133)
    assert comp["orifice_pos"][1] == pytest.approx(math.sqrt(100 / 133))
    assert comp["ratio_neg"][0] == pytest.approx(math.sqrt(65 / 133) / (67 / 133))


@pytest.mark.parametrize(
    "kwargs, name",
    [({"bandwidth_hz": 0.5}, "bandwidth_hz"), ({"bandwidth_hz": 25.0}, "bandwidth_hz"),
     ({"compensation": "cubic"}, "compensation"), ({"k_p": -1.0}, "k_p"), ({"p_c0": 300e5}, "p_c0")],
)
def test_parameter_validation(kwargs, name):
    with pytest.raises(ValueError, match=name):
        ActuatorControlParams(**kwargs)


def test_bandwidth_setter_and_dt_validation():
    c = ActuatorPositionController(CP, 1e-3)
    with pytest.raises(ValueError, match="bandwidth_hz"):
        c.bandwidth_hz = 21.0
    with pytest.raises(ValueError, match="dt"):
        ActuatorPositionController(CP, 0.0)
    with pytest.raises(ValueError, match="k_p"):
        PController(k_p=0.0)


def test_proportional_part_scaled_by_equilibrium_factor_only():
    cp = ActuatorControlParams.from_hydraulics(PAR, k_i=0.0)
    c = ActuatorPositionController(cp, 1e-3)
    for p_c in (40e5, 67e5, 120e5):  # measured pressure must not change the feedback gain
        c.reset(0.01)
        assert c.update(0.01, 0.009, p_c) == pytest.approx(650 * 1e-3)
        c.reset(0.01)
        assert c.update(0.01, 0.011, p_c) == pytest.approx(-650 * 1e-3 * 133 / 67)


def test_feedforward_scaled_by_measured_pressure():
    cp = ActuatorControlParams.from_hydraulics(PAR, k_p=0.0, k_i=0.0)
    c = ActuatorPositionController(cp, 1e-3)
    a = math.exp(-2 * math.pi * 5.0 * 1e-3)
    for p_c in (50e5, 100e5):
        c.reset(0.0)
        v_f = (1 - a) * 0.1  # w_dot = 0.1 m/s through one filter sample
        assert c.update(0.0, 0.0, p_c, w_dot=0.1) == pytest.approx(8.9 * v_f / ((200e5 - p_c) / 133e5))
        c.reset(0.0)
        assert c.update(0.0, 0.0, p_c, w_dot=-0.1) == pytest.approx(-8.9 * v_f / (p_c / 133e5))


def test_saturation_and_anti_windup():
    c = ActuatorPositionController(CP, 1e-3)
    c.reset(0.05)
    us = [c.update(0.05, 0.0, PAR.p_c0) for _ in range(2000)]
    assert max(us) == 10.0 and min(us) >= -10.0
    assert c.signals()["z"] == 0.0  # conditional integration: frozen while saturated
    u_back = c.update(0.05, 0.0499, PAR.p_c0)  # once the error is small the output leaves saturation at once
    assert abs(u_back) < 1.0


def test_filter_step_response_and_state_round_trip():
    cp = ActuatorControlParams.from_hydraulics(PAR, k_p=0.0, k_i=0.0, k_f=0.0)
    c = ActuatorPositionController(cp, 1e-3)
    a = math.exp(-2 * math.pi * 5.0 * 1e-3)
    for k in range(1, 51):
        c.update(1.0, 0.0, PAR.p_c0)
        assert c.signals()["w_f"] == pytest.approx(1 - a**k)
    saved = c.get_state()
    u1 = [c.update(0.3, 0.1, 80e5) for _ in range(5)]
    c.set_state(saved)
    assert [c.update(0.3, 0.1, 80e5) for _ in range(5)] == u1
    p = PController(120.0)
    assert p.update(1.0, 0.0) == 10.0 and p.update(0.0, 1e-3) == pytest.approx(-0.12)
    assert p.get_state() == ()


def test_controlled_actuator_tracks_slow_ramp():
    spring = bench_spring(PAR)
    x_mid = 0.5 * PAR.stroke
    v = 0.02
    t = np.arange(1001) * 1e-3
    w = x_mid - 0.01 + v * t
    res = controlled_reference_run(w, PAR, spring, CP)
    # after the filter transient (5 time constants) the first-order filter lags a ramp by v/omega_c
    lag = v / (2 * math.pi * 5.0)
    late = t > 0.3
    err = w[late] - res.x[late, 0]
    assert np.all(np.abs(err - lag) < 0.1 * lag + 1e-4)  # within 10 % of the lag plus 0.1 mm


def test_static_gains_match_physics_prediction():
    g = measure_static_gains(PAR, bench_spring(PAR), v_ramp=0.1)
    # orifice law with friction: pos ~ 8.4 V/(m/s) near the report's 8.9; neg ~ 12-13 (report 18.2)
    assert 8.0 < g["pos"] < 9.0
    assert 11.5 < g["neg"] < 13.5
    assert g["pos"] / g["neg"] == pytest.approx(math.sqrt(65 / 133), rel=0.08)


def test_validation_quick_run_writes_plots_and_json_and_says_what_it_does(tmp_path):
    """``hybridsusp validate actuator --quick`` as a user runs it, off a terminal: each stage on
    stderr as it starts, the key figures on stdout, the plots and every number in the folder."""
    import json
    import os
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "hybridsusp_mj.cli", "validate", "actuator", "--quick", "--out",
                           str(tmp_path)], cwd=tmp_path, env=dict(os.environ, MUJOCO_GL="egl"), capture_output=True,
                          text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr
    stages = [line for line in proc.stderr.splitlines() if line.startswith("validate actuator: ")]
    assert len(stages) == 6, proc.stderr
    folder = tmp_path / "actuator"
    r = json.loads((folder / "validation.json").read_text())
    json.dumps(r, allow_nan=False)
    for text in ("static flow gain", "-3 dB", "NRMS", "%", str(folder)):
        assert text in proc.stdout, text
    for name in ("fig9_coupled_vs_reference", "fig12_eq14_vs_nonlinear", "bode_closed_loop", "compensation_factors"):
        assert (folder / f"{name}.png").stat().st_size > 10_000
    assert r["equilibrium_pressure_bar"] == pytest.approx(67.0)
    assert r["coupled_vs_reference"]["h_0.5ms"]["nrms_x_r"] < 0.01
    assert r["coupled_vs_reference"]["h_0.5ms"]["nrms_p_c"] < 0.02
    low = r["closed_loop"]["2Hz"]
    assert low["mag_db"][0] == pytest.approx(low["eq14_mag_db"][0], abs=1.0)  # 1 Hz, below cutoff
