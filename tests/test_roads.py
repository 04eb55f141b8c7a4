"""Road inputs: geometry, derivatives, spectra against ISO 8608, CSV profiles, spec grammar."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import cumulative_trapezoid
from scipy.signal import welch

from hybridsusp_mj.plots import plot_iso_road_psd
from hybridsusp_mj.roads import (
    ISO8608_BAND,
    ISO8608_CLASSES,
    BandLimitedWhiteNoise,
    CosineBump,
    IsoRoad,
    Pothole,
    ProfileRoad,
    Sine,
    SineSweep,
    Step,
    StepSequence,
    ZeroRoad,
    iso8608_class_bounds,
    iso8608_psd,
    parse_road_spec,
    road_psd,
)

ROADS = [
    ZeroRoad(),
    Step(0.05, time=0.3, rise_time=0.04),
    StepSequence(((0.2, 0.02), (0.5, -0.01), (0.9, 0.0)), rise_time=0.05),
    CosineBump.at_speed(0.05, 0.5, 10.0, start=0.2),
    Pothole.at_speed(0.04, 0.6, 10.0, start=0.2),
    Sine(0.01, 2.0, phase=0.3),
    SineSweep(0.5, 25.0, 4.0, law="lin"),
    SineSweep(0.5, 25.0, 4.0, mode="velocity", amplitude=0.1),
    BandLimitedWhiteNoise(0.005, 20.0, f_lo=0.5, seed=3, duration=20.0),
    IsoRoad("C", 20.0, seed=2, duration=20.0),
]


@pytest.mark.parametrize("road", ROADS, ids=lambda r: r.kind + ":" + getattr(r, "mode", ""))
def test_velocity_integrates_to_displacement(road):
    """Integrating velocity reproduces displacement, and central differences match velocity."""
    t = np.linspace(0.0, min(road.duration, 4.0), 40001)
    z, v = road.displacement(t), road.velocity(t)
    z_int = z[0] + cumulative_trapezoid(v, t, initial=0.0)
    scale = max(np.max(np.abs(z)), 1e-9)
    assert np.max(np.abs(z_int - z)) <= 1e-4 * scale + 1e-12
    h = 1e-6
    fd = (road.displacement(t + h) - road.displacement(t - h)) / (2 * h)
    assert np.max(np.abs(fd - v)) <= 1e-4 * max(np.max(np.abs(v)), 1e-9) + 1e-9


def test_scalar_in_scalar_out():
    road = Step(0.05)
    assert isinstance(road.displacement(0.52), float)
    assert isinstance(road.velocity(0.52), float)
    assert road.displacement(np.zeros((2, 3))).shape == (2, 3)


def test_step_geometry():
    road = Step(0.05, time=0.5, rise_time=0.1)
    assert road.displacement(0.49) == 0.0 and road.velocity(0.49) == 0.0
    assert road.displacement(0.55) == pytest.approx(0.025)
    assert road.velocity(0.55) == pytest.approx(math.pi * 0.05 / (2 * 0.1))  # peak of a half-cosine
    assert road.displacement(0.6) == pytest.approx(0.05) and road.velocity(0.61) == 0.0
    assert road.displacement(100.0) == pytest.approx(0.05)


def test_step_sequence_levels():
    road = StepSequence(((0.5, 0.02), (1.5, -0.01), (3.0, 0.0)), rise_time=0.05)
    t = np.array([0.4, 1.0, 2.0, 4.0])
    np.testing.assert_allclose(road.displacement(t), [0.0, 0.02, -0.01, 0.0], atol=1e-15)
    assert road.duration == pytest.approx(3.05 + 3.0)
    with pytest.raises(ValueError, match="step times must be increasing"):
        StepSequence(((1.0, 0.01), (1.02, 0.02)), rise_time=0.05)


def test_bump_and_pothole_geometry():
    bump = CosineBump.at_speed(0.05, length=0.5, speed=10.0, start=1.0)
    assert bump.bump_duration == pytest.approx(0.05)
    t = 1.0 + np.linspace(0, 0.05, 11)
    np.testing.assert_allclose(bump.displacement(t), 0.025 * (1 - np.cos(2 * np.pi * (t - 1.0) / 0.05)),
                               atol=1e-15)
    assert bump.displacement(0.99) == 0.0 and bump.displacement(1.06) == 0.0

    hole = Pothole.at_speed(0.04, width=0.6, speed=10.0, edge=0.1, start=1.0)
    assert (hole.pothole_duration, hole.edge) == pytest.approx((0.06, 0.01))
    assert hole.displacement(1.005) == pytest.approx(-0.02)  # half way down the edge
    np.testing.assert_allclose(hole.displacement(np.linspace(1.01, 1.05, 9)), -0.04)  # flat bottom
    assert hole.displacement(1.07) == 0.0 and hole.displacement(0.99) == 0.0
    assert hole.displacement(np.linspace(0, 2, 2001)).min() == pytest.approx(-0.04)


@pytest.mark.parametrize("law", ["lin", "log"])
def test_sweep_instantaneous_frequency(law):
    """Zero crossings of the sweep happen where the closed-form phase crosses multiples of pi."""
    road = SineSweep(1.0, 20.0, 10.0, law=law, fade=0.0)
    expected = {"lin": lambda t: 1.0 + 1.9 * t, "log": lambda t: 20.0 ** (t / 10.0)}[law]
    t = np.linspace(0.0, 10.0, 2001)
    np.testing.assert_allclose(road.instantaneous_frequency(t), expected(t), rtol=1e-12)
    # independent check: local frequency from zero-crossing spacing of the displacement signal
    ts = np.linspace(0.0, 10.0, 2_000_001)
    z = road.displacement(ts)
    idx = np.nonzero(np.signbit(z[1:-1]) != np.signbit(z[2:]))[0] + 1
    crossings = ts[idx] - z[idx] * (ts[idx + 1] - ts[idx]) / (z[idx + 1] - z[idx])
    mid = 0.5 * (crossings[1:] + crossings[:-1])
    local = 0.5 / np.diff(crossings)
    np.testing.assert_allclose(local, expected(mid), rtol=2e-3)


def test_sweep_amplitude_modes():
    disp = SineSweep(1.0, 10.0, 20.0, amplitude=0.004, fade=1.0)
    t = np.linspace(2.0, 18.0, 400001)
    assert np.max(np.abs(disp.displacement(t))) == pytest.approx(0.004, rel=1e-3)
    vel = SineSweep(1.0, 10.0, 20.0, amplitude=0.1, mode="velocity", fade=1.0)
    v = vel.velocity(t)
    assert np.max(np.abs(v)) == pytest.approx(0.1, rel=0.01)  # within the sweep-rate term
    assert vel.displacement(-1.0) == 0.0 and vel.displacement(20.5) == 0.0


def test_white_noise_rms_band_and_seed():
    road = BandLimitedWhiteNoise(0.005, f_hi=20.0, f_lo=2.0, seed=7, duration=50.0)
    fs = 400.0
    t = np.arange(0, 50.0, 1 / fs)  # one full period
    z = road.displacement(t)
    assert np.sqrt(np.mean(z**2)) == pytest.approx(0.005, rel=1e-3)
    assert abs(np.mean(z)) < 1e-6
    spec = np.abs(np.fft.rfft(z)) ** 2
    f = np.fft.rfftfreq(z.size, 1 / fs)
    inside = (f >= 2.0) & (f <= 20.0)
    assert spec[~inside].sum() < 1e-6 * spec[inside].sum()
    # flat inside the band: equal power in each half (octave-independent)
    assert spec[(f >= 2) & (f < 11)].sum() / spec[(f >= 11) & (f <= 20)].sum() == pytest.approx(1.0, rel=0.03)
    same = BandLimitedWhiteNoise(0.005, f_hi=20.0, f_lo=2.0, seed=7, duration=50.0)
    other = BandLimitedWhiteNoise(0.005, f_hi=20.0, f_lo=2.0, seed=8, duration=50.0)
    np.testing.assert_array_equal(same.displacement(t), z)
    assert np.max(np.abs(other.displacement(t) - z)) > 1e-3


def test_spectral_road_spline_accuracy():
    """One spectral line at the top of the band: the spline's velocity follows the exact sine."""
    road = BandLimitedWhiteNoise(0.01, f_hi=5.0, f_lo=4.5, duration=1.0)  # only the 5 Hz line
    t = np.linspace(0.0, 1.0, 20001)
    amp = math.sqrt(2) * 0.01
    assert np.max(np.abs(road.displacement(t))) == pytest.approx(amp, rel=1e-3)
    assert np.max(np.abs(road.velocity(t))) == pytest.approx(2 * np.pi * 5.0 * amp, rel=3e-3)
    assert road.period == 1.0
    np.testing.assert_allclose(road.displacement(t + 3.0), road.displacement(t), atol=1e-15)


