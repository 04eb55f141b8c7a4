"""Shared fixtures: the default rig is compiled once per test session; tests run in a temporary
current folder and may leave nothing new in the source tree (checked after every test and for
the whole session)."""

import os
import shutil
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
# Hypothesis keeps its example database and caches in ./.hypothesis unless told otherwise.
HYPOTHESIS_HOME = tempfile.mkdtemp(prefix="hybridsusp-hypothesis-")
os.environ.setdefault("HYPOTHESIS_STORAGE_DIRECTORY", HYPOTHESIS_HOME)

from hybridsusp_mj.rig import Rig, build_rig  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

NOT_WATCHED = {".git", "__pycache__", ".pytest_cache"}
"""Folders the source-tree check does not look into: git's own, Python's and numba's bytecode
caches, pytest's cache (pytest writes it, not a test)."""


def tree_listing(root: Path) -> set[str]:
    """Every file and folder under ``root`` as a path relative to it, without the folders of
    :data:`NOT_WATCHED` and virtual environments (folders holding ``pyvenv.cfg``)."""
    found = set()
    for folder, dirs, files in os.walk(root):
        dirs[:] = [d for d in dirs if d not in NOT_WATCHED and not (Path(folder, d, "pyvenv.cfg")).exists()]
        relative = Path(folder).relative_to(root)
        found.update(str(relative / name) for name in dirs + files)
    return found


_TREE_AT_START = pytest.StashKey[set]()


def pytest_sessionstart(session):
    session.config.stash[_TREE_AT_START] = tree_listing(ROOT)


def pytest_sessionfinish(session):
    """Fail the run if anything new appeared in the source tree outside a test (at collection,
    in a session fixture's teardown)."""
    new = sorted(tree_listing(ROOT) - session.config.stash[_TREE_AT_START])
    if new:
        reporter = session.config.pluginmanager.get_plugin("terminalreporter")
        if reporter is not None:
            reporter.write("\n")
            reporter.write_line(f"the test run left {', '.join(new)} in the source tree {ROOT}", red=True)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_unconfigure(config):
    shutil.rmtree(HYPOTHESIS_HOME, ignore_errors=True)


@pytest.fixture(scope="session")
def rig() -> Rig:
    return build_rig()


@pytest.fixture(scope="session", autouse=True)
def _work_in_a_temporary_folder(tmp_path_factory):
    """Every test runs with a temporary current folder, so that what lands in the current folder
    (MuJoCo's MUJOCO_LOG.TXT from a deliberately diverging run, default output folders such as
    ``results/``) stays out of the repository."""
    before = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("cwd"))
    yield
    os.chdir(before)


@pytest.fixture(autouse=True)
def _source_tree_unchanged(request):
    """Fail the test that leaves a new file or folder anywhere in the source tree."""
    before = tree_listing(ROOT)
    yield
    new = sorted(tree_listing(ROOT) - before)
    if new:
        pytest.fail(f"{request.node.nodeid} left {', '.join(new)} in the source tree {ROOT}", pytrace=False)
