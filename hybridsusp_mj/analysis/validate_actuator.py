"""Validation of the hydraulic actuator models against each other and the report's numbers.

:func:`run_actuator_validation` measures the static valve gains (orifice and linear valve law,
beside the report's measured ones), the closed-loop frequency
responses of the controlled actuator (nonlinear reference model against report eq. 14), the
eq. 14 fit on a random reference, and the in-MuJoCo coupling (:class:`HydraulicCylinder` on a
small "actuator bench") against :func:`simulate_reference` on the report's Fig. 9 input. It
writes PNG plots and returns a JSON-able summary.

Bench load (assumption): ``c_c = 7.8e4 N/m``, rod extending upward against gravity, ``F_c0``
chosen so that the rod rests at mid-stroke with ``p_c = p_c0 = 67 bar``.
NRMS errors are ``rms(y - y_ref) / std(y_ref)`` (the normalisation of MATLAB's ``goodnessOfFit``).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from hybridsusp_mj.atomic_files import save_figure  # noqa: E402
from hybridsusp_mj.hydraulics import (  # noqa: E402
    ActuatorControlParams,
    ActuatorPositionController,
    ClosedLoopActuatorModel,
    HydraulicCylinder,
    HydraulicParams,
    LinearSpringLoad,
    PController,
    compensation_comparison,
    equilibrium_state,
    simulate_reference,
)

__all__ = [
    "BENCH_C_C",
    "BENCH_G_AXIS",
    "REPORT_STATIC_GAINS",
    "bench_spring",
    "make_actuator_bench",
    "simulate_coupled",
    "nrms",
    "validation_reference",
    "random_reference",
    "controlled_reference_run",
    "measure_static_gains",
    "measure_closed_loop",
    "run_actuator_validation",
]

BENCH_C_C = 7.8e4
"""Load spring stiffness of the bench (N/m), assumption."""
BENCH_G_AXIS = -9.81
"""Gravity along the rod's extension axis on the bench (m/s^2): the rod extends upward."""
_DT_CTRL = 1e-3
REPORT_STATIC_GAINS = {"pos": 8.9, "neg": 18.2}
"""Inverse static velocity gains the report measured (V/(m/s)), extending and retracting (3.2.2)."""
"""Controller sample period (s), the report's validation setting."""


def bench_spring(params: HydraulicParams = HydraulicParams(), g_axis: float = BENCH_G_AXIS) -> LinearSpringLoad:
    """Bench spring: ``c_c = 7.8e4 N/m``, rod at rest at mid-stroke with ``p_c = p_c0``."""
    return LinearSpringLoad.for_equilibrium(BENCH_C_C, 0.5 * params.stroke, params.p_c0, params, g_axis)


def make_actuator_bench(
    params: HydraulicParams,
    spring: LinearSpringLoad,
    g_axis: float = BENCH_G_AXIS,
    h: float = 5e-4,
    integrator: str = "euler",
) -> mujoco.MjModel:
    """Compile the actuator bench: slide joint "actuator" (mass ``m_r``, damping ``d_r``,
    limited to ``0 .. stroke``) and the load spring as a fixed tendon.

    The tendon spring gives the joint ``-c_c (coef q - L0) coef``; ``coef = +-1`` is chosen so
    that ``L0 >= 0`` (MuJoCo reads a negative spring length as "from qpos_spring"). The limit uses
    ``solref = (2 h, 1)``, the stiffest MuJoCo allows at this step (assumption).
    """
    integrators = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
    if integrator not in integrators:
        raise ValueError(f"integrator must be one of {tuple(integrators)}, got {integrator!r}")
    spec = mujoco.MjSpec()
    spec.modelname = "actuator_bench"
    spec.option.timestep = h
    spec.option.integrator = integrators[integrator]
    spec.option.gravity = [0.0, 0.0, g_axis]
    rod = spec.worldbody.add_body(
        name="rod", mass=params.m_r, inertia=[1e-3, 1e-3, 1e-3], explicitinertial=True
    )
    rod.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.01, 0.05, 0.0], contype=0, conaffinity=0,
        mass=0.0,
    )
    rod.add_joint(
        name="actuator", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0],
        range=[0.0, params.stroke], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        damping=params.d_r, solref_limit=[2.0 * h, 1.0],
    )
    L0 = -spring.F_c0 / spring.c_c
    coef = 1.0 if L0 >= 0.0 else -1.0
    tendon = spec.add_tendon(name="load_spring", stiffness=spring.c_c, springlength=[abs(L0), abs(L0)])
    tendon.wrap_joint("actuator", coef)
    return spec.compile()


