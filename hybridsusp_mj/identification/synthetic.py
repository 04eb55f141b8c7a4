"""Synthetic records with known parameters: the rig's models run on the excitation signals, plus
sensor noise and quantisation. The yardstick of the identification (tests, the benchmark) and a
way to try the workflow without a rig.

Actuator: the MuJoCo validation bench (:func:`~hybridsusp_mj.analysis.validate_actuator.make_actuator_bench`,
the cylinder element coupled to MuJoCo) under the report's P controller ``k_p = 120 V/m`` on
:func:`~hybridsusp_mj.identification.excitation.actuator_excitation`; ``friction`` adds MuJoCo
Coulomb friction on the rod (``frictionloss``), a structure the identified model lacks. Damper:
the damper element on :func:`~hybridsusp_mj.identification.excitation.damper_excitation`.
Sensors (assumptions, typical of a rig): stroke 5 um rms noise on a 1 um grid, pressure 0.05 bar
rms on a 400 Pa grid (16 bit over 250 bar), force 20 N rms on a 5 N grid, the valve voltage
through a 12-bit DAC over +-10 V (the recorded command is the applied one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybridsusp_mj.damper import DamperDynamicsParams, DamperMapParams
from hybridsusp_mj.hydraulics import HydraulicParams
from hybridsusp_mj.identification.data import Record

__all__ = ["SensorNoise", "synthetic_actuator_record", "synthetic_damper_record"]


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations and quantisation steps of the sensors (SI units)."""

    x_r: tuple[float, float] = (5e-6, 1e-6)
    p_c: tuple[float, float] = (5e3, 400.0)
    F_d: tuple[float, float] = (20.0, 5.0)
    u_step: float = 20.0 / 4096


def _sensor(values: np.ndarray, noise: tuple[float, float], rng: np.random.Generator) -> np.ndarray:
    std, step = noise
    noisy = values + std * rng.standard_normal(values.size)
    return np.round(noisy / step) * step if step > 0 else noisy


def synthetic_actuator_record(params: HydraulicParams, duration: float, seed: int = 0, friction: float = 0.0,
                              noise: SensorNoise = SensorNoise(), h: float = 5e-4,
                              reference: np.ndarray | None = None) -> tuple[Record, dict]:
    """A bench record of ``duration`` s at 1 kHz with ``params`` as the truth, and the bench load
    (``c_c``, ``F_c0``, ``g_axis``) it ran with; ``reference`` replaces the excitation (m, per ms).
    A zero quantisation step leaves a sensor unquantised."""
    from hybridsusp_mj.analysis.validate_actuator import (
        BENCH_G_AXIS,
        bench_spring,
        make_actuator_bench,
        simulate_coupled,
    )
    from hybridsusp_mj.hydraulics import HydraulicCylinder, PController
    from hybridsusp_mj.identification.excitation import actuator_excitation

    dt = 1e-3
    spring = bench_spring(params)
    w = actuator_excitation(duration, params.stroke, dt, seed=seed) if reference is None else np.asarray(reference)
    x_mid = 0.5 * params.stroke
    model = make_actuator_bench(params, spring, BENCH_G_AXIS, h)
    model.dof_frictionloss[0] = friction
    cylinder = HydraulicCylinder.equilibrium(x_mid, spring.force(x_mid) - params.m_r * BENCH_G_AXIS, params)
    controller = PController(120.0, params.u_max)
    q = noise.u_step

    def command(k: int, x: float, p: float) -> float:
        u = controller.update(w[k], x)
        return round(u / q) * q if q > 0 else u

    run = simulate_coupled(model, cylinder, x_mid, (w.size - 1) * dt, command, control_period=dt)
    rng = np.random.default_rng(seed + 1000)
    signals = {"u": run["u"], "x_r": _sensor(run["x_r"], noise.x_r, rng), "p_c": _sensor(run["p_c"], noise.p_c, rng),
               "w": w}
    load = {"c_c": spring.c_c, "F_c0": spring.F_c0, "g_axis": BENCH_G_AXIS}
    return Record(time=run["t"], signals=signals, source="synthetic actuator record"), load


def synthetic_damper_record(map_params: DamperMapParams, dynamics: DamperDynamicsParams, duration: float,
                            seed: int = 0, noise: SensorNoise = SensorNoise(), h: float = 5e-4) -> Record:
    """A damper record of ``duration`` s at 1 kHz with the map and lags as the truth."""
    from hybridsusp_mj.identification.damper_fit import simulate_damper
    from hybridsusp_mj.identification.excitation import damper_excitation

    dt = 1e-3
    ex = damper_excitation(duration, dt, i_max=map_params.i_max, seed=seed)
    time = np.arange(ex["v"].size) * dt
    signals = {"v": ex["v"], "i_c_cmd": ex["i_c_cmd"], "i_r_cmd": ex["i_r_cmd"]}
    clean = simulate_damper(Record(time, {**signals, "F_d": np.zeros_like(time)}), map_params, dynamics, h)
    rng = np.random.default_rng(seed + 1000)
    return Record(time=time, signals={**signals, "F_d": _sensor(clean, noise.F_d, rng)},
                  source="synthetic damper record")
