"""hybridsusp identify against truth: records from the rig's models with known, perturbed
parameters, sensor noise and quantisation; the fit must find the truth within the standard
errors it states, refuse what the record does not excite, and report a model that lacks
something the data hold."""

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hybridsusp_mj.damper import DamperDynamicsParams, DamperMapParams
from hybridsusp_mj.hydraulics import HydraulicParams
from hybridsusp_mj.identification.actuator_fit import identify_actuator
from hybridsusp_mj.identification.actuator_model import BenchLoad, segment_record, simulate_segments
from hybridsusp_mj.identification.damper_fit import damper_parameters, identify_damper
from hybridsusp_mj.identification.data import read_record, write_record
from hybridsusp_mj.identification.excitation import actuator_excitation, damper_excitation, multisine
from hybridsusp_mj.identification.synthetic import SensorNoise, synthetic_actuator_record, synthetic_damper_record

DATA = Path(__file__).parent / "data"
NOMINAL = HydraulicParams()
TRUE = replace(NOMINAL, K_v=0.43, T_v=0.0016, d_v=0.7, beta=6.5e8, d_r=8000.0)
Z_LIMIT = 3.0
"""|fitted - true| / standard error allowed: 'about 2 sigma' with room for six parameters at once."""


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "hybridsusp_mj.cli", *args], cwd=cwd, capture_output=True, text=True,
                          env=dict(os.environ, MUJOCO_GL="egl"), timeout=600, check=False)


@pytest.fixture(scope="module")
def actuator_record():
    return synthetic_actuator_record(TRUE, 3.0, seed=3)


def test_the_fit_model_steps_as_the_mujoco_bench():
    """The fit's rod loop is MuJoCo's Euler step written out: noise-free, one segment from rest
    (the reference holds still for the segment start's line fit): the same trajectory to rounding."""
    quiet = SensorNoise(x_r=(0.0, 0.0), p_c=(0.0, 0.0), u_step=0.0)
    w = actuator_excitation(2.0, NOMINAL.stroke, seed=1)
    w[:50] = 0.5 * NOMINAL.stroke
    record, load = synthetic_actuator_record(NOMINAL, 2.0, noise=quiet, reference=w)
    seg = segment_record(record.time.size, record.dt, 10.0)
    sim = simulate_segments(record, seg, NOMINAL, BenchLoad(load["c_c"], load["F_c0"], load["g_axis"]))
    assert np.max(np.abs(sim["x_r"] - record["x_r"])[seg.mask]) < 1e-9 * np.ptp(record["x_r"])
    assert np.max(np.abs(sim["p_c"] - record["p_c"])[seg.mask]) < 1e-9 * np.ptp(record["p_c"])


def test_actuator_fit_recovers_the_perturbed_parameters_within_their_standard_errors(actuator_record):
    record, load = actuator_record
    result = identify_actuator(record, NOMINAL, BenchLoad(c_c=load["c_c"]))
    truth = {"K_v": TRUE.K_v, "T_v": TRUE.T_v, "d_v": TRUE.d_v, "beta": TRUE.beta, "d_r": TRUE.d_r,
             "F_c0": load["F_c0"]}
    assert not result.fit.refused and set(result.fit.names) == set(truth)
    z = {n: (v - truth[n]) / s for n, v, s in zip(result.fit.names, result.fit.values, result.fit.se)}
    assert all(abs(v) < Z_LIMIT for v in z.values()), z
    assert 0.8 < result.fit.s2 < 1.2  # the weighted residuals are the sensor noise
    assert result.fit.scales["x_r"] == pytest.approx(5e-6, rel=0.15)
    assert result.fit.scales["p_c"] == pytest.approx(5e3, rel=0.15)
    assert not result.notes  # white residuals, nothing refused
    for c in ("x_r", "p_c"):
        assert result.nrms_holdout[c] < 1.5 * result.nrms_fit[c] < 0.01


