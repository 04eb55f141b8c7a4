"""Physics checks of the rig model: loading, static equilibrium, modes, lift-off, closure."""

import math

import mujoco
import numpy as np
import pytest
from scipy.signal import welch

from hybridsusp_mj.resources import list_scenes, model_path, scene_path
from hybridsusp_mj.rig import RigParams, build_rig
from hybridsusp_mj.simulator import Simulator


class SumOfSines:
    """Broadband ram input: equal-amplitude sines 0.5..25 Hz with seeded random phases."""

    def __init__(self, amplitude=1e-3, seed=0):
        rng = np.random.default_rng(seed)
        self.f = np.arange(0.5, 25.0, 0.05)
        self.phase = rng.uniform(0, 2 * np.pi, self.f.size)
        self.a = amplitude / np.sqrt(self.f.size)

    def displacement(self, t):
        return float(np.sum(self.a * np.sin(2 * np.pi * self.f * t + self.phase)))

    def velocity(self, t):
        w = 2 * np.pi * self.f
        return float(np.sum(self.a * w * np.cos(w * t + self.phase)))


class Drop:
    """The ram plate falls away by ``depth`` with a half-cosine over ``duration``."""

    def __init__(self, depth, start=0.05, duration=0.02):
        self.depth, self.start, self.duration = depth, start, duration

    def _phase(self, t):
        return min(max((t - self.start) / self.duration, 0.0), 1.0)

    def displacement(self, t):
        return -self.depth * 0.5 * (1 - math.cos(math.pi * self._phase(t)))

    def velocity(self, t):
        inside = self.start < t < self.start + self.duration
        return -self.depth * 0.5 * math.pi / self.duration * math.sin(math.pi * self._phase(t)) * inside


@pytest.mark.parametrize("scene", list_scenes())
def test_every_scene_loads_and_steps_without_warnings(scene):
    rig = build_rig(xml=scene_path(scene))
    sim = Simulator(rig, road=SumOfSines(amplitude=5e-3))
    sim.run(3.0, record=False)
    assert all(w.number == 0 for w in sim.data.warning), [w.number for w in sim.data.warning]


def test_model_file_alone_compiles_with_the_dataclass_defaults():
    """The MJCF's own numbers are RigParams' defaults, so the file stands on its own."""
    model = mujoco.MjModel.from_xml_path(str(model_path("hybrid_corner.xml")))
    p = RigParams()
    assert model.body("chassis").mass[0] == pytest.approx(p.chassis_mass)
    assert model.body("upright").mass[0] == pytest.approx(p.upright_mass)
    assert model.body("actuator_rod").mass[0] == pytest.approx(p.hydraulics.m_r)
    assert model.tendon_stiffness[model.tendon("primary_spring").id] == pytest.approx(p.spring_rate)
    assert model.dof_damping[model.joint("actuator").dofadr[0]] == pytest.approx(p.hydraulics.d_r)
    assert model.jnt_range[model.joint("actuator").id][1] == pytest.approx(p.hydraulics.stroke)
    assert model.opt.timestep == pytest.approx(p.timestep)


def test_every_element_is_named(rig):
    m = rig.model
    for kind, count in (("body", m.nbody), ("joint", m.njnt), ("site", m.nsite), ("actuator", m.nu),
                        ("sensor", m.nsensor), ("tendon", m.ntendon), ("equality", m.neq)):
        for i in range(count):
            name = mujoco.mj_id2name(m, getattr(mujoco.mjtObj, f"mjOBJ_{kind.upper()}"), i)
            assert name or (kind == "body" and i == 0), f"unnamed {kind} #{i}"


@pytest.mark.parametrize("compensation", [None, 0.0, 1000.0])
def test_keyframe_is_a_static_equilibrium(compensation):
    rig = build_rig(RigParams(strut_support_N=compensation))
    sim = Simulator(rig)
    rec = sim.run(1.0)
    assert np.max(np.abs(rec["body_acc"])) < 0.01
    assert np.max(np.abs(rec["wheel_acc"])) < 0.05
    assert np.max(np.abs(rec["wheel_travel"])) < 1e-5
    total_weight = sum(rig.model.body_mass[1:-1]) * 9.81  # all but world and ram plate
    assert rec["tire_force"][-1] == pytest.approx(total_weight, rel=1e-4)


def test_seed_operating_point_and_full_load_case():
    report_case = build_rig()
    assert report_case.static.cylinder_pressure == pytest.approx(67e5)
    assert report_case.static.strut_support > 0
    full = build_rig(RigParams(strut_support_N=0.0))
    assert full.static.strut_support == 0.0
    assert full.static.tire_force == pytest.approx(report_case.static.tire_force, rel=1e-9)
    # The whole load on the strut: about 2.3 times the report's pressure.
    assert 140e5 < full.static.cylinder_pressure < 180e5


def _peak_frequency(x, fs, band):
    f, p = welch(x - np.mean(x), fs=fs, nperseg=8192)
    inside = (f >= band[0]) & (f <= band[1])
    return f[inside][np.argmax(p[inside])]


@pytest.mark.slow
def test_body_mode_and_wheel_hop_from_simulation(rig):
    sim = Simulator(rig, road=SumOfSines(amplitude=2e-3, seed=1))
    rec = sim.run(40.0)
    fs = 1.0 / sim.control_period
    body = _peak_frequency(rec["body_acc"][2000:], fs, (0.5, 4.0))
    hop = _peak_frequency(rec["wheel_travel"][2000:], fs, (5.0, 20.0))
    assert 1.0 <= body <= 1.3
    assert 9.0 <= hop <= 13.0


def test_ram_drop_lifts_the_wheel_off_with_zero_never_negative_tire_force(rig):
    sim = Simulator(rig, road=Drop(depth=0.15))
    rec = sim.run(0.6)
    force = rec["tire_force"]
    assert np.min(force) >= 0.0
    airborne = force == 0.0
    assert airborne.sum() * sim.control_period > 0.03, "the wheel should fly for tens of ms"


def test_equality_violation_small_on_rough_road(rig):
    sim = Simulator(rig, road=SumOfSines(amplitude=0.03, seed=2))
    worst = 0.0
    for _ in range(4000):
        sim.step()
        worst = max(worst, sim.equality_violation())
    assert worst < 1e-4


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("chassis_mass", 0.0, "chassis_mass"),
        ("spring_rate", -1.0, "spring_rate"),
        ("tire_stiffness", float("nan"), "tire_stiffness"),
        ("actuator_operating_point", 0.2, "actuator_operating_point"),
        ("strut_support_N", -5.0, "strut_support_N"),
        ("timestep", 0.01, "timestep"),
    ],
)
def test_bad_rig_parameters_are_rejected_by_name(field, value, message):
    with pytest.raises(ValueError, match=message):
        RigParams(**{field: value})


def test_control_period_must_be_a_multiple_of_the_step(rig):
    with pytest.raises(ValueError, match="whole multiple"):
        Simulator(rig, control_period=0.00075)
