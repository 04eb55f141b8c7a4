"""Bad input on the command line: every case ends in exactly one line ``hybridsusp: error: ...``
on stderr and exit code 2, with no traceback; a controller's failure mid-run keeps the signals up
to it and the reason beside them; a signal stops a pooled command and every one of its workers."""

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hybridsusp_mj.cli import main

ENV = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))

CONTROLLERS = '''
import sys
import time
from hybridsusp_mj.control import Commands


class Base:
    def reset(self, rig):
        pass

    def update(self, t, y):
        return Commands()


class ResetTypeError(Base):
    def reset(self, rig):
        raise TypeError("bad reset")


class UpdateZeroDivision(Base):
    def update(self, t, y):
        return 1 / 0


class UpdateKeyErrorLate(Base):
    def update(self, t, y):
        if t >= 0.2:
            raise KeyError("k")
        return Commands()


class ReturnsNone(Base):
    def update(self, t, y):
        return None


class ReturnsDict(Base):
    def update(self, t, y):
        return {"damper_force": 1.0}


class ReturnsTuple(Base):
    def update(self, t, y):
        return (1.0, 2.0)


class NanLate(Base):
    def update(self, t, y):
        return Commands(damper_force=float("nan") if t >= 0.3 else 0.0)


class InfReference(Base):
    def update(self, t, y):
        return Commands(actuator_reference=float("inf"))


class StringForce(Base):
    def update(self, t, y):
        return Commands(damper_force="3")


class ExitInUpdate(Base):
    def update(self, t, y):
        sys.exit(3)


class ExitInReset(Base):
    def reset(self, rig):
        raise SystemExit(0)


class ActiveForce(Base):
    def update(self, t, y):
        return Commands(active_force=100.0)


class SeriesActuator(Base):
    def update(self, t, y):
        return Commands(actuator_reference=y.actuator_pos)


class DamperForce(Base):
    def update(self, t, y):
        return Commands(damper_force=100.0)


class DeclaresActive(Base):
    outputs = ("active_force",)


class HangUpdate(Base):
    def update(self, t, y):
        while True:
            pass


class SleepLate(Base):
    def update(self, t, y):
        if t >= 0.1:
            time.sleep(1000)
        return Commands()


class HangReset(Base):
    def reset(self, rig):
        while True:
            pass


class HangInit(Base):
    def __init__(self):
        while True:
            pass


class CatchesTheGuard(Base):
    def update(self, t, y):
        try:
            time.sleep(1000)
        except BaseException:
            pass
        return Commands()


class Own(BaseException):
    pass


class OwnBaseException(Base):
    def update(self, t, y):
        raise Own("own")


class GeneratorExitInUpdate(Base):
    def update(self, t, y):
        raise GeneratorExit("closed")


class KeyboardInterruptInUpdate(Base):
    def update(self, t, y):
        raise KeyboardInterrupt("not a Ctrl-C")


class KeyboardInterruptInReset(Base):
    def reset(self, rig):
        raise KeyboardInterrupt()


class OwnBaseExceptionInReset(Base):
    def reset(self, rig):
        raise Own("own")


class Slow(Base):
    def update(self, t, y):
        time.sleep(0.002)
        return Commands()


class WarnsThenRaises(Base):
    def update(self, t, y):
        import numpy
        numpy.float64(1.0) / numpy.float64(0.0)  # numpy's RuntimeWarning, then the error
        raise ValueError("after a warning")


class IgnoresTheGuard(Base):
    def update(self, t, y):
        while True:
            try:
                while True:
                    pass
            except BaseException:
                pass
'''

NOT_THE_RIG = '<mujoco><worldbody><body name="b"><freejoint/><geom size="0.1"/></body></worldbody></mujoco>\n'

