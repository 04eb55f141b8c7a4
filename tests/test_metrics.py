"""Ride metrics: W_k against ISO 2631-1, metrics of synthetic signals, estimators, quarter car."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import butter, freqs, freqz, lfilter, sosfreqz, ss2tf

from hybridsusp_mj.metrics import (
    FORCE_LIMIT_BAND,
    WK,
    RideMetrics,
    frequency_response,
    iso2631_wk_filter,
    quarter_car_response,
    weighted_acceleration,
    wk_analog_response,
)

# ISO 2631-1:1997 Table 3, W_k weighting factors x 1000 at the nominal one-third-octave frequencies.
WK_TABLE = {
    0.1: 31.2, 0.125: 48.6, 0.16: 79.0, 0.2: 121, 0.25: 182, 0.315: 263, 0.4: 352, 0.5: 418,
    0.63: 459, 0.8: 477, 1.0: 482, 1.25: 484, 1.6: 494, 2.0: 531, 2.5: 631, 3.15: 804, 4.0: 967,
    5.0: 1039, 6.3: 1054, 8.0: 1036, 10.0: 988, 12.5: 902, 16.0: 768, 20.0: 636, 25.0: 513,
    31.5: 405, 40.0: 314, 50.0: 246, 63.0: 186, 80.0: 132, 100.0: 88.7, 125.0: 54.0, 160.0: 28.5,
    200.0: 15.2, 250.0: 7.90, 315.0: 3.98, 400.0: 1.95,
}


def _wk_standard_form(f):
    """W_k written as in ISO 2631-1 Annex A, with s = j 2 pi f, block by block."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    w = {k: 2 * np.pi * v for k, v in dict(f1=0.4, f2=100.0, f3=12.5, f4=12.5, f5=2.37, f6=3.35).items()}
    hh = 1 / (1 + math.sqrt(2) * w["f1"] / s + (w["f1"] / s) ** 2)
    hl = 1 / (1 + math.sqrt(2) * s / w["f2"] + (s / w["f2"]) ** 2)
    ht = (1 + s / w["f3"]) / (1 + s / (0.63 * w["f4"]) + (s / w["f4"]) ** 2)
    hs = (1 + s / (0.91 * w["f5"]) + (s / w["f5"]) ** 2) / (1 + s / (0.91 * w["f6"]) + (s / w["f6"]) ** 2)
    return hh * hl * ht * hs * (w["f5"] / w["f6"]) ** 2


def test_wk_analog_equals_the_standards_blocks():
    f = np.geomspace(0.05, 500, 300)
    np.testing.assert_allclose(wk_analog_response(f), _wk_standard_form(f), rtol=1e-12)


def test_wk_matches_the_standards_table_to_its_rounding():
    f = np.array(list(WK_TABLE))
    table = np.array(list(WK_TABLE.values()))
    got = 1000 * np.abs(wk_analog_response(f))
    half_digit = 0.5 * 10.0 ** (np.floor(np.log10(table)) - 2)  # table has 3 significant figures
    # plus 0.1 %: the entries at 1.25 Hz and 16 Hz sit 0.11 % and 0.09 % above their rounding
    assert np.all(np.abs(got - table) <= half_digit + 1e-3 * table)
    assert np.sum(np.abs(got - table) > half_digit) <= 2


@pytest.mark.parametrize("fs", [250.0, 500.0, 1000.0, 2000.0, 4000.0])
def test_wk_digital_follows_analog(fs):
    f = np.geomspace(0.1, fs / 10, 400)
    _, hd = sosfreqz(iso2631_wk_filter(fs), worN=f, fs=fs)
    ratio = np.abs(hd) / np.abs(wk_analog_response(f))
    assert np.max(np.abs(20 * np.log10(ratio))) < 1.0  # within 1 dB up to fs/10
    band = f <= min(80.0, fs / 10)
    assert np.max(np.abs(ratio[band] - 1)) < 0.025  # within 2.5 % over the comfort band


def test_weighted_sine_rms():
    fs, amp = 1000.0, 2.0
    t = np.arange(0, 20.0, 1 / fs)
    for f0, w in ((5.0, 1.039), (1.0, 0.482), (16.0, 0.768)):
        aw = weighted_acceleration(amp * np.sin(2 * np.pi * f0 * t), fs)
        rms = np.sqrt(np.mean(aw[t > 10.0] ** 2))
        assert rms == pytest.approx(amp / math.sqrt(2) * w, rel=4e-3)


