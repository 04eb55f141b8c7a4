"""Position control of the hydraulic series actuator (report section 3.2).

Pressure compensation (eq. 9-13): the valve flow per volt depends on the pressure drop across
the open control edge, ``p_V - p_c`` (supply edge, ``u >= 0``) or ``p_c - p_T`` (tank edge,
``u < 0``). Writing the flow as ``q = c * f(p_c, sign u) * u`` with ``f = 1`` at the equilibrium
for ``u >= 0`` (the reference drop ``p_0 = p_V - p_c0``, eq. 5), a demanded flow ``q = c u*``
(eq. 12) needs ``u = u* / f``. Two forms of ``f``:

* ``"linear"`` (report eq. 13): ``f = dp/p_0 + 1`` with ``dp = p_c0 - p_c`` (u >= 0) or
  ``dp = p_c - p_0`` (u < 0), i.e. ``f = (p_V - p_c)/p_0`` or ``f = p_c/p_0``
  (tank pressure neglected). At the equilibrium ``f = 1`` and ``p_c0/p_0 = 0.504`` (eq. 11).
* ``"orifice"`` (consistent with the orifice law eq. 4): ``f = sqrt((p_V - p_c)/p_0)`` or
  ``f = sqrt((p_c - p_T)/p_0)``; at the equilibrium 1 and ``sqrt((p_c0 - p_T)/p_0) = 0.699``.

Controller (report 3.2.2, docs/physics.md P17): the reference ``w`` and its velocity pass a
first-order low-pass of cutoff ``bandwidth_hz``; ``u* = k_f v_f + k_p e + k_i int(e)`` with
``e = w_f - x_r``. The branch (supply or tank edge) is the sign of the total demand ``u*``,
because the valve opens the edge of the voltage's sign. The feedforward is divided by ``f`` at
the measured ``p_c``; the proportional part only by the equilibrium value of ``f`` for that
sign (1, or 0.504 in linear mode: a negative proportional voltage is multiplied by
``p_0/p_c0 = 1.985``), so measured pressure does not enter the feedback gain; the integral
part is not scaled (it trims slow offsets whatever the branch). The sum saturates at
``+-u_max``. Anti-windup by conditional integration: the integrator is frozen while the
output is saturated and the error would drive it further into saturation.

The factor :func:`flow_factor` and the controller's sample :func:`position_controller_update`
are kernels; :class:`ActuatorPositionController` owns their :data:`CONSTANTS` and :data:`STATE`
records, and the compiled run loop calls the same kernel on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numba
import numpy as np

from hybridsusp_mj.hydraulics.params import HydraulicParams

__all__ = [
    "CONSTANTS",
    "STATE",
    "ActuatorControlParams",
    "ActuatorPositionController",
    "PController",
    "compensation_comparison",
    "compensation_factor",
    "flow_factor",
    "position_controller_update",
]

_MODES = ("linear", "orifice")

CONSTANTS = np.dtype([
    ("a", "f8"),  # low-pass coefficient exp(-2 pi bandwidth_hz dt)
    ("dt", "f8"),
    ("k_f", "f8"), ("k_p", "f8"), ("k_i", "f8"), ("u_max", "f8"),
    ("p_V", "f8"), ("p_T", "f8"), ("p_0", "f8"), ("f_min", "f8"),
    ("f_eq_supply", "f8"), ("f_eq_tank", "f8"),  # the factor at the equilibrium, per edge, bounded by f_min
    ("orifice", "b1"),  # the orifice compensation (else the linear one)
])
"""What a controller sample needs, constant while the bandwidth is."""

STATE = np.dtype([("w_f", "f8"), ("v_f", "f8"), ("z", "f8"), ("u", "f8"), ("bandwidth_hz", "f8")])
"""Filtered reference and its velocity, integrator, last output, the low-pass cutoff (Hz)."""


@dataclass(frozen=True)
class ActuatorControlParams:
    """Gains and operating point of the actuator position controller.

    Sources: report 3.2.2 for ``k_f``, ``k_p``, ``k_i`` and the default 5 Hz bandwidth; Table 1
    for ``u_max``, ``p_V``, ``p_T``; report eq. 5 for ``p_c0``. ``f_min`` (assumption) bounds the
    compensation gain ``1/f`` to 10 when the open edge has almost no pressure drop left.
    """

    k_f: float = 8.9
    """Velocity feedforward gain (V/(m/s)), referred to ``p_0``."""
    k_p: float = 650.0
    """Proportional gain (V/m)."""
    k_i: float = 1000.0
    """Integral gain (V/(m s))."""
    bandwidth_hz: float = 5.0
    """Cutoff of the reference low-pass (Hz), 1 .. 20."""
    u_max: float = 10.0
    """Valve voltage limit (V)."""
    p_V: float = 200e5
    """Supply pressure (Pa)."""
    p_T: float = 2e5
    """Tank pressure (Pa), used by the orifice compensation only."""
    p_c0: float = 67e5
    """Equilibrium cylinder pressure (Pa)."""
    compensation: str = "linear"
    """``"linear"`` (report eq. 13) or ``"orifice"`` (square-root law, eq. 4)."""
    f_min: float = 0.1
    """Lower bound of the compensation factor (-)."""

    def __post_init__(self) -> None:
        for name in ("k_f", "k_p", "k_i"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if not (math.isfinite(self.bandwidth_hz) and 1.0 <= self.bandwidth_hz <= 20.0):
            raise ValueError(f"bandwidth_hz must be in [1, 20] Hz, got {self.bandwidth_hz!r}")
        if not (math.isfinite(self.u_max) and self.u_max > 0.0):
            raise ValueError(f"u_max must be finite and > 0, got {self.u_max!r}")
        if not 0.0 < self.p_T < self.p_c0 < self.p_V:
            raise ValueError(
                f"need 0 < p_T < p_c0 < p_V, got p_T={self.p_T}, p_c0={self.p_c0}, p_V={self.p_V}"
            )
        if self.compensation not in _MODES:
            raise ValueError(f"compensation must be one of {_MODES}, got {self.compensation!r}")
        if not 0.0 < self.f_min <= 1.0:
            raise ValueError(f"f_min must be in (0, 1], got {self.f_min!r}")

    @classmethod
    def from_hydraulics(cls, hydraulics: HydraulicParams, **kwargs) -> "ActuatorControlParams":
        """Operating point (``p_V``, ``p_T``, ``p_c0``, ``u_max``) taken from the plant's parameters."""
        base = dict(p_V=hydraulics.p_V, p_T=hydraulics.p_T, p_c0=hydraulics.p_c0, u_max=hydraulics.u_max)
        base.update(kwargs)
        return cls(**base)

    @property
    def p_0(self) -> float:
        """Reference pressure drop ``p_V - p_c0`` (Pa), eq. 5."""
        return self.p_V - self.p_c0


