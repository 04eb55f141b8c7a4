"""Shared fixtures: the default rig is compiled once per test session."""

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from hybridsusp_mj.rig import Rig, build_rig  # noqa: E402


@pytest.fixture(scope="session")
def rig() -> Rig:
    return build_rig()


@pytest.fixture(scope="session", autouse=True)
def _work_in_a_temporary_folder(tmp_path_factory):
    """Every test runs with a temporary current folder, so what lands in the current folder
    (MuJoCo's MUJOCO_LOG.TXT from a deliberately diverging run, default output folders) stays out
    of the repository."""
    before = os.getcwd()
    log = Path(__file__).resolve().parents[1] / "MUJOCO_LOG.TXT"
    had_log = log.exists()
    os.chdir(tmp_path_factory.mktemp("cwd"))
    yield
    os.chdir(before)
    assert had_log or not log.exists(), f"a test wrote {log}"
