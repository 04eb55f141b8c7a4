"""FMI co-simulation: controllers given as FMUs (built here with pythonfmu3 for FMI 3.0 and
pythonfmu for FMI 2.0) drive the rig as the built-in controller with the same law does, and FMUs
that do not fit are refused in one line."""

import subprocess
import sys
import textwrap
import zipfile
from dataclasses import replace

import numpy as np
import pytest

from hybridsusp_mj.scenario import Scenario, run_scenario

SKYHOOK = {
    "3": """
        from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64


        class Skyhook(Fmi3Slave):
            def __init__(self, **kwargs):
                super().__init__(**kwargs)
                self.time = 0.0
                self.body_vel = self.wheel_vel = self.damper_force = 0.0
                self.c_sky, self.c_ground, self.transmission_ratio = 4000.0, 0.0, 1.0
                self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                               variability=Fmi3Variability.continuous))
                for name in ("body_vel", "wheel_vel"{extra_inputs},):
                    setattr(self, name, 0.0)
                    self.register_variable(Float64(name, causality=Fmi3Causality.input))
                for name in ("c_sky", "c_ground", "transmission_ratio"):
                    self.register_variable(Float64(name, causality=Fmi3Causality.parameter,
                                                   variability=Fmi3Variability.tunable))
                for name in ("damper_force"{extra_outputs},):
                    setattr(self, name, 0.0)
                    self.register_variable(Float64(name, causality=Fmi3Causality.output))

            def do_step(self, current_time, step_size):
                self.damper_force = ((self.c_sky * self.body_vel - self.c_ground * self.wheel_vel)
                                     / self.transmission_ratio)
                self.time = current_time + step_size
                return True
    """,
    "2": """
        from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


        class Skyhook(Fmi2Slave):
            def __init__(self, **kwargs):
                super().__init__(**kwargs)
                self.body_vel = self.wheel_vel = self.damper_force = 0.0
                self.c_sky, self.c_ground, self.transmission_ratio = 4000.0, 0.0, 1.0
                for name in ("body_vel", "wheel_vel"{extra_inputs},):
                    setattr(self, name, 0.0)
                    self.register_variable(Real(name, causality=Fmi2Causality.input))
                for name in ("c_sky", "c_ground", "transmission_ratio"):
                    self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                                variability=Fmi2Variability.tunable))
                for name in ("damper_force"{extra_outputs},):
                    setattr(self, name, 0.0)
                    # (exact: pythonfmu leaves a calculated output out of InitialUnknowns)
                    self.register_variable(Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.exact))

            def do_step(self, current_time, step_size):
                self.damper_force = ((self.c_sky * self.body_vel - self.c_ground * self.wheel_vel)
                                     / self.transmission_ratio)
                return True
    """,
}


def build_skyhook(folder, version="3", extra_inputs=(), extra_outputs=()):
    """A skyhook damper law as a co-simulation FMU (``Skyhook.fmu`` in ``folder``)."""
    folder.mkdir(exist_ok=True)
    extra = lambda names: "".join(f', "{n}"' for n in names)  # noqa: E731
    script = folder / f"skyhook_{folder.name}.py"  # a module name of its own: the builders import it
    script.write_text(textwrap.dedent(SKYHOOK[version]).replace("{extra_inputs}", extra(extra_inputs))
                      .replace("{extra_outputs}", extra(extra_outputs)))
    if version == "3":
        from pythonfmu3 import FmuBuilder
    else:
        from pythonfmu import FmuBuilder
    return FmuBuilder.build_FMU(script, dest=folder)


@pytest.mark.parametrize("version", ["3", "2"])
def test_a_skyhook_fmu_drives_the_rig_as_the_builtin_skyhook(tmp_path, version):
    from fmpy.validation import validate_fmu

    fmu = build_skyhook(tmp_path / f"fmi{version}", version)
    assert validate_fmu(str(fmu)) == []
    scenario = Scenario(scene="semi_active", road="iso:C:20:seed=2", duration=2.0, sensor_noise={"body_acc": 0.05})
    builtin = run_scenario(replace(scenario, controller="skyhook"), out_root=None)
    through_fmu = run_scenario(replace(scenario, controller=f"fmu:{fmu}"), out_root=None)
    for name in builtin.recording.signals:
        assert np.array_equal(through_fmu.recording[name], builtin.recording[name]), name
    assert through_fmu.metrics == builtin.metrics