FILES = {
    "ctl.py": CONTROLLERS,
    "ctl_syntax.py": "class C(\n",
    "ctl_import.py": "import not_a_module_xyz\nclass C: pass\n",
    "ctl_exit.py": "import sys\nsys.exit(1)\n",
    "ctl_hang_import.py": "while True:\n    pass\n",
    "toml_negative_gain.toml": 'configuration = "semi_active"\n[controller_params]\nc_sky = -1e6\n',
    "toml_scene_hybrid.toml": 'scene = "hybrid"\n',
    "toml_control_period_tiny.toml": "control_period = 1e-300\n",
    "toml_sensor_noise_huge.toml": "[sensor_noise]\nbody_acc = 1e308\n",
    "toml_diverges.toml": "control_period = 0.002\n[rig]\ntimestep = 0.002\ntire_stiffness = 1e8\nupright_mass = 1\n",
    "params_negative_gain.json": '{"semi_active": {"c_sky": -1e6}}\n',
    "params_nan_gain.json": '{"semi_active": {"c_sky": NaN}}\n',
    "front_nan.json": '{"road": "iso:C:20", "studies": {}, "points": [{"configuration": "passive", '
                      '"body_acc_wk_rms": NaN, "wheel_load_ratio_rms": 0.2}]}\n',
    "a_folder.png/notes.txt": "a folder named like a figure\n",
    "ctl_generator_exit.py": "raise GeneratorExit('at import')\n",
    "ctl_own_base.py": "class Own(BaseException):\n    pass\n\n\nraise Own('at import')\n",
    "not_the_rig.xml": NOT_THE_RIG,
    "toml_list.toml": "rig = [1, 2]\n",
    "toml_duration_string.toml": 'duration = "3"\n',
    "toml_rig_string.toml": '[rig]\nspring_rate = "abc"\n',
    "toml_rig_table.toml": "[rig]\nspring_rate = {a = 1}\n",
    "toml_rig_list.toml": "[rig]\nspring_rate = [1, 2]\n",
    "toml_hydraulics_number.toml": "[rig]\nhydraulics = 3\n",
    "toml_hydraulics_string_field.toml": '[rig.hydraulics]\nd_r = "x"\n',
    "toml_hydraulics_unknown_field.toml": "[rig.hydraulics]\nnope = 1.0\n",
    "toml_discard_beyond.toml": "duration = 0.5\ndiscard = 2.0\n",
    "toml_discard_at.toml": "duration = 0.5\ndiscard = 0.5\n",
    "toml_unknown_key.toml": "speed = 3\n",
    "params_list.json": "[1, 2]\n",
    "params_number.json": '{"hybrid": 3}\n',
    "params_unknown_configuration.json": '{"nonsense": {}}\n',
    "params_unknown_key.json": '{"hybrid": {"gain_xyz": 1}}\n',
    "params_controller_number.json": '{"hybrid": {"controller": 5}}\n',
    "params_unknown_controller.json": '{"hybrid": {"controller": "nope"}}\n',
    "params_broken.json": '{"hybrid": \n',
    "road_no_header.csv": "1,2\n3,4\n",
    "not_a_result/notes.txt": "not a result\n",
    "diverged.partial/DIVERGED.txt": "simulation diverged at t=0.6 s\n",
    "broken_metrics/metrics.json": '{"duration": \n',
    "tiny_result/metrics.json": '{"duration": 1.0}\n',
    "tiny_result/scenario.json": '{"scene": "passive", "road": "zero"}\n',
    "a_folder.html/notes.txt": "a folder named like a page\n",
}
BINARY_FILES = {"binary.toml": b"\x00\x01\xff\xfe", "binary.csv": b"\xff\xfe\x00\x01"}

RUN = ["--quiet", "run", "hybrid", "--duration", "0.5", "--out", "out"]
PASSIVE = ["--quiet", "run", "passive", "--duration", "0.5", "--out", "out"]
COMPARE = ["--quiet", "compare", "--duration", "0.5", "--executor", "serial", "--params"]

GUARDED = ["--controller-timeout", "0.5"] + RUN
SCENARIO = ["--quiet", "run", "passive", "--scenario"]
FRONT = ["--quiet", "front", "--out", "front", "--executor", "serial"]