def simulate_coupled(
    model: mujoco.MjModel,
    cylinder: HydraulicCylinder,
    x_init: float,
    t_end: float,
    controller: Callable[[int, float, float], float],
    control_period: float = _DT_CTRL,
    v_init: float = 0.0,
) -> dict[str, np.ndarray]:
    """Step the bench with the cylinder: prepare, set ``qfrc_applied`` and ``dof_damping``,
    ``mj_step1``, ``mj_step2``, commit.

    The element's damping is written to ``dof_damping`` *before* ``mj_step1``, so that the
    passive force of that step (computed in ``mj_step1``) and the implicit integration use the
    same coefficient and the joint force is exactly ``force - damping * qvel_next``.
    ``controller(k, x_r, p_c)`` is called at sample ``k`` (every ``control_period``) and returns
    the valve voltage. Returns the samples ``t, x_r, dx_r, p_c, u``.
    """
    h = model.opt.timestep
    ratio = int(round(control_period / h))
    if ratio < 1 or abs(ratio * h - control_period) > 1e-9 * control_period:
        raise ValueError(f"control_period {control_period} must be a whole multiple of h = {h}")
    data = mujoco.MjData(model)
    j = model.joint("actuator")
    qadr, dadr = int(j.qposadr[0]), int(j.dofadr[0])
    d_joint = float(model.dof_damping[dadr])
    data.qpos[qadr] = x_init
    data.qvel[dadr] = v_init
    n_samples = int(round(t_end / control_period))
    out = np.empty((n_samples + 1, 5))
    step = 0
    try:
        for k in range(n_samples + 1):
            p_c = cylinder.get_state()[0]
            x_r = float(data.qpos[qadr])
            cylinder.u = controller(k, x_r, p_c)
            out[k] = (k * control_period, x_r, data.qvel[dadr], p_c, cylinder.u)
            if k == n_samples:
                break
            for _ in range(ratio):
                t = step * h
                sf = cylinder.prepare(t, h, float(data.qpos[qadr]), float(data.qvel[dadr]))
                data.qfrc_applied[dadr] = sf.force
                model.dof_damping[dadr] = d_joint + sf.damping
                mujoco.mj_step1(model, data)
                mujoco.mj_step2(model, data)
                cylinder.commit(t, h, float(data.qpos[qadr]), float(data.qvel[dadr]))
                step += 1
    finally:
        model.dof_damping[dadr] = d_joint
    return {"t": out[:, 0], "x_r": out[:, 1], "dx_r": out[:, 2], "p_c": out[:, 3], "u": out[:, 4]}


def nrms(y: np.ndarray, y_ref: np.ndarray) -> float:
    """``rms(y - y_ref) / std(y_ref)``."""
    y, y_ref = np.asarray(y, float), np.asarray(y_ref, float)
    return float(np.sqrt(np.mean((y - y_ref) ** 2)) / np.std(y_ref))


def _lowpass(x: np.ndarray, f_c: float, dt: float) -> np.ndarray:
    a = math.exp(-2.0 * math.pi * f_c * dt)
    y = np.empty_like(x)
    acc = 0.0
    for i, xi in enumerate(x):
        acc = a * acc + (1.0 - a) * xi
        y[i] = acc
    return y