def test_the_command_line_runs_an_fmu_controller(tmp_path):
    fmu = build_skyhook(tmp_path / "fmu")
    out = subprocess.run([sys.executable, "-m", "hybridsusp_mj.cli", "run", "semi_active", "--controller",
                          f"fmu:{fmu}", "--duration", "0.5", "--out", str(tmp_path / "res"), "--quiet"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "results written" in out.stdout


def test_fmus_that_do_not_fit_are_refused_in_one_line(tmp_path):
    from hybridsusp_mj.control import load_controller

    odd_input = build_skyhook(tmp_path / "a", extra_inputs=("road_preview",))
    with pytest.raises(ValueError, match=r"input\(s\) \['road_preview'\] are not measurements"):
        load_controller(f"fmu:{odd_input}")
    odd_output = build_skyhook(tmp_path / "b", extra_outputs=("spring_rate",))
    with pytest.raises(ValueError, match=r"output\(s\) \['spring_rate'\] are not commands"):
        load_controller(f"fmu:{odd_output}")
    half = build_skyhook(tmp_path / "c", extra_outputs=("damper_current_c",))
    with pytest.raises(ValueError, match="as the pair"):
        load_controller(f"fmu:{half}")
    with pytest.raises(ValueError, match="does not exist"):
        load_controller(f"fmu:{tmp_path / 'none.fmu'}")
    not_fmu = tmp_path / "x.fmu"
    with zipfile.ZipFile(not_fmu, "w") as z:
        z.writestr("readme.txt", "no model description")
    with pytest.raises(ValueError, match="is not an FMU"):
        load_controller(f"fmu:{not_fmu}")
    # a damper law on a configuration without a controlled damper: the suspension's own check
    out = subprocess.run([sys.executable, "-m", "hybridsusp_mj.cli", "run", "slow_active", "--controller",
                          f"fmu:{build_skyhook(tmp_path / 'd')}", "--duration", "0.1", "--out", str(tmp_path)],
                         capture_output=True, text=True)
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert "commands damper_force" in out.stderr


CONSTANT_CURRENTS = """
from hybridsusp_mj.control import Commands


class Constant:
    def reset(self, rig):
        pass

    def update(self, t, y):
        return Commands(damper_currents=(0.9, 0.4))
"""


def _simulate_rig_fmu(fmu, road_spec, duration, period, inputs=None):
    """FMPy's co-simulation of the rig FMU on a road given one step ahead (as the FMU takes it)."""
    import fmpy

    from hybridsusp_mj.roads import FadeIn, parse_road_spec
    from hybridsusp_mj.scenario import ROAD_FADE_IN

    t = np.arange(round(duration / period) + 1) * period
    road = FadeIn(parse_road_spec(road_spec), ROAD_FADE_IN)
    names = ["road_height", "road_velocity", *(inputs or {})]
    table = np.zeros(t.size, dtype=[("time", float)] + [(n, float) for n in names])
    table["time"] = t
    table["road_height"], table["road_velocity"] = road.displacement(t + period), road.velocity(t + period)
    for name, value in (inputs or {}).items():
        table[name] = value
    return fmpy.simulate_fmu(str(fmu), stop_time=duration, step_size=period, output_interval=period, input=table)


def _export(tmp_path, scene, **options):
    from hybridsusp_mj.fmi.export import export_rig_fmu

    fmu = export_rig_fmu(Scenario(scene=scene, **options), tmp_path / f"{scene}.fmu")
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu)) == []
    return fmu


