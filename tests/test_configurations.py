"""Every suspension configuration on every road type, determinism, passivity, limits, the servo
actuator mode, controller plug-ins and settings validation.

Runs are short (1 s simulated) and shared between tests through a module-level cache, so the
whole module stays at a few tens of seconds.
"""

from __future__ import annotations

import importlib
import math
import sys
import textwrap

import mujoco
import numpy as np
import pytest

from hybridsusp_mj.configurations import CONFIGURATIONS, SuspensionSettings
from hybridsusp_mj.control import Commands, Controller, ENTRY_POINT_GROUP, available_controllers, load_controller
from hybridsusp_mj.hydraulics import ClosedLoopActuatorModel, HydraulicParams
from hybridsusp_mj.scenario import Scenario, run_scenario

DURATION = 1.0

ROADS = {
    "zero": "zero",
    "step": "step:0.03",
    "bump": "bump:height=0.04,length=0.5,speed=5",
    "pothole": "pothole:depth=0.03,width=0.4,speed=10",
    "sweep": "sweep:0.5:20:2",
    "noise": "noise:rms=0.003,fmax=20",
    "iso": "iso:C:20",
}

STROKE = HydraulicParams().stroke
I_MAX = 1.6
U_MAX = 10.0


# -- running and caching -------------------------------------------------------------------------
def run_with_sim(scenario: Scenario):
    """``run_scenario(scenario, out_root=None)`` plus the simulator it ran (for MuJoCo warnings)."""
    sims = []
    original = Scenario.make_simulator

    def capture(self):
        sim = original(self)
        sims.append(sim)
        return sim

    Scenario.make_simulator = capture
    try:
        result = run_scenario(scenario, out_root=None)
    finally:
        Scenario.make_simulator = original
    (sim,) = sims
    return result, sim


_CACHE: dict[tuple, tuple] = {}


def cached_run(configuration: str, road: str, actuator_mode: str = "hydraulic"):
    """One shared run of ``configuration``'s own scene on ``road`` (a key of ROADS)."""
    key = (configuration, road, actuator_mode)
    if key not in _CACHE:
        scenario = Scenario(scene=configuration, road=ROADS[road], duration=DURATION, actuator_mode=actuator_mode)
        _CACHE[key] = run_with_sim(scenario)
    return _CACHE[key]


def matrix():
    return [(c, r) for c in CONFIGURATIONS for r in ROADS]


# -- every configuration, every road -------------------------------------------------------------
@pytest.mark.parametrize("configuration,road", matrix())
def test_configuration_runs_road_cleanly(configuration, road):
    result, sim = cached_run(configuration, road)
    assert sim.suspension.settings.configuration == configuration, "scene declares its configuration"
    assert result.recording.time[-1] == pytest.approx(DURATION, abs=2e-3)
    assert result.metrics, "no metrics"
    bad = {k: v for k, v in result.metrics.items() if not math.isfinite(v)}
    assert not bad, f"non-finite metrics: {bad}"
    for name, values in result.recording.signals.items():
        assert np.all(np.isfinite(values)), f"signal {name} not finite"
    warnings = {
        mujoco.mjtWarning(i).name: sim.data.warning[i].number
        for i in range(len(sim.data.warning))
        if sim.data.warning[i].number != 0
    }
    assert not warnings, f"MuJoCo warnings: {warnings}"
    # A road that moves must move the body; the zero road must leave the rig at rest.
    body_rms = result.metrics["body_acc_rms"]
    if road == "zero":
        assert body_rms < 0.05
    else:
        assert body_rms > 0.01


def test_same_scenario_twice_gives_identical_metrics():
    scenario = Scenario(scene="hybrid", road=ROADS["noise"], duration=DURATION)
    first, _ = cached_run("hybrid", "noise")
    second = run_scenario(scenario, out_root=None)
    assert second.metrics == first.metrics
    for name, values in first.recording.signals.items():
        np.testing.assert_array_equal(second.recording.signals[name], values, err_msg=name)


