"""Shared fixtures: the default rig is compiled once per test session."""

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from hybridsusp_mj.rig import Rig, build_rig  # noqa: E402


@pytest.fixture(scope="session")
def rig() -> Rig:
    return build_rig()