CASES = {
    # wrong types from --set, TOML, JSON
    "set_string": (PASSIVE + ["--set", "spring_rate=abc"], "not a number"),
    "set_no_value": (PASSIVE + ["--set", "spring_rate"], "NAME=VALUE"),
    "set_group_as_number": (PASSIVE + ["--set", "hydraulics=3"], "hydraulics is a group"),
    "set_unknown": (PASSIVE + ["--set", "nope=3"], "unknown rig parameter"),
    "set_timestep_too_small": (PASSIVE + ["--set", "timestep=1e-7"], "timestep must lie in"),
    "set_timestep_too_large": (PASSIVE + ["--set", "timestep=0.01"], "timestep must lie in"),
    "toml_top_level_list": (SCENARIO + ["toml_list.toml"], "rig must be a dict"),
    "toml_duration_string": (SCENARIO + ["toml_duration_string.toml"], "duration"),
    "toml_rig_string": (SCENARIO + ["toml_rig_string.toml"], "spring_rate must be a number"),
    "toml_rig_table": (SCENARIO + ["toml_rig_table.toml"], "spring_rate must be a number"),
    "toml_rig_list": (SCENARIO + ["toml_rig_list.toml"], "spring_rate must be a number"),
    "toml_hydraulics_number": (SCENARIO + ["toml_hydraulics_number.toml"],
                               "hydraulics is a group"),
    "toml_hydraulics_string_field": (SCENARIO + ["toml_hydraulics_string_field.toml"],
                                     "hydraulics.d_r must be a number"),
    "toml_hydraulics_unknown_field": (["--quiet", "run", "passive", "--scenario",
                                       "toml_hydraulics_unknown_field.toml"], "hydraulics."),
    "toml_binary": (SCENARIO + ["binary.toml"], "binary.toml"),
    "toml_missing": (SCENARIO + ["missing.toml"], "does not exist"),
    "toml_unknown_key": (SCENARIO + ["toml_unknown_key.toml"], "unknown key"),
    "params_top_level_list": (COMPARE + ["params_list.json"], "expected a table"),
    "params_configuration_number": (COMPARE + ["params_number.json"], "hybrid must be a table"),
    "params_unknown_configuration": (COMPARE + ["params_unknown_configuration.json"],
                                     "unknown configuration 'nonsense'"),
    "params_unknown_key": (COMPARE + ["params_unknown_key.json"], "gain_xyz"),
    "params_controller_number": (COMPARE + ["params_controller_number.json"], "controller name"),
    "params_unknown_controller": (COMPARE + ["params_unknown_controller.json"], "unknown controller 'nope'"),
    "params_broken_json": (COMPARE + ["params_broken.json"], "params_broken.json"),
    "params_missing": (COMPARE + ["missing.json"], "missing.json"),
    # models and controller files
    "mjcf_not_the_rig": (["--quiet", "run", "not_the_rig.xml", "--duration", "0.1"], "lacks body 'chassis'"),
    "controller_syntax_error": (RUN + ["--controller", "ctl_syntax.py:C"], "syntax error"),
    "controller_missing_import": (RUN + ["--controller", "ctl_import.py:C"], "not_a_module_xyz"),
    "controller_module_exits": (RUN + ["--controller", "ctl_exit.py:C"], "SystemExit"),
    "controller_missing_class": (RUN + ["--controller", "ctl.py:Nope"], "defines no 'Nope'"),
    "controller_missing_file": (RUN + ["--controller", "nothing.py:C"], "does not exist"),
    "controller_unknown_name": (RUN + ["--controller", "nope"], "unknown controller"),
    # exceptions and bad returns of a controller
    "reset_type_error": (RUN + ["--controller", "ctl.py:ResetTypeError"],
                         "controller ResetTypeError raised TypeError in reset: bad reset"),
    "update_zero_division": (RUN + ["--controller", "ctl.py:UpdateZeroDivision"],
                             "raised ZeroDivisionError in update at t=0.0000 s"),
    "update_key_error_late": (RUN + ["--controller", "ctl.py:UpdateKeyErrorLate"],
                              "raised KeyError in update at t=0.2000 s"),
    "update_returns_none": (RUN + ["--controller", "ctl.py:ReturnsNone"], "returned NoneType None, not Commands"),
    "update_returns_dict": (RUN + ["--controller", "ctl.py:ReturnsDict"], "returned dict"),
    "update_returns_tuple": (RUN + ["--controller", "ctl.py:ReturnsTuple"], "returned tuple"),
    "update_nan_late": (RUN + ["--controller", "ctl.py:NanLate"], "damper_force is nan"),
    "update_inf_reference": (RUN + ["--controller", "ctl.py:InfReference"], "actuator_reference is inf"),
    "update_string_force": (RUN + ["--controller", "ctl.py:StringForce"], "raised TypeError in update"),
    "update_system_exit": (RUN + ["--controller", "ctl.py:ExitInUpdate"], "raised SystemExit in update"),
    "reset_system_exit": (RUN + ["--controller", "ctl.py:ExitInReset"], "raised SystemExit in reset"),
    # hung calls end at --controller-timeout; BaseException subclasses are the controller's errors
    "update_hangs": (GUARDED + ["--controller", "ctl.py:HangUpdate"],
                     "controller HangUpdate did not return from update at t=0.0000 s within 0.5 s"),
    "update_sleeps_late": (GUARDED + ["--controller", "ctl.py:SleepLate"],
                           "controller SleepLate did not return from update at t=0.1000 s within 0.5 s"),
    "update_catches_the_guard": (GUARDED + ["--controller", "ctl.py:CatchesTheGuard"],
                                 "CatchesTheGuard did not return from update"),
    "reset_hangs": (GUARDED + ["--controller", "ctl.py:HangReset"],
                    "controller HangReset did not return from reset within 0.5 s"),
    "constructor_hangs": (GUARDED + ["--controller", "ctl.py:HangInit"],
                          "ctl.py:HangInit did not return from construction within 0.5 s"),
    "import_hangs": (GUARDED + ["--controller", "ctl_hang_import.py:C"], "its import did not finish within 0.5 s"),
    "timeout_option_after_the_command": (RUN + ["--controller-timeout", "0.5", "--controller", "ctl.py:HangUpdate"],
                                         "within 0.5 s"),
    "timeout_zero": (RUN + ["--controller-timeout", "0"], "must be a finite number > 0"),
    "timeout_not_a_number": (["--controller-timeout", "soon"] + RUN, "is not a number"),
    "update_own_base_exception": (RUN + ["--controller", "ctl.py:OwnBaseException"],
                                  "controller OwnBaseException raised Own in update at t=0.0000 s: own"),
    "update_generator_exit": (RUN + ["--controller", "ctl.py:GeneratorExitInUpdate"],
                              "raised GeneratorExit in update at t=0.0000 s: closed"),
    "update_keyboard_interrupt": (RUN + ["--controller", "ctl.py:KeyboardInterruptInUpdate"],
                                  "raised KeyboardInterrupt in update at t=0.0000 s: not a Ctrl-C"),
    "reset_keyboard_interrupt": (RUN + ["--controller", "ctl.py:KeyboardInterruptInReset"],
                                 "controller KeyboardInterruptInReset raised KeyboardInterrupt in reset"),
    "reset_own_base_exception": (RUN + ["--controller", "ctl.py:OwnBaseExceptionInReset"], "raised Own in reset: own"),
    "module_generator_exit": (RUN + ["--controller", "ctl_generator_exit.py:C"], "GeneratorExit: at import"),
    "module_own_base_exception": (RUN + ["--controller", "ctl_own_base.py:C"], "Own: at import"),
    # silently wrong input: a gain of the wrong sign, an ignored setting, a scene in two places
    "params_negative_gain": (COMPARE + ["params_negative_gain.json"], "SkyhookDamper.c_sky must lie in [0, inf)"),
    "params_nan_gain": (COMPARE + ["params_nan_gain.json"], "SkyhookDamper.c_sky must lie in [0, inf), got nan"),
    "toml_negative_gain": (SCENARIO + ["toml_negative_gain.toml", "--out", "out"],
                           "SkyhookDamper.c_sky must lie in [0, inf), got -1000000.0"),
    "front_negative_range": (FRONT + ["semi_active", "--range", "c_sky=-1e7:-1e6"],
                             "leaves SkyhookDamper's c_sky limits [0, inf)"),
    "front_range_past_a_threshold": (FRONT + ["hybrid", "--range", "travel_threshold=0.5:1.5"],
                                     "travel_threshold limits [0, 1)"),
    "set_strut_damping_ignored": (PASSIVE + ["--set", "strut_damping=1e30"], "strut_damping"),
    "toml_scene_conflicts": (SCENARIO + ["toml_scene_hybrid.toml", "--out", "out"],
                             "has scene 'hybrid', the command line 'passive'"),
    "bounds_fronts_nan": (["bounds", "--fronts", "front_nan.json"], "point 0 (passive): body_acc_wk_rms is nan"),
    "bounds_plot_in_no_folder": (["bounds", "--plot", "no/such/folder/b.png"],
                                 "the folder no/such/folder does not exist"),
    "bounds_plot_is_a_folder": (["bounds", "--plot", "a_folder.png"], "a_folder.png is a folder"),
    "bounds_plot_not_png": (["bounds", "--plot", "b.svg"], "must end in .png"),
    # one line, not MuJoCo's and numpy's warnings first: physical ranges checked before simulating
    "set_chassis_mass_huge": (PASSIVE + ["--set", "chassis_mass=1e30"], "chassis_mass must lie in 10..10000"),
    "set_tire_stiffness_huge": (PASSIVE + ["--set", "tire_stiffness=1e30"], "tire_stiffness must lie in"),
    "set_spring_rate_tiny": (PASSIVE + ["--set", "spring_rate=1e-30"], "spring_rate must lie in"),
    "control_period_tiny": (SCENARIO + ["toml_control_period_tiny.toml", "--out", "out"],
                            "control_period must lie in 1e-05..0.1 s, got 1e-300"),
    "sensor_noise_huge": (SCENARIO + ["toml_sensor_noise_huge.toml", "--out", "out"],
                          "sensor_noise['body_acc'] must lie in 0..100"),
    "update_warns_then_raises": (RUN + ["--controller", "ctl.py:WarnsThenRaises"],
                                 "raised ValueError in update at t=0.0000 s: after a warning"),
    "diverged_run": (SCENARIO + ["toml_diverges.toml", "--duration", "0.5", "--out", "out"],
                     "hybridsusp: error: simulation diverged: t="),
    "bench_quiet_after_it": (["bench", "--quiet", "--soak-hours", "-1"], "must lie in 0..24"),
    "bench_quiet_before_it": (["--quiet", "bench", "--soak-hours", "x"], "not a number"),
    # commands the configuration has no hardware for
    "active_force_in_passive": (PASSIVE + ["--controller", "ctl.py:ActiveForce"],
                                "active_force, which the passive configuration does not have"),
    "series_actuator_in_semi_active": (PASSIVE + ["--configuration", "semi_active", "--controller",
                                                  "ctl.py:SeriesActuator"], "actuator_reference"),
    "damper_in_slow_active": (PASSIVE + ["--configuration", "slow_active", "--controller", "ctl.py:DamperForce"],
                              "damper_force needs the controlled damper"),
    "declared_active_in_hybrid": (RUN + ["--controller", "ctl.py:DeclaresActive"], "active_force"),
    "active_lqr_in_semi_active": (PASSIVE + ["--configuration", "semi_active", "--controller", "active-lqr"],
                                  "controller active-lqr commands active_force"),
    "skyhook_in_passive": (PASSIVE + ["--controller", "skyhook"], "controller skyhook commands damper_currents"),
    "hybrid_skyhook_in_fully_active": (PASSIVE + ["--configuration", "fully_active", "--controller",
                                                  "hybrid-skyhook"], "actuator_reference, damper_force"),
    "unknown_configuration": (PASSIVE + ["--configuration", "sporty"], "unknown configuration 'sporty'"),
    # runaways and unresolvable roads
    "duration_1e12_samples": (["--quiet", "run", "passive", "--duration", "1e9"], "the limit is 20000000 steps"),
    "road_speed_1e12_samples": (["--quiet", "run", "passive", "--road", "bump:height=0.05,length=0.5,speed=1e-9"],
                                "the limit is 20000000 steps"),
    "iso_road_too_long": (["--quiet", "run", "passive", "--road", "iso:C:20:duration=1e9", "--duration", "1"],
                          "spline knots"),
    "noise_road_too_long": (["--quiet", "run", "passive", "--road", "noise:0.01:50:duration=1e9", "--duration", "1"],
                            "spline knots"),
    "sine_above_resolution": (PASSIVE + ["--road", "sine:0.01:400"], "resolves up to 200 Hz"),
    "sweep_above_resolution": (PASSIVE + ["--road", "sweep:1:600:2"], "resolves up to 200 Hz"),
    "noise_above_resolution": (PASSIVE + ["--road", "noise:0.01:600"], "resolves up to 200 Hz"),
    "sine_above_resolution_of_coarse_step": (PASSIVE + ["--road", "sine:0.01:150", "--set", "timestep=0.001"],
                                             "resolves up to 100 Hz"),
    "csv_device": (PASSIVE + ["--road", "csv:/dev/zero"], "not a regular file"),
    "csv_binary": (PASSIVE + ["--road", "csv:binary.csv"], "not UTF-8"),
    "csv_no_header": (PASSIVE + ["--road", "csv:road_no_header.csv"], "header"),
    "discard_beyond_duration": (SCENARIO + ["toml_discard_beyond.toml", "--out", "out"],
                                "discard 2 s leaves nothing"),
    "discard_at_duration": (SCENARIO + ["toml_discard_at.toml", "--out", "out"],
                            "discard 0.5 s leaves nothing"),
    "kinematics_one_point": (["kinematics", "--points", "1"], "must lie in 2..10001"),
    "kinematics_huge_points": (["kinematics", "--points", "100000000"], "must lie in 2..10001"),
    "kinematics_points_not_a_number": (["kinematics", "--points", "many"], "not a whole number"),
    "negative_soak_hours": (["bench", "--soak-hours", "-1"], "must lie in 0..24"),
    "soak_hours_not_a_number": (["bench", "--soak-hours", "x"], "not a number"),
    "negative_duration": (["run", "passive", "--duration", "-1"], "must be a finite number > 0"),
    "quiet_after_command_with_bad_road": (["run", "passive", "--quiet", "--road", "iso:Q:20"], "iso:Q:20"),
    "unknown_executor": (["--quiet", "compare", "--duration", "0.5", "--executor", "gpu"], "unknown executor"),
    "unknown_option": (["run", "passive", "--bogus"],
                       "error: hybridsusp run: unrecognized arguments: --bogus (see hybridsusp run --help)"),
    # report: what it reads and where it writes
    "bounds_fronts_missing": (["bounds", "--fronts", "no_such_front.json"],
                              "--fronts no_such_front.json: cannot read it"),
    "bounds_fronts_not_json": (["bounds", "--fronts", "ctl.py"], "--fronts ctl.py: not JSON"),
    "bounds_fronts_not_a_front": (["bounds", "--fronts", "tiny_result/metrics.json"],
                                  "not a front.json of hybridsusp front"),
    "report_missing_folder": (["report", "no_such_folder"], "no_such_folder does not exist"),
    "report_of_a_file": (["report", "ctl.py"], "is not a folder"),
    "report_not_a_result": (["report", "not_a_result"], "is not a result folder: no metrics.json"),
    "report_diverged_run": (["report", "diverged.partial"], "holds a diverged run (DIVERGED.txt)"),
    "report_broken_metrics": (["report", "broken_metrics"], "metrics.json: cannot read it as JSON"),
    "report_out_not_html": (["report", "tiny_result", "--out", "page.txt"], "must end in .html"),
    "report_out_under_a_file": (["report", "tiny_result", "--out", "ctl.py/page.html"], "cannot write the report"),
    "report_out_is_a_folder": (["report", "tiny_result", "--out", "a_folder.html"], "cannot write the report"),
    "report_negative_video_limit": (["report", "tiny_result", "--video-limit", "-1"], "must be a finite number > 0"),
    # Pareto fronts
    "front_unknown_configuration": (FRONT + ["sporty"], "unknown configuration 'sporty'"),
    "front_unknown_controller": (FRONT + ["hybrid", "--controller", "nope"], "unknown controller 'nope'"),
    "front_controller_the_configuration_lacks": (FRONT + ["semi_active:active-lqr"],
                                                 "controller active-lqr commands active_force"),
    "front_empty_range": (FRONT + ["hybrid", "--range", "c_sky=5:5"], "the range is empty"),
    "front_non_finite_range": (FRONT + ["hybrid", "--range", "c_sky=0:inf"], "the range is not finite"),
    "front_nan_range": (FRONT + ["hybrid", "--range", "c_sky=nan:1"], "the range is not finite"),
    "front_range_of_no_parameter": (FRONT + ["hybrid", "--range", "gain_xyz=0:1"], "no searched parameter"),
    "front_storage_cannot_be_opened": (FRONT + ["hybrid", "--storage", "sqlite:////no/such/folder/front.db"],
                                       "cannot be opened"),
    "front_storage_unknown_kind": (FRONT + ["hybrid", "--storage", "nosuchdb://host/db"], "cannot be opened"),
    "front_budget_zero": (FRONT + ["hybrid", "--budget", "0"], "must be > 0"),
    "front_road_not_random": (FRONT + ["hybrid", "--road", "step:0.05"], "is not random"),
    "front_one_sample": (FRONT + ["hybrid", "--samples", "1"], "at least 2 road samples"),
    "front_road_repeats_within_a_sample": (FRONT + ["hybrid", "--road", "noise:0.01:20:duration=5"],
                                           "repeats after 5 s"),
    "front_controller_with_several": (FRONT + ["hybrid", "semi_active", "--controller", "skyhook"],
                                      "--controller goes with one configuration"),
}


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bad_input")
    for name, text in FILES.items():
        (folder / name).parent.mkdir(exist_ok=True)
        (folder / name).write_text(text)
    for name, data in BINARY_FILES.items():
        (folder / name).write_bytes(data)
    return folder