def test_configurations_differ():
    """The controllers act: the configurations do not all give the same body acceleration."""
    values = {c: cached_run(c, "bump")[0].metrics["body_acc_rms"] for c in CONFIGURATIONS}
    assert len({round(v, 9) for v in values.values()}) == len(values), values


# -- passivity of the damper ---------------------------------------------------------------------
@pytest.mark.parametrize("configuration", ["semi_active", "hybrid"])
def test_damper_stays_passive(configuration):
    """What is checked (signals ``damper_force`` F_d, ``strut_vel`` v, currents i_c, i_r):

    1. the *static* map output ``F_ds(v, i_c, i_r)`` of the damper's own map on the recorded
       currents and velocity dissipates at every tick: ``F_ds v >= 0``;
    2. the lagged force F_d (a Maxwell-like first-order lag of F_ds) may deliver power briefly
       after a velocity reversal, so instantaneous ``F_d v`` is not checked; instead the energy
       dissipated so far, ``int F_d v dt``, never goes below a small bound (the energy a lag can
       store), and the total over the run is positive;
    3. the recorded ``damper_power`` is the damper's own ``F_d v``, consistent with the force.
    """
    result, sim = cached_run(configuration, "bump")
    rec = result.recording
    v = rec["strut_vel"]
    i_c, i_r = rec["damper_current_c"], rec["damper_current_r"]
    f_static = sim.suspension.damper.map.force(v, i_c, i_r)
    tol = 1e-9
    assert np.min(f_static * v) >= -tol
    # The semi-active controller really switched the currents (else the check is trivial).
    assert np.ptp(i_c) > 0.5 and np.ptp(i_r) > 0.5

    power = rec["damper_force"] * v
    energy = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(rec.time))])
    assert energy[-1] > 1.0, "the damper dissipated (almost) nothing on a bump"
    assert energy.min() >= -0.5, f"damper delivered {-energy.min():.3f} J net"
    # damper_power uses the damper's commit velocity; same sign convention as F_d * strut_vel.
    assert np.corrcoef(rec["damper_power"], power)[0, 1] > 0.95


# -- controllers respect limits ------------------------------------------------------------------
@pytest.mark.parametrize("configuration", ["slow_active", "hybrid"])
def test_actuator_position_and_reference_within_stroke(configuration):
    rec = cached_run(configuration, "bump")[0].recording
    x, ref = rec["actuator_pos"], rec["actuator_reference"]
    assert np.ptp(ref) > 1e-3, "the controller never moved the reference"
    assert np.all((ref >= 0.0) & (ref <= STROKE))
    # The rod has penalty end stops: allow a fraction of a millimetre of penetration.
    assert x.min() >= -5e-4 and x.max() <= STROKE + 5e-4, (x.min(), x.max())


@pytest.mark.parametrize("configuration", ["slow_active", "hybrid"])
def test_valve_voltage_within_limits(configuration):
    rec = cached_run(configuration, "bump")[0].recording
    u = rec["valve_voltage"]
    assert np.max(np.abs(u)) > 0.0
    assert np.all(np.abs(u) <= U_MAX + 1e-12), np.max(np.abs(u))


@pytest.mark.parametrize("configuration", list(CONFIGURATIONS))
def test_damper_currents_within_range(configuration):
    rec = cached_run(configuration, "bump")[0].recording
    for name in ("damper_current_c", "damper_current_r"):
        i = rec[name]
        assert np.all((i >= 0.0) & (i <= I_MAX + 1e-12)), (name, i.min(), i.max())
    if configuration not in ("semi_active", "hybrid"):
        # A damper that is not controlled runs at the passive current once the lag settled.
        settled = rec.time > 0.5
        assert np.allclose(rec["damper_current_c"][settled], SuspensionSettings().passive_current, atol=1e-3)


def test_active_force_within_limit():
    result, sim = cached_run("fully_active", "bump")
    limit = SuspensionSettings().active_force_limit
    force = result.recording["active_force"]
    assert np.max(np.abs(force)) > 0.0
    assert np.all(np.abs(force) <= limit + 1e-9)