def test_iso8608_reference_psd():
    assert ISO8608_CLASSES["A"] == 16e-6 and ISO8608_CLASSES["E"] == 4096e-6
    assert ISO8608_CLASSES["F"] == pytest.approx(16384e-6)
    assert iso8608_psd(0.1, "C") == pytest.approx(256e-6)
    assert iso8608_psd(1.0, "c") == pytest.approx(256e-6 / 100)
    lower, upper = iso8608_class_bounds("C")
    # class boundaries sit at the geometric means of neighbouring classes
    assert lower == pytest.approx(math.sqrt(ISO8608_CLASSES["B"] * ISO8608_CLASSES["C"]))
    assert upper == pytest.approx(math.sqrt(ISO8608_CLASSES["C"] * ISO8608_CLASSES["D"]))
    with pytest.raises(ValueError, match="road class must be one of A, B"):
        iso8608_psd(0.1, "Z")


@pytest.mark.parametrize("road_class,speed", [("C", 20.0), ("A", 30.0), ("E", 8.0)])
def test_iso_road_matches_its_class(road_class, speed):
    road = IsoRoad(road_class, speed, seed=1, duration=200.0)
    n_lo, n_hi = ISO8608_BAND
    fs = 8.0 * n_hi * speed
    f, p = road_psd(road, 200.0, fs, nperseg=2**int(np.log2(200 * fs / 3)))
    n, gd = f[1:] / speed, p[1:] * speed
    lower, upper = iso8608_class_bounds(road_class)
    edges = np.geomspace(2 * n_lo, n_hi / 2, 9)
    band_means = []
    for a, b in zip(edges, edges[1:]):
        m = (n >= a) & (n < b)
        band_means.append(np.mean(gd[m] * (n[m] / 0.1) ** 2))  # Gd(n0) seen from this band
    assert all(lower < g < upper for g in band_means)
    m = (n >= 2 * n_lo) & (n <= n_hi / 2)
    assert np.mean(gd[m] * (n[m] / 0.1) ** 2) == pytest.approx(ISO8608_CLASSES[road_class], rel=0.1)
    slope = np.polyfit(np.log(n[m]), np.log(gd[m]), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.1)
    # nothing generated outside the band (spatial)
    assert np.all(gd[n > 1.1 * n_hi] < 1e-6 * iso8608_psd(n_hi, road_class))