def test_wk_filter_rejects_low_sample_rate():
    with pytest.raises(ValueError, match=r"fs must be > 200 Hz \(twice the W_k band limit\)"):
        iso2631_wk_filter(150.0)
    assert WK.f5 == 2.37 and WK.q4 == 0.63


def _time(duration=10.0, fs=1000.0):
    return np.arange(int(duration * fs)) / fs


def test_ride_metrics_known_answers():
    t = _time()
    n = t.size
    load = np.full(n, 4000.0)
    load[: n // 4] = -1.0  # first quarter lifted off
    defl = 0.05 * np.sin(2 * np.pi * 1.0 * t)
    signals = {
        "time": t,
        "body_acc": 3.0 * np.sin(2 * np.pi * 5.0 * t),
        "wheel_load": load,
        "static_wheel_load": 5000.0,
        "deflection": defl,
        "deflection_min": -0.04,
        "deflection_max": 0.04,
        "actuator_stroke": 0.04 + 0.01 * np.cos(2 * np.pi * t),
        "valve_voltage": np.full(n, -2.0),
        "hydraulic_power": np.full(n, 250.0),
        "damper_power": 100.0 * t,
        "active_power": 50.0 * np.sin(2 * np.pi * t),
        "unrelated": np.zeros(3),
    }
    m = RideMetrics.from_signals(signals)
    assert m.duration == pytest.approx(10.0)
    assert m.body_acc_rms == pytest.approx(3.0 / math.sqrt(2), rel=1e-9)
    assert m.body_acc_wk_rms == pytest.approx(3.0 / math.sqrt(2) * 1.039, rel=0.01)
    assert m.lift_off_share == pytest.approx(0.25)
    dyn = np.concatenate([np.full(n // 4, -5001.0), np.full(n - n // 4, -1000.0)])
    assert m.wheel_load_ratio_rms == pytest.approx(np.sqrt(np.mean(dyn**2)) / 5000.0)
    assert m.deflection_rms == pytest.approx(0.05 / math.sqrt(2), rel=1e-9)
    assert m.deflection_peak == pytest.approx(0.05, rel=1e-6)
    # |sin| >= 0.8 for a share 1 - 2 asin(0.8) / pi of the time
    assert m.stop_share == pytest.approx(1 - 2 * math.asin(0.8) / math.pi, abs=1e-3)
    assert m.actuator_stroke_used == pytest.approx(0.02, rel=1e-6)
    assert m.valve_voltage_rms == pytest.approx(2.0)
    assert m.hydraulic_energy == pytest.approx(250.0 * (t[-1] - t[0]))
    assert m.hydraulic_mean_power == pytest.approx(250.0, rel=1e-3)
    assert m.damper_energy == pytest.approx(50.0 * t[-1] ** 2)
    assert m.active_energy == pytest.approx(10 * 50.0 / math.pi, rel=1e-4)  # positive half-waves
    assert m.active_mean_power == pytest.approx(50.0 / math.pi, rel=1e-3)
    assert "unrelated" not in m.to_dict()


def test_travel_is_dynamic_beside_its_mean_offset():
    """A sag of 6 mm under a 20 mm sine: the dynamic travel is the sine's RMS alone, the offset
    is reported beside it, and the peak counts from the static position."""
    t = _time()
    defl = -0.006 + 0.02 * np.sin(2 * np.pi * 1.0 * t)
    m = RideMetrics.from_signals({"time": t, "deflection": defl})
    assert m.deflection_rms == pytest.approx(0.02 / math.sqrt(2), rel=1e-6)
    assert m.deflection_mean == pytest.approx(-0.006, abs=1e-9)
    assert m.deflection_peak == pytest.approx(0.026, rel=1e-6)


def test_missing_signals_are_omitted_and_discard_applies():
    t = _time()
    acc = np.where(t < 2.0, 100.0, 1.0)
    m = RideMetrics.from_signals({"time": t, "body_acc": acc}, discard=2.0)
    assert m.body_acc_rms == pytest.approx(1.0)
    assert m.duration == pytest.approx(8.0)
    assert set(m.to_dict()) == {"duration", "body_acc_rms", "body_acc_wk_rms"}
    low_rate = RideMetrics.from_signals({"time": _time(fs=100.0), "body_acc": np.ones(1000)})
    assert low_rate.body_acc_wk_rms is None and low_rate.body_acc_rms == 1.0


def test_time_at_the_actuator_ends_and_at_the_force_limit():
    """Share of a sine's period beyond a level: 1 - 2 asin(level) / pi."""
    t = _time()
    m = RideMetrics.from_signals({
        "time": t,
        "actuator_stroke": 0.043 + 0.05 * np.sin(2 * np.pi * t),
        "actuator_stroke_min": 0.001, "actuator_stroke_max": 0.085,  # 0.042 either side: |sin| >= 0.84
        "active_force": 4000.0 * np.sin(2 * np.pi * 0.2 * t), "active_force_limit": 4000.0,
    })
    assert m.actuator_end_share == pytest.approx(1 - 2 * math.asin(0.84) / math.pi, abs=1e-3)
    assert m.active_force_limit_share == pytest.approx(1 - 2 * math.asin(1 - FORCE_LIMIT_BAND) / math.pi, abs=1e-3)
    inside = RideMetrics.from_signals({"time": t, "actuator_stroke": np.full(t.size, 0.043),
                                       "actuator_stroke_min": 0.001, "actuator_stroke_max": 0.085,
                                       "active_force": np.full(t.size, 3900.0), "active_force_limit": 4000.0})
    assert inside.actuator_end_share == 0.0 and inside.active_force_limit_share == 0.0
    without = RideMetrics.from_signals({"time": t, "actuator_stroke": np.zeros(t.size),
                                        "active_force": np.zeros(t.size)})
    assert without.actuator_end_share is None and without.active_force_limit_share is None


@pytest.mark.parametrize(
    "signals,discard,message",
    [
        ({"body_acc": np.ones(3)}, 0.0, "signals must be a mapping with a 'time' array"),
        ({"time": np.array([0.0, 0.1, 0.3])}, 0.0, "time must be finite, increasing and uniformly sampled"),
        ({"time": _time(), "body_acc": np.ones(5)}, 0.0, "body_acc must be an array of 10000 samples"),
        ({"time": _time(), "wheel_load": np.ones(10000), "static_wheel_load": 0.0}, 0.0,
         "static_wheel_load must be > 0 N"),
        ({"time": _time()}, 20.0, r"discard must be in 0 \.\. 9\.999 s"),
        ({"time": _time(), "valve_voltage": np.full(10000, np.nan)}, 0.0, "valve_voltage must be finite"),
        ({"time": _time(), "active_force": np.ones(10000), "active_force_limit": 0.0}, 0.0,
         "active_force_limit must be > 0 N"),
        ({"time": _time(), "actuator_stroke": np.ones(10000), "actuator_stroke_min": 0.1,
          "actuator_stroke_max": 0.05}, 0.0, "actuator_stroke_min must be < actuator_stroke_max"),
    ],
)
def test_ride_metrics_errors(signals, discard, message):
    with pytest.raises(ValueError, match=message):
        RideMetrics.from_signals(signals, discard=discard)


def test_frequency_response_recovers_a_filter_under_output_noise():
    fs, n = 500.0, 2**18
    rng = np.random.default_rng(0)
    x = rng.standard_normal(n)
    b, a = butter(2, 20.0, fs=fs)
    y_clean = lfilter(b, a, x)
    noise = 0.1 * rng.standard_normal(n)
    est = frequency_response(x, y_clean + noise, fs, nperseg=1024)
    _, h_true = freqz(b, a, worN=est.f, fs=fs)
    band = (est.f > 1.0) & (est.f < 15.0)
    np.testing.assert_allclose(est.h[band], h_true[band], rtol=0.03, atol=0.0)
    # expected coherence: signal power over signal plus noise power at each frequency
    expected = np.abs(h_true) ** 2 / (np.abs(h_true) ** 2 + 0.1**2)
    np.testing.assert_allclose(est.coherence[band], expected[band], atol=0.02)
    with pytest.raises(ValueError, match="nperseg must be an integer in 8"):
        frequency_response(x[:100], y_clean[:100], fs, nperseg=4096)


QC = dict(ms=500.0, mu=70.0, ks=3.2e4, cs=2.5e3, kt=2.7e5, ct=100.0)


def _state_space(ms, mu, ks, cs, kt, ct):
    """States [z_s, z_u, z_r, v_s, v_u], input road velocity; outputs body acc, tire force, deflection."""
    a = np.array([
        [0, 0, 0, 1, 0],
        [0, 0, 0, 0, 1],
        [0, 0, 0, 0, 0],
        [-ks / ms, ks / ms, 0, -cs / ms, cs / ms],
        [ks / mu, -(ks + kt) / mu, kt / mu, cs / mu, -(cs + ct) / mu],
    ])
    b = np.array([[0.0], [0.0], [1.0], [0.0], [ct / mu]])
    c = np.array([a[3], [0, -kt, kt, 0, -ct], [1, -1, 0, 0, 0]])
    d = np.array([[0.0], [ct], [0.0]])
    return a, b, c, d


def test_quarter_car_matches_state_space():
    f = np.geomspace(0.1, 50.0, 200)
    got = quarter_car_response(f, **QC)
    a, b, c, d = _state_space(**QC)
    w = 2 * np.pi * f
    ref = np.array([c @ np.linalg.solve(1j * wi * np.eye(5) - a, b) + d for wi in w])[:, :, 0]
    np.testing.assert_allclose(got.body_acc, ref[:, 0], rtol=1e-9)
    np.testing.assert_allclose(got.tire_force, ref[:, 1], rtol=1e-9)
    np.testing.assert_allclose(got.deflection, ref[:, 2], rtol=1e-9)
    num, den = ss2tf(a, b, c, d)
    _, h_tf = freqs(num[1], den, worN=w)
    np.testing.assert_allclose(got.tire_force, h_tf, rtol=1e-6)
    disp = quarter_car_response(f, **QC, per="displacement")
    np.testing.assert_allclose(disp.body_acc, got.body_acc * 1j * w, rtol=1e-12)


def test_quarter_car_static_limits():
    """Slow road motion: the car follows; tire force = total mass x road acceleration."""
    f = 1e-4
    r = quarter_car_response(f, **QC, per="displacement")
    road_acc = -(2 * np.pi * f) ** 2
    assert r.body_acc / road_acc == pytest.approx(1.0, rel=1e-6)
    assert r.tire_force / road_acc == pytest.approx(QC["ms"] + QC["mu"], rel=1e-6)
    assert r.deflection / road_acc == pytest.approx(-QC["ms"] / QC["ks"], rel=1e-4)
    at_zero = quarter_car_response(0.0, **QC)
    assert at_zero.body_acc == 0 and at_zero.tire_force == 0 and at_zero.deflection == 0


def test_quarter_car_undamped_modes_and_absorber_zero():
    ms, mu, ks, kt = 500.0, 70.0, 3.2e4, 2.7e5
    # det = 0: ms mu w^4 - (ms (ks + kt) + mu ks) w^2 + ks kt = 0
    w2 = np.roots([ms * mu, -(ms * (ks + kt) + mu * ks), ks * kt])
    f_modes = np.sort(np.sqrt(w2)) / (2 * np.pi)
    assert f_modes[0] == pytest.approx(1.2, abs=0.1) and f_modes[1] == pytest.approx(10.9, abs=0.5)
    for fm in f_modes:
        r = quarter_car_response(np.array([fm * (1 - 1e-9), fm * (1 + 1e-9)]), ms, mu, ks, 0.0, kt)
        assert np.all(np.abs(r.body_acc) > 1e7)
        assert np.sign(r.deflection.imag[0]) != np.sign(r.deflection.imag[1])  # passes a pole
    # wheel stands still at the body's fixed-wheel frequency: tire force per road displacement = kt
    f_abs = math.sqrt(ks / ms) / (2 * np.pi)
    r = quarter_car_response(f_abs, ms, mu, ks, 0.0, kt, per="displacement")
    assert r.tire_force == pytest.approx(kt, rel=1e-9)


def test_quarter_car_errors():
    with pytest.raises(ValueError, match="ms must be > 0"):
        quarter_car_response(1.0, 0.0, 70.0, 1e4, 1e3, 2e5)
    with pytest.raises(ValueError, match="cs must be >= 0"):
        quarter_car_response(1.0, 500.0, 70.0, 1e4, -1.0, 2e5)
    with pytest.raises(ValueError, match="per must be 'velocity' or 'displacement'"):
        quarter_car_response(1.0, 500.0, 70.0, 1e4, 1e3, 2e5, per="force")