def test_active_force_limit_saturates():
    """A controller demanding far beyond the limit gets exactly the limit (after the lag)."""

    class Greedy:
        def reset(self, rig):
            self.rig = rig

        def update(self, t, y):
            return Commands(active_force=1e7)

    scenario = Scenario(scene="fully_active", road="zero", duration=0.3)
    sim = scenario.make_simulator()
    sim.suspension.controller = Greedy()
    sim.suspension.controller.reset(sim.suspension.description)
    rec = sim.run(0.3)
    limit = SuspensionSettings().active_force_limit
    force = rec["active_force"]
    assert np.all(force <= limit + 1e-9)
    assert force[-1] == pytest.approx(limit, rel=1e-3)


def _active_skyhook_rms(road, signal, c_sky, c_ground):
    scenario = Scenario(scene="fully_active", road=road, duration=3.0, controller="active-skyhook",
                        controller_params={"c_sky": c_sky, "c_ground": c_ground})
    rec = scenario.make_simulator().run(3.0)
    return float(np.std(rec[signal][rec.time > 1.5]))


def test_active_skyhook_damps_the_body_and_groundhook_the_wheel():
    """The parallel force's two terms act with the right signs, each at its own mode: skyhook
    lowers the body acceleration at the body mode (1.2 Hz), groundhook the dynamic wheel load at
    the wheel hop (9.4 Hz); with the groundhook sign flipped the wheel load grows instead."""
    body = "sine:0.01:1.2"
    assert _active_skyhook_rms(body, "body_acc", 3000.0, 0.0) < 0.8 * _active_skyhook_rms(body, "body_acc", 0.0, 0.0)
    hop = "sine:0.002:9.4"
    off = _active_skyhook_rms(hop, "tire_force", 0.0, 0.0)
    assert _active_skyhook_rms(hop, "tire_force", 0.0, 1500.0) < 0.97 * off
    assert _active_skyhook_rms(hop, "tire_force", 0.0, -1500.0) > 1.1 * off


# -- servo actuator mode ------------------------------------------------------------------------
def test_servo_mode_follows_filtered_reference():
    result, sim = cached_run("hybrid", "bump", actuator_mode="servo")
    assert sim.suspension.servo is not None and sim.suspension.cylinder is None
    rec = result.recording
    assert "valve_voltage" not in rec.signals
    assert "servo_force" in rec.signals
    pos, ref = rec["actuator_pos"], rec["actuator_reference"]
    assert np.ptp(pos) > 1e-3, "stroke used must be > 0"
    assert result.metrics["actuator_stroke_used"] > 1e-3
    # Rebuild the servo output from the recorded reference (the reference recorded at tick k is
    # the one applied at tick k-1) with the model the configuration uses.
    model = ClosedLoopActuatorModel(bandwidth_hz=SuspensionSettings().actuator_bandwidth_hz)
    model.reset(ref[0])
    applied = np.r_[ref[1:], ref[-1]]
    filtered = np.array([model.step(r, sim.control_period)[0] for r in applied])
    rms = lambda e: float(np.sqrt(np.mean(np.square(e))))  # noqa: E731
    err_filtered = rms(pos - filtered)
    err_raw = rms(pos - ref)
    assert err_filtered < 0.25 * err_raw, (err_filtered, err_raw)
    assert err_filtered < 0.1 * rms(pos - pos[0])


# -- controller plug-ins -------------------------------------------------------------------------
PLUGIN_SOURCE = textwrap.dedent(
    """
    from hybridsusp_mj.control import Commands

    class FixedCurrents:
        def __init__(self, i_c=0.3, i_r=0.9):
            self.i_c, self.i_r = i_c, i_r

        def reset(self, rig):
            self.rig = rig

        def update(self, t, y):
            return Commands(damper_currents=(self.i_c, self.i_r))
    """
)


