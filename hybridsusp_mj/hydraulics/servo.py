"""The report's linear model of the position-controlled actuator (eq. 14-15) as a servo element.

:class:`ClosedLoopActuatorModel` owns a :data:`CONSTANTS` record (the exact zero-order-hold
transition over the sample time it was last stepped with) and a :data:`STATE` record; its
:meth:`~ClosedLoopActuatorModel.step` calls :func:`servo_step` on them, which a compiled loop
can call on the same arrays.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.linalg import expm

from hybridsusp_mj.hydraulics.params import check_positive

__all__ = ["CONSTANTS", "STATE", "ClosedLoopActuatorModel", "servo_output", "servo_step"]

CONSTANTS = np.dtype([
    ("dt", "f8"),  # sample time the transition is for (NaN before the first step)
    ("T_d", "f8"),
    # [x1, x_r]_next = E [x1, x_r] + e x_ref over dt
    ("e_11", "f8"), ("e_12", "f8"), ("e_1ref", "f8"),
    ("e_21", "f8"), ("e_22", "f8"), ("e_2ref", "f8"),
])
"""The servo's discrete transition over one sample."""

STATE = np.dtype([("x1", "f8"), ("x_r", "f8")])
"""The reference low-pass output ``x1`` and the rod position ``x_r``."""


@numba.njit(cache=True)
def servo_output(constants, state):
    """``(x_r, dx_r)`` now."""
    st = state[0]
    return st["x_r"], (st["x1"] - st["x_r"]) / constants[0]["T_d"]


@numba.njit(cache=True)
def servo_step(constants, state, x_ref):
    """Advance one sample with ``x_ref`` held; returns ``(x_r, dx_r)`` at its end."""
    c = constants[0]
    st = state[0]
    x1 = st["x1"]
    x2 = st["x_r"]
    st["x1"] = c["e_11"] * x1 + c["e_12"] * x2 + c["e_1ref"] * x_ref
    st["x_r"] = c["e_21"] * x1 + c["e_22"] * x2 + c["e_2ref"] * x_ref
    return servo_output(constants, state)


class ClosedLoopActuatorModel:
    """Linear model of the controlled actuator, report eq. 14-15, as a position servo.

    ``x1' = omega_c (x_r* - x1)`` (the reference low-pass) and ``x_r' = (x1 - x_r) / T_d``
    (first-order lag for the loop's ``T_d = 3 ms`` delay). Stepped with the exact zero-order-hold
    discretisation of the step size used.
    """

    def __init__(self, bandwidth_hz: float = 5.0, T_d: float = 3e-3, x0: float = 0.0) -> None:
        check_positive("T_d", T_d)
        self.constants = np.zeros(1, CONSTANTS)
        """The transition (:data:`CONSTANTS`) over the last sample time."""
        self.state = np.zeros(1, STATE)
        """``(x1, x_r)`` (:data:`STATE`), advanced in place by :func:`servo_step`."""
        self.constants["T_d"] = T_d
        self.bandwidth_hz = bandwidth_hz
        self.reset(x0)

    @property
    def T_d(self) -> float:
        """Lag time constant of the loop (s)."""
        return float(self.constants["T_d"][0])

    @property
    def bandwidth_hz(self) -> float:
        """Cutoff ``f_c`` (Hz) of the reference low-pass, 1 .. 20 Hz."""
        return self._fc

    @bandwidth_hz.setter
    def bandwidth_hz(self, value: float) -> None:
        if not (math.isfinite(value) and 1.0 <= value <= 20.0):
            raise ValueError(f"bandwidth_hz must be in [1, 20] Hz, got {value!r}")
        self._fc = float(value)
        self.constants["dt"] = math.nan

    @property
    def omega_c(self) -> float:
        """``2 pi f_c`` (rad/s)."""
        return 2.0 * math.pi * self._fc

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous ``(A, B)`` of eq. 14."""
        w = self.omega_c
        return np.array([[-w, 0.0], [1.0 / self.T_d, -1.0 / self.T_d]]), np.array([w, 0.0])

    def frequency_response(self, f_hz: np.ndarray) -> np.ndarray:
        """Complex ``x_r / x_r*`` at frequencies ``f_hz``: ``1 / ((1 + s/omega_c)(1 + s T_d))``."""
        s = 2j * np.pi * np.asarray(f_hz, dtype=float)
        return 1.0 / ((1.0 + s / self.omega_c) * (1.0 + s * self.T_d))

    def configure(self, dt: float) -> None:
        """Fill :attr:`constants` with the exact zero-order-hold transition over ``dt`` (s)."""
        check_positive("dt", dt)
        A, B = self.matrices()
        M = np.zeros((3, 3))
        M[:2, :2] = A
        M[:2, 2] = B
        E = expm(M * dt)
        c = self.constants
        c["e_11"], c["e_12"], c["e_1ref"] = E[0]
        c["e_21"], c["e_22"], c["e_2ref"] = E[1]
        c["dt"] = dt

    def reset(self, x0: float = 0.0) -> None:
        """Rest at ``x_r = x0``."""
        self.set_state((x0, x0))

    def step(self, x_ref: float, dt: float) -> tuple[float, float]:
        """Advance by ``dt`` with ``x_ref`` held; returns ``(x_r, dx_r)`` at the end."""
        if dt != self.constants["dt"][0]:
            self.configure(dt)
        x_r, dx_r = servo_step(self.constants, self.state, float(x_ref))
        return float(x_r), float(dx_r)

    def output(self) -> tuple[float, float]:
        """``(x_r, dx_r)`` now."""
        x_r, dx_r = servo_output(self.constants, self.state)
        return float(x_r), float(dx_r)

    def get_state(self) -> tuple[float, float]:
        """``(x1, x_r)``."""
        return self.state.item(0)

    def set_state(self, state: tuple[float, float]) -> None:
        """Restore :meth:`get_state`."""
        x1, x2 = (float(v) for v in state)
        st = self.state
        st["x1"] = x1
        st["x_r"] = x2