def _run_cli(argv, cwd: Path) -> tuple[int, str, str]:
    """``main(argv)`` in this process, from ``cwd``: exit code (SystemExit counts), stdout, stderr."""
    err, out = io.StringIO(), io.StringIO()
    here = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                code = main(list(argv))
            except SystemExit as exc:  # argparse's exit
                code = exc.code
    finally:
        os.chdir(here)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("case", CASES)
def test_bad_input_is_one_line_error_with_exit_2(workdir, case):
    argv, expected = CASES[case]
    code, _, err = _run_cli(argv, workdir)
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err, err
    assert code == 2, (code, err)
    assert len(lines) == 1, lines
    assert lines[0].startswith("hybridsusp: error: "), lines[0]
    assert expected in lines[0], lines[0]
    assert not (workdir / "MUJOCO_LOG.TXT").exists()


def test_controller_error_mid_run_keeps_the_signals_up_to_it_and_the_reason(workdir):
    code, _, err = _run_cli(RUN + ["--out", "late", "--controller", "ctl.py:UpdateKeyErrorLate"], workdir)
    assert code == 2
    (folder,) = (workdir / "late").iterdir()
    assert folder.name.endswith(".partial")
    assert str(folder.name) in err
    reason = (folder / "ERROR.txt").read_text()
    assert "raised KeyError in update at t=0.2000 s" in reason
    with np.load(folder / "signals.npz") as signals:
        time_ = signals["time"]
        assert np.all(np.isfinite(signals["body_acc"]))
    # every control tick up to the failing one, whose measurements are recorded (1 ms period)
    assert time_.size == 201 and time_[-1] == pytest.approx(0.2)