def test_valve_gain_with_the_orifice_coefficient_is_refused_as_rank_deficient(actuator_record):
    """K_v and k_sv enter only as their product: one is refused, the other carries it."""
    record, load = actuator_record
    result = identify_actuator(record, replace(NOMINAL, T_v=TRUE.T_v, d_v=TRUE.d_v, beta=TRUE.beta),
                               BenchLoad(c_c=load["c_c"]), free=("K_v", "k_sv", "d_r", "F_c0"))
    (refused, why), = result.fit.refused.items()
    kept = ({"K_v", "k_sv"} - {refused}).pop()
    assert f"only its combination with {kept}" in why
    assert any(n.startswith(f"{refused} not identified") for n in result.notes)
    i = result.fit.names.index(kept)
    product = result.fit.values[i] * (NOMINAL.k_sv if kept == "K_v" else NOMINAL.K_v)
    assert abs(product - TRUE.K_v * TRUE.k_sv) < Z_LIMIT * result.fit.se[i] * product / result.fit.values[i]


def test_a_slow_record_determines_only_the_spools_delay():
    """Below 1.5 Hz the 100 Hz spool acts as its delay 2 d_v T_v alone: one of T_v, d_v is refused
    as correlated with the other, which carries the delay; flow gain and friction are found."""
    true = replace(NOMINAL, K_v=0.43, d_r=8000.0)
    slow = 0.5 * NOMINAL.stroke + 0.01 * multisine(2.0, 1e-3, (0.3, 1.5), seed=1)
    record, load = synthetic_actuator_record(true, 2.0, seed=4, reference=slow)
    result = identify_actuator(record, NOMINAL, BenchLoad(c_c=load["c_c"], F_c0=load["F_c0"]), holdout=0.0,
                               free=("K_v", "T_v", "d_v", "d_r"))
    (refused, why), = result.fit.refused.items()
    assert refused in ("T_v", "d_v") and "correlation" in why and "combination" in why
    delay = 2 * result.fit.value("T_v") * result.fit.value("d_v")
    assert delay == pytest.approx(2 * NOMINAL.T_v * NOMINAL.d_v, rel=0.01)
    for name, value in (("K_v", 0.43), ("d_r", 8000.0)):
        i = result.fit.names.index(name)
        assert abs(result.fit.values[i] - value) < Z_LIMIT * result.fit.se[i]


def test_a_richer_plant_is_reported_as_structure_error(actuator_record):
    """Data from a rod with 150 N Coulomb friction, which the model lacks: the residuals are not
    white and the note says so; the pressure error is far above the sensor noise."""
    record, load = synthetic_actuator_record(TRUE, 3.0, seed=3, friction=150.0)
    result = identify_actuator(record, NOMINAL, BenchLoad(c_c=load["c_c"]))
    assert any("residuals are not white" in n and "misses dynamics" in n for n in result.notes)
    assert result.fit.scales["p_c"] > 5 * 5e3
    matched = identify_actuator(actuator_record[0], NOMINAL, BenchLoad(c_c=load["c_c"]))
    assert result.nrms_holdout["p_c"] > 5 * matched.nrms_holdout["p_c"]


def test_damper_fit_recovers_the_map_and_lags_within_their_standard_errors():
    truth = {"rebound_hard.c_low": 27000.0, "rebound_soft.c_high": 900.0, "compression_hard.v_knee": 0.18,
             "current_shape": 1.3, "T_el": 0.015, "T_mech": 0.007}
    map_params, dynamics = damper_parameters(truth, DamperMapParams(), DamperDynamicsParams())
    record = synthetic_damper_record(map_params, dynamics, 3.0, seed=2)
    result = identify_damper(record)
    assert not result.fit.refused
    for name, value, se in zip(result.fit.names, result.fit.values, result.fit.se):
        true = truth.get(name, result.fit.parameters[name].start)
        assert abs(value - true) < Z_LIMIT * se, (name, value, se, true)
    assert 0.8 < result.fit.s2 < 1.2
    assert result.fit.scales["F_d"] == pytest.approx(20.0, rel=0.15)


