"""The rig's static operating point written into its MJCF file, so that the scenes rest in plain
MuJoCo (``mujoco.MjModel.from_xml_path`` and ``mj_step``, the viewer, the ``simulate`` app).

:func:`hybridsusp_mj.rig.build_rig` solves the operating point for any :class:`RigParams`; for
the default parameters :func:`write_statics` stores its results in ``models/hybrid_corner.xml``:
the spring preload (``springlength`` of ``primary_spring``), the ram plate height, the actuator
lock's position and the ``static`` keyframe (pose, cylinder force, parallel support, ram
setpoint). ``hybridsusp statics --write`` runs it; ``tests/test_scenes.py`` checks that the
file holds what ``build_rig`` computes.

The file stores each value to :data:`STORED_DIGITS` significant digits and the check compares
with :data:`STATICS_RTOL`: the solve's last bits move between numerical stacks (another mujoco,
numpy or BLAS gives 2e-15 relative), and a model file must not go stale with them.

The file is edited with :mod:`xml.etree.ElementTree` and written back in its own layout: comments,
blank lines and indentation stay, attributes wrap at :data:`LINE_WIDTH` columns aligned under
the first one.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from hybridsusp_mj.atomic_files import write_text_atomic
from hybridsusp_mj.resources import model_path
from hybridsusp_mj.rig import Rig, build_rig

__all__ = ["LINE_WIDTH", "STATICS_RTOL", "STORED_DIGITS", "same_numbers", "static_attributes", "stale_statics",
           "write_statics"]

LINE_WIDTH = 100
"""Longest line the writer makes when it wraps an element's attributes."""


STORED_DIGITS = 13
"""Significant digits of each static value in the file: a rounding error of at most 5e-14."""

STATICS_RTOL = 1e-12
"""Relative tolerance (of each attribute's largest magnitude) within which the file's static values
count as the solve's: above the stored rounding plus the spread between numerical stacks (2e-15),
far below anything physical (1e-12 m of a 1 m pose, 5e-9 N of a 4.6 kN force)."""


def _numbers(values) -> str:
    """``values`` to :data:`STORED_DIGITS` significant digits, integers without a decimal point."""
    texts = []
    for value in np.atleast_1d(np.asarray(values, dtype=float)):
        text = f"{float(value) + 0.0:.{STORED_DIGITS}g}"
        texts.append("0" if text == "-0" else text)
    return " ".join(texts)


def same_numbers(text: str | None, expected: str) -> bool:
    """Whether the attribute ``text`` holds the numbers of ``expected`` within :data:`STATICS_RTOL`
    of their largest magnitude (and as many of them)."""
    try:
        now = np.array(text.split(), dtype=float) if text is not None else None
    except ValueError:
        return False
    want = np.array(expected.split(), dtype=float)
    if now is None or now.shape != want.shape or not np.isfinite(now).all():
        return False
    scale = float(np.max(np.abs(want), initial=0.0))
    return bool(np.all(np.abs(now - want) <= STATICS_RTOL * scale))


def static_attributes(rig: Rig) -> dict[tuple[str, str, str], str]:
    """The MJCF attributes that hold ``rig``'s static operating point, as
    ``{(element tag, element name, attribute): text}``."""
    m = rig.model
    key = m.key("static")
    return {
        ("fixed", "primary_spring", "springlength"): _numbers(m.tendon_lengthspring[m.tendon("primary_spring").id]),
        ("body", "ram_plate", "pos"): _numbers(m.body("ram_plate").pos),
        ("joint", "actuator_lock", "polycoef"): _numbers(m.eq_data[m.equality("actuator_lock").id, :5]),
        ("key", "static", "qpos"): _numbers(key.qpos),
        ("key", "static", "ctrl"): _numbers(key.ctrl),
    }


