"""The rig's frequency responses from the series actuator's reference against its linear model.

:func:`measure_rig_frf` drives the slow-active rig on a flat road with a random-phase multisine
reference (the CVD at its passive current) and estimates, by Welch's averaged cross spectra
(``H = S_ur / S_uu``, ``scipy.signal.csd`` and ``welch``), the responses of the body
acceleration, the tire force and the actuator's extension to the reference, with each one's
coherence. :func:`model_frf` gives the same responses of the linear plant
(:func:`hybridsusp_mj.linear.plants.add_series_actuator`), its CVD linearised at the strut
velocity the run measured (:func:`~hybridsusp_mj.linear.design.cvd_equivalent_damping`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import csd, welch

from hybridsusp_mj.control import Commands
from hybridsusp_mj.linear.design import cvd_equivalent_damping
from hybridsusp_mj.linear.plants import QuarterCar, add_series_actuator, quarter_car_plant

__all__ = ["MultisineReference", "RigFrf", "measure_rig_frf", "model_frf", "FRF_OUTPUTS"]

FRF_OUTPUTS = ("body_acc", "tire_force", "stroke")
"""Responses to the actuator reference: body acceleration (m/s^2), tire force (N), extension (m)."""


@dataclass
class MultisineReference:
    """Actuator reference ``x0 + sum_k a cos(2 pi f_k t + phi_k)``: every multiple of
    ``resolution_hz`` from it up to ``top_hz``, equal amplitudes of ``rms`` (m) in all, random
    phases of ``seed`` (a flat reference spectrum with a low crest factor)."""

    rms: float = 0.004
    top_hz: float = 40.0
    resolution_hz: float = 0.25
    seed: int = 0

    def reset(self, rig) -> None:
        self.x0 = rig.actuator_operating_point
        self.frequencies = np.arange(1, int(round(self.top_hz / self.resolution_hz)) + 1) * self.resolution_hz
        self.phases = np.random.default_rng(self.seed).uniform(0.0, 2 * math.pi, self.frequencies.size)
        self.amplitude = self.rms * math.sqrt(2.0 / self.frequencies.size)

    def offset(self, t: np.ndarray | float) -> np.ndarray:
        """The reference less ``x0`` (m) at times ``t``."""
        t = np.asarray(t, dtype=float)
        angles = 2 * math.pi * np.multiply.outer(t, self.frequencies) + self.phases
        return self.amplitude * np.cos(angles).sum(axis=-1)

        self.issued: list[tuple[float, float]] = []

    def update(self, t: float, y) -> Commands:
        return Commands(actuator_reference=self.x0 + float(self.offset(t)))


@dataclass
class RigFrf:
    """Measured responses to the reference offset at ``frequency_hz``, each with its coherence,
    and the RMS strut velocity of the run (m/s)."""

    frequency_hz: np.ndarray
    response: dict[str, np.ndarray]
    coherence: dict[str, np.ndarray]
    strut_vel_rms: float


def measure_rig_frf(actuator_mode: str = "servo", duration: float = 40.0, settle: float = 2.0,
                    reference: MultisineReference | None = None, segment: float = 4.0) -> RigFrf:
    """Run the slow-active rig with the multisine reference on a flat road and estimate the
    responses (Welch segments of ``segment`` s, Hann window, half overlap) after ``settle`` s."""
    from hybridsusp_mj.rig import build_rig
    from hybridsusp_mj.roads import parse_road_spec
    from hybridsusp_mj.scenario import scene_path
    from hybridsusp_mj.simulator import Simulator
    from hybridsusp_mj.suspension import Suspension, SuspensionSettings

    reference = reference or MultisineReference()
    rig = build_rig(xml=scene_path("slow_active"))
    suspension = Suspension(rig, SuspensionSettings(configuration="slow_active", actuator_mode=actuator_mode,
                                                    estimator="integrator"), controller=reference)
    sim = Simulator(rig, road=parse_road_spec("zero"), suspension=suspension)
    rec = sim.run(settle + duration)
    keep = rec.time >= settle
    t = rec.time[keep]
    fs = 1.0 / float(np.median(np.diff(t)))
    u = rec["actuator_reference"][keep] - reference.x0  # as the rig applied it
    signals = {"body_acc": rec["body_acc"][keep], "tire_force": rec["tire_force"][keep],
               "stroke": rec["actuator_pos"][keep]}
    nperseg = int(round(segment * fs))
    f, s_uu = welch(u, fs, nperseg=nperseg)
    response, coherence = {}, {}
    for name, y in signals.items():
        _, s_uy = csd(u, y, fs, nperseg=nperseg)
        _, s_yy = welch(y, fs, nperseg=nperseg)
        response[name] = s_uy / s_uu
        coherence[name] = np.abs(s_uy) ** 2 / (s_uu * s_yy)
    strut_vel = float(np.std(rec["strut_vel"][keep]))
    return RigFrf(f, response, coherence, strut_vel)


def model_frf(car: QuarterCar, actuator: tuple[np.ndarray, np.ndarray], strut_vel_rms: float,
              frequency_hz: np.ndarray, current: float, damper_map=None) -> dict[str, np.ndarray]:
    """The linear plant's responses (:data:`FRF_OUTPUTS`) to the series actuator's reference,
    the CVD at ``current`` as the linear damper equivalent at ``strut_vel_rms``."""
    plant = quarter_car_plant(car, cvd_equivalent_damping(strut_vel_rms, current, damper_map))
    j = add_series_actuator(plant, car, *actuator)
    plant.output("tire_force", plant.C["wheel_load"] * car.static_wheel_load)
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
    n = plant.A.shape[0]
    b = plant.B_control[:, j]
    x = np.array([np.linalg.solve(si * np.eye(n) - plant.A, b) for si in s])
    return {name: x @ plant.C[name] + plant.D[name][j] for name in FRF_OUTPUTS}