def validation_reference(
    x_mid: float, seed: int = 0, hold: float = 0.5, noise_std: float = 4e-3, dt: float = _DT_CTRL
) -> np.ndarray:
    """Report Fig. 9 input, sampled every ``dt``: steps of several amplitudes around ``x_mid``
    (held ``hold`` s each) plus seeded white noise through a first-order 20 Hz low-pass."""
    steps = np.array([0.0, 10.0, -5.0, 20.0, -15.0, 5.0, -25.0, 0.0]) * 1e-3
    n_hold = int(round(hold / dt))
    w = x_mid + np.repeat(steps, n_hold)
    rng = np.random.default_rng(seed)
    return np.append(w + _lowpass(rng.standard_normal(w.size) * noise_std, 20.0, dt), x_mid)


def random_reference(x_mid: float, t_end: float, seed: int = 1, rms: float = 8e-3, f_c: float = 3.0,
                     dt: float = _DT_CTRL) -> np.ndarray:
    """Band-limited random reference: white noise through two first-order ``f_c`` low-passes,
    scaled to ``rms``, around ``x_mid``."""
    rng = np.random.default_rng(seed)
    n = int(round(t_end / dt)) + 1
    y = _lowpass(_lowpass(rng.standard_normal(n), f_c, dt), f_c, dt)
    return x_mid + rms * y / np.std(y)


def controlled_reference_run(
    w: np.ndarray,
    params: HydraulicParams,
    spring: LinearSpringLoad,
    ctrl_params: ActuatorControlParams,
    g_axis: float = BENCH_G_AXIS,
    dt: float = _DT_CTRL,
    rtol: float = 1e-7,
):
    """Nonlinear closed loop: reference model plus :class:`ActuatorPositionController` on the
    sampled reference ``w`` (starting at rest at ``w[0]``)."""
    ctrl = ActuatorPositionController(ctrl_params, dt)
    ctrl.reset(w[0])
    x0 = equilibrium_state(w[0], spring.force(w[0]) - params.m_r * g_axis, params)
    ctrl_u = lambda t, x: ctrl.update(w[int(round(t / dt))], x[0], x[2])  # noqa: E731
    return simulate_reference(
        x0, (w.size - 1) * dt, ctrl_u, params=params, spring=spring, g_axis=g_axis,
        control_period=dt, rtol=rtol,
    )


def measure_static_gains(
    params: HydraulicParams, spring: LinearSpringLoad, g_axis: float = BENCH_G_AXIS, v_ramp: float = 0.05
) -> dict[str, float]:
    """Inverse static velocity gains around the equilibrium, report-style ramp excitation.

    The P-controller (k_p = 120) tracks a ramp of ``+-v_ramp`` through mid-stroke, starting at
    rest 20 mm before it; the gain is ``mean(u) / mean(dx_r)`` while ``|x_r - x_mid| < 2 mm``.
    """
    x_mid = 0.5 * params.stroke
    pc = PController(120.0, params.u_max)
    out = {}
    for name, sgn in (("pos", 1.0), ("neg", -1.0)):
        x_start = x_mid - sgn * 0.02
        t_end = 0.04 / v_ramp
        x0 = equilibrium_state(x_start, spring.force(x_start) - params.m_r * g_axis, params)
        res = simulate_reference(
            x0, t_end, lambda t, x, x_start=x_start, sgn=sgn: pc.update(x_start + sgn * v_ramp * t, x[0]),
            params=params,
            spring=spring, g_axis=g_axis, control_period=_DT_CTRL, rtol=1e-7,
        )
        sel = np.abs(res.x[:, 0] - x_mid) < 2e-3
        out[name] = float(np.mean(res.u[sel]) / np.mean(res.x[sel, 1]))
    return out


