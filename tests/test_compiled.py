"""The compiled backend against the Python backend: whole runs bit for bit, for every
configuration it takes, with noise, either estimator, Python and built-in controllers; resumed
and streamed runs; the same errors; and what stays on the Python backend."""

import math

import numpy as np
import pytest

from hybridsusp_mj.scenario import Scenario
from hybridsusp_mj.simulator import NpyChunkSink, SimulationDiverged

NOISE = {"body_acc": 0.05, "wheel_acc": 0.3, "wheel_travel": 2e-4, "strut_vel": 0.01,
         "actuator_pos": 1e-4, "cylinder_pressure": 2e4}


def _assert_same(a, b):
    assert np.array_equal(a.time, b.time)
    assert list(a.signals) == list(b.signals)
    for key in a.signals:
        assert np.array_equal(a[key], b[key], equal_nan=True), key


def _both(scenario, duration, **run):
    python = scenario.make_simulator(backend="python")
    compiled = scenario.make_simulator(backend="compiled")
    a = python.run(duration, **run)
    b = compiled.run(duration, **run)
    return python, compiled, a, b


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


def _assert_same_states(python, compiled):
    assert python.step_count == compiled.step_count
    assert np.array_equal(python.data.qpos, compiled.data.qpos)
    assert np.array_equal(python.data.qvel, compiled.data.qvel)
    a = list(_leaves(python.controller.get_state()))
    b = list(_leaves(compiled.controller.get_state()))
    assert [p for p, _ in a] == [p for p, _ in b]
    for (path, x), (_, y) in zip(a, b):
        assert x == y or (math.isnan(x) and math.isnan(y)), path


@pytest.mark.parametrize("configuration", ["passive", "semi_active", "slow_active", "hybrid", "fully_active"])
def test_every_configuration_runs_bit_identical_to_the_python_backend(configuration):
    scenario = Scenario(scene="hybrid", road="iso:D:3:seed=4", configuration=configuration)
    python, compiled, a, b = _both(scenario, 1.5)
    assert isinstance(compiled.compiled_plan(), object) and not isinstance(compiled.compiled_plan(), str)
    _assert_same(a, b)
    _assert_same_states(python, compiled)


@pytest.mark.parametrize("estimator", ["kalman", "integrator"])
def test_noise_and_estimators_are_bit_identical(estimator):
    scenario = Scenario(scene="hybrid", road="bump:height=0.04,duration=0.3,start=0.4", configuration="hybrid", estimator=estimator,
                        sensor_noise=NOISE, noise_seed=11)
    python, compiled, a, b = _both(scenario, 1.2)
    _assert_same(a, b)
    _assert_same_states(python, compiled)


def test_true_states_and_controller_parameters_are_bit_identical():
    scenario = Scenario(scene="hybrid", road="iso:E:2", configuration="hybrid",
                        controller_params={"c_sky": 9000.0, "c_ground_comfort": 800.0, "travel_threshold": 0.3})
    python, compiled, a, b = _both(scenario, 1.0)
    _assert_same(a, b)
    assert python.controller.controller.safety == compiled.controller.controller.safety > 0.0


@pytest.mark.parametrize("controller, configuration, params", [
    ("active-lqr", "fully_active", {"weighting": "wk"}),
    ("hybrid-lqr", "hybrid", {}),
    ("groundhook", "semi_active", {}),
])
def test_the_lqr_and_groundhook_built_ins_run_inside_the_compiled_loop(controller, configuration, params):
    scenario = Scenario(scene="hybrid", road="iso:C:2", configuration=configuration, controller=controller,
                        controller_params=params)
    python, compiled, a, b = _both(scenario, 1.0)
    assert compiled.compiled_plan().controller_kind >= 0
    _assert_same(a, b)
    _assert_same_states(python, compiled)


def test_a_python_controller_is_called_from_the_compiled_loop(tmp_path):
    plugin = tmp_path / "softer.py"
    plugin.write_text(
        "from hybridsusp_mj.controllers.builtin import ActiveLQR\n"
        "class SofterLQR(ActiveLQR):\n"
        "    def update(self, t, y):\n"
        "        return super().update(t, y)\n"
    )
    scenario = Scenario(scene="hybrid", road="iso:C:2", configuration="fully_active", controller=f"{plugin}:SofterLQR")
    _, compiled, a, b = _both(scenario, 1.0)
    assert compiled.compiled_plan().controller_kind == -1
    _assert_same(a, b)


