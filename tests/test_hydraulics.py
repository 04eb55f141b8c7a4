"""Tests of the hydraulic actuator models (hybridsusp_mj.hydraulics)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hybridsusp_mj.analysis.validate_actuator import (
    BENCH_G_AXIS,
    bench_spring,
    make_actuator_bench,
    nrms,
    simulate_coupled,
    validation_reference,
)
from hybridsusp_mj.forces import JointForceElement
from hybridsusp_mj.hydraulics import (
    ClosedLoopActuatorModel,
    HydraulicCylinder,
    HydraulicParams,
    LinearSpringLoad,
    PController,
    actuator_jacobian,
    actuator_rhs,
    equilibrium_state,
    simulate_reference,
    valve_flow,
)

PAR = HydraulicParams()
G = BENCH_G_AXIS
MID = 0.5 * PAR.stroke


def _load(spring: LinearSpringLoad, x: float, par: HydraulicParams = PAR) -> float:
    return spring.force(x) - par.m_r * G


def test_derived_parameters_closed_form():
    assert PAR.L_h == pytest.approx(2.23 * 888.0348 / 3.228e-5)
    assert PAR.C_h == pytest.approx(2.23 * 3.228e-5 / 7.12e8)
    assert PAR.p_0 == pytest.approx(133e5)
    assert PAR.tube_resonance_hz == pytest.approx(63.9, abs=0.1)  # docs/physics.md P11: 63.9 Hz


@pytest.mark.parametrize(
    "kwargs, name",
    [({"beta": -1.0}, "beta"), ({"p_T": 300e5}, "p_T"), ({"p_c0": 1e5}, "p_c0"), ({"d_r": -1.0}, "d_r"),
     ({"stroke": 0.0}, "stroke")],
)
def test_parameter_validation(kwargs, name):
    with pytest.raises(ValueError, match=name):
        HydraulicParams(**kwargs)


def test_spring_and_element_validation():
    with pytest.raises(ValueError, match="c_c"):
        LinearSpringLoad(c_c=-1.0, F_c0=0.0)
    with pytest.raises(ValueError, match="substeps"):
        HydraulicCylinder(substeps=0)
    with pytest.raises(ValueError, match="theta_min"):
        HydraulicCylinder(theta_min=0.4)
    with pytest.raises(ValueError, match="bandwidth_hz"):
        ClosedLoopActuatorModel(25.0)


def test_valve_flow_sign_and_magnitude_eq4():
    p_v = 67e5
    q_pos = valve_flow(0.4, p_v, PAR)
    q_neg = valve_flow(-0.4, p_v, PAR)
    assert q_pos == pytest.approx(4.172e-8 * 0.4 * math.sqrt(133e5), rel=1e-4)
    assert q_neg == pytest.approx(-4.172e-8 * 0.4 * math.sqrt(65e5), rel=1e-4)
    assert valve_flow(0.0, p_v, PAR) == 0.0
    # laminar regularisation: finite slope at zero pressure difference, flow reverses past p_V
    eps = 10.0
    slope = (valve_flow(1.0, PAR.p_V - eps, PAR) - valve_flow(1.0, PAR.p_V + eps, PAR)) / (2 * eps)
    assert slope == pytest.approx(PAR.k_sv / math.sqrt(PAR.dp_lam), rel=1e-3)
    assert valve_flow(1.0, PAR.p_V + 1e5, PAR) < 0.0


def test_jacobian_matches_finite_differences():
    spring = bench_spring(PAR)
    x = np.array([0.03, 0.02, 80e5, 90e5, 1e-5, 0.3, 20.0])
    J = actuator_jacobian(0.0, x, 2.0, PAR, spring, G)
    scale = np.array([1e-3, 1e-2, 1e5, 1e5, 1e-6, 1e-2, 1.0])
    for j in range(7):
        dx = np.zeros(7)
        dx[j] = 1e-6 * scale[j]
        fd = (actuator_rhs(0, x + dx, 2.0, PAR, spring, G) - actuator_rhs(0, x - dx, 2.0, PAR, spring, G)) / (2 * dx[j])
        tol = 1e-5 * np.abs(J).max(axis=1) * scale[j]  # relative to each row's largest term
        assert np.all(np.abs(J[:, j] - fd) * scale[j] <= tol + 1e-12), j


def test_tube_resonance_from_linearised_model():
    # With a huge cylinder the cylinder pressure is a fixed boundary: the full 7-state model's
    # eigenvalues must contain the tube's L_h-C_h pair.
    par = replace(PAR, V0=1.0)
    spring = LinearSpringLoad.for_equilibrium(7.8e4, MID, par.p_c0, par, G)
    x = equilibrium_state(MID, _load(spring, MID, par), par)
    eig = np.linalg.eigvals(actuator_jacobian(0.0, x, 0.0, par, spring, G))
    f = np.abs(eig.imag) / (2 * np.pi)
    assert np.min(np.abs(f - par.tube_resonance_hz)) < 0.01 * par.tube_resonance_hz


def test_spool_bandwidth_near_the_reports_value():
    w = 2 * np.pi * np.linspace(50, 200, 15001)
    G_v = 1.0 / (1.0 - (w * PAR.T_v) ** 2 + 2j * PAR.d_v * w * PAR.T_v)
    f3 = w[np.argmax(np.abs(G_v) < 10 ** (-3 / 20))] / (2 * np.pi)
    assert 90.0 < f3 < 115.0  # docs/physics.md section 13: 98 Hz; the report: about 105 Hz


def test_reference_at_rest_stays_at_rest():
    spring = bench_spring(PAR)
    x0 = equilibrium_state(MID, _load(spring, MID), PAR)
    res = simulate_reference(x0, 0.2, lambda t, x: 0.0, spring=spring, g_axis=G)
    assert np.max(np.abs(res.x[:, 0] - MID)) < 1e-9
    assert np.max(np.abs(res.x[:, 2] - PAR.p_c0)) < 10.0


def _bench(h, spring, par=PAR):
    return make_actuator_bench(par, spring, G, h)


def test_coupled_at_rest_stays_at_rest():
    spring = bench_spring(PAR)
    cyl = HydraulicCylinder.equilibrium(MID, _load(spring, MID), PAR)
    assert isinstance(cyl, JointForceElement)
    run = simulate_coupled(_bench(5e-4, spring), cyl, MID, 0.2, lambda k, x, p: 0.0)
    assert np.max(np.abs(run["x_r"] - MID)) < 1e-9
    assert np.max(np.abs(run["p_c"] - PAR.p_c0)) < 10.0


def test_reference_end_stops_and_open_valve_equilibria():
    spring = bench_spring(PAR)
    x0 = equilibrium_state(MID, _load(spring, MID), PAR)
    up = simulate_reference(x0, 1.0, lambda t, x: 10.0, spring=spring, g_axis=G, output_period=1e-2)
    f_max = PAR.A * PAR.p_V - _load(spring, PAR.stroke)
    assert up.x[-1, 0] == pytest.approx(PAR.stroke + f_max / PAR.k_stop, abs=1e-6)
    assert up.x[-1, 2] == pytest.approx(PAR.p_V, rel=1e-4)
    down = simulate_reference(x0, 1.0, lambda t, x: -10.0, spring=spring, g_axis=G, output_period=1e-2)
    # valve open to tank: p_c -> p_T, rod rests where A p_T carries spring and weight
    x_eq = (PAR.A * PAR.p_T - spring.F_c0 + PAR.m_r * G) / spring.c_c
    assert down.x[-1, 0] == pytest.approx(x_eq, abs=2e-6)
    assert down.x[-1, 2] == pytest.approx(PAR.p_T, rel=1e-3)
    assert down.x[:, 2].min() >= PAR.p_cav and down.x[:, 3].min() >= PAR.p_cav


@pytest.mark.parametrize("h", [5e-4, 1e-3])
def test_coupled_stable_at_stops_and_saturation(h):
    # preloaded spring: 60 bar at 0.5 mm, so -10 V drives the rod into the lower stop
    spring = LinearSpringLoad.for_equilibrium(7.8e4, 5e-4, 60e5, PAR, G)
    cyl = HydraulicCylinder.equilibrium(5e-4, _load(spring, 5e-4), PAR)
    sched = lambda k, x, p: -10.0 if k < 300 else (10.0 if k < 1200 else -10.0)  # noqa: E731
    run = simulate_coupled(_bench(h, spring), cyl, 5e-4, 1.6, sched)
    assert np.all(np.isfinite(run["x_r"])) and np.all(np.isfinite(run["p_c"]))
    assert run["p_c"].min() >= PAR.p_cav
    assert np.all(np.abs(run["u"]) <= 10.0)
    # MuJoCo's soft limit (solref 2h) lets the preloaded rod sink ~7 mm into the lower stop
    assert -0.01 < run["x_r"].min() and run["x_r"].max() < PAR.stroke + 1e-3
    i_top = 1190  # sample at 1.19 s, end of the +10 V phase
    assert run["x_r"][i_top] == pytest.approx(PAR.stroke, abs=1e-3)
    assert run["p_c"][i_top] == pytest.approx(PAR.p_V, rel=1e-3)
    assert run["p_c"][-1] == pytest.approx(PAR.p_T, rel=1e-2)


@pytest.mark.parametrize("h", [5e-4, 1e-3])
def test_coupled_stiff_column_near_zero_decays(h):
    # x_r = 0.5 mm: oil column stiffness beta A^2 / V ~ 5.7e8 N/m, a 1.2 kHz mode unresolved by h
    spring = LinearSpringLoad.for_equilibrium(7.8e4, 5e-4, 60e5, PAR, G)
    cyl = HydraulicCylinder.equilibrium(5e-4, _load(spring, 5e-4), PAR)
    run = simulate_coupled(_bench(h, spring), cyl, 5e-4, 0.2, lambda k, x, p: 0.0, v_init=0.05)
    assert np.all(np.isfinite(run["p_c"])) and run["p_c"].min() >= PAR.p_cav
    assert np.abs(run["dx_r"][-20:]).max() < 1e-6
    assert run["x_r"][-1] == pytest.approx(5e-4, abs=1e-4)


@pytest.mark.parametrize("h", [5e-4, 1e-3])
def test_coupled_energy_does_not_grow_without_friction(h):
    par = replace(PAR, d_r=0.0)
    spring = LinearSpringLoad.for_equilibrium(7.8e4, MID, par.p_c0, par, G)
    cyl = HydraulicCylinder.equilibrium(MID, _load(spring, MID, par), par)
    model = make_actuator_bench(par, spring, G, h)
    states = []
    ctrl = lambda k, x, p: (states.append(cyl.get_state()), 0.0)[1]  # noqa: E731
    run = simulate_coupled(model, cyl, MID, 0.5, ctrl, v_init=0.02)
    s = np.array(states)
    V = par.volume(MID)
    dp_c, dp_v = s[:, 0] - par.p_c0, s[:, 1] - par.p_c0
    E = (0.5 * par.m_r * run["dx_r"] ** 2 + 0.5 * spring.c_c * (run["x_r"] - MID) ** 2
         + 0.5 * V / par.beta * dp_c**2 + 0.5 * par.C_h * dp_v**2 + 0.5 * par.L_h * s[:, 2] ** 2)
    assert E.max() <= E[0] * 1.02
    assert E[-1] < E[0]


def test_coupled_matches_reference_on_validation_input():
    spring = bench_spring(PAR)
    w = validation_reference(MID, hold=0.2)[:1001]
    ctrl = PController(120.0)
    x0 = equilibrium_state(MID, _load(spring, MID), PAR)
    ref = simulate_reference(x0, 1.0, lambda t, x: ctrl.update(w[int(round(t / 1e-3))], x[0]),
                             spring=spring, g_axis=G, control_period=1e-3)
    cyl = HydraulicCylinder.equilibrium(MID, _load(spring, MID), PAR)
    run = simulate_coupled(_bench(5e-4, spring), cyl, MID, 1.0, lambda k, x, p: ctrl.update(w[k], x))
    assert nrms(run["x_r"], ref.x[:, 0]) < 0.005
    assert nrms(run["p_c"], ref.x[:, 2]) < 0.02


def test_substeps_converge_to_reference_at_1ms():
    # At h = 1 ms the oil-column mode is under-resolved; splitting the step brings the element
    # closer to the stiff reference.
    spring = bench_spring(PAR)
    w = validation_reference(MID, hold=0.2)[:1001]
    ctrl = PController(120.0)
    x0 = equilibrium_state(MID, _load(spring, MID), PAR)
    ref = simulate_reference(x0, 1.0, lambda t, x: ctrl.update(w[int(round(t / 1e-3))], x[0]),
                             spring=spring, g_axis=G, control_period=1e-3)
    errors = []
    for substeps in (1, 4):
        cyl = HydraulicCylinder.equilibrium(MID, _load(spring, MID), PAR, substeps=substeps)
        run = simulate_coupled(_bench(1e-3, spring), cyl, MID, 1.0, lambda k, x, p: ctrl.update(w[k], x))
        errors.append((nrms(run["x_r"], ref.x[:, 0]), nrms(run["p_c"], ref.x[:, 2])))
    (x1, p1), (x4, p4) = errors
    assert x1 < 0.005 and p1 < 0.02
    assert x4 < 0.5 * x1 and p4 < 0.6 * p1


def test_checkpoint_round_trip():
    spring = bench_spring(PAR)
    model = _bench(5e-4, spring)
    cyl = HydraulicCylinder.equilibrium(MID, _load(spring, MID), PAR)
    cyl.u = 3.0
    simulate_coupled(model, cyl, MID, 0.01, lambda k, x, p: 3.0)
    saved = cyl.get_state()
    a = simulate_coupled(model, cyl, saved[6], 0.02, lambda k, x, p: -2.0, v_init=saved[7])
    cyl.set_state(saved)
    b = simulate_coupled(model, cyl, saved[6], 0.02, lambda k, x, p: -2.0, v_init=saved[7])
    np.testing.assert_array_equal(a["p_c"], b["p_c"])
    with pytest.raises(ValueError, match="p_cav"):
        cyl.set_state((0.0,) * 8)


def test_voltage_clipped_and_signals():
    cyl = HydraulicCylinder()
    cyl.u = 25.0
    assert cyl.u == 10.0
    cyl.u = -25.0
    assert cyl.u == -10.0
    sig = cyl.signals()
    assert sig["force"] == pytest.approx(PAR.A * sig["p_c"])
    assert sig["P_supply"] == 0.0


def test_closed_loop_model_step_response_closed_form():
    model = ClosedLoopActuatorModel(5.0)
    a, b = model.omega_c, 1.0 / model.T_d
    dt = 1e-3
    t = dt * np.arange(1, 501)
    y = np.array([model.step(1.0, dt)[0] for _ in t])
    exact = 1.0 - (b * np.exp(-a * t) - a * np.exp(-b * t)) / (b - a)
    np.testing.assert_allclose(y, exact, atol=1e-12)
    assert y[-1] == pytest.approx(1.0, abs=1e-6)  # DC gain 1
    assert abs(model.frequency_response([0.0])[0]) == 1.0
    model.set_state((0.2, 0.1))
    assert model.get_state() == (0.2, 0.1)
    assert model.output()[1] == pytest.approx((0.2 - 0.1) / 3e-3)


H = 5e-4  # the rig's physics step


@pytest.mark.parametrize("theta_min", [0.55, 1.0])
def test_closed_valve_conserves_oil_volume(theta_min):
    # Valve closed (u = 0, spool at rest): no oil enters or leaves the tube and cylinder, so
    # each step's compressed volume V/beta dp_c + C_h dp_v equals the volume the rod displaced,
    # -A h qd_next (the rod moves h qd_next, as MuJoCo integrates it).
    rng = np.random.default_rng(5)
    cyl = HydraulicCylinder.equilibrium(MID, PAR.p_c0 * PAR.A, PAR, theta_min=theta_min)
    q, qd = MID, 0.0
    worst = 0.0
    for k in range(2000):  # +-0.2 mm at 5 Hz with jitter: pressures within +-40 bar
        qd_next = 0.005 * math.cos(2 * np.pi * 5.0 * H * (k + 1)) + 0.002 * rng.standard_normal()
        p_c, p_v = cyl.get_state()[:2]
        cyl.prepare(0.0, H, q, qd)
        cyl.commit(0.0, H, q + H * qd_next, qd_next)
        p_c1, p_v1 = cyl.get_state()[:2]
        stored = PAR.volume(q) / PAR.beta * (p_c1 - p_c) + PAR.C_h * (p_v1 - p_v)
        displaced = PAR.A * H * qd_next
        worst = max(worst, abs(stored + displaced) / (PAR.A * H * 0.005))
        q, qd = q + H * qd_next, qd_next
    assert cyl.valve_flow() == 0.0 and cyl.pressure > PAR.p_cav
    assert worst < 1e-10


@pytest.mark.parametrize("substeps", [1, 3])
@pytest.mark.parametrize("u", [0.0, -10.0])
def test_cavitation_holds_the_floor_and_recovers(substeps, u):
    # Fast extension (volume grows, p_c falls to the floor), then compression back.
    cyl = HydraulicCylinder.equilibrium(MID, PAR.p_c0 * PAR.A, PAR, substeps=substeps)
    cyl.u = u
    q = MID
    cavitating = 0
    for k in range(400):
        v = 0.8 if k < 60 else (-0.3 if k < 260 else 0.0)
        sf = cyl.prepare(0.0, H, q, v)
        if sf.damping == 0.0:  # a cavitating step: force A p_cav, no oil-column stiffness
            assert sf.force == PAR.A * PAR.p_cav
            cavitating += 1
        cyl.commit(0.0, H, q + H * v, v)
        q += H * v
        p_c, p_v = cyl.get_state()[:2]
        assert p_c >= PAR.p_cav and p_v >= PAR.p_cav
        if k == 260:
            cyl.u = 2.0
    assert cavitating > 0
    assert cyl.pressure > 10 * PAR.p_cav  # recovered


def test_missed_prediction_clamps_to_the_floor_and_commit_needs_prepare():
    cyl = HydraulicCylinder.equilibrium(MID, PAR.p_c0 * PAR.A, PAR)
    with pytest.raises(RuntimeError, match="prepare"):
        cyl.commit(0.0, H, MID, 0.0)
    # prepared at rest, committed with a fast extension: the affine map would go below p_cav
    sf = cyl.prepare(0.0, H, MID, 0.0)
    assert sf.force - sf.damping * 80.0 < PAR.A * PAR.p_cav
    cyl.commit(0.0, H, MID, 80.0)
    assert cyl.pressure == PAR.p_cav
    with pytest.raises(RuntimeError, match="prepare"):
        cyl.commit(0.0, H, MID, 0.0)  # one commit per prepare
    cyl.prepare(0.0, H, MID, 0.0)
    cyl.set_state(cyl.get_state())  # a restored state has no prepared step
    with pytest.raises(RuntimeError, match="prepare"):
        cyl.commit(0.0, H, MID, 0.0)


def test_affine_force_matches_committed_pressure():
    # prepare's force - damping * qd_next is A times the theta-weighted cylinder pressure of the
    # step taken at qd_next: with theta = 1 (backward Euler) that is A p_c at the step's end.
    cyl = HydraulicCylinder.equilibrium(MID, PAR.p_c0 * PAR.A, PAR, theta_min=1.0)
    cyl.u = 1.5
    for qd_next in (-0.05, 0.0, 0.03):
        saved = cyl.get_state()
        sf = cyl.prepare(0.0, H, MID, 0.01)
        assert sf.damping > 0.0
        cyl.commit(0.0, H, MID + H * qd_next, qd_next)
        assert sf.force - sf.damping * qd_next == pytest.approx(PAR.A * cyl.pressure, rel=1e-12)
        cyl.set_state(saved)


def test_kernels_run_as_plain_python():
    # NUMBA_DISABLE_JIT=1 runs the kernels' source as Python: same numbers as compiled.
    import os
    import subprocess
    import sys

    script = (
        "import numpy as np\n"
        "from hybridsusp_mj.hydraulics import *\n"
        "p = HydraulicParams()\n"
        "cyl = HydraulicCylinder.equilibrium(0.04, p.p_c0 * p.A, p, substeps=2)\n"
        "pc = ActuatorPositionController(ActuatorControlParams.from_hydraulics(p, compensation='orifice'))\n"
        "pc.reset(0.04)\n"
        "servo = ClosedLoopActuatorModel(5.0, x0=0.04)\n"
        "out = []\n"
        "q, qd = 0.04, 0.0\n"
        "for k in range(300):\n"
        "    w = 0.04 + 0.01 * np.sin(0.05 * k)\n"
        "    if k % 2 == 0:\n"
        "        cyl.u = pc.update(w, q, cyl.pressure)\n"
        "        out.append(servo.step(w, 1e-3)[0])\n"
        "    sf = cyl.prepare(0.0, 5e-4, q, qd)\n"
        "    qd1 = (sf.force - 67e5 * p.A) / 5e4\n"
        "    cyl.commit(0.0, 5e-4, q + 5e-4 * qd1, qd1)\n"
        "    q, qd = q + 5e-4 * qd1, qd1\n"
        "    out.extend(cyl.get_state())\n"
        "print(np.array(out, dtype=float).view(np.uint64).sum() % 2**61)\n"
    )
    runs = []
    for jit in ("0", "1"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=jit)
        done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
        runs.append(done.stdout.strip())
    assert runs[0] == runs[1]


def test_closed_loop_model_bandwidth_eq14():
    # eq. 14: a first-order reference low-pass of cutoff f_c in series with the T_d lag; the
    # stepped (exact zero-order-hold) model follows a sinusoid with that gain and phase.
    model = ClosedLoopActuatorModel(5.0)
    f_c, T_d = 5.0, model.T_d
    for f in (1.0, 5.0, 12.0):
        expected = 1.0 / ((1.0 + 1j * f / f_c) * (1.0 + 2j * np.pi * f * T_d))
        assert model.frequency_response([f])[0] == pytest.approx(expected, rel=1e-12)
        dt = 1e-4
        t = dt * np.arange(int(round(6.0 / f / dt)))
        model.reset(0.0)
        # reference held over each sample from its start: half a sample's delay
        x = np.array([model.step(math.sin(2 * np.pi * f * tk), dt)[0] for tk in t])
        late = t >= 3.0 / f
        basis = np.column_stack([np.sin(2 * np.pi * f * t[late]), np.cos(2 * np.pi * f * t[late])])
        (a, b), *_ = np.linalg.lstsq(basis, x[late], rcond=None)
        measured = complex(a, b) * np.exp(-1j * np.pi * f * dt)  # undo the hold's half-sample delay
        assert measured == pytest.approx(expected, rel=2e-3)
    # the -3 dB point lies below f_c (the lag adds attenuation), within the lag's share
    freqs = np.linspace(1.0, 10.0, 90001)
    f3 = freqs[np.argmax(np.abs(model.frequency_response(freqs)) < 10 ** (-3 / 20))]
    assert 0.95 * f_c < f3 < f_c
