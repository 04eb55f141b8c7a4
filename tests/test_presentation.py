"""What people look at: the live panel's axes, render quality, number formatting and what the
commands print."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from hybridsusp_mj.recording import Recording
from hybridsusp_mj.render import QUALITY, LivePanel, VideoSettings, prepare_model
from hybridsusp_mj.terminal import headline_metrics, significant

ENV = dict(os.environ, MUJOCO_GL="egl")


def cli(*args: str, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hybridsusp_mj.cli", *args], cwd=cwd, env=ENV,
                          capture_output=True, text=True, timeout=300, check=False)


def panel_recording(t: np.ndarray, body_acc: np.ndarray, tire_force: np.ndarray, actuator_pos: np.ndarray):
    return Recording(time=t, signals={"body_acc": body_acc, "tire_force": tire_force, "actuator_pos": actuator_pos})


def test_live_panel_axes_follow_a_pothole_and_show_a_flat_signal_flat(rig):
    panel = LivePanel(rig, 300, 300)
    t = np.arange(0.0, 1.0, 0.001)
    static = rig.static.tire_force
    spike = 8.0 * np.exp(-(((t - 0.5) / 0.01) ** 2))  # the pothole's 8 m/s^2
    x0 = rig.params.actuator_operating_point
    panel.add(panel_recording(t, spike, static + 1e3 * spike, np.full_like(t, x0) + 1e-8 * t))
    image = panel.draw(float(t[-1]))
    assert image.shape == (300, 300, 3)
    acc, force, stroke = (ax.get_ylim() for ax in panel.axes)
    assert acc[0] <= 0.0 and acc[1] >= 8.0, acc
    assert force[1] >= (static + 8e3) * 1e-3, force
    # a flat actuator (1e-5 mm wiggle) gets at least the channel's smallest span around it
    assert stroke[1] - stroke[0] >= 2.0 and stroke[0] < x0 * 1e3 < stroke[1], stroke
    assert not panel.axes[2].yaxis.get_major_formatter().get_useOffset()


def test_live_panel_redraws_its_axes_only_when_a_signal_leaves_them(rig):
    panel = LivePanel(rig, 200, 200)
    t = np.arange(0.0, 2.0, 0.001)
    quiet = panel_recording(t, 0.5 * np.sin(10 * t), np.full_like(t, rig.static.tire_force),
                            np.full_like(t, rig.params.actuator_operating_point))
    panel.add(quiet)
    start = panel.redraws
    for now in np.linspace(1.0, 2.0, 30):
        panel.draw(float(now))
    assert panel.redraws - start <= 1
    panel.add(panel_recording(t + 2.0, 20.0 * np.sin(10 * t), quiet["tire_force"], quiet["actuator_pos"]))
    panel.draw(4.0)
    assert panel.axes[0].get_ylim()[1] >= 20.0 * np.max(np.sin(10 * t[t >= 0.0]))


def test_high_quality_sets_a_large_shadow_map_and_antialiasing_and_the_buffer_fits_the_video(rig):
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(rig_scene()))
    assert model.vis.quality.shadowsize <= 1024 and model.vis.quality.offsamples == 0, "CPU-friendly scene"
    prepare_model(model, VideoSettings(width=1280, height=720, quality="high"))
    assert (model.vis.global_.offwidth, model.vis.global_.offheight) == (1280, 720)
    assert model.vis.quality.shadowsize == QUALITY["high"]["shadowsize"] > 1024
    assert model.vis.quality.offsamples == QUALITY["high"]["offsamples"] > 0
    with pytest.raises(ValueError, match="quality"):
        VideoSettings(quality="ultra")


def rig_scene():
    from hybridsusp_mj.resources import scene_path

    return scene_path("hybrid")


@pytest.mark.parametrize("value,text", [(0.45, "0.45"), (0.000123456, "0.000123"), (1.2345, "1.23"),
                                        (12345.6, "12346"), (None, "-"), (-0.0045, "-0.0045")])
def test_small_numbers_keep_their_significant_digits(value, text):
    assert significant(value) == text


def test_headline_metrics_name_every_figure_with_its_unit():
    text = headline_metrics({"body_acc_wk_rms": 1.234, "wheel_load_ratio_rms": 0.1834, "lift_off_share": 0.0,
                             "deflection_rms": 0.0106, "active_mean_power": 0.45})
    assert "a_w" in text and "1.23 m/s^2" in text
    assert "18.3 % static" in text and "10.6 mm" in text and "0.45 W" in text


def test_scenes_lists_one_line_per_scene_with_configuration_controller_and_description(tmp_path):
    from hybridsusp_mj.resources import list_scenes

    proc = cli("scenes", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1 + len(list_scenes())
    row = next(line for line in lines if line.startswith("semi_active"))
    assert "skyhook" in row and "inverse damper map" in row


def test_run_prints_headline_metrics_and_its_folder(tmp_path):
    proc = cli("run", "passive", "--duration", "1.5", "--out", str(tmp_path / "r"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    for label in ("a_w", "body acc RMS", "dyn. wheel load RMS", "dynamic travel RMS", "travel mean offset",
                  "wheel lift-off"):
        assert label in proc.stdout, label
    (folder,) = (tmp_path / "r").iterdir()
    assert str(folder) in proc.stdout
    # a run shorter than twice the 1 s settling time keeps its second half, and says so
    analysed, discarded = map(float, re.search(r"([\d.]+) s analysed \(after ([\d.]+) s of start-up\)",
                                               proc.stdout).groups())
    assert analysed == pytest.approx(json.loads((folder / "metrics.json").read_text())["duration"], rel=1e-3)
    assert discarded == pytest.approx(0.75, abs=2e-3) and analysed + discarded == pytest.approx(1.5, abs=2e-3)


def test_validate_damper_prints_its_key_figures_and_writes_every_number(tmp_path):
    proc = cli("validate", "damper", "--out", str(tmp_path / "v"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    folder = tmp_path / "v" / "damper"
    numbers = json.loads((folder / "validation.json").read_text())
    force = numbers["force_at_0p5_mps_N"]
    assert f"rebound {force['rebound_hard_0A']:.0f} N at 0 A" in proc.stdout
    for text in ("T_el", "T_mech", "passivity violations", "tabulated vs parametric", str(folder)):
        assert text in proc.stdout, text
    assert "validate damper:" in proc.stderr, "what it is doing, also off a terminal"
    assert {p.name for p in folder.glob("*.png")} >= {"damper_force_velocity.png", "damper_surface.png",
                                                      "damper_step_response.png"}


def test_kinematics_plot_says_where_it_went(tmp_path):
    plot = tmp_path / "k.png"
    proc = cli("kinematics", "--points", "5", "--plot", str(plot), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert f"kinematics plot written to {plot}" in proc.stdout
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_compare_help_names_the_roads_it_adds(tmp_path):
    from hybridsusp_mj.analysis.compare import DEFAULT_ROADS, FREQUENCY_ROAD

    proc = cli("compare", "--help", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    text = " ".join(proc.stdout.split())
    for road in (*DEFAULT_ROADS, FREQUENCY_ROAD):
        assert road in text, road
    assert f"20 s on the broadband road {FREQUENCY_ROAD}" in text


def test_tune_writes_a_result_that_compare_reads_as_it_is(tmp_path):
    proc = cli("tune", "semi_active", "--duration", "2", "--budget", "2", "--executor", "serial",
               "--out", str(tmp_path / "tune"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    path = tmp_path / "tune" / "semi_active.json"
    assert str(path) in proc.stdout
    assert "margin" in proc.stdout and "passive" in proc.stdout
    saved = json.loads(path.read_text())
    assert saved["semi_active"]["controller"] == "skyhook"
    assert {k: v for k, v in saved["semi_active"].items() if k != "controller"} == saved["_tune"]["params"]