@numba.njit(cache=True)
def flow_factor(p_c, supply_edge, orifice, p_V, p_T, p_0):
    """Flow factor ``f(p_c)`` of the open edge relative to the equilibrium supply edge (module
    docstring), linear (eq. 13) or orifice form; not bounded below."""
    if not orifice:
        return (p_V - p_c) / p_0 if supply_edge else p_c / p_0
    drop = p_V - p_c if supply_edge else p_c - p_T
    return math.sqrt((0.0 if 0.0 > drop else drop) / p_0)


def compensation_factor(p_c: float, positive: bool, params: ActuatorControlParams) -> float:
    """:func:`flow_factor` at ``p_c`` for the supply edge (``positive``) or the tank edge."""
    return float(flow_factor(float(p_c), bool(positive), params.compensation == "orifice",
                             params.p_V, params.p_T, params.p_0))


def compensation_comparison(
    params: ActuatorControlParams, p_c: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """Linear (eq. 13) and orifice factors over a ``p_c`` range, both edges, and their ratio.

    The two agree at the equilibrium of the supply edge (both 1) and differ most at the tank
    edge: linear 0.504 against orifice 0.699 at ``p_c0``; the orifice law predicts a negative
    to positive static-gain ratio of 0.699, the report measured 8.9/18.2 = 0.489.
    """
    if p_c is None:
        p_c = np.linspace(params.p_T, params.p_V, 200)
    p_c = np.asarray(p_c, dtype=float)
    out: dict[str, np.ndarray] = {"p_c": p_c}
    for mode in _MODES:
        par = replace(params, compensation=mode)
        for edge, positive in (("pos", True), ("neg", False)):
            out[f"{mode}_{edge}"] = np.array([compensation_factor(p, positive, par) for p in p_c])
    for edge in ("pos", "neg"):
        with np.errstate(divide="ignore", invalid="ignore"):
            out[f"ratio_{edge}"] = out[f"orifice_{edge}"] / out[f"linear_{edge}"]
    return out


@numba.njit(cache=True)
def _output(c, ff, fb, z, p_c):
    """Valve voltage of feedforward ``ff``, proportional part ``fb`` and integrator ``z`` at
    ``p_c``, and whether it saturated: ``(u, saturated)``."""
    integral = c["k_i"] * z
    supply_edge = ff + fb + integral >= 0.0
    f = flow_factor(p_c, supply_edge, c["orifice"], c["p_V"], c["p_T"], c["p_0"])
    f_min = c["f_min"]
    f = f_min if f_min > f else f
    u = ff / f + fb / (c["f_eq_supply"] if supply_edge else c["f_eq_tank"]) + integral
    u_max = c["u_max"]
    if u > u_max:
        return u_max, True
    if u < -u_max:
        return -u_max, True
    return u, False


@numba.njit(cache=True)
def position_controller_update(constants, state, w, x_r, p_c, use_w_dot, w_dot):
    """One sample with reference ``w``, measured rod position ``x_r`` and cylinder pressure
    ``p_c``: the valve voltage to hold until the next. The reference velocity is ``w_dot``
    low-passed where ``use_w_dot``, else the slope of the filtered reference over the sample."""
    c = constants[0]
    st = state[0]
    a = c["a"]
    w_f_old = st["w_f"]
    w_f = a * w_f_old + (1.0 - a) * w
    st["w_f"] = w_f
    if use_w_dot:
        v_f = a * st["v_f"] + (1.0 - a) * w_dot
    else:
        v_f = (w_f - w_f_old) / c["dt"]
    st["v_f"] = v_f
    e = w_f - x_r
    ff = c["k_f"] * v_f
    fb = c["k_p"] * e
    z = st["z"]
    z_new = z + e * c["dt"]
    u, saturated = _output(c, ff, fb, z_new, p_c)
    if saturated and e * u > 0.0:
        u, _ = _output(c, ff, fb, z, p_c)
    else:
        st["z"] = z_new
    st["u"] = u
    return u


class ActuatorPositionController:
    """Discrete position controller of report 3.2 (module docstring), sampled every ``dt``.

    Call :meth:`update` once per sample with the reference ``w``, the measured rod position
    ``x_r`` and cylinder pressure ``p_c``; it returns the valve voltage to hold until the next
    sample. The filtered reference velocity is the low-passed ``w_dot`` when given, otherwise the
    slope of the filtered reference over the last sample, ``(w_f[k] - w_f[k-1]) / dt``.
    """

    def __init__(self, params: ActuatorControlParams = ActuatorControlParams(), dt: float = 1e-3) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        self._params = params
        self._dt = float(dt)
        self.constants = np.zeros(1, CONSTANTS)
        """The kernel's constants (:data:`CONSTANTS`)."""
        self.state = np.zeros(1, STATE)
        """The controller's state (:data:`STATE`), advanced in place by the kernel."""
        c = self.constants
        c["dt"] = self.dt
        for name in ("k_f", "k_p", "k_i", "u_max", "p_V", "p_T", "p_0", "f_min"):
            c[name] = getattr(params, name)
        c["orifice"] = params.compensation == "orifice"
        c["f_eq_supply"] = 1.0
        c["f_eq_tank"] = max(compensation_factor(params.p_c0, False, params), params.f_min)
        self.bandwidth_hz = params.bandwidth_hz
        self.reset()

    @property
    def params(self) -> ActuatorControlParams:
        """Gains and operating point."""
        return self._params

    @property
    def dt(self) -> float:
        """Sample time (s)."""
        return self._dt

    @property
    def bandwidth_hz(self) -> float:
        """Reference low-pass cutoff (Hz), settable in 1 .. 20."""
        return float(self.state["bandwidth_hz"][0])

    @bandwidth_hz.setter
    def bandwidth_hz(self, value: float) -> None:
        if not (math.isfinite(value) and 1.0 <= value <= 20.0):
            raise ValueError(f"bandwidth_hz must be in [1, 20] Hz, got {value!r}")
        self.state["bandwidth_hz"] = float(value)
        self.constants["a"] = math.exp(-2.0 * math.pi * float(value) * self.dt)

    def reset(self, w0: float = 0.0) -> None:
        """Filters at rest on ``w0``, integrator and output zero."""
        st = self.state
        st["w_f"] = float(w0)
        st["v_f"] = 0.0
        st["z"] = 0.0
        st["u"] = 0.0

    def update(self, w: float, x_r: float, p_c: float, w_dot: float | None = None) -> float:
        """One sample: returns the valve voltage (V), within ``+-u_max``."""
        return float(position_controller_update(
            self.constants, self.state, float(w), float(x_r), float(p_c),
            w_dot is not None, 0.0 if w_dot is None else float(w_dot)))

    def signals(self) -> dict[str, float]:
        """Filtered reference, its velocity, integrator state and last output."""
        w_f, v_f, z, u, _ = self.state.item(0)
        return {"w_f": w_f, "v_f": v_f, "z": z, "u": u}

    def get_state(self) -> tuple[float, float, float, float, float]:
        """``(w_f, v_f, z, u, bandwidth_hz)``."""
        return self.state.item(0)

    def set_state(self, state: tuple[float, ...]) -> None:
        """Restore :meth:`get_state`."""
        w_f, v_f, z, u, bw = (float(v) for v in state)
        self.bandwidth_hz = bw
        st = self.state
        st["w_f"], st["v_f"], st["z"], st["u"] = w_f, v_f, z, u


class PController:
    """Proportional rod-position controller used for the model validation (report 3.1, ``k_p = 120``)."""

    def __init__(self, k_p: float = 120.0, u_max: float = 10.0) -> None:
        if not (math.isfinite(k_p) and k_p > 0.0):
            raise ValueError(f"k_p must be finite and > 0, got {k_p!r}")
        if not (math.isfinite(u_max) and u_max > 0.0):
            raise ValueError(f"u_max must be finite and > 0, got {u_max!r}")
        self.k_p = float(k_p)
        self.u_max = float(u_max)

    def update(self, w: float, x_r: float) -> float:
        """Valve voltage ``clip(k_p (w - x_r))`` (V)."""
        return min(max(self.k_p * (w - x_r), -self.u_max), self.u_max)

    def reset(self) -> None:
        """Stateless: nothing to reset."""

    def get_state(self) -> tuple[()]:
        """Stateless: empty tuple."""
        return ()

    def set_state(self, state: tuple[()]) -> None:
        """Stateless: accepts only the empty tuple."""
        if tuple(state) != ():
            raise ValueError(f"PController has no state, got {state!r}")