def test_controller_from_file(tmp_path):
    path = tmp_path / "my_controller.py"
    path.write_text(PLUGIN_SOURCE)
    controller = load_controller(f"{path}:FixedCurrents", i_c=0.2)
    assert isinstance(controller, Controller)
    assert controller.i_c == 0.2
    # ... and it runs in a scenario, where its commands reach the damper.
    scenario = Scenario(scene="semi_active", road="zero", duration=0.3, controller=f"{path}:FixedCurrents")
    rec = run_scenario(scenario, out_root=None).recording
    assert rec["damper_current_c"][-1] == pytest.approx(0.3, abs=1e-3)
    assert rec["damper_current_r"][-1] == pytest.approx(0.9, abs=1e-3)


def test_controller_from_entry_point(tmp_path, monkeypatch):
    module = "hybridsusp_test_ep_plugin"
    (tmp_path / f"{module}.py").write_text(PLUGIN_SOURCE)
    dist = tmp_path / "hybridsusp_fake_plugin-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: hybridsusp-fake-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\nfixed-currents = {module}:FixedCurrents\n")
    monkeypatch.syspath_prepend(str(tmp_path))  # also invalidates the import caches
    monkeypatch.delitem(sys.modules, module, raising=False)
    importlib.invalidate_caches()
    try:
        assert "fixed-currents" in available_controllers()
        controller = load_controller("fixed-currents", i_r=1.1)
        assert type(controller).__module__ == module
        assert controller.i_r == 1.1
        assert controller.update(0.0, None).damper_currents == (0.3, 1.1)
    finally:
        sys.modules.pop(module, None)
    importlib.invalidate_caches()


def test_unknown_controller_name():
    with pytest.raises(ValueError, match=r"unknown controller 'no-such-controller'.*available:.*skyhook"):
        load_controller("no-such-controller")


def test_controller_file_without_class(tmp_path):
    path = tmp_path / "empty_controller.py"
    path.write_text("X = 1\n")
    with pytest.raises(ValueError, match=r"defines no 'Missing'"):
        load_controller(f"{path}:Missing")


def test_controller_file_missing(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_controller(f"{tmp_path / 'nope.py'}:Anything")


def test_controller_file_without_class_name(tmp_path):
    path = tmp_path / "c.py"
    path.write_text(PLUGIN_SOURCE)
    with pytest.raises(ValueError, match="ClassName"):
        load_controller(str(path))


def test_controller_bad_parameters():
    with pytest.raises(ValueError, match="bad parameters"):
        load_controller("skyhook", no_such_gain=1.0)


# -- settings validation ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"configuration": "turbo"}, "configuration"),
        ({"actuator_bandwidth_hz": 0.5}, "actuator_bandwidth_hz"),
        ({"actuator_bandwidth_hz": 25.0}, "actuator_bandwidth_hz"),
        ({"actuator_bandwidth_hz": float("nan")}, "actuator_bandwidth_hz"),
        ({"passive_current": 2.0}, "passive_current"),
        ({"passive_current": -0.1}, "passive_current"),
        ({"actuator_mode": "x"}, "actuator_mode"),
        ({"active_bandwidth_hz": 10.0}, "active_bandwidth_hz"),
        ({"active_force_limit": 0.0}, "active_force_limit"),
    ],
)
def test_bad_settings_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        SuspensionSettings(**kwargs)


@pytest.mark.parametrize("kwargs", [{"configuration": "turbo"}, {"actuator_mode": "x"}])
def test_bad_scenario_settings_fail_before_running(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        Scenario(scene="hybrid", road="zero", duration=0.1, **kwargs).make_simulator()


def test_two_runs_in_the_same_second_keep_both_results(tmp_path, monkeypatch):
    import hybridsusp_mj.scenario as scenario_module

    monkeypatch.setattr(scenario_module.time, "strftime", lambda fmt, *a: "20250101-000000")
    scenario = Scenario(scene="passive", road="zero", duration=0.05)
    first = run_scenario(scenario, out_root=tmp_path)
    marker = first.folder / "metrics.json"
    assert marker.is_file()
    run_scenario(scenario, out_root=tmp_path)
    results = [p for p in tmp_path.iterdir() if p.is_dir()]
    assert len(results) == 2, f"expected two result folders, found {sorted(p.name for p in results)}"
    assert marker.is_file(), "the first run's results were overwritten"
    assert not [p for p in results if p.name.endswith(".partial")]