def test_non_finite_command_mid_run_keeps_the_signals_up_to_it(workdir):
    code, _, err = _run_cli(RUN + ["--out", "nan", "--controller", "ctl.py:NanLate"], workdir)
    assert code == 2
    (folder,) = (workdir / "nan").iterdir()
    assert "damper_force is nan" in (folder / "ERROR.txt").read_text()
    with np.load(folder / "signals.npz") as signals:
        assert signals["time"][-1] == pytest.approx(0.3)


def test_commands_the_configuration_lacks_of_a_builtin_are_refused_before_any_folder(workdir):
    code, _, _ = _run_cli(PASSIVE + ["--out", "lqr", "--configuration", "semi_active", "--controller", "active-lqr"],
                          workdir)
    assert code == 2 and not (workdir / "lqr").exists()


def test_valid_declared_outputs_run(workdir):
    code, out, err = _run_cli(["--quiet", "run", "fully_active", "--duration", "0.3", "--out", "ok", "--json",
                               "--controller", "ctl.py:DeclaresActive"], workdir)
    assert code == 0, err
    assert "body_acc_rms" in json.loads(out)


def test_pothole_run_metrics_cover_the_event(workdir):
    """The pothole starts at 0.5 s, right after the fade-in: the default discard of an event road
    is the fade-in, so the metrics report the lift-off and the peak travel the signals show."""
    code, out, err = _run_cli(["--quiet", "run", "passive", "--road", "pothole:depth=0.05,width=0.5,speed=8",
                               "--json", "--out", "pothole"], workdir)
    assert code == 0, err
    metrics = json.loads(out)
    (folder,) = (workdir / "pothole").iterdir()
    with np.load(folder / "signals.npz") as signals:
        time_, tire, travel = signals["time"], signals["tire_force"], signals["wheel_travel"]
    lifted = tire <= 0.0
    assert lifted.any() and time_[lifted].min() >= 0.5  # the tire leaves the plate in the event
    window = time_ >= time_[0] + 0.5 - 0.5 * np.diff(time_).mean()  # the metrics' window after 0.5 s
    assert metrics["lift_off_share"] == pytest.approx(lifted[window].mean(), rel=1e-12)
    assert metrics["lift_off_share"] > 0
    assert metrics["deflection_peak"] == pytest.approx(np.abs(travel[window]).max(), rel=1e-6)
    assert metrics["deflection_peak"] > 0.05