def test_the_rig_fmu_at_the_physics_step_is_the_run(tmp_path):
    """Communication at every physics step: the ram is on the road at every step, as in the run;
    what is left is the Hermite curve's rounding at its end point (ulps)."""
    fmu = _export(tmp_path, "passive", control_period=0.0005)
    res = _simulate_rig_fmu(fmu, "iso:C:20:seed=2", 1.0, 0.0005)
    ref = run_scenario(Scenario(scene="passive", road="iso:C:20:seed=2", duration=1.0, control_period=0.0005),
                       out_root=None).recording
    n = ref.time.size
    np.testing.assert_allclose(res["time"][:n], ref.time, rtol=0, atol=1e-12)
    for name in ("body_acc", "wheel_acc", "wheel_travel", "strut_vel", "tire_force", "road", "damper_force"):
        scale = np.sqrt(np.mean(ref[name] ** 2))
        assert np.max(np.abs(res[name][:n] - ref[name])) <= 1e-9 * scale, name


def test_the_rig_fmu_matches_the_run_with_the_ram_interpolated_between_ticks(tmp_path):
    """At 1 ms communication the ram's middle physics step lies on the Hermite curve through the
    road's ends (the road's own spline differs by ~1e-12 m there): every signal within 1e-4 of
    its RMS."""
    (tmp_path / "constant.py").write_text(CONSTANT_CURRENTS)
    fmu = _export(tmp_path, "semi_active")
    res = _simulate_rig_fmu(fmu, "iso:C:20:seed=4", 2.0, 0.001, {"damper_current_c": 0.9, "damper_current_r": 0.4})
    ref = run_scenario(Scenario(scene="semi_active", road="iso:C:20:seed=4", duration=2.0,
                                controller=f"{tmp_path / 'constant.py'}:Constant"), out_root=None).recording
    n = ref.time.size
    assert np.array_equal(res["valve_current_c"][n // 2:n], ref["damper_current_c"][n // 2:])
    for name in ("body_acc", "wheel_acc", "wheel_travel", "strut_vel", "tire_force", "road", "damper_force"):
        scale = np.sqrt(np.mean(ref[name] ** 2))
        assert np.max(np.abs(res[name][:n] - ref[name])) <= 1e-4 * scale, name


def test_export_fmu_command_line(tmp_path):
    cli = [sys.executable, "-m", "hybridsusp_mj.cli", "export-fmu", "hybrid"]
    out = subprocess.run(cli + ["--out", str(tmp_path / "rig.fmu")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    import fmpy

    md = fmpy.read_model_description(str(tmp_path / "rig.fmu"))
    causality = {v.name: v.causality for v in md.modelVariables}
    assert {n for n, c in causality.items() if c == "input"} == {
        "damper_current_c", "damper_current_r", "actuator_reference", "active_force", "road_height", "road_velocity"}
    assert {"body_acc", "tire_force", "wheel_travel", "cylinder_pressure", "hydraulic_power"} <= set(causality)
    assert next(v.start for v in md.modelVariables if v.name == "configuration") == "hybrid"
    bad = subprocess.run(cli + ["--out", str(tmp_path / "rig.zip")], capture_output=True, text=True)
    assert bad.returncode == 2
    assert bad.stderr.strip() == f"hybridsusp: error: --out {tmp_path / 'rig.zip'} must end in .fmu"


def test_the_guide_examples_run(tmp_path, monkeypatch):
    """docs/gymnasium-fmi.md: its RL example (ten lines) and its FMI example, as written."""
    import re
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "gymnasium-fmi.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", page, flags=re.S)
    assert len(blocks) == 2 and len(blocks[0].strip().splitlines()) == 10
    monkeypatch.chdir(tmp_path)
    for code in blocks:
        exec(compile(code, "docs/gymnasium-fmi.md", "exec"), {})
    assert (tmp_path / "rig.fmu").is_file()


def test_the_rig_fmu_refuses_a_step_that_is_not_whole_control_periods(tmp_path, capfd):
    import fmpy
    from fmpy.fmi1 import FMICallException

    fmu = _export(tmp_path, "passive")
    with pytest.raises(FMICallException, match="fmi3DoStep"):
        fmpy.simulate_fmu(str(fmu), stop_time=0.01, step_size=0.0007, output_interval=0.0007)
    assert "steps are whole control periods (0.001 s)" in capfd.readouterr().out