def measure_closed_loop(
    params: HydraulicParams,
    spring: LinearSpringLoad,
    bandwidth_hz: float,
    freqs: np.ndarray,
    amplitude: float = 1e-3,
    settle: float = 0.3,
    min_window: float = 0.5,
    compensation: str = "linear",
    g_axis: float = BENCH_G_AXIS,
) -> dict:
    """Closed-loop ``x_r / x_r*`` of the nonlinear controlled actuator, one sine at a time.

    Each run starts at rest at mid-stroke, applies ``amplitude * sin(2 pi f t)`` and reads the
    fundamental by a DFT over whole periods (at least ``min_window`` s) after ``settle`` s.
    One sine per run keeps the valve's asymmetric nonlinearity from leaking intermodulation
    into other lines. The eq. 14 model's response is evaluated in closed form.
    """
    freqs = np.asarray(freqs, float)
    x_mid = 0.5 * params.stroke
    cp = ActuatorControlParams.from_hydraulics(params, bandwidth_hz=bandwidth_hz, compensation=compensation)
    H = np.empty(freqs.size, complex)
    for i, f in enumerate(freqs):
        n_per = max(1, math.ceil(min_window * f))
        n_settle = int(round(settle / _DT_CTRL))
        n_meas = int(round(n_per / f / _DT_CTRL))
        t = np.arange(n_settle + n_meas + 1) * _DT_CTRL
        w = x_mid + amplitude * np.sin(2 * np.pi * f * t)
        res = controlled_reference_run(w, params, spring, cp, g_axis)
        seg = slice(n_settle, n_settle + n_meas)
        basis = np.exp(-2j * np.pi * f * t[seg])
        H[i] = (basis @ (res.x[seg, 0] - x_mid)) / (basis @ (w[seg] - x_mid))
    model = ClosedLoopActuatorModel(bandwidth_hz)
    fine = np.geomspace(0.1, 100.0, 4000)
    H14 = model.frequency_response(freqs)
    return {
        "freq_hz": freqs.tolist(),
        "mag_db": (20 * np.log10(np.abs(H))).tolist(),
        "phase_deg": np.degrees(np.unwrap(np.angle(H))).tolist(),
        "f_3db_hz": _f_3db(freqs, np.abs(H)),
        "eq14_mag_db": (20 * np.log10(np.abs(H14))).tolist(),
        "eq14_phase_deg": np.degrees(np.unwrap(np.angle(H14))).tolist(),
        "eq14_f_3db_hz": _f_3db(fine, np.abs(model.frequency_response(fine))),
    }


def _f_3db(freqs: np.ndarray, mag: np.ndarray) -> float | None:
    """First -3 dB crossing (log-interpolated); None if not within ``freqs``."""
    db = 20 * np.log10(mag)
    below = np.nonzero(db <= -3.0103)[0]
    if below.size == 0 or below[0] == 0:
        return None
    i = below[0]
    lf = np.interp(-3.0103, [db[i], db[i - 1]], [np.log(freqs[i]), np.log(freqs[i - 1])])
    return float(np.exp(lf))


