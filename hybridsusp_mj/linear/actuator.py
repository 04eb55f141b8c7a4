"""The series actuator's loaded position loop as identified on the rig: a low-order fit of its
response from reference to extension, the design plant's actuator where eq. 14 alone is not the
rig's (docs/physics.md P45-P47).

``x_r / x_r* = (1 + s/z) / ((1 + s/p_1)(1 + s/p_2)(1 + 2 zeta s/omega + s^2/omega^2))``: unit
static gain, relative degree three (so the rod's acceleration is a function of the loop's states
and input), fitted by :func:`fit_actuator_loop` to the rig's measured response
(:func:`hybridsusp_mj.analysis.plant_frf.measure_rig_frf`).
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass

import control
import numpy as np
from scipy.linalg import matrix_balance
from scipy.optimize import least_squares

__all__ = ["ActuatorLoop", "fit_actuator_loop", "IDENTIFIED_LOOPS", "actuator_loop", "ACTUATOR_MODELS",
           "design_actuator"]

ACTUATOR_MODELS = ("hydraulic", "servo", "eq14")
"""Design models of the series actuator: the identified loops of the rig's two actuator modes,
or report eq. 14 alone."""


@dataclass(frozen=True)
class ActuatorLoop:
    """Zero ``z``, real poles ``p_1``, ``p_2`` and the pole pair ``omega``, ``zeta`` (rad/s, -)."""

    zero: float
    pole_1: float
    pole_2: float
    omega: float
    zeta: float

    def transfer_function(self) -> control.TransferFunction:
        z, p1, p2, w, zeta = astuple(self)
        num = [1.0 / z, 1.0]
        den = np.polymul(np.polymul([1.0 / p1, 1.0], [1.0 / p2, 1.0]), [1.0 / w**2, 2 * zeta / w, 1.0])
        return control.tf(num, den)

    def frequency_response(self, f_hz: np.ndarray) -> np.ndarray:
        """Complex ``x_r / x_r*`` at ``f_hz``."""
        s = 2j * np.pi * np.asarray(f_hz, dtype=float)
        z, p1, p2, w, zeta = astuple(self)
        return (1 + s / z) / ((1 + s / p1) * (1 + s / p2) * (1 + 2 * zeta * s / w + (s / w) ** 2))

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, c)`` of a state-space realisation (extension ``x_r = c x``)."""
        ss = control.ss(self.transfer_function())
        # balanced (scipy matrix_balance), so that the states are of one order and an LQ gain on
        # them is too
        A, T = matrix_balance(np.asarray(ss.A), permute=False)
        return A, np.linalg.solve(T, np.asarray(ss.B)[:, 0]), np.asarray(ss.C)[0] @ T


def fit_actuator_loop(f_hz: np.ndarray, response: np.ndarray, weight: np.ndarray,
                      start: ActuatorLoop) -> ActuatorLoop:
    """The :class:`ActuatorLoop` nearest to the measured ``response`` at ``f_hz`` in weighted
    relative complex error (``weight``, e.g. the coherence), from ``start``."""
    f_hz, response, weight = (np.asarray(a) for a in (f_hz, response, weight))

    def residual(log_params: np.ndarray) -> np.ndarray:
        model = ActuatorLoop(*np.exp(log_params)).frequency_response(f_hz)
        error = np.sqrt(weight) * (model - response) / np.abs(response)
        return np.concatenate([error.real, error.imag])

    fit = least_squares(residual, np.log(astuple(start)), method="lm")
    return ActuatorLoop(*(float(v) for v in np.exp(fit.x)))


IDENTIFIED_LOOPS = {
    "servo": (5.0, ActuatorLoop(zero=4.54e8, pole_1=31.398, pole_2=346.18, omega=1770.9, zeta=1.6580)),
    "hydraulic": (5.0, ActuatorLoop(zero=10.366, pole_1=9.3951, pole_2=63.331, omega=175.03, zeta=0.42189)),
}
"""Identified loops by actuator mode, each with the reference bandwidth (Hz) it was identified at:
:func:`fit_actuator_loop` to :func:`~hybridsusp_mj.analysis.plant_frf.measure_rig_frf` (40 s,
the default multisine, coherence as the weight, 0.25-40 Hz). The servo is eq. 14 (poles at
5 Hz and 1/T_d) behind the actuator lock's constraint dynamics (``solref`` 1 ms, critically
damped); the hydraulic loop is faster than eq. 14 and resonant near 28 Hz under the spring's load
(tests/test_plant_frf.py measures both again)."""


def actuator_loop(mode: str, bandwidth_hz: float) -> ActuatorLoop:
    """The identified loop of ``mode`` ("servo" or "hydraulic"); ValueError at a bandwidth it
    was not identified at."""
    loops = IDENTIFIED_LOOPS[mode]
    if not math.isclose(bandwidth_hz, loops[0]):
        raise ValueError(f"the {mode} actuator loop is identified at {loops[0]:g} Hz, not {bandwidth_hz:g} Hz")
    return loops[1]


def design_actuator(model: str, bandwidth_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, c)`` of the series actuator's design model (:data:`ACTUATOR_MODELS`) at the
    reference bandwidth ``bandwidth_hz``."""
    if model == "eq14":
        from hybridsusp_mj.hydraulics import ClosedLoopActuatorModel

        A, B = ClosedLoopActuatorModel(bandwidth_hz=bandwidth_hz).matrices()
        return A, B, np.eye(2)[-1]
    if model not in IDENTIFIED_LOOPS:
        raise ValueError(f"unknown actuator model {model!r}; one of {', '.join(ACTUATOR_MODELS)}")
    return actuator_loop(model, bandwidth_hz).matrices()