def test_iso_road_variance_closed_form():
    """Variance = integral of Gd over the band = Gd(n0) n0^2 (1/n_lo - 1/n_hi), up to line spacing."""
    road = IsoRoad("B", 20.0, seed=4, duration=100.0)
    n_lo, n_hi = ISO8608_BAND
    z = road.displacement(np.arange(0, road.period, 1 / 200.0))
    expected = 64e-6 * 0.1**2 * (1 / n_lo - 1 / n_hi)
    assert np.var(z) == pytest.approx(expected, rel=0.05)


def test_iso_seed_reproducible():
    t = np.linspace(0, 10, 1001)
    a = IsoRoad("D", 15.0, seed=5).displacement(t)
    np.testing.assert_array_equal(a, IsoRoad("D", 15.0, seed=5).displacement(t))
    assert np.max(np.abs(a - IsoRoad("D", 15.0, seed=6).displacement(t))) > 1e-3


def test_plot_iso_road_psd():
    road = IsoRoad("C", 20.0, seed=1, duration=60.0)
    ax = plot_iso_road_psd(road)
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    generated = ax.get_lines()[-1].get_xydata()
    n, gd = generated[:, 0], generated[:, 1]
    m = (n > 0.05) & (n < 1.0)
    assert np.mean(gd[m] * (n[m] / 0.1) ** 2) == pytest.approx(256e-6, rel=0.2)