def run_actuator_validation(outdir: Path, quick: bool = False,
                            progress: Callable[[str], None] | None = None) -> dict:
    """Run all checks, write the plots into ``outdir`` and return the summary dict.

    ``quick`` shortens every run (for tests); the numbers are then less precise.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    par = HydraulicParams()
    spring = bench_spring(par)
    x_mid = 0.5 * par.stroke
    result: dict = {}
    say = progress or (lambda _: None)
    say("static flow gains (ramps through mid-stroke), orifice and linear valve law")

    v_ramp = 0.1 if quick else 0.05
    gains = measure_static_gains(par, spring, v_ramp=v_ramp)
    result["static_gain_pos_V_per_mps"] = gains["pos"]
    result["static_gain_neg_V_per_mps"] = gains["neg"]
    linear = replace(par, valve_law="linear")
    result["static_gains_V_per_mps"] = {
        "orifice": gains,
        "linear": measure_static_gains(linear, bench_spring(linear), v_ramp=v_ramp),
        "report": dict(REPORT_STATIC_GAINS),
    }
    result["static_gain_method"] = (
        "reference model with the bench spring (c_c = 7.8e4 N/m, 67 bar at mid-stroke), "
        "P-controller k_p = 120 V/m at 1 ms tracking a ramp of +-%.2f m/s through mid-stroke; "
        "gain = mean(u)/mean(dx_r) while |x_r - x_mid| < 2 mm" % (0.1 if quick else 0.05)
    )

    freqs = np.array([0.5, 1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 20])
    if quick:
        freqs = np.array([1.0, 5.0, 10.0, 20.0])
    closed = {}
    for bw in (2.0, 5.0, 10.0):
        say(f"closed-loop frequency response at {bw:g} Hz bandwidth ({freqs.size} sines)")
        closed[f"{bw:g}Hz"] = measure_closed_loop(par, spring, bw, freqs)
    result["closed_loop"] = closed

    t_fit = 2.0 if quick else 5.0
    w = random_reference(x_mid, t_fit)
    eq14 = ClosedLoopActuatorModel(5.0, x0=w[0])
    x14 = np.array([w[0]] + [eq14.step(wk, _DT_CTRL)[0] for wk in w[:-1]])
    result["eq14_fit"] = {"bandwidth_hz": 5.0, "duration_s": t_fit, "reference_rms_m": float(np.std(w))}
    fits = {}
    say(f"eq. 14 against the nonlinear closed loop on a {t_fit:g} s random reference")
    for mode in ("linear", "orifice"):
        cp = ActuatorControlParams.from_hydraulics(par, compensation=mode)
        fits[mode] = controlled_reference_run(w, par, spring, cp).x[:, 0]
        result["eq14_fit"][f"nrms_x_r_{mode}_compensation"] = nrms(x14, fits[mode])
    res_t = np.arange(w.size) * _DT_CTRL

    w9 = validation_reference(x_mid, hold=0.25 if quick else 0.5)
    p_ctrl = PController(120.0, par.u_max)
    x0 = equilibrium_state(x_mid, spring.force(x_mid) - par.m_r * BENCH_G_AXIS, par)
    ref = simulate_reference(
        x0, (w9.size - 1) * _DT_CTRL, lambda t, x: p_ctrl.update(w9[int(round(t / _DT_CTRL))], x[0]),
        params=par, spring=spring, g_axis=BENCH_G_AXIS, control_period=_DT_CTRL,
    )
    coupled = {}
    runs = {}
    say("coupled MuJoCo actuator against the solve_ivp reference (the report's Fig. 9 input)")
    for h in (5e-4, 1e-3):
        model = make_actuator_bench(par, spring, BENCH_G_AXIS, h)
        cyl = HydraulicCylinder.equilibrium(x_mid, spring.force(x_mid) - par.m_r * BENCH_G_AXIS, par)
        run = simulate_coupled(model, cyl, x_mid, (w9.size - 1) * _DT_CTRL, lambda k, x, p: p_ctrl.update(w9[k], x))
        runs[h] = run
        coupled[f"h_{h * 1e3:g}ms"] = {"nrms_x_r": nrms(run["x_r"], ref.x[:, 0]),
                                       "nrms_p_c": nrms(run["p_c"], ref.x[:, 2])}
    result["coupled_vs_reference"] = coupled
    result["equilibrium_pressure_bar"] = (spring.force(x_mid) - par.m_r * BENCH_G_AXIS) / par.A / 1e5

    cp = ActuatorControlParams.from_hydraulics(par)
    comp = compensation_comparison(cp)
    at_p_c0 = compensation_comparison(cp, np.array([par.p_c0]))
    result["compensation_at_p_c0"] = {
        k: float(at_p_c0[k][0]) for k in ("linear_pos", "linear_neg", "orifice_pos", "orifice_neg")
    }

    _plot_fig9(outdir / "fig9_coupled_vs_reference.png", ref, runs)
    _plot_fig12(outdir / "fig12_eq14_vs_nonlinear.png", res_t, w, fits, x14)
    _plot_bode(outdir / "bode_closed_loop.png", closed)
    _plot_compensation(outdir / "compensation_factors.png", comp)
    return result


def _plot_fig9(path: Path, ref, runs: dict) -> None:
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    ax[0].plot(ref.t, ref.x[:, 0] * 1e3, "k", lw=1.5, label="reference (solve_ivp)")
    ax[1].plot(ref.t, ref.x[:, 2] / 1e5, "k", lw=1.5, label="reference (solve_ivp)")
    for h, run in runs.items():
        ax[0].plot(run["t"], run["x_r"] * 1e3, "--", lw=1, label=f"MuJoCo coupled, h = {h * 1e3:g} ms")
        ax[1].plot(run["t"], run["p_c"] / 1e5, "--", lw=1, label=f"MuJoCo coupled, h = {h * 1e3:g} ms")
    ax[0].set_ylabel("x_r (mm)")
    ax[1].set_ylabel("p_c (bar)")
    ax[1].set_xlabel("t (s)")
    ax[0].legend(fontsize=8)
    ax[0].set_title("P-controlled actuator (k_p = 120 V/m), report Fig. 9 input")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _plot_fig12(path: Path, t, w, fits: dict, x14) -> None:
    fig, ax = plt.subplots(figsize=(8, 4.6))
    ax.plot(t, w * 1e3, color="0.7", lw=1, label="reference x_r*")
    for mode, x_nl in fits.items():
        ax.plot(t, x_nl * 1e3, lw=1.2, label=f"nonlinear closed loop (5 Hz), {mode} compensation")
    ax.plot(t, x14 * 1e3, "r--", lw=1, label="eq. 14 model")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("x_r (mm)")
    ax.set_title("Actuator on a random reference: eq. 14 second-order model against the nonlinear "
                 "closed loop (the report's Fig. 12)", fontsize=9)
    ax.legend(fontsize=8, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)  # below the data
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _plot_bode(path: Path, closed: dict) -> None:
    fig, ax = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for i, (name, d) in enumerate(closed.items()):
        col = f"C{i}"
        ax[0].semilogx(d["freq_hz"], d["mag_db"], "o-", color=col, label=f"nonlinear, {name}")
        ax[0].semilogx(d["freq_hz"], d["eq14_mag_db"], "--", color=col, label=f"eq. 14, {name}")
        ax[1].semilogx(d["freq_hz"], d["phase_deg"], "o-", color=col)
        ax[1].semilogx(d["freq_hz"], d["eq14_phase_deg"], "--", color=col)
    ax[0].axhline(-3.0, color="0.5", lw=0.8, ls=":", label="-3 dB (bandwidth)")
    ax[0].set_ylabel("|x_r / x_r*| (dB)")
    ax[0].set_title("Closed-loop actuator x_r / x_r* at three reference bandwidths: nonlinear model "
                    "(markers) and eq. 14 (dashed)", fontsize=9)
    ax[1].set_ylabel("phase (deg)")
    ax[1].set_xlabel("f (Hz)")
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _plot_compensation(path: Path, comp: dict) -> None:
    fig, ax = plt.subplots(figsize=(7, 4))
    p = comp["p_c"] / 1e5
    ax.plot(p, comp["linear_pos"], "C0-", label="linear (eq. 13), u >= 0")
    ax.plot(p, comp["linear_neg"], "C1-", label="linear (eq. 13), u < 0")
    ax.plot(p, comp["orifice_pos"], "C0--", label="orifice (eq. 4), u >= 0")
    ax.plot(p, comp["orifice_neg"], "C1--", label="orifice (eq. 4), u < 0")
    ax.axvline(67.0, color="0.5", lw=0.8, ls=":", label="67 bar (mid-stroke equilibrium)")
    ax.set_xlabel("p_c (bar)")
    ax.set_ylabel("flow factor f (-)")
    ax.set_title("Pressure compensation of the valve command: linear (eq. 13) and orifice (eq. 4)",
                 fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
