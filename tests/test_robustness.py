"""Robustness: divergence detection, determinism, checkpoint/resume, streaming, an energy-balance
soak and rejection of bad parameters."""

import math
import warnings

import numpy as np
import pytest

from hybridsusp_mj.damper import DamperDynamicsParams
from hybridsusp_mj.forces import StepForce
from hybridsusp_mj.hydraulics import HydraulicParams
from hybridsusp_mj.rig import RigParams
from hybridsusp_mj.scenario import Scenario, ride_metrics
from hybridsusp_mj.simulator import NpyChunkSink, SimulationDiverged, Simulator
from hybridsusp_mj.suspension import SuspensionSettings


def _assert_same(a, b):
    assert np.array_equal(a.time, b.time)
    assert sorted(a.signals) == sorted(b.signals)
    for key in a.signals:
        assert np.array_equal(a[key], b[key], equal_nan=True), key


# -- checkpoint / resume ----------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["hydraulic", "servo"])
def test_resumed_run_repeats_the_uninterrupted_one_bit_for_bit(mode):
    scenario = Scenario(scene="hybrid", road="iso:D:10", configuration="hybrid", actuator_mode=mode)
    sim = scenario.make_simulator()
    sim.run(1.0)
    checkpoint = sim.get_checkpoint()
    a = sim.run(1.0)
    fresh = scenario.make_simulator()
    fresh.set_checkpoint(checkpoint)
    b = fresh.run(1.0)
    _assert_same(a, b)
    assert fresh.suspension.controller.safety == sim.suspension.controller.safety
    # Splitting a run changes nothing either.
    whole = scenario.make_simulator().run(2.0)
    for key in a.signals:
        assert np.array_equal(whole[key][1000:], a[key]), key


def test_checkpoint_of_another_model_is_refused():
    sim = Scenario(configuration="passive").make_simulator()
    checkpoint = sim.get_checkpoint()
    checkpoint["physics"] = checkpoint["physics"][:-1]
    with pytest.raises(ValueError, match="different model"):
        Scenario(configuration="passive").make_simulator().set_checkpoint(checkpoint)


# -- determinism --------------------------------------------------------------------------------
def test_same_scenario_and_seed_give_bit_identical_metrics():
    scenario = Scenario(scene="hybrid", road="iso:C:3:seed=7", configuration="hybrid", discard=0.5)
    runs = []
    for _ in range(2):
        sim = scenario.make_simulator()
        rec = sim.run(2.0)
        runs.append((rec, ride_metrics(rec, sim.rig, scenario.discard)))
    assert runs[0][1] == runs[1][1]
    _assert_same(runs[0][0], runs[1][0])


# -- divergence -----------------------------------------------------------------------------------
class _Faulty:
    """Strut element that misbehaves from ``t_fail`` on: NaN force or negative damping."""

    joint = "strut"

    def __init__(self, t_fail, kind):
        self.t_fail, self.kind, self.state = t_fail, kind, 0.0

    def prepare(self, t, h, q, qd):
        if t < self.t_fail:
            return StepForce(force=0.0, damping=2000.0)
        if self.kind == "nan":
            return StepForce(force=math.nan)
        return StepForce(force=2e6 * qd + 50.0, damping=0.0)  # pumps energy in

    def commit(self, t, h, q, qd):
        self.state = qd

    def signals(self):
        return {"v": self.state}

    def get_state(self):
        return (self.state,)

    def set_state(self, state):
        (self.state,) = state


