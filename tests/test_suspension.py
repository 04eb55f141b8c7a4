"""Every suspension configuration on every road type, determinism, passivity, limits, the
built-in controllers' laws, the servo actuator mode, controller plug-ins and settings validation.

Runs are short (1 s simulated) and shared between tests through a module-level cache, so the
whole module stays at a few tens of seconds.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import subprocess
import sys
import textwrap

import mujoco
import numpy as np
import pytest

from hybridsusp_mj.control import (
    ENTRY_POINT_GROUP,
    Commands,
    Controller,
    Measurements,
    available_controllers,
    load_controller,
)
from hybridsusp_mj.controllers.builtin import (
    BUILTIN_KINDS,
    HybridSkyhook,
    SkyhookDamper,
    compiled_kind,
)
from hybridsusp_mj.hydraulics import ClosedLoopActuatorModel, HydraulicParams
from hybridsusp_mj.scenario import Scenario, run_scenario
from hybridsusp_mj.suspension import CONFIGURATIONS, Suspension, SuspensionSettings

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


def _active_skyhook_rms(road, signal, c_sky, c_ground, controller="active-skyhook"):
    scenario = Scenario(scene="fully_active", road=road, duration=3.0, controller=controller,
                        controller_params={"c_sky": c_sky, "c_ground": c_ground})
    rec = scenario.make_simulator().run(3.0)
    return float(np.std(rec[signal][rec.time > 1.5]))


def test_active_skyhook_damps_the_body_and_groundhook_the_wheel(tmp_path):
    """The parallel force's two terms act with the right signs, each at its own mode: skyhook
    lowers the body acceleration at the body mode (1.2 Hz), groundhook the dynamic wheel load at
    the wheel hop (9.4 Hz); with the groundhook sign flipped (a subclass without the built-in's
    limits, which refuse a negative gain) the wheel load grows instead."""
    flipped = tmp_path / "flipped.py"
    flipped.write_text("from hybridsusp_mj.controllers.builtin import ActiveSkyhook\n\n\n"
                       "class Flipped(ActiveSkyhook):\n    limits = {}\n")
    body = "sine:0.01:1.2"
    assert _active_skyhook_rms(body, "body_acc", 3000.0, 0.0) < 0.8 * _active_skyhook_rms(body, "body_acc", 0.0, 0.0)
    hop = "sine:0.002:9.4"
    off = _active_skyhook_rms(hop, "tire_force", 0.0, 0.0)
    assert _active_skyhook_rms(hop, "tire_force", 0.0, 1500.0) < 0.97 * off
    assert _active_skyhook_rms(hop, "tire_force", 0.0, -1500.0, f"{flipped}:Flipped") > 1.1 * off


# -- the built-in controllers' laws --------------------------------------------------------------
@pytest.fixture(scope="module")
def description(rig):
    return Suspension(rig).description


def _measured(body_acc=0.0, wheel_acc=0.0, wheel_travel=0.0, body_vel=0.0, wheel_vel=0.0):
    return Measurements(body_acc, wheel_acc, wheel_travel, 0.0, 0.043, 67e5, (0.6, 0.6), body_vel, wheel_vel)


def _reset(name, description, **params):
    controller = load_controller(name, **params)
    controller.reset(description)
    return controller


def test_skyhook_groundhook_and_active_skyhook_are_their_closed_forms(description):
    """The semi-active laws' currents are the inverse map's for their closed-form force at the
    measured strut velocity, ``passive_share`` of the way to the passive current."""
    from hybridsusp_mj.damper import DamperMapParams, ParametricDamperMap

    dmap = ParametricDamperMap(DamperMapParams())
    i = description.transmission_ratio
    rng = np.random.default_rng(4)
    sky = _reset("skyhook", description, c_sky=5200.0, c_ground=730.0)
    ground = _reset("groundhook", description)
    blend = _reset("skyhook", description, c_sky=5200.0, c_ground=730.0, passive_share=0.25)
    active = _reset("active-skyhook", description)

    def currents(force, strut_vel):
        command = dmap.inverse(force, strut_vel)
        return float(command.i_c), float(command.i_r)

    for body_vel, wheel_vel, strut_vel in rng.standard_normal((50, 3)) * [0.3, 1.0, 0.3]:
        y = Measurements(0.0, 0.0, 0.0, strut_vel, 0.043, 67e5, (0.6, 0.6), body_vel, wheel_vel)
        cmd = sky.update(0.0, y)
        law = currents((5200.0 * body_vel - 730.0 * wheel_vel) / i, strut_vel)
        assert cmd.damper_currents == pytest.approx(law, rel=1e-12, abs=1e-12)
        assert cmd.actuator_reference is None and cmd.active_force is None and cmd.damper_force is None
        assert ground.update(0.0, y).damper_currents == pytest.approx(currents(-3000.0 * wheel_vel / i, strut_vel),
                                                                      rel=1e-12, abs=1e-12)
        passive = description.passive_current
        assert blend.update(0.0, y).damper_currents == pytest.approx(
            tuple(c + 0.25 * (passive - c) for c in law), rel=1e-12, abs=1e-12)
        y = _measured(body_vel=body_vel, wheel_vel=wheel_vel)
        assert active.update(0.0, y).active_force == pytest.approx((-6000.0 * body_vel + 1000.0 * wheel_vel) / i,
                                                                    rel=1e-14)
    assert _reset("passive", description).update(0.0, _measured(body_vel=1.0)) == Commands()


def test_actuator_skyhook_pulls_the_body_down_and_softens_the_spring_within_the_stroke(description):
    controller = _reset("actuator-skyhook", description)
    op, stroke, i = description.actuator_operating_point, description.actuator_stroke, description.transmission_ratio
    spring_rate = description.wheel_rate / i**2
    assert controller.update(0.0, _measured()).actuator_reference == op
    rising = controller.update(0.0, _measured(body_vel=0.01)).actuator_reference
    assert rising == pytest.approx(op - 6000.0 * 0.01 / (i * spring_rate), rel=1e-12) and rising < op
    bump = controller.update(0.0, _measured(wheel_travel=0.01)).actuator_reference
    assert bump == pytest.approx(op - 0.5 * i * 0.01, rel=1e-12)
    for travel in (-1.0, 1.0):
        reference = controller.update(0.0, _measured(wheel_travel=travel)).actuator_reference
        assert reference == pytest.approx(0.004 if travel > 0 else stroke - 0.004, abs=1e-15)


def test_hybrid_skyhook_attacks_at_once_and_releases_with_half_a_second(description):
    controller = _reset("hybrid-skyhook", description)
    hi = description.travel_limits[1]
    assert controller.update(0.0, _measured(wheel_travel=0.5 * hi, body_vel=0.1)).damper_force > 0
    assert controller.safety == 0.0  # below the 0.6 travel threshold
    controller.update(0.0, _measured(wheel_travel=0.95 * hi))
    assert controller.safety == pytest.approx((0.95 - 0.6) / 0.4, rel=1e-12)
    controller.update(0.0, _measured(wheel_travel=1.2 * hi))
    assert controller.safety == 1.0
    cmd = controller.update(0.0, _measured(body_vel=0.1, wheel_vel=-0.2))
    release = 1.0 - description.control_period / 0.5
    # In full safety: groundhook only, the actuator back at its operating point.
    w = release
    i = description.transmission_ratio
    assert cmd.damper_force == pytest.approx(((1 - w) * 2500.0 * 0.1 + w * 2500.0 * 0.2) / i, rel=1e-12)
    for _ in range(499):
        controller.update(0.0, _measured())
    assert controller.safety == pytest.approx(release**500, rel=1e-9)
    assert controller.safety == pytest.approx(math.exp(-1.0), rel=2e-3)
    # A large dynamic wheel load (here 80 % of the static one) is a safety demand as well.
    load = 0.8 * description.static_wheel_load / description.unsprung_mass
    controller.update(0.0, _measured(wheel_acc=-load))
    assert controller.safety == pytest.approx((0.8 - 0.5) / 0.5, rel=1e-9)
    state = controller.get_state()
    twin = _reset("hybrid-skyhook", description)
    twin.set_state(state)
    y = _measured(wheel_travel=0.01, body_vel=0.05)
    assert twin.update(0.0, y) == controller.update(0.0, y) and twin.get_state() == controller.get_state()


@pytest.mark.parametrize("name, field, measurement", [
    ("actuator-skyhook", "actuator_reference", "body_vel"),
    ("hybrid-skyhook", "actuator_reference", "wheel_travel"),
    ("active-skyhook", "active_force", "wheel_vel"),
    ("active-lqr", "active_force", "body_vel"),
    ("slow-active-lq", "actuator_reference", "wheel_travel"),
    ("hybrid-lq", "actuator_reference", "body_acc"),
    ("hybrid-adaptive", "actuator_reference", "wheel_acc"),
])
def test_a_non_finite_command_raises_naming_it(name, field, measurement, description):
    """(The semi-active laws command currents, whose non-finite values the run loop reports:
    tests/test_loop.py.)"""
    controller = _reset(name, description)
    with pytest.raises(ValueError, match=f"controller command {field} is nan"):
        controller.update(0.0, _measured(**{measurement: math.nan}))


def test_builtin_parameters_are_checked_at_reset(description):
    with pytest.raises(ValueError, match="margin must be a real number"):
        _reset("actuator-skyhook", description, margin="0.004")
    with pytest.raises(ValueError, match=r"HybridSkyhook.travel_threshold must lie in \[0, 1\), got 1.0"):
        _reset("hybrid-skyhook", description, travel_threshold=1.0)


@pytest.mark.parametrize("name", ["skyhook", "groundhook", "actuator-skyhook", "hybrid-skyhook", "active-skyhook",
                                  "active-lqr", "slow-active-lq", "hybrid-lq", "hybrid-adaptive"])
def test_every_declared_parameter_of_a_builtin_is_refused_outside_its_limits(name, description):
    """A negative gain (the wrong sign), a zero weight, NaN: refused when built, and at reset
    after a change; the defaults lie inside."""
    controller = _reset(name, description)
    limits = type(controller).limits
    assert limits and all(limits[k].contains(getattr(controller, k)) for k in limits)
    for field, limit in limits.items():
        outside = limit.low - 1.0 if not limit.low_open else limit.low
        for bad in (outside, math.nan):
            with pytest.raises(ValueError, match=f"{field} must lie in"):
                load_controller(name, **{field: bad})
        setattr(controller, field, outside)
        with pytest.raises(ValueError, match=f"{type(controller).__name__}.{field} must lie in"):
            controller.reset(description)
        setattr(controller, field, getattr(load_controller(name), field))


def test_only_exact_builtin_classes_run_compiled(description):
    class Softer(SkyhookDamper):
        pass

    kinds = [compiled_kind(_reset(name, description)) for name in
             ("passive", "skyhook", "actuator-skyhook", "hybrid-skyhook", "active-skyhook", "active-lqr",
              "slow-active-lq", "hybrid-lq", "hybrid-adaptive", "semi-active-lq")]
    assert len(set(kinds)) == len(kinds) and min(kinds) >= 0
    assert compiled_kind(Softer()) == -1 and compiled_kind(object()) == -1
    assert compiled_kind(HybridSkyhook()) >= 0 and len(BUILTIN_KINDS) == 11


_PLAIN_PYTHON = """
import json
from hybridsusp_mj.control import Measurements, load_controller
from tests.test_lqr import RIG
from hybridsusp_mj.estimation import KalmanEstimator
out = {}
for name, params in [("hybrid-skyhook", {}), ("active-lqr", {}), ("hybrid-lq", {}), ("hybrid-adaptive", {})]:
    c = load_controller(name, **params)
    c.reset(RIG)
    values = []
    for k in range(200):
        y = Measurements(0.3 * (k % 7 - 3), -2.0 * (k % 5 - 2), 0.0004 * k, 0.05 * (k % 3 - 1), 0.043, 6e6, (0.6, 0.6),
                         0.01, -0.02)
        cmd = c.update(0.001 * k, y)
        values.append([cmd.actuator_reference, cmd.damper_force, cmd.active_force])
    out[name] = [values, list(c.get_state())]
est = KalmanEstimator(RIG)
for k in range(200):
    est.update((0.3 * (k % 7 - 3), -2.0 * (k % 5 - 2), 0.0004 * k), (100.0, 0.001))
out["kalman"] = list(est.get_state())
print(json.dumps(out))
"""


def test_the_kernels_run_as_plain_python_with_numba_disabled():
    """``NUMBA_DISABLE_JIT=1`` runs the same source: the same commands, states and estimates."""
    results = []
    for disabled in ("0", "1"):
        env = {**os.environ, "NUMBA_DISABLE_JIT": disabled}
        done = subprocess.run([sys.executable, "-c", _PLAIN_PYTHON], env=env, capture_output=True, text=True,
                              check=True, cwd=os.path.dirname(os.path.dirname(__file__)))
        results.append(json.loads(done.stdout))
    assert results[0] == results[1]
    assert results[0]["hybrid-skyhook"][1][0] > 0.0  # the safety blend moved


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
