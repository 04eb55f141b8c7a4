"""The models and scenes are found from a plain wheel install, outside the source tree."""

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_wheel_install_loads_every_scene(tmp_path):
    # Build from a clean copy so that no stale build/ folder of the work tree leaks in.
    source = tmp_path / "source"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".*", "build", "results", "*.egg-info", "__pycache__"))
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(wheels), str(source)],
        check=True,
    )
    (wheel,) = wheels.glob("hybridsusp_mj-*.whl")
    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(site), str(wheel)],
        check=True,
    )
    script = textwrap.dedent(
        """
        import hybridsusp_mj, sys
        from hybridsusp_mj.resources import list_scenes, scene_path
        from hybridsusp_mj.rig import build_rig
        assert hybridsusp_mj.__file__.startswith(sys.argv[1]), hybridsusp_mj.__file__
        scenes = list_scenes()
        for scene in scenes:
            build_rig(xml=scene_path(scene)).make_data()
        import importlib.util
        assert importlib.util.find_spec("controllers") is None, "no top-level 'controllers'"
        print(len(scenes))
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", script, str(site)],
        cwd=tmp_path,
        env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"},
        check=True,
        capture_output=True,
        text=True,
    )
    assert int(out.stdout.strip()) >= 6
    assert not (site / "controllers").exists()