def test_excitations_stay_inside_their_limits():
    w = actuator_excitation(20.0, NOMINAL.stroke, seed=5)
    assert 0.01 <= w.min() and w.max() <= NOMINAL.stroke - 0.01
    y = multisine(10.0, 1e-3, (1.0, 40.0), seed=2)
    assert np.std(y) == pytest.approx(1.0)
    spectrum = np.abs(np.fft.rfft(y))
    lines = np.fft.rfftfreq(y.size, 1e-3)[spectrum > 1e-6 * spectrum.max()]
    assert lines.min() >= 1.0 - 1e-9 and lines.max() <= 40.0 + 1e-9 and lines.size > 20
    d = damper_excitation(10.0, seed=1)
    assert np.max(np.abs(d["v"])) <= 0.6 * 1.01 and np.max(np.abs(d["x"])) <= 0.04 + 1e-12
    assert 0.0 <= d["i_c_cmd"].min() and d["i_r_cmd"].max() <= 1.6
    with pytest.raises(ValueError, match="outside"):
        actuator_excitation(5.0, NOMINAL.stroke, step_amplitude=0.04)


def test_record_reading_checks_columns_and_sampling(tmp_path):
    good = read_record(DATA / "actuator_record.csv", "actuator")
    assert good.dt == 1e-3 and {"u", "x_r", "p_c"} <= set(good.signals)
    path = tmp_path / "r.csv"
    t = np.arange(50) * 1e-3
    write_record(path, t, {"valve_voltage": np.zeros(50), "actuator_pos": np.full(50, 0.04)})
    assert set(read_record(path, "actuator").signals) == {"u", "x_r"}  # the project's signals.csv names
    write_record(path, t, {"u": np.zeros(50)})
    with pytest.raises(ValueError, match=r"missing column\(s\) \['x_r'\]"):
        read_record(path, "actuator")
    t[30] += 4e-4
    write_record(path, t, {"u": np.zeros(50), "x_r": np.zeros(50)})
    with pytest.raises(ValueError, match="even steps"):
        read_record(path, "actuator")


def test_cli_identifies_writes_what_the_rig_runs_and_reports(tmp_path):
    from hybridsusp_mj.scenario import Scenario

    out = tmp_path / "act"
    proc = _cli("identify", "actuator", str(DATA / "actuator_record.csv"), "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "K_v = 0.4299" in proc.stdout and "NRMS fitted x_r" in proc.stdout
    summary = json.loads((out / "identification.json").read_text())
    assert summary["parameters"]["K_v"]["identified"] and summary["nrms_holdout"]["x_r"] < 0.01
    hydraulics = Scenario.from_toml(out / "parameters.toml").make_rig().params.hydraulics
    assert hydraulics.K_v == pytest.approx(summary["parameters"]["K_v"]["value"])
    for name in ("fit.png", "confidence.png"):
        assert (out / name).stat().st_size > 10_000
    proc = _cli("report", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "actuator identification" in (out / "report.html").read_text()

    out = tmp_path / "damp"
    proc = _cli("identify", "damper", str(DATA / "damper_record.csv"), "--out", str(out), "--free", "T_el", "T_mech",
                cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    damper = Scenario.from_toml(out / "parameters.toml").make_simulator().suspension.damper
    summary = json.loads((out / "identification.json").read_text())
    assert damper.dynamics.T_el == pytest.approx(summary["parameters"]["T_el"]["value"])  # the rig's element runs it
    assert damper.map.params == DamperMapParams()  # only the lags were free


def test_cli_bad_input_is_one_line_and_exit_2(tmp_path):
    csv = tmp_path / "ref.csv"
    proc = _cli("identify", "excite", "actuator", "--duration", "2", "--out", str(csv), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    for args, text in ((["actuator", str(csv)], "missing column"),
                       (["actuator", str(DATA / "actuator_record.csv"), "--free", "leakage"], "unknown parameter"),
                       (["damper", str(tmp_path / "none.csv")], "does not exist"),
                       (["actuator", str(DATA / "actuator_record.csv"), "--holdout", "1.5"], "fraction")):
        proc = _cli("identify", *args, cwd=tmp_path)
        assert proc.returncode == 2, (args, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("hybridsusp: error:") and text in lines[0], (args, proc.stderr)
