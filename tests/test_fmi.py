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
                self.damper_force = (self.c_sky * self.body_vel - self.c_ground * self.wheel_vel) / self.transmission_ratio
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
                self.damper_force = (self.c_sky * self.body_vel - self.c_ground * self.wheel_vel) / self.transmission_ratio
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