def _element(root: ET.Element, tag: str, name: str) -> ET.Element:
    for element in root.iter(tag):
        if element.get("name") == name:
            return element
    if tag == "key":
        return _new_keyframe(root, name)
    raise ValueError(f"the model has no <{tag} name={name!r}> to hold the static operating point")


def _new_keyframe(root: ET.Element, name: str) -> ET.Element:
    """A ``<key name=...>`` in the model's ``<keyframe>`` (added as the last section if missing)."""
    keyframe = root.find("keyframe")
    if keyframe is None:
        if len(root):
            root[-1].tail = "\n\n  "
        keyframe = ET.SubElement(root, "keyframe")
        keyframe.text, keyframe.tail = "\n    ", "\n"
    elif len(keyframe):
        keyframe[-1].tail = "\n    "
    key = ET.SubElement(keyframe, "key", name=name)
    key.tail = "\n  "
    return key


def _parse(path: Path) -> ET.ElementTree:
    return ET.parse(path, ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))


def _column(out: list[str]) -> int:
    """Column where the next character of ``out`` goes."""
    width = 0
    for chunk in reversed(out):
        if "\n" in chunk:
            return width + len(chunk) - chunk.rindex("\n") - 1
        width += len(chunk)
    return width


def _serialize(element: ET.Element, out: list[str]) -> None:
    """Append ``element`` (with its tail) to ``out`` in the file's layout."""
    if element.tag is ET.Comment:
        out.append(f"<!--{element.text}-->")
    else:
        column = _column(out)
        empty = not len(element) and not element.text
        line = [f"<{element.tag}"]
        width = column + len(line[0])
        items = [f"{k}={quoteattr(v)}" for k, v in element.attrib.items()]
        for i, item in enumerate(items):
            closing = 2 if i == len(items) - 1 else 0
            if i and width + 1 + len(item) + closing > LINE_WIDTH:
                line.append("\n" + " " * (column + len(element.tag) + 2) + item)
                width = column + len(element.tag) + 2 + len(item)
            else:
                line.append(" " + item)
                width += 1 + len(item)
        out.append("".join(line) + ("/>" if empty else ">"))
        if not empty:
            out.append(escape(element.text or ""))
            for child in element:
                _serialize(child, out)
            out.append(f"</{element.tag}>")
    out.append(escape(element.tail or ""))


def _render(tree: ET.ElementTree) -> str:
    out: list[str] = []
    _serialize(tree.getroot(), out)
    return "".join(out).rstrip("\n") + "\n"


def stale_statics(path: Path | None = None, rig: Rig | None = None) -> list[str]:
    """The attributes of the MJCF file ``path`` (default ``models/hybrid_corner.xml``) that
    differ from ``rig``'s static operating point (default: ``build_rig`` of that file) by more
    than :data:`STATICS_RTOL`, one line each."""
    path = Path(path or model_path("hybrid_corner.xml"))
    root = _parse(path).getroot()
    stale = []
    for (tag, name, attribute), text in static_attributes(rig or build_rig(xml=path)).items():
        found = [e for e in root.iter(tag) if e.get("name") == name]
        now = found[0].get(attribute) if found else None
        if not same_numbers(now, text):
            stale.append(f"<{tag} name={name!r}> {attribute}: {now!r} in the file, "
                         f"{text!r} from the statics")
    return stale


def write_statics(path: Path | None = None) -> list[str]:
    """Write the static operating point of the default rig into the MJCF file ``path`` (default
    ``models/hybrid_corner.xml``); returns what changed (:func:`stale_statics`), empty when the
    file was up to date (then it is left untouched). The file is replaced atomically: a write cut
    short leaves the old model, never a truncated one."""
    path = Path(path or model_path("hybrid_corner.xml"))
    rig = build_rig(xml=path)
    changed = stale_statics(path, rig)
    if changed:
        tree = _parse(path)
        for (tag, name, attribute), text in static_attributes(rig).items():
            _element(tree.getroot(), tag, name).set(attribute, text)
        write_text_atomic(path, _render(tree))
    return changed
