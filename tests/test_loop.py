"""The one run loop: what runs inside the kernel and what is handed to Python, and the loop's
own properties - a split, resumed, streamed or stepped run repeats the uninterrupted run bit for
bit, rows are taken every control period from a run's start, errors stop it where they happen
with the rows recorded so far."""

import math

import numpy as np
import pytest

from hybridsusp_mj.control import Commands
from hybridsusp_mj.damper import ParametricDamperMap, TabulatedDamperMap
from hybridsusp_mj.scenario import Scenario
from hybridsusp_mj.simulator import NpyChunkSink, SimulationDiverged

NOISE = {"body_acc": 0.05, "wheel_acc": 0.3, "wheel_travel": 2e-4, "strut_vel": 0.01,
         "actuator_pos": 1e-4, "cylinder_pressure": 2e4}
CONFIGURATIONS = ["passive", "semi_active", "slow_active", "hybrid", "fully_active"]


def _assert_same(a, b):
    assert np.array_equal(a.time, b.time)
    assert list(a.signals) == list(b.signals)
    for key in a.signals:
        assert np.array_equal(a[key], b[key], equal_nan=True), key


def _leaves(state, path=""):
    """(path, value) of every number in a nested state (dicts, tuples, lists)."""
    if isinstance(state, dict):
        for key in sorted(state, key=str):
            yield from _leaves(state[key], f"{path}/{key}")
    elif isinstance(state, (tuple, list)):
        for k, value in enumerate(state):
            yield from _leaves(value, f"{path}[{k}]")
    else:
        yield path, state


def _assert_same_states(a, b):
    assert a.step_count == b.step_count
    assert np.array_equal(a.data.qpos, b.data.qpos)
    assert np.array_equal(a.data.qvel, b.data.qvel)
    x, y = list(_leaves(a.suspension.get_state())), list(_leaves(b.suspension.get_state()))
    assert [p for p, _ in x] == [p for p, _ in y]
    for (path, u), (_, v) in zip(x, y):
        assert u == v or (math.isnan(u) and math.isnan(v)), path


@pytest.mark.parametrize("configuration", CONFIGURATIONS)
@pytest.mark.parametrize("estimator", ["kalman", "integrator"])
def test_every_configuration_runs_inside_the_kernel(configuration, estimator):
    sim = Scenario(scene="hybrid", configuration=configuration, estimator=estimator).make_simulator()
    assert sim.python_parts() == []
    recording = sim.run(0.2)
    assert recording.time.size == 200
    assert all(np.isfinite(v).all() for v in recording.signals.values())


@pytest.mark.parametrize("scene, controller", [("fully_active", "active-lqr"), ("hybrid", "hybrid-lq"),
                                               ("semi_active", "groundhook"), ("slow_active", "actuator-skyhook")])
def test_built_in_controllers_run_inside_the_kernel(scene, controller):
    sim = Scenario(scene=scene, controller=controller, road="iso:C:2").make_simulator()
    assert sim.python_parts() == []
    recording = sim.run(0.3)
    assert all(np.isfinite(v).all() for v in recording.signals.values())


def test_a_tabulated_damper_map_runs_inside_the_kernel_close_to_the_map_it_samples():
    table = TabulatedDamperMap.sample(ParametricDamperMap(), np.geomspace(0.005, 1.5, 30), np.linspace(0.0, 1.6, 9))
    scenario = Scenario(scene="hybrid", road="iso:D:3:seed=4", configuration="semi_active")
    parametric = scenario.make_simulator().run(1.0)
    sim = scenario.make_simulator()
    sim.suspension.damper.map = table
    assert sim.python_parts() == []
    tabulated = sim.run(1.0)
    assert not np.array_equal(tabulated["damper_force"], parametric["damper_force"])  # the table acted
    rms = float(np.sqrt(np.mean(parametric["damper_force"] ** 2)))
    assert np.sqrt(np.mean((tabulated["damper_force"] - parametric["damper_force"]) ** 2)) < 0.02 * rms


def test_what_runs_in_python_is_said():
    servo = Scenario(configuration="hybrid", actuator_mode="servo").make_simulator()
    assert servo.python_parts() == ["the signal source Suspension.servo_signals"]  # its constraint force
    ledger = Scenario(configuration="hybrid").make_simulator()
    ledger.start_energy_ledger()
    assert "the energy ledger" in ledger.python_parts()


class _PythonSkyhook:
    """A plug-in controller (called from Python at every tick) with the built-in skyhook's law."""

    def reset(self, rig):
        from hybridsusp_mj.control import load_controller

        self.inner = load_controller("skyhook")
        self.inner.reset(rig)

    def update(self, t, y):
        cmd = self.inner.update(t, y)
        return Commands(damper_force=cmd.damper_force, damper_currents=cmd.damper_currents)


def test_a_python_controller_at_its_stage_of_the_step_gives_the_built_in_trajectory():
    built_in = Scenario(scene="semi_active", road="iso:D:3:seed=4", controller="skyhook").make_simulator()
    plugin = Scenario(scene="semi_active", road="iso:D:3:seed=4").make_simulator()
    plugin.suspension.controller = _PythonSkyhook()
    plugin.suspension.controller.reset(plugin.suspension.description)
    assert plugin.python_parts() == ["the controller _PythonSkyhook"]
    _assert_same(built_in.run(1.0), plugin.run(1.0))