def _write(tmp_path, text, name="p.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_profile_from_csv_time_and_distance(tmp_path):
    path = _write(tmp_path, "time_s,displacement_m\n0,0\n1,0.01\n2,0.0\n3,0.02\n")
    road = ProfileRoad.from_csv(path)
    np.testing.assert_allclose(road.displacement(np.array([0.0, 1.0, 2.0, 3.0])), [0, 0.01, 0, 0.02])
    assert road.displacement(-1.0) == 0.0 and road.displacement(5.0) == pytest.approx(0.02)
    assert road.velocity(5.0) == 0.0 and road.duration == 3.0
    # PCHIP: no overshoot between samples
    assert road.displacement(np.linspace(0, 3, 301)).max() <= 0.02 + 1e-15
    dist = _write(tmp_path, "distance_m,displacement_m\n0,0\n10,0.01\n20,0\n", "d.csv")
    by_dist = ProfileRoad.from_csv(dist, speed=5.0)
    assert by_dist.displacement(2.0) == pytest.approx(0.01) and by_dist.duration == 4.0
    assert parse_road_spec(f"csv:{dist},speed=5").displacement(2.0) == pytest.approx(0.01)
    again = parse_road_spec(by_dist.describe()["spec"])
    np.testing.assert_array_equal(again.time, by_dist.time)


@pytest.mark.parametrize(
    "text,speed,message",
    [
        ("t,z\n0,0\n1,1\n", None, "header 'time_s,displacement_m' or 'distance_m,displacement_m'"),
        ("", None, "header"),
        ("time_s,displacement_m\n0,0\n1,abc\n", None, "line 3: expected 2 numbers"),
        ("time_s,displacement_m\n0,0\n1,1,2\n", None, "line 3: expected 2 numbers"),
        ("time_s,displacement_m\n0,0\n", None, "at least 2 samples"),
        ("time_s,displacement_m\n0,0\n1,1\n1,2\n", None, "profile time must be strictly increasing"),
        ("time_s,displacement_m\n0,0\n1,nan\n", None, "finite numbers"),
        ("distance_m,displacement_m\n0,0\n1,1\n", None, "speed must be given"),
        ("distance_m,displacement_m\n0,0\n1,1\n", -2.0, "speed must be > 0"),
        ("time_s,displacement_m\n0,0\n1,1\n", 3.0, "speed must be omitted"),
    ],
)
def test_profile_csv_errors(tmp_path, text, speed, message):
    path = _write(tmp_path, text)
    with pytest.raises(ValueError, match=message) as err:
        ProfileRoad.from_csv(path, speed=speed)
    assert "\n" not in str(err.value)


def test_profile_missing_file(tmp_path):
    with pytest.raises(ValueError, match="cannot be read"):
        ProfileRoad.from_csv(tmp_path / "nope.csv")


@pytest.mark.parametrize(
    "spec,expected",
    [
        ("iso:C:20", IsoRoad("C", 20.0)),
        ("iso:class=C,speed=20,seed=3", IsoRoad("C", 20.0, seed=3)),
        ("iso:c:20:seed=3,duration=30", IsoRoad("C", 20.0, seed=3, duration=30.0)),
        ("step:0.05", Step(0.05)),
        ("step:0.05:1:0.1", Step(0.05, 1.0, 0.1)),
        ("step:height=-0.02,rise=0.02", Step(-0.02, rise_time=0.02)),
        ("steps:0.02@0.5,-0.01@1.5,0@3", StepSequence(((0.5, 0.02), (1.5, -0.01), (3.0, 0.0)))),
        ("steps:0.02@0.5,rise=0.1", StepSequence(((0.5, 0.02),), rise_time=0.1)),
        ("bump:height=0.05,length=0.5,speed=10", CosineBump(0.05, 0.05)),
        ("bump:0.05:0.5:10:start=2", CosineBump(0.05, 0.05, 2.0)),
        ("bump:height=0.05,duration=0.2", CosineBump(0.05, 0.2)),
        ("pothole:depth=0.04,width=0.6,speed=10", Pothole(0.04, 0.06, 0.015)),
        ("pothole:depth=0.04,duration=0.1,edge=0.05", Pothole(0.04, 0.1, 0.05)),
        ("sweep:0.5:25:30", SineSweep(0.5, 25.0, 30.0)),
        ("sweep:0.5:25:30:amp=0.1,mode=velocity,law=lin", SineSweep(0.5, 25.0, 30.0, 0.1, "velocity", "lin")),
        ("noise:rms=0.005,fmax=20", BandLimitedWhiteNoise(0.005, 20.0)),
        ("noise:rms=0.005,fmax=20,fmin=1,seed=2", BandLimitedWhiteNoise(0.005, 20.0, 1.0, 2)),
        ("sine:amp=0.01,freq=2", Sine(0.01, 2.0)),
        ("sine:0.01:2", Sine(0.01, 2.0)),
        ("zero", ZeroRoad()),
        (" ZERO:duration=5 ", ZeroRoad(5.0)),
    ],
)
def test_spec_parses_and_round_trips(spec, expected):
    road = parse_road_spec(spec)
    assert road == expected
    record = json.loads(json.dumps(road.describe()))
    assert record["kind"] == expected.kind
    assert parse_road_spec(record["spec"]) == road


@given(height=st.floats(-0.2, 0.2).filter(lambda h: h != 0), t=st.floats(0, 100), rise=st.floats(1e-3, 1))
@settings(max_examples=50, deadline=None)
def test_step_spec_round_trip_is_exact(height, t, rise):
    road = Step(height, t, rise)
    assert parse_road_spec(road.spec()) == road


@pytest.mark.parametrize(
    "spec,message",
    [
        ("", "empty spec; allowed kinds: zero, step"),
        ("wave:1", "unknown kind 'wave'; allowed kinds"),
        ("step", "missing height; allowed: step:HEIGHT"),
        ("step:abc", "height='abc' is not a number"),
        ("step:0.05:1:0.1:7", "too many positional items"),
        ("step:height=0.05,0.5", "positional item '0.5' after keyword items"),
        ("step:0.05,height=0.1", "key 'height' given twice"),
        ("step:0.05,,rise=1", "empty item"),
        ("step:0.05:rise=0", "rise_time must be > 0"),
        ("iso:Q:20", "road class must be one of A, B, C, D, E, F, G, H"),
        ("iso:C:-5", "speed must be > 0"),
        ("iso:C:20:seed=1.5", "seed='1.5' is not an integer"),
        ("iso:C", "missing speed"),
        ("bump:height=0.05,length=0.5", "length needs speed"),
        ("bump:height=0.05,length=0.5,speed=3,duration=1", "give either length"),
        ("noise:rms=0.005,fmax=20,colour=pink", "unknown key 'colour' for 'noise'"),
        ("noise:rms=0.005,fmax=20,fmin=30", "fmin must be < fmax"),
        ("sweep:1:2:10:mode=force", "mode must be 'displacement' or 'velocity'"),
        ("sweep:1:2:10:fade=6", "fade must be <= duration/2"),
        ("steps:0.02at0.5", "step '0.02at0.5' is not HEIGHT@TIME"),
        ("steps:", "no steps given"),
        ("csv:", "missing PATH"),
    ],
)
def test_spec_errors(spec, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace("[", r"\[")) as err:
        parse_road_spec(spec)
    text = str(err.value)
    assert "\n" not in text and "allowed" in text


@pytest.mark.parametrize(
    "make,message",
    [
        (lambda: Step(float("nan")), "height must be a finite number"),
        (lambda: Sine(0.01, 0.0), "frequency must be > 0"),
        (lambda: CosineBump(-0.01, 0.1), "height must be > 0"),
        (lambda: Pothole(0.05, 0.1, 0.06), r"edge must be <= half the pothole"),
        (lambda: SineSweep(2.0, 2.0, 10.0), "f1 must be different from f0"),
        (lambda: BandLimitedWhiteNoise(0.01, 0.5, duration=1.0), "duration must be >= 1/"),
        (lambda: IsoRoad("C", 20.0, seed=-1), "seed must be an integer >= 0"),
    ],
)
def test_constructor_errors(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_road_psd_of_a_sine():
    """Welch PSD integrates to the variance A^2/2 of a sine."""
    f, p = road_psd(Sine(0.01, 5.0), 20.0, 200.0)
    assert np.sum(p) * (f[1] - f[0]) == pytest.approx(0.01**2 / 2, rel=1e-2)
    assert f[np.argmax(p)] == pytest.approx(5.0, abs=f[1])
    ref_f, ref_p = welch(Sine(0.01, 5.0).displacement(np.arange(4000) / 200.0), fs=200.0, nperseg=1000)
    np.testing.assert_allclose(p, ref_p)
    with pytest.raises(ValueError, match="nperseg must be an integer in 16"):
        road_psd(Sine(0.01, 5.0), 1.0, 100.0, nperseg=1000)


def _log_sweep_phase(f0, f1, T, t):
    r = math.log(f1 / f0) / T
    return 2 * math.pi * f0 * (math.exp(r * t) - 1) / r


# (spec, [(t, displacement)], [(t, velocity)], duration): values from each profile's closed form
CLOSED_FORMS = [
    ("zero", [(1.0, 0.0)], [(1.0, 0.0)], 10.0),
    ("zero:7", [(3.0, 0.0)], [], 7.0),
    (" ZERO:duration=2.5 ", [(1.0, 0.0)], [], 2.5),
    # step: half-cosine rise, half height and peak velocity pi h / (2 rise) at mid-rise
    ("step:0.05", [(0.49, 0.0), (0.525, 0.025), (0.55, 0.05), (9.0, 0.05)],
     [(0.525, math.pi * 0.05 / (2 * 0.05)), (0.6, 0.0)], 0.5 + 0.05 + 3.0),
    ("step:0.05:1", [(0.99, 0.0), (1.025, 0.025), (1.05, 0.05)], [], 1.0 + 0.05 + 3.0),
    ("step:0.05:1:0.1", [(1.05, 0.025), (1.1, 0.05)], [(1.05, math.pi * 0.05 / 0.2)], 4.1),
    ("step:height=-0.02,rise=0.02", [(0.51, -0.01), (0.52, -0.02)], [(0.51, -math.pi * 0.02 / 0.04)], 3.52),
    ("step:0.03,time=0.2", [(0.225, 0.015), (1.0, 0.03)], [], 3.25),
    # steps: each level reached one rise after its time, half way at mid-rise
    ("steps:0.02@0.5,-0.01@1.5,0@3", [(0.4, 0.0), (0.525, 0.01), (1.0, 0.02), (1.525, 0.005),
                                       (2.0, -0.01), (4.0, 0.0)], [], 3.05 + 3.0),
    ("steps:0.02@0.5,rise=0.1", [(0.55, 0.01), (0.6, 0.02)], [(0.55, math.pi * 0.02 / 0.2)], 3.6),
    ("steps:0.02@0.5,rise=0.1,0.01@1", [(1.05, 0.015), (1.2, 0.01)], [], 4.1),
    # bump: one cosine period, crest height at start + duration/2, half height at a quarter
    ("bump:height=0.05,length=0.5,speed=10", [(0.49, 0.0), (0.5125, 0.025), (0.525, 0.05), (0.56, 0.0)],
     [(0.525, 0.0), (0.5125, math.pi * 0.05 / 0.05)], 0.5 + 0.05 + 3.0),
    ("bump:0.05:0.5:10:start=2", [(2.025, 0.05), (1.9, 0.0)], [], 5.05),
    ("bump:height=0.05,duration=0.2", [(0.6, 0.05), (0.55, 0.025)], [], 3.7),
    ("bump:height=0.05,duration=0.2,start=0,speed=10", [(0.1, 0.05)], [], 3.2),
    # pothole: half depth half way down the edge (width/4 by default), flat bottom
    ("pothole:depth=0.04,width=0.6,speed=10", [(0.5075, -0.02), (0.53, -0.04), (0.5525, -0.02), (0.57, 0.0)],
     [(0.53, 0.0)], 0.5 + 0.06 + 3.0),
    ("pothole:0.04:0.6:10:edge=0.1,start=1", [(1.005, -0.02), (1.02, -0.04), (1.04, -0.04), (1.055, -0.02)],
     [], 1.0 + 0.06 + 3.0),
    ("pothole:depth=0.04,duration=0.1,edge=0.05", [(0.525, -0.02), (0.55, -0.04), (0.575, -0.02)], [], 3.6),
    ("pothole:depth=0.04,duration=0.1", [(0.5125, -0.02), (0.55, -0.04), (0.5875, -0.02)], [], 3.6),
    # sine: A sin(2 pi f t + phase)
    ("sine:amp=0.01,freq=2", [(0.125, 0.01), (0.375, -0.01)], [(0.0, 2 * math.pi * 2 * 0.01)], 10.0),
    ("sine:0.01:2:phase=0.3,duration=4", [(0.7, 0.01 * math.sin(4 * math.pi * 0.7 + 0.3))],
     [(0.7, 0.04 * math.pi * math.cos(4 * math.pi * 0.7 + 0.3))], 4.0),
    # sweep: A sin(phase(t)) between the fades, zero outside
    ("sweep:0.5:25:30", [(7.3, 0.005 * math.sin(_log_sweep_phase(0.5, 25.0, 30.0, 7.3))), (-1.0, 0.0),
                         (31.0, 0.0)], [], 30.0),
    ("sweep:1:10:8:amp=0.002,law=lin,fade=1",
     [(4.2, 0.002 * math.sin(2 * math.pi * (4.2 + 0.5 * 9 / 8 * 4.2**2)))], [], 8.0),
    ("sweep:1:10:8:fade=0", [(0.3, 0.005 * math.sin(_log_sweep_phase(1.0, 10.0, 8.0, 0.3))), (8.5, 0.0)], [], 8.0),
    # velocity mode: displacement amplitude amp / (2 pi f(t))
    ("sweep:f0=2,f1=1,duration=5,mode=velocity,amp=0.1",
     [(2.5, 0.1 / (2 * math.pi * 2 * 0.5 ** 0.5) * math.sin(_log_sweep_phase(2.0, 1.0, 5.0, 2.5)))], [], 5.0),
]


@pytest.mark.parametrize("spec,displacements,velocities,duration", CLOSED_FORMS, ids=[c[0] for c in CLOSED_FORMS])
def test_spec_gives_the_closed_form_profile(spec, displacements, velocities, duration):
    road = parse_road_spec(spec)
    assert road.duration == pytest.approx(duration, rel=1e-12)
    for t, z in displacements:
        assert road.displacement(t) == pytest.approx(z, rel=1e-9, abs=1e-15), f"z({t})"
    for t, v in velocities:
        assert road.velocity(t) == pytest.approx(v, rel=1e-9, abs=1e-12), f"v({t})"


def _spectral_lines(road, period):
    """Amplitudes of the profile's Fourier lines over one period (exact for a sum of sinusoids)."""
    m = 2**16
    z = road.displacement(np.arange(m) * period / m)
    return np.abs(np.fft.rfft(z)) * 2 / m, np.arange(m // 2 + 1) / period


@pytest.mark.parametrize(
    "spec,rms,band,period",
    [
        ("noise:rms=0.005,fmax=20", 0.005, (1 / 60, 20.0), 60.0),
        ("noise:0.002:25:duration=10", 0.002, (0.1, 25.0), 10.0),
        ("noise:rms=0.003,fmax=30,fmin=2,seed=5,duration=10", 0.003, (2.0, 30.0), 10.0),
    ],
)
def test_noise_spec_rms_and_band(spec, rms, band, period):
    """Equal lines k / period inside the band, RMS exactly ``rms``, nothing outside."""
    road = parse_road_spec(spec)
    assert road.period == pytest.approx(period)
    amplitudes, f = _spectral_lines(road, period)
    inside = (f >= band[0] - 1e-9) & (f <= band[1] + 1e-9)
    assert np.sqrt(0.5 * np.sum(amplitudes[inside] ** 2)) == pytest.approx(rms, rel=1e-3)
    np.testing.assert_allclose(amplitudes[inside], rms * math.sqrt(2.0 / inside.sum()), rtol=1e-2)
    assert np.max(amplitudes[~inside]) < 1e-3 * np.max(amplitudes[inside])


@pytest.mark.parametrize(
    "spec,road_class,speed,duration",
    [("iso:C:20", "C", 20.0, 60.0), ("iso:class=a,speed=30,seed=3", "A", 30.0, 60.0),
     ("iso:E:8:seed=2,duration=150", "E", 8.0, 150.0)],
)
def test_iso_spec_line_amplitudes(spec, road_class, speed, duration):
    """Line k / L (spatial) has amplitude sqrt(2 Gd(k / L) / L), L = max(speed * duration, 10 / n_lo)."""
    road = parse_road_spec(spec)
    n_lo, n_hi = ISO8608_BAND
    length = max(speed * duration, 10 / n_lo)
    assert (road.road_class, road.duration, road.period) == (road_class, duration, pytest.approx(length / speed))
    amplitudes, f = _spectral_lines(road, length / speed)
    n = f * length / speed  # line index k
    inside = (n >= math.ceil(n_lo * length) - 1e-6) & (n <= math.floor(n_hi * length) + 1e-6)
    expected = np.sqrt(2 * iso8608_psd(f[inside] / speed, road_class) / length)
    np.testing.assert_allclose(amplitudes[inside], expected, rtol=1e-2)
    assert np.max(amplitudes[~inside]) < 1e-3 * np.min(expected)


def test_every_kind_and_key_is_covered_by_the_spec_tests():
    from hybridsusp_mj.roads import ROAD_KINDS

    specs = [c[0].strip().lower() for c in CLOSED_FORMS] + [
        "noise:rms=0.003,fmax=30,fmin=2,seed=5,duration=10", "iso:class=a,speed=30,seed=3",
        "iso:E:8:seed=2,duration=150", "csv:d.csv,speed=5"]
    for name, kind in ROAD_KINDS.items():
        mine = [s for s in specs if s.split(":")[0] == name]
        assert mine, f"no spec of kind {name!r}"
        for key in kind.keys:
            assert any(f"{key.name}=" in s for s in mine), f"{name}: key {key.name!r} never given"


def test_spec_help_lists_every_kind_with_the_road_defaults():
    from hybridsusp_mj.roads import ROAD_KINDS, road_spec_help

    text = road_spec_help()
    assert all(f"  {name} " in text for name in ROAD_KINDS)
    assert f"rise (s, default {Step.rise_time!r})" in text
    assert f"duration (s, the period, default {BandLimitedWhiteNoise.duration!r})" in text
    assert "class (A .. H, required)" in text