def test_resumed_and_split_compiled_runs_repeat_the_python_run():
    scenario = Scenario(scene="hybrid", road="iso:D:4:seed=2", configuration="hybrid", sensor_noise=NOISE)
    reference = scenario.make_simulator(backend="python").run(2.0)
    sim = scenario.make_simulator(backend="compiled")
    first = sim.run(0.7)
    checkpoint = sim.get_checkpoint()
    resumed = scenario.make_simulator(backend="compiled")
    resumed.set_checkpoint(checkpoint)
    second = resumed.run(1.3)
    for key in reference.signals:
        assert np.array_equal(reference[key], np.concatenate([first[key], second[key]])), key
    # and a compiled run carries on a Python-backend run
    mixed = scenario.make_simulator(backend="python")
    mixed.run(0.7)
    mixed.backend = "compiled"
    tail = mixed.run(1.3)
    _assert_same(second, tail)


def test_a_run_not_on_the_control_grid_records_like_the_python_backend():
    scenario = Scenario(scene="hybrid", road="iso:C:2", configuration="hybrid")
    python = scenario.make_simulator(backend="python")
    compiled = scenario.make_simulator(backend="compiled")
    for duration in (0.0005, 0.2995, 0.3):
        _assert_same(python.run(duration), compiled.run(duration))
    assert python.step_count == compiled.step_count


def test_streamed_compiled_run_writes_the_python_chunks(tmp_path):
    scenario = Scenario(scene="hybrid", road="iso:C:2", configuration="hybrid")
    sinks = []
    for backend in ("python", "compiled"):
        sink = NpyChunkSink(tmp_path / backend, chunk_rows=300)
        assert scenario.make_simulator(backend=backend).run(1.0, sink=sink).time.size == 0
        sinks.append(sink)
    assert [p.name for p in sinks[0].files()] == [p.name for p in sinks[1].files()]
    _assert_same(sinks[0].load(), sinks[1].load())


def test_divergence_raises_the_python_backend_error_with_its_partial_recording():
    scenario = Scenario(scene="hybrid", road="iso:C:2", configuration="hybrid")
    errors = []
    for backend in ("python", "compiled"):
        sim = scenario.make_simulator(backend=backend)
        sim.run(0.3)
        sim.data.qvel[sim.model.joint("actuator").dofadr[0]] = 1e3  # a rod shot out of the cylinder
        with pytest.raises(SimulationDiverged) as info:
            sim.run(0.5)
        errors.append(info.value)
    assert str(errors[0]) == str(errors[1])
    assert errors[0].element == errors[1].element
    _assert_same(errors[0].recording, errors[1].recording)


def test_what_stays_on_the_python_backend_is_said():
    servo = Scenario(configuration="hybrid", actuator_mode="servo").make_simulator()
    assert "servo" in servo.compiled_plan()
    with pytest.raises(ValueError, match="backend 'compiled' cannot run this simulator: .*servo"):
        Scenario(configuration="hybrid", actuator_mode="servo").make_simulator(backend="compiled").run(0.01)
    ledger = Scenario(configuration="hybrid").make_simulator()
    ledger.start_energy_ledger()
    assert "energy ledger" in ledger.compiled_plan()
    assert "python" in Scenario().make_simulator(backend="python").compiled_plan()
    with pytest.raises(ValueError, match="backend must be one of"):
        Scenario().make_simulator(backend="gpu")


def test_a_non_finite_command_of_a_python_controller_is_refused_as_in_python(tmp_path):
    plugin = tmp_path / "bad.py"
    plugin.write_text(
        "from hybridsusp_mj.control import Commands\n"
        "class Bad:\n"
        "    def reset(self, rig): pass\n"
        "    def update(self, t, y):\n"
        "        return Commands(damper_currents=(float('nan'), 0.0)) if t > 0.1 else Commands()\n"
    )
    scenario = Scenario(configuration="semi_active", controller=f"{plugin}:Bad", road="iso:C:1")
    messages, sims = [], []
    for backend in ("python", "compiled"):
        sim = scenario.make_simulator(backend=backend)
        with pytest.raises(ValueError) as info:
            sim.run(0.5)
        messages.append(str(info.value))
        sims.append(sim)
    assert messages[0] == messages[1] and "finite" in messages[0]
    _assert_same_states(*sims)  # the Python objects hold the state where the run stopped
