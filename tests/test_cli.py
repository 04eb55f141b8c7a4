"""The ``hybridsusp`` command line, run as a subprocess like a user would."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hybridsusp_mj.scenario import Scenario, run_scenario

ENV = dict(os.environ, MUJOCO_GL="egl")


def cli(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hybridsusp_mj.cli", *args],
        cwd=cwd,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def decode_video(path: Path) -> np.ndarray:
    """Frames (n, h, w, 3) of an MP4, through ``mediapy.read_video`` with imageio-ffmpeg's binary.

    mediapy 1.2.7's reader passes ``-vsync``, an option that the FFmpeg 9 bundled with
    imageio-ffmpeg 0.8 no longer has (an environment incompatibility, not this package's: the
    package only writes videos). In that case decode with imageio-ffmpeg's own reader.
    """
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    try:
        return np.asarray(mediapy.read_video(str(path)))
    except RuntimeError as exc:
        if "vsync" not in str(exc):
            raise
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(height, width, 3) for f in reader]
    return np.stack(frames)


def test_help_mentions_demo(tmp_path):
    proc = cli("--help", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "demo" in proc.stdout


def test_roads_lists_every_kind_with_its_keys(tmp_path):
    from hybridsusp_mj.roads import ROAD_KINDS

    proc = cli("roads", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    for name, kind in ROAD_KINDS.items():
        assert f"  {name} " in proc.stdout
        assert kind.grammar() in proc.stdout


def test_kinematics_json(tmp_path):
    proc = cli("kinematics", "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    keys = ("wheel_travel_m", "transmission_ratio", "wheel_rate_N_per_m", "strut_length_m", "camber_deg")
    assert set(keys) <= set(data)
    lengths = {len(data[k]) for k in keys}
    assert len(lengths) == 1 and lengths.pop() > 2
    travel = np.array(data["wheel_travel_m"])
    assert np.all(np.diff(travel) > 0)
    ratio_at_zero = float(np.interp(0.0, travel, data["transmission_ratio"]))
    assert 0.6 <= ratio_at_zero <= 0.7
    for k in keys:
        assert np.all(np.isfinite(data[k])), k


def test_run_writes_complete_result_folder(tmp_path):
    out = tmp_path / "results"
    proc = cli("run", "passive", "--duration", "1", "--out", str(out), "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads(proc.stdout)
    assert metrics and all(isinstance(v, float) for v in metrics.values())
    assert "body_acc_rms" in metrics

    folders = list(out.iterdir())
    assert not [f for f in folders if f.name.endswith(".partial")]
    (folder,) = folders
    for name in ("metrics.json", "signals.csv", "signals.npz", "scenario.json", "time_histories.png"):
        assert (folder / name).is_file(), name
        assert (folder / name).stat().st_size > 0, name
    assert json.loads((folder / "metrics.json").read_text()) == metrics

    table = np.genfromtxt(folder / "signals.csv", delimiter=",", names=True)
    for column in ("time", "body_acc", "tire_force"):
        assert column in table.dtype.names
    assert len(table) > 100 and np.all(np.isfinite(table["body_acc"]))
    assert table["time"][-1] == pytest.approx(1.0, abs=2e-3)
    npz = np.load(folder / "signals.npz")
    np.testing.assert_allclose(table["tire_force"], npz["tire_force"], rtol=1e-8)

    # The scenario as run is re-runnable and reproduces the metrics.
    scenario = Scenario(**json.loads((folder / "scenario.json").read_text()))
    assert scenario.scene == "passive" and scenario.duration == 1.0
    again = run_scenario(scenario, out_root=None)
    assert again.metrics == pytest.approx(metrics, rel=1e-12, abs=1e-15)


def test_demo_prints_comparison(tmp_path):
    out = tmp_path / "results"
    proc = cli("demo", "--duration", "1", "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    header = [line for line in proc.stdout.splitlines() if line.startswith("metric")]
    assert header and "hybrid" in header[0] and "passive" in header[0]
    assert "body acc RMS" in proc.stdout
    names = sorted(p.name for p in out.iterdir())
    assert any(n.startswith("hybrid-") for n in names) and any(n.startswith("passive-") for n in names)
    assert not [n for n in names if n.endswith(".partial")]
    assert list(out.glob("demo-*.png"))


@pytest.mark.parametrize("speed,frames", [(None, 10), ("0.5", 20)])
def test_render_video(tmp_path, speed, frames):
    video = tmp_path / "out" / "v.mp4"
    args = ["render", "passive", "--out", str(video), "--duration", "0.5", "--fps", "20"]
    args += ["--width", "320", "--height", "240"]
    if speed is not None:
        args += ["--speed", speed]
    proc = cli(*args, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    decoded = decode_video(video)
    assert decoded.shape == (frames, 240, 320, 3)
    assert decoded.std() > 1.0, "blank frames"


# -- user mistakes: exit 2, one line on stderr ---------------------------------------------------
BROKEN_XML = "<mujoco><worldbody><body>\n"

ERROR_CASES = {
    "unknown_scene": ["run", "no_such_scene", "--duration", "1"],
    "malformed_scene_file": ["run", "broken.xml", "--duration", "1"],
    "missing_scene_file": ["run", "missing/nothing.xml", "--duration", "1"],
    "unknown_road_class": ["run", "passive", "--road", "iso:Q:20", "--duration", "1"],
    "negative_duration": ["run", "passive", "--duration", "-1"],
    "non_number_duration": ["run", "passive", "--duration", "abc"],
    "unknown_camera": ["render", "passive", "--out", "v.mp4", "--duration", "0.2", "--camera", "nope"],
    "not_mp4": ["render", "passive", "--out", "x.avi", "--duration", "0.2"],
    "view_unknown_scene": ["view", "no_such_scene"],
    "view_unknown_camera": ["view", "passive", "--camera", "nope"],
    "view_unknown_controller": ["view", "hybrid", "--controller", "no_such_controller"],
    "view_zero_speed": ["view", "hybrid", "--speed", "0"],
    "view_negative_speed": ["view", "hybrid", "--speed", "-2"],
    "view_nan_speed": ["view", "hybrid", "--speed", "nan"],
    "view_non_number_speed": ["view", "hybrid", "--speed", "fast"],
}


@pytest.fixture(scope="module")
def error_runs(tmp_path_factory):
    """All error cases, started at once (each is dominated by interpreter start-up)."""
    cwd = tmp_path_factory.mktemp("cli_errors")
    (cwd / "broken.xml").write_text(BROKEN_XML)
    procs = {
        name: subprocess.Popen(
            [sys.executable, "-m", "hybridsusp_mj.cli", *args],
            cwd=cwd,
            env=ENV,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name, args in ERROR_CASES.items()
    }
    results = {}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        results[name] = (proc.returncode, out, err)
    results["_cwd"] = cwd
    return results


@pytest.mark.parametrize("case", ERROR_CASES)
def test_user_mistake_exits_2_with_one_line(error_runs, case):
    code, out, err = error_runs[case]
    assert "Traceback" not in err, err
    assert code == 2, (code, err)
    lines = err.splitlines()
    if lines and lines[0].startswith("usage:"):
        # argparse's own form: usage lines, then "prog: error: ..." as the last line.
        assert lines[-1].startswith("hybridsusp") and ": error:" in lines[-1], err
    else:
        assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}: {err!r}"
        assert lines[0].startswith("hybridsusp:"), err
    if case == "not_mp4":
        assert ".mp4" in err
    if case == "unknown_camera":
        assert "nope" in err and "corner" in err
        assert not (error_runs["_cwd"] / "v.mp4").exists()
    if case == "view_unknown_camera":
        assert "nope" in err and "corner" in err
    if case == "view_unknown_controller":
        assert "no_such_controller" in err and "skyhook" in err
    if case.startswith("view_") and case.endswith("_speed"):
        assert "--speed" in err
    if case == "unknown_road_class":
        assert "Q" in err
    if case.startswith(("unknown_scene", "view_unknown_scene")):
        assert "no_such_scene" in err


def test_malformed_scene_file_names_the_xml_problem(error_runs):
    """A malformed MJCF file: the one line says it is an XML problem."""
    code, out, err = error_runs["malformed_scene_file"]
    assert code == 2 and "Traceback" not in err
    assert err.startswith("hybridsusp: error:") and "XML" in err



def test_unusable_gl_backend_is_one_line_not_a_traceback(tmp_path):
    """MuJoCo loads MUJOCO_GL at import; a backend it cannot load is a clear user error."""
    env = dict(os.environ, MUJOCO_GL="no-such-backend")
    proc = subprocess.run(
        [sys.executable, "-m", "hybridsusp_mj.cli", "scenes"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "MUJOCO_GL=no-such-backend" in lines[0]


def test_run_with_video_puts_a_decodable_clip_with_panel_in_the_result_folder(tmp_path):
    proc = cli("--quiet", "run", "passive", "--duration", "0.5", "--video", "--panel",
               "--camera", "wheel", "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (folder,) = (tmp_path / "out").iterdir()
    frames = decode_video(folder / "video.mp4")
    # 30 fps over 0.5 s; the panel (as wide as the video is high) sits right of the 640x480 view.
    assert frames.shape == (15, 480, 640 + 480, 3)
    assert (folder / "metrics.json").exists()


def test_statics_reports_the_operating_point_and_an_up_to_date_model_file(tmp_path):
    proc = cli("statics", "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["cylinder_pressure"] == pytest.approx(67e5)
    assert out["model_file"].endswith("hybrid_corner.xml")
    assert out["stale"] == [] and out["written"] == []
    proc = cli("statics", "--write", "--bogus", cwd=tmp_path)
    assert proc.returncode == 2 and "unrecognized arguments: --bogus" in proc.stderr
