"""Locate the MJCF models and scenes that ship inside the package (editable or wheel install)."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

__all__ = ["model_path", "scene_path", "list_scenes"]


def _folder(package: str) -> Path:
    return Path(str(files(package)))


def model_path(name: str) -> Path:
    """Path of a model file in ``models/``."""
    return _folder("hybridsusp_mj.models") / name


def list_scenes() -> list[str]:
    """Names (without ``.xml``) of the runnable scenes in ``scenes/``."""
    return sorted(p.stem for p in _folder("hybridsusp_mj.scenes").glob("*.xml"))


def scene_texts(scene: str) -> dict[str, str]:
    """The ``<custom><text>`` entries of a scene file (configuration, description), read from the
    XML without compiling the model."""
    import xml.etree.ElementTree as ET

    root = ET.parse(scene_path(scene)).getroot()
    return {t.get("name"): t.get("data", "") for t in root.iter("text")}


def scene_path(scene: str) -> Path:
    """Resolve a scene name (``hybrid``) or an MJCF file path to a path; ValueError if unknown."""
    candidate = Path(scene)
    if candidate.suffix == ".xml":
        if not candidate.is_file():
            raise ValueError(f"scene file {scene!r} does not exist")
        return candidate
    path = _folder("hybridsusp_mj.scenes") / f"{scene}.xml"
    if not path.is_file():
        raise ValueError(f"unknown scene {scene!r}; available: {', '.join(list_scenes())}")
    return path