def test_resumed_split_and_stepped_runs_repeat_the_uninterrupted_run():
    scenario = Scenario(scene="hybrid", road="iso:D:4:seed=2", configuration="hybrid", sensor_noise=NOISE)
    reference_sim = scenario.make_simulator()
    reference = reference_sim.run(2.0)
    sim = scenario.make_simulator()
    first = sim.run(0.7)
    checkpoint = sim.get_checkpoint()
    resumed = scenario.make_simulator()
    resumed.set_checkpoint(checkpoint)
    second = resumed.run(1.3)
    for key in reference.signals:
        assert np.array_equal(reference[key], np.concatenate([first[key], second[key]])), key
    stepped = scenario.make_simulator()
    for _ in range(4000):
        stepped.step()
    _assert_same_states(reference_sim, stepped)


def test_rows_are_taken_every_control_period_from_a_runs_start():
    sim = Scenario(scene="hybrid", road="iso:C:2", configuration="hybrid").make_simulator()
    h = sim.timestep
    for duration, rows in ((0.0005, 1), (0.2995, 300), (0.3, 300)):
        start = sim.time
        recording = sim.run(duration)
        assert recording.time.size == rows
        assert recording.time[0] == pytest.approx(start, abs=1e-12)
        assert np.allclose(np.diff(recording.time), sim.control_period)
    assert sim.step_count == round((0.0005 + 0.2995 + 0.3) / h)


def test_a_streamed_run_writes_the_rows_of_an_in_memory_run(tmp_path):
    scenario = Scenario(scene="hybrid", road="iso:C:2", configuration="hybrid")
    sink = NpyChunkSink(tmp_path / "chunks", chunk_rows=300)
    assert scenario.make_simulator().run(1.0, sink=sink).time.size == 0
    assert len(sink.files()) == 4
    _assert_same(scenario.make_simulator().run(1.0), sink.load())


def test_divergence_stops_the_run_with_the_rows_so_far():
    sim = Scenario(scene="hybrid", road="iso:C:2", configuration="hybrid").make_simulator()
    sim.run(0.3)
    sim.data.qvel[sim.model.joint("actuator").dofadr[0]] = 1e3  # a rod shot out of the cylinder
    with pytest.raises(SimulationDiverged) as info:
        sim.run(0.5)
    assert info.value.time < 0.31 and info.value.recording.time.size >= 1
    assert sim.last_recording is info.value.recording


def test_a_non_finite_command_of_a_python_controller_stops_the_run_in_a_consistent_state(tmp_path):
    plugin = tmp_path / "bad.py"
    plugin.write_text(
        "from hybridsusp_mj.control import Commands\n"
        "class Bad:\n"
        "    def reset(self, rig): pass\n"
        "    def update(self, t, y):\n"
        "        return Commands(damper_currents=(float('nan'), 0.0)) if t > 0.1 else Commands()\n"
    )
    scenario = Scenario(configuration="semi_active", controller=f"{plugin}:Bad", road="iso:C:1")
    sim = scenario.make_simulator()
    with pytest.raises(ValueError, match="finite"):
        sim.run(0.5)
    assert sim.step_count == 200  # stopped in the step of the first tick past 0.1 s (time sums h)
    checkpoint_free = sim.suspension.get_state()
    assert all(math.isfinite(v) for _, v in _leaves(checkpoint_free["damper"]))


def test_a_control_tick_runs_after_the_suspensions_own_at_every_tick():
    sim = Scenario(scene="semi_active", road="iso:C:1").make_simulator()
    seen = []
    sim.control_tick = lambda t, s: seen.append((t, s.suspension.damper.get_state()[:2]))
    assert sim.python_parts() == ["the control tick"]
    sim.run(0.1)
    assert len(seen) == 100
    assert np.allclose(np.diff([t for t, _ in seen]), sim.control_period)
    # it sees the currents the skyhook has just commanded at this tick
    assert len({currents for _, currents in seen}) > 10


@pytest.mark.parametrize("actuator_mode", ["hydraulic", "servo"])
def test_recorded_body_acceleration_is_the_mean_over_the_period_the_velocity_change_says(actuator_mode):
    """A row's body acceleration is the body's mean acceleration since the last row: times the
    period, it is the change of the body's velocity between rows (a single accelerometer sample
    is not: MuJoCo's implicit damping and the series actuator's command steps at the control
    rate make it differ, and sampling folds the latter onto low frequencies)."""
    sim = Scenario(scene="hybrid", road="iso:C:20:seed=2", actuator_mode=actuator_mode,
                   control_period=0.002).make_simulator()
    # the body's velocity sensor (the IMU site's world velocity, as of the last mj_step1 like every sensor in a row)
    address = int(sim.model.sensor_adr[sim.model.sensor("body_vel").id]) + 2
    sim.signal_sources.append(lambda: {"heave_vel": float(sim.data.sensordata[address])})
    recording = sim.run(0.4)
    period = recording.time[1] - recording.time[0]
    assert period == pytest.approx(0.002)
    change = np.diff(recording["heave_vel"]) / period
    mean = recording["body_acc"][1:]
    # the first row's velocity is mj_forward's of the start state, later ones the last mj_step1's,
    # one step behind: the first period has one step less
    change[0] = (recording["heave_vel"][1] - recording["heave_vel"][0]) / (period - sim.timestep)
    assert np.max(np.abs(mean - change)) < 1e-9 * np.max(np.abs(change)) + 1e-9
