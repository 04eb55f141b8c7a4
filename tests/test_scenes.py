"""Every scene stands on its own in plain MuJoCo (the habit of MuJoCo Menagerie's model test), and
the model file holds the static operating point that build_rig computes, so the two cannot drift."""

import shutil
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from hybridsusp_mj.model_statics import (
    STATICS_RTOL,
    STORED_DIGITS,
    same_numbers,
    stale_statics,
    static_attributes,
    write_statics,
)
from hybridsusp_mj.resources import list_scenes, model_path, scene_path
from hybridsusp_mj.rig import build_rig

SCENES = list_scenes()
REST_DURATION = 10.0
"""Seconds of plain ``mj_step`` from the ``static`` keyframe."""
REST_TOLERANCE = 1e-3
"""Largest drift (m) of body, wheel and series actuator from rest without noise."""
FORCE_NOISE = 50.0
"""Standard deviation (N) of the noise on the force actuators' ctrl, about 1 % of the wheel load."""
RAM_NOISE = 1e-4
"""Standard deviation (m) of the noise on the ram servo's position setpoint."""
STATIC_FIELDS = ("key_qpos", "key_ctrl", "tendon_lengthspring", "body_pos", "eq_data", "eq_active0")
"""Model arrays that hold the static operating point: build_rig's to the file's stored digits."""


def _plain(scene: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_path(str(scene_path(scene)))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("static").id)
    mujoco.mj_forward(model, data)
    return model, data


def _rest_coordinates(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Body heave, wheel centre height and series actuator extension (m)."""
    return np.array([
        data.joint("heave").qpos[0],
        data.site("wheel_center").xpos[2],
        data.joint("actuator").qpos[0],
    ])


@pytest.mark.parametrize("scene", SCENES)
def test_the_scene_file_holds_build_rigs_model(scene):
    """Loaded with plain MuJoCo, the scene is build_rig's model: the static operating point to the
    file's stored digits, integers exactly, every other array to rounding (the file writes the
    parameter defaults in decimal)."""
    plain = mujoco.MjModel.from_xml_path(str(scene_path(scene)))
    built = build_rig(xml=scene_path(scene)).model
    compared = 0
    for name in dir(plain):
        value = getattr(plain, name)
        if name.startswith("_") or not isinstance(value, np.ndarray):
            continue
        expected = getattr(built, name)
        if value.dtype.kind not in "f":
            np.testing.assert_array_equal(value, expected, err_msg=name)
        elif name in STATIC_FIELDS:
            scale = np.max(np.abs(expected), initial=0.0)
            np.testing.assert_allclose(value, expected, rtol=0, atol=STATICS_RTOL * scale, err_msg=name)
        else:
            np.testing.assert_allclose(value, expected, rtol=1e-12, atol=1e-12, err_msg=name)
        compared += 1
    assert compared > 100 and plain.nkey == 1


def test_the_model_file_is_up_to_date_with_the_statics():
    assert stale_statics() == [], "run 'hybridsusp statics --write'"


def test_write_statics_restores_the_file_from_a_stale_copy(tmp_path):
    """Spring preload and ram plate changed, keyframe removed: writing gives back the shipped file
    (comments and layout character for character, the static values within the tolerance: the
    stored last digit may round the other way on another numerical stack), and a second write
    changes nothing."""
    shipped = model_path("hybrid_corner.xml")
    copy = tmp_path / "hybrid_corner.xml"
    shutil.copy(shipped, copy)
    tree = ET.parse(copy, ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
    root = tree.getroot()
    root.find("tendon/fixed[@name='primary_spring']").set("springlength", "-0.0037")
    root.find("worldbody/body[@name='ram_plate']").set("pos", "0 0.80 0.06")
    root.remove(root.find("keyframe"))
    root[-1].tail = "\n"
    tree.write(copy, encoding="unicode")
    stale = stale_statics(copy)
    assert len(stale) == len(static_attributes(build_rig())) - 1  # the lock's position is right

    assert write_statics(copy) == stale
    written, expected = copy.read_text(), shipped.read_text()
    for (tag, name, attribute), text in static_attributes(build_rig()).items():
        ours = ET.parse(copy).getroot().iter(tag)
        ours = next(e for e in ours if e.get("name") == name).get(attribute)
        theirs = next(e for e in ET.parse(shipped).getroot().iter(tag) if e.get("name") == name).get(attribute)
        assert same_numbers(ours, text) and same_numbers(theirs, text), (tag, name, attribute)
        written = written.replace(f'{attribute}="{ours}"', f'{attribute}="{theirs}"')
    assert written == expected
    assert write_statics(copy) == []


def test_the_model_file_stores_rounded_values_that_a_stack_change_does_not_stale(tmp_path):
    """A static value moved by far more than a numerical stack moves it (1e-14 relative, five
    times the spread seen between mujoco releases) still counts as up to date; one moved by 1e-9
    is stale. Stored values carry at most STORED_DIGITS significant digits."""
    rig = build_rig()
    attributes = static_attributes(rig)
    for text in attributes.values():
        for number in text.split():
            assert len(number.lstrip("-").replace(".", "").lstrip("0").split("e")[0]) <= STORED_DIGITS
    key = ("key", "static", "ctrl")
    values = np.array(attributes[key].split(), dtype=float)
    nudged = " ".join(repr(float(v)) for v in values * (1 + 1e-14))
    moved = " ".join(repr(float(v)) for v in values * (1 + 1e-9))
    assert same_numbers(nudged, attributes[key])
    assert not same_numbers(moved, attributes[key])
    assert not same_numbers("1 2", attributes[key]) and not same_numbers("nan " * len(values), attributes[key])


@pytest.mark.parametrize("cylinder", ["static force", "off"])
@pytest.mark.parametrize("scene", SCENES)
def test_the_scene_rests_in_plain_mujoco(scene, cylinder):
    """At the keyframe's ctrl, and with the cylinder's force off (no Python hydraulics): then the
    actuator lock, active in the file, carries the strut's load."""
    model, data = _plain(scene)
    if cylinder == "off":
        data.ctrl[model.actuator("cylinder").id] = 0.0
    rest = _rest_coordinates(model, data)
    worst = np.zeros(3)
    for _ in range(int(round(REST_DURATION / model.opt.timestep)) // 100):
        mujoco.mj_step(model, data, nstep=100)
        worst = np.maximum(worst, np.abs(_rest_coordinates(model, data) - rest))
    assert (worst < REST_TOLERANCE).all(), f"drift from rest (body, wheel, actuator) {worst} m"
    assert not any(w.number for w in data.warning)


@pytest.mark.parametrize("scene", SCENES)
def test_the_scene_takes_noise_in_ctrl_without_warnings(scene):
    model, data = _plain(scene)
    steps = int(round(REST_DURATION / model.opt.timestep))
    sigma = np.full(model.nu, FORCE_NOISE)
    sigma[model.actuator("ram").id] = RAM_NOISE
    noisy = data.ctrl + np.random.default_rng(0).standard_normal((steps, model.nu)) * sigma
    limited = model.actuator_ctrllimited.astype(bool)
    low, high = model.actuator_ctrlrange.T
    noisy[:, limited] = np.clip(noisy[:, limited], low[limited], high[limited])
    for ctrl in noisy:
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)
    warnings = {mujoco.mjtWarning(i).name: w.number for i, w in enumerate(data.warning) if w.number}
    assert warnings == {}
    assert np.isfinite(data.qpos).all()