@pytest.mark.parametrize("kind", ["nan", "pump"])
def test_divergence_stops_the_run_naming_time_and_keeps_the_partial_recording(rig, kind):
    sim = Simulator(rig, elements=[_Faulty(0.2, kind)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(SimulationDiverged, match=r"t=0\.2\d* s") as info:
            sim.run(1.0)
    exc = info.value
    assert 0.2 <= exc.time < 0.4
    assert exc.element
    rec = exc.recording
    assert rec is sim.last_recording
    assert 150 <= rec.time.size <= 400 and rec.time[-1] <= exc.time
    assert np.all(np.isfinite(rec["body_acc"][: 150]))


# -- streaming ------------------------------------------------------------------------------------
def test_streamed_run_writes_the_same_signals_in_chunks(tmp_path):
    scenario = Scenario(scene="hybrid", road="iso:C:2", configuration="hybrid", actuator_mode="servo")
    kept = scenario.make_simulator().run(1.0)
    sink = NpyChunkSink(tmp_path, chunk_rows=300)
    streamed = scenario.make_simulator().run(1.0, sink=sink)
    assert streamed.time.size == 0
    assert len(sink.files()) == 4 and sink.rows == 1000
    _assert_same(kept, sink.load())


# -- soak and energy balance ------------------------------------------------------------------------
BALANCE_TOLERANCE = 0.003
"""Closure of the exact energy ledger, as a fraction of the energy dissipated.

The ledger (``Simulator.start_energy_ledger``) books every generalized force MuJoCo applied in
each physics step over the displacement it integrated, plus semi-implicit Euler's own quadratic
energy error (``D_integrator``). What is left is geometry the ledger does not linearise (the
mass matrix changing over a step against the Coriolis work, the tire's curvature, dead-band and
lift-off crossings): measured 0.029 % over 20 s of ``iso:E:20`` (hydraulic, 9 J of 31.8 kJ),
0.033 % over 5 s, 0.013 % over 2 s in servo mode. 0.3 % is ten times that, and still below the
smallest term a sign error or a missing term would show (the strut support, 0.74 %; the cylinder
2.4 %; the integrator's own error 1.6 %; the damper 65 %).
"""


def _assert_balance_closes(sim, rec):
    b = sim.energy_balance()
    assert b["dissipated"] > 1e3, b
    assert abs(b["residual"]) < BALANCE_TOLERANCE * b["dissipated"], b
    # The integrator's numerical energy error (O(h): halves at h = 0.25 ms) stays a small part
    # of the physics: -1.6 % over 20 s hydraulic, -4.6 % over 2 s servo.
    assert abs(b["D_integrator"]) < 0.08 * b["dissipated"], b
    # The recorded cumulative signals end where the balance is (rows are taken before a step,
    # so the last row lags the final state by one control period).
    assert rec["ledger_W_ram"][0] == 0.0
    assert 0.0 < rec["ledger_W_ram"][-1] <= b["W_ram"] + 0.01 * abs(b["W_ram"])
    return b


@pytest.mark.slow
def test_soak_iso_E_hybrid_has_no_warnings_and_its_energy_balance_closes():
    """20 s of ISO class E with the hybrid controller (hydraulic actuator).

    Balance: ram work + actuator work (cylinder, parallel support, servo lock) = dissipation
    (damper, tire, joint damping, constraint softness, integrator) + change of stored energy
    (kinetic, gravity, spring, tire), accumulated exactly per physics step (see
    :data:`BALANCE_TOLERANCE`). The former balance from powers sampled at the 1 kHz ticks
    closed only to -7.2 %: -1.8 kJ of it the sampling (the tire force of step k times the road
    velocity of step k+1, every second step), -0.5 kJ the integrator's own error (the explicit
    tire spring against the rough road creates 3.1 kJ, the implicit velocity update dissipates
    2.8 kJ).
    """
    scenario = Scenario(scene="hybrid", road="iso:E:20", configuration="hybrid")
    sim = scenario.make_simulator()
    sim.start_energy_ledger()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rec = sim.run(20.0)
    assert all(w.number == 0 for w in sim.data.warning)
    for key, values in rec.signals.items():
        assert np.all(np.isfinite(values)), key
    b = _assert_balance_closes(sim, rec)
    assert b["W_cylinder"] > 0.01 * b["dissipated"] and b["D_damper"] > 0.5 * b["dissipated"], b


@pytest.mark.slow
def test_hybrid_servo_energy_balance_closes():
    """2 s of ISO class E, hybrid controller, actuator as a position servo (lock constraint)."""
    scenario = Scenario(scene="hybrid", road="iso:E:20", configuration="hybrid", actuator_mode="servo")
    sim = scenario.make_simulator()
    sim.start_energy_ledger()
    rec = sim.run(2.0)
    b = _assert_balance_closes(sim, rec)
    assert abs(b["W_servo"]) > 1.0, b  # the servo does work through the lock constraint


def test_energy_ledger_is_off_by_default_and_survives_a_checkpoint():
    scenario = Scenario(scene="hybrid", road="iso:D:10", configuration="hybrid")
    sim = scenario.make_simulator()
    assert sim.energy_ledger is None
    with pytest.raises(RuntimeError, match="ledger"):
        sim.energy_balance()
    sim.start_energy_ledger(record=False)
    sim.run(0.5, record=False)
    checkpoint = sim.get_checkpoint()
    sim.run(0.5, record=False)
    fresh = scenario.make_simulator()
    fresh.set_checkpoint(checkpoint)
    fresh.run(0.5, record=False)
    assert fresh.energy_balance() == sim.energy_balance()


# -- bad parameters ---------------------------------------------------------------------------------
NAN = float("nan")


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: RigParams(chassis_mass=-1.0), "chassis_mass"),
        (lambda: RigParams(upright_mass=0.0), "upright_mass"),
        (lambda: RigParams(lower_arm_mass=NAN), "lower_arm_mass"),
        (lambda: RigParams(damper_tube_mass=-3.0), "damper_tube_mass"),
        (lambda: RigParams(spring_rate=0.0), "spring_rate"),
        (lambda: RigParams(tire_stiffness=-2.7e5), "tire_stiffness"),
        (lambda: RigParams(tire_damping=NAN), "tire_damping"),
        (lambda: RigParams(tire_radius=0.0), "tire_radius"),
        (lambda: RigParams(timestep=NAN), "timestep"),
        (lambda: RigParams(actuator_operating_point=-0.01), "actuator_operating_point"),
        (lambda: RigParams(actuator_operating_point=0.0859), "actuator_operating_point"),
        (lambda: RigParams(actuator_operating_point=NAN), "actuator_operating_point"),
        (lambda: RigParams(strut_support_N=NAN), "strut_support_N"),
        (lambda: HydraulicParams(A=0.0), "A"),
        (lambda: HydraulicParams(A=-4.7e-4), "A"),
        (lambda: HydraulicParams(A=NAN), "A"),
        (lambda: HydraulicParams(m_r=0.0), "m_r"),
        (lambda: HydraulicParams(beta=-1.0), "beta"),
        (lambda: HydraulicParams(stroke=0.0), "stroke"),
        (lambda: HydraulicParams(T_v=0.0), "T_v"),
        (lambda: HydraulicParams(p_V=2e5), "p_V"),
        (lambda: HydraulicParams(p_V=1e5), "p_V"),
        (lambda: HydraulicParams(p_c0=1e5), "p_c0"),
        (lambda: HydraulicParams(d_r=NAN), "d_r"),
        (lambda: DamperDynamicsParams(T_el=0.0), "T_el"),
        (lambda: DamperDynamicsParams(T_el=-0.01), "T_el"),
        (lambda: DamperDynamicsParams(T_mech=NAN), "T_mech"),
        (lambda: SuspensionSettings(actuator_bandwidth_hz=NAN), "actuator_bandwidth_hz"),
        (lambda: SuspensionSettings(active_force_limit=0.0), "active_force_limit"),
        (lambda: SuspensionSettings(passive_current=NAN), "passive_current"),
        (lambda: RigParams(hydraulics=HydraulicParams(stroke=0.03)), "actuator_operating_point"),
    ],
)
def test_bad_parameters_are_rejected_at_load_by_name(make, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        make()
