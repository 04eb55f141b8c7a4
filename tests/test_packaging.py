"""Packaging: the models and scenes are found from a plain wheel install outside the source tree,
an editable install maps the top-level folders into the package, and building (a wheel, an sdist,
an editable install) leaves the source tree as it was."""

import re
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import textwrap
from pathlib import Path

import pytest
from conftest import NOT_WATCHED, tree_listing

pytestmark = pytest.mark.slow  # builds wheels and sdists and installs them: tens of seconds each

ROOT = Path(__file__).resolve().parents[1]

CHECK_SCENES = textwrap.dedent(
    """
    import hybridsusp_mj, hybridsusp_mj.controllers.builtin, sys
    from pathlib import Path
    from hybridsusp_mj.resources import list_scenes, scene_path
    from hybridsusp_mj.rig import build_rig
    for module in (hybridsusp_mj, hybridsusp_mj.controllers.builtin):
        assert Path(module.__file__).is_relative_to(sys.argv[1]), module.__file__
    scenes = list_scenes()
    for scene in scenes:
        build_rig(xml=scene_path(scene)).make_data()
    import importlib.util
    assert importlib.util.find_spec("controllers") is None, "no top-level 'controllers'"
    print(len(scenes))
    """
)
"""Run with the install's site folder first on the path and the place the package must come from
as argument: imports the package, its remapped controllers, builds every scene."""


def source_copy(tmp_path: Path) -> Path:
    """The source tree as a user has it after a clone: without what builds and runs generate."""
    source = tmp_path / "source"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".git", ".venv", "build", "dist", "results",
                                                                "*.egg-info", *NOT_WATCHED))
    return source


def test_tree_listing_sees_a_new_file_anywhere_but_not_in_caches_or_virtual_environments(tmp_path):
    (tmp_path / "docs").mkdir()
    before = tree_listing(tmp_path)
    (tmp_path / "docs" / "new.png").write_bytes(b"")
    (tmp_path / "__pycache__").mkdir()
    (tmp_path / "__pycache__" / "kernel.nbi").write_bytes(b"")
    (tmp_path / "env").mkdir()
    (tmp_path / "env" / "pyvenv.cfg").write_text("")
    assert tree_listing(tmp_path) - before == {"docs/new.png"}


@pytest.mark.slow
def test_wheel_install_loads_every_scene(tmp_path):
    source = source_copy(tmp_path)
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
    out = subprocess.run(
        [sys.executable, "-c", CHECK_SCENES, str(site)],
        cwd=tmp_path,
        env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"},
        check=True,
        capture_output=True,
        text=True,
    )
    assert int(out.stdout.strip()) >= 6
    assert not (site / "controllers").exists()


@pytest.mark.slow
def test_building_and_an_editable_install_leave_the_source_tree_as_it_was(tmp_path):
    source = source_copy(tmp_path)
    before = tree_listing(source)
    out = tmp_path / "out"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(out / "pip"),
                    str(source)], check=True)
    subprocess.run([sys.executable, "-m", "build", "--outdir", str(out / "build"), str(source)], check=True,
                   capture_output=True)
    assert {p.suffix for p in (out / "build").iterdir()} == {".whl", ".gz"}, "an sdist and a wheel built from it"
    (sdist,) = (out / "build").glob("*.tar.gz")
    with tarfile.open(sdist) as archive:
        names = {name.split("/", 1)[1] for name in archive.getnames() if "/" in name}
    linked = set(re.findall(r"\]\((docs/[^)#\s]+)", (ROOT / "README.md").read_text()))
    assert linked and linked <= names, "the README's physics page and figures travel with the sdist"
    # An editable install into a new environment that borrows this one's dependencies.
    env = tmp_path / "env"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(env)], check=True)
    python = env / "bin" / "python"
    env_site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                              check=True, capture_output=True, text=True).stdout.strip()
    Path(env_site, "dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps",
                    "-e", str(source)], check=True)
    assert sorted(tree_listing(source) ^ before) == [], "what building changed in the source tree"
    # The editable install runs the copy's files, the remapped controllers included.
    checked = subprocess.run([str(python), "-c", CHECK_SCENES, str(source)], cwd=tmp_path, check=True,
                             capture_output=True, text=True)
    assert int(checked.stdout.strip()) >= 6
