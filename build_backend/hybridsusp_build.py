"""The package's PEP 517 build backend: setuptools, run so that building leaves the source tree
as it was.

setuptools writes ``build/`` and ``*.egg-info`` into the folder it builds in. A wheel or an sdist
(``pip wheel .``, ``python -m build``) is therefore built from a temporary copy of the tree
(without what builds and runs generate, the patterns of :data:`NOT_COPIED`); the result lands
where the frontend asked. An editable install must point at the tree itself: its requirements
are read on the copy, its metadata goes to the frontend's folder (``dist_info``), and only
setuptools' ``editable_wheel`` runs in the tree (it writes nothing there).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile

from setuptools import build_meta as _setuptools

__all__ = [
    "build_editable",
    "build_sdist",
    "build_wheel",
    "get_requires_for_build_editable",
    "get_requires_for_build_sdist",
    "get_requires_for_build_wheel",
    "prepare_metadata_for_build_editable",
    "prepare_metadata_for_build_wheel",
]

NOT_COPIED = (".git", ".venv", "venv", ".tox", ".nox", "build", "dist", "*.egg-info", "__pycache__",
              ".pytest_cache", ".hypothesis", "results", "results_*", "*.mp4", "MUJOCO_LOG.TXT")
"""What builds and runs generate (the .gitignore's patterns): left out of the copy, as is any
virtual environment (a folder holding ``pyvenv.cfg``)."""


def _not_copied(folder, names):
    skipped = shutil.ignore_patterns(*NOT_COPIED)(folder, names)
    return skipped | {n for n in names if os.path.isfile(os.path.join(folder, n, "pyvenv.cfg"))}


@contextlib.contextmanager
def _in_a_copy():
    """Run the block in a temporary copy of the current folder (the source tree)."""
    source = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="hybridsusp-build-") as folder:
        copy = os.path.join(folder, os.path.basename(source) or "source")
        shutil.copytree(source, copy, ignore=_not_copied, symlinks=True)
        os.chdir(copy)
        try:
            yield
        finally:
            os.chdir(source)


def _absolute(path):
    return None if path is None else os.path.abspath(path)


def get_requires_for_build_wheel(config_settings=None):
    with _in_a_copy():
        return _setuptools.get_requires_for_build_wheel(config_settings)


def get_requires_for_build_sdist(config_settings=None):
    with _in_a_copy():
        return _setuptools.get_requires_for_build_sdist(config_settings)


def get_requires_for_build_editable(config_settings=None):
    with _in_a_copy():
        return _setuptools.get_requires_for_build_editable(config_settings)


def prepare_metadata_for_build_wheel(metadata_directory, config_settings=None):
    target = _absolute(metadata_directory)
    with _in_a_copy():
        return _setuptools.prepare_metadata_for_build_wheel(target, config_settings)


def prepare_metadata_for_build_editable(metadata_directory, config_settings=None):
    return _setuptools.prepare_metadata_for_build_editable(metadata_directory, config_settings)


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    target, metadata = _absolute(wheel_directory), _absolute(metadata_directory)
    with _in_a_copy():
        return _setuptools.build_wheel(target, config_settings, metadata)


def build_sdist(sdist_directory, config_settings=None):
    target = _absolute(sdist_directory)
    with _in_a_copy():
        return _setuptools.build_sdist(target, config_settings)


def build_editable(wheel_directory, config_settings=None, metadata_directory=None):
    return _setuptools.build_editable(wheel_directory, config_settings, metadata_directory)