def _children(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def _alive_in_group(group: int) -> list[int]:
    alive = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == group and fields[0] != "Z":
                alive.append(int(entry.name))
    return alive


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("command, signum", [
    # long enough (minutes) that the signal always comes while the pool works
    (["compare", "--duration", "60", "--out", "compare"], signal.SIGTERM),
    (["compare", "--duration", "60", "--out", "compare"], signal.SIGINT),
    (["tune", "hybrid", "--duration", "60", "--budget", "40"], signal.SIGTERM),
    (["front", "hybrid", "--duration", "60", "--budget", "40"], signal.SIGINT),
])
def test_signal_during_a_pooled_command_ends_every_worker(tmp_path, command, signum):
    proc = subprocess.Popen(
        [sys.executable, "-m", "hybridsusp_mj.cli", "--quiet", *command, "--executor", "processes:2"],
        cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while len(_children(proc.pid)) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert len(_children(proc.pid)) >= 2, "the pool never started"
        time.sleep(2.0)
        proc.send_signal(signum)  # to the command only: it must stop its own workers
        _, err = proc.communicate(timeout=15)
        deadline = time.monotonic() + 10
        while _alive_in_group(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert _alive_in_group(proc.pid) == []
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode != 0
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("hybridsusp: error: "), err
    assert "Traceback" not in err
    assert not (tmp_path / "compare" / "comparison.json").exists()
    # what finished is kept, marked partial, and the line says where
    partial = tmp_path / {"compare": "compare/comparison.partial.json", "tune": "results/tune/hybrid.partial.json",
                          "front": "results/front/front.partial.json"}[command[0]]
    assert partial.exists() and "marked partial" in lines[0] and str(partial.name) in lines[0], err
    kept = json.loads(partial.read_text())
    assert kept.get("comparison", kept.get("tuning", kept.get("front"))) == "partial"


def _cli_process(argv, cwd: Path, **popen) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hybridsusp_mj.cli", *argv], cwd=cwd, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen)


def _one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in err and len(lines) == 1 and lines[0].startswith("hybridsusp: error: "), err
    return lines[0]


def test_a_controller_that_catches_the_guard_and_keeps_running_ends_the_process(workdir):
    proc = _cli_process(GUARDED + ["--out", "ignores", "--controller", "ctl.py:IgnoresTheGuard"], workdir)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2
    assert "IgnoresTheGuard did not return from update within 0.5 s" in _one_error_line(err)


def test_a_hung_controller_in_a_pool_worker_is_one_line(workdir):
    (workdir / "sleeps.json").write_text(json.dumps({"hybrid": {"controller": "ctl.py:SleepLate"}}))
    proc = _cli_process(["--quiet", "--controller-timeout", "0.5", "compare", "--duration", "0.3", "--road",
                         "iso:C:20", "--no-frequency", "--executor", "processes:1", "--params", "sleeps.json",
                         "--out", "sleeps"], workdir)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 2
    assert "controller SleepLate did not return from update at t=0.1000 s within 0.5 s" in _one_error_line(err)


@pytest.mark.parametrize("signum, cause, code", [(signal.SIGINT, "interrupted (Ctrl-C)", 130),
                                                 (signal.SIGTERM, "terminated (SIGTERM)", 128 + signal.SIGTERM)])
def test_a_real_signal_during_a_python_controller_still_stops_the_run(workdir, signum, cause, code):
    """The guard's alarms and the controller's own KeyboardInterrupt aside, Ctrl-C and SIGTERM
    stop a run as they stop any other (the controller sleeps in every update)."""
    proc = _cli_process(["--quiet", "run", "hybrid", "--duration", "60", "--out", f"slow{signum}", "--controller",
                         "ctl.py:Slow"], workdir)
    deadline = time.monotonic() + 120
    while not list((workdir / f"slow{signum}").glob("*")) and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code
    assert cause in _one_error_line(err)


def test_mujoco_log_is_off_in_a_command_and_on_again_after(tmp_path, capfd, monkeypatch):
    """MuJoCo's own warning (printed by the C library on fd 1 or 2, appended to MUJOCO_LOG.TXT)
    is silent inside the command line's scope; the same warning outside it prints, so the check
    can fail. The warning is still counted in MjData.warning, where the health checks read it."""
    import mujoco

    from hybridsusp_mj.cli_errors import quiet_mujoco_log

    monkeypatch.chdir(tmp_path)
    model = mujoco.MjModel.from_xml_string(NOT_THE_RIG)

    def bad_qpos() -> int:
        data = mujoco.MjData(model)
        data.qpos[0] = np.nan
        mujoco.mj_checkPos(model, data)
        return data.warning[mujoco.mjtWarning.mjWARN_BADQPOS].number

    with quiet_mujoco_log():
        assert bad_qpos() == 1
    out, err = capfd.readouterr()
    assert "WARNING" not in out + err and not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert bad_qpos() == 1
    out, err = capfd.readouterr()
    assert "WARNING" in out + err


def test_a_diverged_run_in_a_process_is_one_line_and_leaves_no_mujoco_log(workdir):
    proc = _cli_process(SCENARIO + ["toml_diverges.toml", "--duration", "0.5", "--out", "diverged_proc"], workdir)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and out == ""
    assert _one_error_line(err).startswith("hybridsusp: error: simulation diverged: t=")
    assert not (workdir / "MUJOCO_LOG.TXT").exists()


def test_bench_help_names_every_figure_and_option():
    proc = subprocess.run([sys.executable, "-m", "hybridsusp_mj.cli", "bench", "--help"], env=ENV,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    for word in ("bare_step_us", "render_fps", "sweep", "front", "soak", "--full", "--json", "--soak-hours",
                 "--no-render", "--quiet", "--controller-timeout"):
        assert word in proc.stdout, word
