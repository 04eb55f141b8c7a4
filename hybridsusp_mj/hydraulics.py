"""Hydraulic series actuator of the hybrid suspension (seed section 3.1, Table 1).

Three views of the same physics:

* :func:`actuator_rhs` / :func:`simulate_reference`: the full 7-state model of
  ``docs physics.md`` section 1 as a pure ODE, integrated stiffly with ``solve_ivp``. This is the
  reference every other model is measured against.
* :class:`HydraulicCylinder`: the five valve/tube/cylinder states as a force element on the
  MuJoCo series-actuator joint (rod mass, spring, friction and gravity are MuJoCo's).
* :class:`ClosedLoopActuatorModel`: the seed's linear model of the *controlled* actuator
  (eq. 14-15).

Two modelling choices go beyond the seed and are assumptions:

* Orifice law near zero pressure difference: ``sqrt(|dp|)`` of eq. 4 has infinite slope at
  ``dp = 0``; it is replaced by ``dp / (dp^2 + dp_lam^2)^(1/4)`` (laminar transition), which
  equals ``sign(dp) sqrt(|dp|)`` within ``(dp_lam/dp)^2 / 4`` for ``|dp| >> dp_lam``. The root
  is signed, so flow reverses if ``p_v`` exceeds ``p_V`` or falls below ``p_T``; eq. 4 with
  ``|.|`` is identical whenever ``p_T <= p_v <= p_V``.
* Cavitation: no pressure falls below ``p_cav``. While the net flow would lower a pressure at
  the floor, it is held there and the missing volume is a vapour cavity. The cavity volume is
  not tracked: it condenses as soon as the net flow turns positive (the cavities that occur
  here are tiny and short). Reference and force element use the same rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from hybridsusp_mj.forces import StepForce

__all__ = [
    "HydraulicParams",
    "LinearSpringLoad",
    "valve_flow",
    "actuator_rhs",
    "actuator_jacobian",
    "equilibrium_state",
    "ReferenceResult",
    "simulate_reference",
    "HydraulicCylinder",
    "ClosedLoopActuatorModel",
    "STATE_NAMES",
]

STATE_NAMES = ("x_r", "dx_r", "p_c", "p_v", "q_c", "x_v", "dx_v")
"""Order of the reference model's states (seed eq. 1)."""


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")


@dataclass(frozen=True)
class HydraulicParams:
    """Parameters of the valve, tube and cylinder, SI units.

    Sources: seed Table 1 for ``p_V .. l_t`` and ``u_max``; seed text (eq. 5) for ``p_c0``;
    assumptions for ``dp_lam``, ``p_cav``, ``k_stop``, ``d_stop``. Table 1's nominal flow
    (40e-3 l/min at 35 bar) is not used: ``k_sv`` already fixes the valve gain, and the two
    do not agree. ``K_v`` is per volt: the spool position is normalised, ``x_v = K_v u`` at rest.
    """

    p_V: float = 200e5
    """Supply pressure (Pa), Table 1."""
    p_T: float = 2e5
    """Tank pressure (Pa), Table 1."""
    beta: float = 7.12e8
    """Oil bulk modulus (Pa), Table 1."""
    rho: float = 888.0348
    """Oil density (kg/m^3), Table 1."""
    k_sv: float = 4.1720e-8
    """Hydraulic valve gain (m^3/s per unit spool per sqrt(Pa)), Table 1."""
    K_v: float = 0.4
    """Electromechanical valve gain (spool units per V), Table 1."""
    T_v: float = 0.0014
    """Valve time constant (s), Table 1."""
    d_v: float = 0.8038
    """Valve damping ratio (-), Table 1."""
    A: float = 4.7263e-4
    """Piston area (m^2), Table 1."""
    V0: float = 4.3367e-8
    """Cylinder volume at x_r = 0 (m^3), Table 1."""
    m_r: float = 9.8816
    """Rod (piston) mass (kg), Table 1."""
    d_r: float = 7.0006e3
    """Rod viscous friction (N s/m), Table 1."""
    stroke: float = 0.0859
    """Maximum stroke (m), Table 1; the rod moves in 0 .. stroke."""
    A_t: float = 3.228e-5
    """Tube cross section (m^2), Table 1."""
    l_t: float = 2.23
    """Tube length (m), Table 1."""
    u_max: float = 10.0
    """Valve voltage limit (V), Table 1."""
    g: float = 9.81
    """Gravitational acceleration (m/s^2), Table 1."""
    p_c0: float = 67e5
    """Cylinder pressure at the suspension equilibrium (Pa), seed text before eq. 5."""
    dp_lam: float = 1e5
    """Laminar transition of the orifice law (Pa); assumption, << the 65..133 bar in use."""
    p_cav: float = 1e4
    """Cavitation floor, absolute (Pa); assumption (vapour/air release near 0 bar abs)."""
    k_stop: float = 1e8
    """End-stop stiffness of the reference model (N/m); assumption (stiff steel stop)."""
    d_stop: float = 6e4
    """End-stop damping of the reference model (N s/m); assumption (about critical)."""

    def __post_init__(self) -> None:
        for name in (
            "p_V", "p_T", "beta", "rho", "k_sv", "K_v", "T_v", "d_v", "A", "V0", "m_r",
            "stroke", "A_t", "l_t", "u_max", "g", "dp_lam", "p_cav", "k_stop",
        ):
            _positive(name, getattr(self, name))
        for name in ("d_r", "d_stop"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not self.p_cav < self.p_T < self.p_V:
            raise ValueError(
                f"need p_cav < p_T < p_V, got p_cav={self.p_cav}, p_T={self.p_T}, p_V={self.p_V}"
            )
        if not self.p_T < self.p_c0 < self.p_V:
            raise ValueError(f"p_c0 must lie in (p_T, p_V) = ({self.p_T}, {self.p_V}), got {self.p_c0}")

    @property
    def L_h(self) -> float:
        """Hydraulic inductance of the tube, ``l_t rho / A_t`` (kg/m^4)."""
        return self.l_t * self.rho / self.A_t

    @property
    def C_h(self) -> float:
        """Hydraulic capacity of the tube, ``l_t A_t / beta`` (m^3/Pa)."""
        return self.l_t * self.A_t / self.beta

    @property
    def p_0(self) -> float:
        """Reference pressure difference ``p_V - p_c0`` (Pa), seed eq. 5."""
        return self.p_V - self.p_c0

    @property
    def tube_resonance_hz(self) -> float:
        """Resonance of the tube's own L-C pair, ``1 / (2 pi sqrt(L_h C_h))`` (Hz)."""
        return 1.0 / (2.0 * math.pi * math.sqrt(self.L_h * self.C_h))

    @property
    def x_v_max(self) -> float:
        """Static spool position at full voltage, ``K_v u_max``."""
        return self.K_v * self.u_max

    def volume(self, x_r: float) -> float:
        """Cylinder oil volume (m^3); held at ``V0`` inside the lower stop."""
        return self.V0 + self.A * max(x_r, 0.0)


@dataclass(frozen=True)
class LinearSpringLoad:
    """Load on the rod, ``F_c(x_r) = c_c x_r + F_c0`` pushing it in (seed eq. 2 text)."""

    c_c: float
    """Stiffness (N/m)."""
    F_c0: float
    """Force at x_r = 0 (N); may be negative (the spring then pulls the rod out)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.c_c) and self.c_c >= 0.0):
            raise ValueError(f"c_c must be finite and >= 0, got {self.c_c!r}")
        if not math.isfinite(self.F_c0):
            raise ValueError(f"F_c0 must be finite, got {self.F_c0!r}")

    def force(self, x_r: float) -> float:
        """Spring force (N) at rod extension ``x_r``."""
        return self.c_c * x_r + self.F_c0

    @classmethod
    def for_equilibrium(
        cls, c_c: float, x_r: float, p_c: float, params: HydraulicParams, g_axis: float = 0.0
    ) -> "LinearSpringLoad":
        """Spring of stiffness ``c_c`` that holds the rod at rest at ``x_r`` with pressure ``p_c``.

        ``g_axis`` is gravity along the extension axis (m/s^2), e.g. ``-9.81`` for a rod that
        extends upward; the rod weight then adds to the load.
        """
        return cls(c_c=c_c, F_c0=params.A * p_c + params.m_r * g_axis - c_c * x_r)


def _root(dp: float, dp_lam: float) -> float:
    """Regularised signed square root ``dp / (dp^2 + dp_lam^2)^(1/4)``."""
    return dp / math.sqrt(math.sqrt(dp * dp + dp_lam * dp_lam))


def _root_slope(dp: float, dp_lam: float) -> float:
    """Derivative of :func:`_root` with respect to ``dp`` (always > 0)."""
    s = dp * dp + dp_lam * dp_lam
    return (0.5 * dp * dp + dp_lam * dp_lam) / (s * math.sqrt(math.sqrt(s)))


def valve_flow(x_v: float, p_v: float, params: HydraulicParams) -> float:
    """Flow out of the valve into the tube (m^3/s), seed eq. 4 with the laminar regularisation.

    ``x_v > 0`` connects the supply (flow ``k_sv x_v sqrt(p_V - p_v)``), ``x_v < 0`` the tank
    (flow ``-k_sv |x_v| sqrt(p_v - p_T)``).
    """
    if x_v > 0.0:
        return params.k_sv * x_v * _root(params.p_V - p_v, params.dp_lam)
    if x_v < 0.0:
        return params.k_sv * x_v * _root(p_v - params.p_T, params.dp_lam)
    return 0.0


def _valve_flow_and_slopes(x_v: float, p_v: float, par: HydraulicParams) -> tuple[float, float, float]:
    """``(q_v, dq_v/dp_v, dq_v/dx_v)``; the x_v slope at 0 is the opening side's."""
    if x_v >= 0.0:
        d = par.p_V - p_v
        r = _root(d, par.dp_lam)
        return par.k_sv * x_v * r, -par.k_sv * x_v * _root_slope(d, par.dp_lam), par.k_sv * r
    d = p_v - par.p_T
    r = _root(d, par.dp_lam)
    return par.k_sv * x_v * r, par.k_sv * x_v * _root_slope(d, par.dp_lam), par.k_sv * r


def _stop_force(x_r: float, v: float, par: HydraulicParams) -> tuple[float, float, float]:
    """Penalty end-stop force on the rod and its x/v slopes (push-only spring-damper)."""
    if x_r < 0.0:
        f = -par.k_stop * x_r - par.d_stop * v
        return (f, -par.k_stop, -par.d_stop) if f > 0.0 else (0.0, 0.0, 0.0)
    if x_r > par.stroke:
        f = -par.k_stop * (x_r - par.stroke) - par.d_stop * v
        return (f, -par.k_stop, -par.d_stop) if f < 0.0 else (0.0, 0.0, 0.0)
    return 0.0, 0.0, 0.0


def actuator_rhs(
    t: float,
    x: np.ndarray,
    u: float,
    params: HydraulicParams,
    spring: LinearSpringLoad,
    g_axis: float = 0.0,
) -> np.ndarray:
    """Time derivative of the 7-state actuator model (physics.md section 1), for ``solve_ivp``.

    ``u`` is the valve voltage (clipped to ``+-u_max``); ``g_axis`` the gravity component along
    the rod's extension axis (m/s^2). End stops at 0 and ``stroke`` are stiff penalties
    (``k_stop``, ``d_stop``); pressures obey the cavitation floor (module docstring).
    """
    par = params
    x_r, v, p_c, p_v, q_c, x_v, dx_v = (float(s) for s in x)
    u = min(max(u, -par.u_max), par.u_max)
    f_stop = _stop_force(x_r, v, par)[0]
    acc = (par.A * p_c - spring.force(x_r) - par.d_r * v + f_stop) / par.m_r + g_axis
    net_c = q_c - par.A * v
    dp_c = 0.0 if (p_c <= par.p_cav and net_c < 0.0) else par.beta / par.volume(x_r) * net_c
    net_v = valve_flow(x_v, p_v, par) - q_c
    dp_v = 0.0 if (p_v <= par.p_cav and net_v < 0.0) else net_v / par.C_h
    ddx_v = (par.K_v * u - x_v - 2.0 * par.d_v * par.T_v * dx_v) / par.T_v**2
    return np.array([v, acc, dp_c, dp_v, (p_v - p_c) / par.L_h, dx_v, ddx_v])


def actuator_jacobian(
    t: float,
    x: np.ndarray,
    u: float,
    params: HydraulicParams,
    spring: LinearSpringLoad,
    g_axis: float = 0.0,
) -> np.ndarray:
    """Analytic Jacobian ``d actuator_rhs / dx`` (7x7), same arguments as :func:`actuator_rhs`."""
    par = params
    x_r, v, p_c, p_v, q_c, x_v, _ = (float(s) for s in x)
    J = np.zeros((7, 7))
    _, ks, ds = _stop_force(x_r, v, par)
    J[0, 1] = 1.0
    J[1, 0] = (-spring.c_c + ks) / par.m_r
    J[1, 1] = (-par.d_r + ds) / par.m_r
    J[1, 2] = par.A / par.m_r
    net_c = q_c - par.A * v
    if not (p_c <= par.p_cav and net_c < 0.0):
        vol = par.volume(x_r)
        if x_r > 0.0:
            J[2, 0] = -par.beta * par.A / vol**2 * net_c
        J[2, 1] = -par.beta * par.A / vol
        J[2, 4] = par.beta / vol
    q_v, dq_dp, dq_dx = _valve_flow_and_slopes(x_v, p_v, par)
    if not (p_v <= par.p_cav and q_v - q_c < 0.0):
        J[3, 3] = dq_dp / par.C_h
        J[3, 4] = -1.0 / par.C_h
        J[3, 5] = dq_dx / par.C_h
    J[4, 2] = -1.0 / par.L_h
    J[4, 3] = 1.0 / par.L_h
    J[5, 6] = 1.0
    J[6, 5] = -1.0 / par.T_v**2
    J[6, 6] = -2.0 * par.d_v / par.T_v
    return J


def equilibrium_state(x_r: float, load_force: float, params: HydraulicParams) -> np.ndarray:
    """Reference state at rest at ``x_r``: valve closed, ``p_c = p_v = load_force / A``, no flow.

    ``load_force`` is everything the oil column carries (spring plus rod weight along the axis).
    """
    p = load_force / params.A
    if not params.p_cav <= p:
        raise ValueError(f"load_force gives p_c = {p:.6g} Pa below the cavitation floor {params.p_cav}")
    return np.array([x_r, 0.0, p, p, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class ReferenceResult:
    """Trajectory of :func:`simulate_reference`."""

    t: np.ndarray
    """Sample times (s), shape (n,)."""
    x: np.ndarray
    """States at ``t`` in :data:`STATE_NAMES` order, shape (n, 7)."""
    u: np.ndarray
    """Valve voltage applied from each ``t`` on (clipped), shape (n,)."""


def simulate_reference(
    x0: np.ndarray,
    t_end: float,
    u: Callable[[float, np.ndarray], float],
    *,
    params: HydraulicParams = HydraulicParams(),
    spring: LinearSpringLoad,
    g_axis: float = 0.0,
    control_period: float | None = None,
    output_period: float = 1e-3,
    rtol: float = 1e-8,
    method: str = "Radau",
) -> ReferenceResult:
    """Integrate the 7-state model stiffly with ``solve_ivp`` and the analytic Jacobian.

    ``u(t, x)`` gives the valve voltage. With ``control_period`` it is a sampled controller:
    called once at each ``k * control_period`` with the state there, held constant (zero-order
    hold) and the ODE integrated piecewise between samples; outputs are at the samples.
    Without it ``u`` is evaluated inside the right-hand side and outputs are every
    ``output_period``. Absolute tolerances are ``rtol`` times each state's natural scale.
    """
    par = params
    _positive("t_end", t_end)
    q_scale = par.k_sv * par.x_v_max * math.sqrt(par.p_V)
    atol = rtol * np.array(
        [par.stroke, 1.0, par.p_V, par.p_V, q_scale, par.x_v_max, par.x_v_max / par.T_v]
    )
    args = (par, spring, g_axis)
    x = np.asarray(x0, dtype=float).copy()
    if control_period is None:
        _positive("output_period", output_period)
        t_eval = np.arange(0.0, t_end + 0.5 * output_period, output_period)
        sol = solve_ivp(
            lambda t, y: actuator_rhs(t, y, u(t, y), *args),
            (0.0, t_eval[-1]), x, method=method, t_eval=t_eval, rtol=rtol, atol=atol,
            jac=lambda t, y: actuator_jacobian(t, y, u(t, y), *args),
        )
        if not sol.success:
            raise RuntimeError(f"reference integration failed: {sol.message}")
        us = np.array([min(max(u(ti, xi), -par.u_max), par.u_max) for ti, xi in zip(sol.t, sol.y.T)])
        return ReferenceResult(t=sol.t, x=sol.y.T.copy(), u=us)
    _positive("control_period", control_period)
    n = int(round(t_end / control_period))
    ts = np.arange(n + 1) * control_period
    xs = np.empty((n + 1, 7))
    us = np.empty(n + 1)
    first_step = None
    for k in range(n + 1):
        xs[k] = x
        uk = min(max(float(u(ts[k], x)), -par.u_max), par.u_max)
        us[k] = uk
        if k == n:
            break
        sol = solve_ivp(
            actuator_rhs, (ts[k], ts[k + 1]), x, method=method, args=(uk, *args), rtol=rtol,
            atol=atol, jac=actuator_jacobian, first_step=first_step,
        )
        if not sol.success:
            raise RuntimeError(f"reference integration failed at t={ts[k]:.6g}: {sol.message}")
        x = sol.y[:, -1]
        first_step = min(float(sol.t[-1] - sol.t[-2]), control_period)
    return ReferenceResult(t=ts, x=xs, u=us)


_new = object.__new__


def _step_force(force: float, damping: float) -> StepForce:
    """``StepForce(force, damping)`` without the frozen dataclass's ``__init__`` (half the cost;
    the same frozen instance)."""
    sf = _new(StepForce)
    sf.__dict__.update(force=force, damping=damping)
    return sf


def _spool_matrices(h: float, par: HydraulicParams) -> tuple[float, float, float, float, float, float]:
    """Exact zero-order-hold discretisation of the spool (seed eq. 2, rows 6-7) over ``h``.

    Returns ``(phi11, phi12, phi21, phi22, gam1, gam2)`` of
    ``[x_v, dx_v]_next = Phi [x_v, dx_v] + Gamma u``.
    """
    M = np.zeros((3, 3))
    M[0, 1] = 1.0
    M[1, 0] = -1.0 / par.T_v**2
    M[1, 1] = -2.0 * par.d_v / par.T_v
    M[1, 2] = par.K_v / par.T_v**2
    E = expm(M * h)
    return E[0, 0], E[0, 1], E[1, 0], E[1, 1], E[0, 2], E[1, 2]


class HydraulicCylinder:
    """Valve, tube and cylinder as a :class:`~hybridsusp_mj.forces.JointForceElement`.

    Acts on the series-actuator slide joint (``q = x_r`` rod extension, ``qd`` its velocity;
    positive force pushes the rod out and compresses the primary spring). It owns the states
    ``p_c, p_v, q_c, x_v, dx_v`` and the valve voltage :attr:`u`; the rod's mass, spring,
    gravity and friction ``d_r`` (MJCF joint damping) belong to MuJoCo.

    Each step the spool is advanced exactly (zero-order hold on ``u``) and the stiff
    ``(p_c, p_v, q_c)`` part by a linearised theta-method (one Newton step; valve flow
    linearised in ``p_v``), with the rod velocity at the end of the step as unknown in the
    rod-flow term ``A dx_r`` (so the volume change matches MuJoCo's displacement ``h qd_next``).
    The theta-weighted cylinder pressure over the step is then affine in ``qd_next``;
    :meth:`prepare` hands MuJoCo ``A p_c = force - damping * qd_next``, so the hydraulic stiffness
    ``beta A^2 / V`` is integrated implicitly, and :meth:`commit` evaluates the same affine map
    at the velocity MuJoCo produced. ``theta`` adapts to the rod/oil-column mode
    ``Omega^2 = beta A^2 h^2 / (V m_r)``: ``theta = theta_min + (1 - theta_min) Omega^2 /
    (1 + Omega^2)``, close to ``theta_min`` (nearly trapezoidal, accurate) where the mode is
    resolved (mid-stroke) and close to 1 (backward Euler, L-stable) where it is not (``x_r`` near
    0, ``V ~ V0``); any ``theta >= 0.5`` is A-stable. ``substeps`` splits the step (the map stays
    affine in ``qd_next``). If the predicted ``p_c`` falls below ``p_cav``, the step runs
    cavitating: ``p_c`` held at the floor, force ``A p_cav``, no extra damping, tube by backward
    Euler. Should
    the prediction miss (``qd_next`` far above ``qd``), that one step's force is the affine one
    and the committed pressure is clamped to the floor.
    """

    def __init__(
        self,
        params: HydraulicParams = HydraulicParams(),
        *,
        joint: str = "actuator",
        substeps: int = 1,
        theta_min: float = 0.55,
        state: tuple[float, ...] | None = None,
    ) -> None:
        if not (isinstance(substeps, int) and substeps >= 1):
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        if not 0.5 <= theta_min <= 1.0:
            raise ValueError(f"theta_min must be in [0.5, 1], got {theta_min!r}")
        self.theta_min = float(theta_min)
        self.params = params
        self.joint = joint
        self.substeps = substeps
        self._spool_cache: dict[float, tuple[float, ...]] = {}
        self._consts: tuple | None = None
        self._pending: tuple[float, ...] | None = None
        p = params.p_c0
        self._s = [p, p, 0.0, 0.0, 0.0, 0.0, 0.5 * params.stroke, 0.0]
        if state is not None:
            self.set_state(state)

    @classmethod
    def equilibrium(
        cls,
        x_r: float,
        spring_force: float,
        params: HydraulicParams = HydraulicParams(),
        **kwargs,
    ) -> "HydraulicCylinder":
        """Element at rest at ``x_r`` carrying ``spring_force`` (N, spring plus rod weight).

        Valve closed, ``u = 0``, ``p_c = p_v = spring_force / A``, ``q_c = 0``.
        """
        x = equilibrium_state(x_r, spring_force, params)
        return cls(params, state=(x[2], x[3], 0.0, 0.0, 0.0, 0.0, x_r, 0.0), **kwargs)

    @property
    def u(self) -> float:
        """Valve voltage (V), held over each step; the setter clips to ``+-u_max``."""
        return self._s[5]

    @u.setter
    def u(self, value: float) -> None:
        value = float(value)
        if math.isnan(value):
            raise ValueError("u must not be NaN")
        self._s[5] = min(max(value, -self.params.u_max), self.params.u_max)

    def _spool(self, h: float) -> tuple[float, ...]:
        mats = self._spool_cache.get(h)
        if mats is None:
            mats = self._spool_cache[h] = _spool_matrices(h, self.params)
        return mats

    def _step_constants(self, h: float) -> tuple:
        """What :meth:`prepare` needs for a step ``h`` that does not depend on the state,
        computed as it did inline (same operations, same order), kept for the last ``h``."""
        par = self.params
        n = self.substeps
        tm = self.theta_min
        k = self._consts
        if k is not None and k[0] == h and k[1] is par and k[2] == n and k[3] == tm:
            return k
        hs = h / n
        beta, A = par.beta, par.A
        k = self._consts = (
            h, par, n, tm,
            hs, self._spool(hs), hs / par.C_h, hs / par.L_h,
            beta * A * A * h * h, par.m_r, par.V0, A, 1.0 - tm,
            hs * beta, par.k_sv, -par.k_sv, par.dp_lam * par.dp_lam, par.p_V, par.p_T, par.p_cav,
        )
        return k

    def prepare(self, t: float, h: float, q: float, qd: float) -> StepForce:
        """Affine force over the step ``t .. t+h`` given the rod position ``q`` and velocity ``qd``."""
        # The valve flow and its slopes (_valve_flow_and_slopes) are inlined and the constants
        # hoisted (_step_constants); every expression keeps the original's operation order, so
        # the result is the same to the bit.
        (_, _, n, tm, hs, (f11, f12, f21, f22, g1, g2), c, ell, om2_num, m_r, V0, A, tm1, hs_beta,
         k_sv, nk_sv, lam2, p_V, p_T, p_cav) = self._step_constants(h)
        p_c, p_v, q_c, x_v, dx_v, u = self._s[:6]
        om2 = om2_num / (m_r * (V0 + A * (0.0 if 0.0 > q else q)))  # par.volume(q): max(q, 0.0)
        th = tm + tm1 * om2 / (1.0 + om2)
        th1 = 1.0 - th
        sqrt = math.sqrt
        if n == 1:
            # One substep: the loop below with the sensitivities starting at 0, whose terms
            # vanish exactly (``0.0 + a * 0.0`` is 0.0 for finite ``a``), written out.
            if x_v >= 0.0:
                d = p_V - p_v
                q_n = k_sv * x_v * (d / sqrt(sqrt(d * d + lam2)))
            else:
                d = p_v - p_T
                q_n = k_sv * x_v * (d / sqrt(sqrt(d * d + lam2)))
            x_v, dx_v = f11 * x_v + f12 * dx_v + g1 * u, f21 * x_v + f22 * dx_v + g2 * u
            if x_v >= 0.0:
                d = p_V - p_v
                sd = d * d + lam2
                rs = sqrt(sqrt(sd))
                q_v = k_sv * x_v * (d / rs)
                dq_dp = nk_sv * x_v * ((0.5 * d * d + lam2) / (sd * rs))
            else:
                d = p_v - p_T
                sd = d * d + lam2
                rs = sqrt(sqrt(sd))
                q_v = k_sv * x_v * (d / rs)
                dq_dp = k_sv * x_v * ((0.5 * d * d + lam2) / (sd * rs))
            ha = hs_beta / (V0 + A * (q if q > 0.0 else 0.0))
            w = c / (1.0 - c * th * dq_dp)
            gam = th * w
            den = 1.0 + ell * th * (gam + th * ha)
            pv_star = p_v + w * (th1 * (q_n - q_c) + th * q_v)
            pc_star = p_c + ha * th1 * q_c
            f_sum = 0.0 + th1 * p_c
            ell_th_ha_A = ell * th * ha * A
            q_c = (q_c + ell * (th1 * (p_v - p_c) + th * (pv_star - pc_star)) + ell_th_ha_A * qd) / den
            p_c = pc_star + ha * (th * q_c - A * qd)
            p_v = pv_star - gam * q_c
            s_qc = (0.0 + ell_th_ha_A) / den
            s_pc = 0.0 + ha * (th * s_qc - A)
            s_pv = 0.0 - gam * s_qc
            f_sum += th * p_c
            s_sum = 0.0 + th * s_pc
            if p_c >= p_cav:
                self._pending = (p_c, p_v, q_c, x_v, dx_v, s_pc, s_pv, s_qc, qd)
                return _step_force(A * (f_sum - s_sum * qd), -A * s_sum)
            return self._cavitating(c, ell, A, (x_v,), x_v, dx_v, qd)
        s_pc = s_pv = s_qc = 0.0  # sensitivities of the states to qd_next
        f_sum = s_sum = 0.0  # theta-weighted cylinder pressure summed over the substeps
        spool = []
        x = q
        for _ in range(n):
            # q_n, dq_n = _valve_flow_and_slopes(x_v, p_v)[:2]
            if x_v >= 0.0:
                d = p_V - p_v
                sd = d * d + lam2
                rs = sqrt(sqrt(sd))
                q_n = k_sv * x_v * (d / rs)
                dq_n = nk_sv * x_v * ((0.5 * d * d + lam2) / (sd * rs))
            else:
                d = p_v - p_T
                sd = d * d + lam2
                rs = sqrt(sqrt(sd))
                q_n = k_sv * x_v * (d / rs)
                dq_n = k_sv * x_v * ((0.5 * d * d + lam2) / (sd * rs))
            x_v, dx_v = f11 * x_v + f12 * dx_v + g1 * u, f21 * x_v + f22 * dx_v + g2 * u
            spool.append(x_v)
            if x_v >= 0.0:
                d = p_V - p_v
                sd = d * d + lam2
                rs = sqrt(sqrt(sd))
                q_v = k_sv * x_v * (d / rs)
                dq_dp = nk_sv * x_v * ((0.5 * d * d + lam2) / (sd * rs))
            else:
                d = p_v - p_T
                sd = d * d + lam2
                rs = sqrt(sqrt(sd))
                q_v = k_sv * x_v * (d / rs)
                dq_dp = k_sv * x_v * ((0.5 * d * d + lam2) / (sd * rs))
            ha = hs_beta / (V0 + A * (x if x > 0.0 else 0.0))
            w = c / (1.0 - c * th * dq_dp)
            gam = th * w
            den = 1.0 + ell * th * (gam + th * ha)
            pv_star = p_v + w * (th1 * (q_n - q_c) + th * q_v)
            pc_star = p_c + ha * th1 * q_c
            s_pvs = s_pv + w * th1 * (dq_n * s_pv - s_qc)
            s_pcs = s_pc + ha * th1 * s_qc
            f_sum += th1 * p_c
            s_sum += th1 * s_pc
            q_c = (
                q_c + ell * (th1 * (p_v - p_c) + th * (pv_star - pc_star)) + ell * th * ha * A * qd
            ) / den
            p_c = pc_star + ha * (th * q_c - A * qd)
            p_v = pv_star - gam * q_c
            s_qc = (s_qc + ell * (th1 * (s_pv - s_pc) + th * (s_pvs - s_pcs)) + ell * th * ha * A) / den
            s_pc = s_pcs + ha * (th * s_qc - A)
            s_pv = s_pvs - gam * s_qc
            f_sum += th * p_c
            s_sum += th * s_pc
            x += hs * qd
        if p_c >= p_cav:
            self._pending = (p_c, p_v, q_c, x_v, dx_v, s_pc, s_pv, s_qc, qd)
            f_sum /= n
            s_sum /= n
            return _step_force(A * (f_sum - s_sum * qd), -A * s_sum)
        return self._cavitating(c, ell, A, spool, x_v, dx_v, qd)

    def _cavitating(self, c: float, ell: float, A: float, spool, x_v: float, dx_v: float, qd: float) -> StepForce:
        par = self.params
        p_c, p_v, q_c = self._s[:3]
        for x_v_k in spool:  # cavitating step: tube only, p_c held at the floor
            q_v, dq_dp, _ = _valve_flow_and_slopes(x_v_k, p_v, par)
            gam = c / (1.0 - c * dq_dp)
            pv_star = p_v + gam * q_v
            q_c = (q_c + ell * (pv_star - par.p_cav)) / (1.0 + ell * gam)
            p_v = pv_star - gam * q_c
        self._pending = (par.p_cav, p_v, q_c, x_v, dx_v, 0.0, 0.0, 0.0, qd)
        return StepForce(force=A * par.p_cav, damping=0.0)

    def commit(self, t: float, h: float, q: float, qd: float) -> None:
        """Take the step prepared last with the rod's new position ``q`` and velocity ``qd``."""
        pending = self._pending
        if pending is None:
            raise RuntimeError("commit() called without a preceding prepare()")
        p_c, p_v, q_c, x_v, dx_v, s_pc, s_pv, s_qc, qd0 = pending
        dv = qd - qd0
        floor = self.params.p_cav
        p_c = p_c + s_pc * dv
        p_v = p_v + s_pv * dv
        # max(value, floor), NaN kept as max() keeps it
        self._s = [floor if floor > p_c else p_c, floor if floor > p_v else p_v, q_c + s_qc * dv,
                   x_v, dx_v, self._s[5], float(q), float(qd)]
        self._pending = None

    def valve_flow(self) -> float:
        """Flow through the valve into the tube at the committed state (m^3/s)."""
        return valve_flow(self._s[3], self._s[1], self.params)

    def signals(self) -> dict[str, float]:
        """Committed signals, SI units.

        ``P_supply = p_V * max(q_v, 0)`` is the power drawn from the constant-pressure supply
        (flow to the tank is not credited; the tank is at ~``p_T``); ``P_mech = A p_c dx_r``
        the power delivered to the rod (negative when the spring drives the rod in).
        """
        p_c, p_v, q_c, x_v, dx_v, u, x_r, dx_r = self._s
        q_v = self.valve_flow()
        par = self.params
        return {
            "p_c": p_c, "p_v": p_v, "q_c": q_c, "q_v": q_v, "x_v": x_v, "dx_v": dx_v, "u": u,
            "x_r": x_r, "dx_r": dx_r, "force": par.A * p_c,
            "P_supply": par.p_V * max(q_v, 0.0), "P_mech": par.A * p_c * dx_r,
        }

    def get_state(self) -> tuple[float, ...]:
        """``(p_c, p_v, q_c, x_v, dx_v, u, x_r, dx_r)``; the last two only feed :meth:`signals`."""
        return tuple(self._s)

    def set_state(self, state: tuple[float, ...]) -> None:
        """Restore a state from :meth:`get_state` (pressures must be >= ``p_cav``)."""
        s = [float(v) for v in state]
        if len(s) != 8 or not all(math.isfinite(v) for v in s):
            raise ValueError(f"state must be 8 finite floats, got {state!r}")
        if min(s[0], s[1]) < self.params.p_cav:
            raise ValueError(f"state pressures must be >= p_cav = {self.params.p_cav} Pa")
        self._s = s
        self.u = s[5]
        self._pending = None


class ClosedLoopActuatorModel:
    """Linear model of the controlled actuator, seed eq. 14-15, as a position servo.

    ``x1' = omega_c (x_r* - x1)`` (the reference low-pass) and ``x_r' = (x1 - x_r) / T_d``
    (first-order lag for the loop's ``T_d = 3 ms`` delay). Stepped with the exact zero-order-hold
    discretisation of the step size used.
    """

    def __init__(self, bandwidth_hz: float = 5.0, T_d: float = 3e-3, x0: float = 0.0) -> None:
        _positive("T_d", T_d)
        self.T_d = T_d
        self._cache: dict[float, np.ndarray] = {}
        self.bandwidth_hz = bandwidth_hz
        self.reset(x0)

    @property
    def bandwidth_hz(self) -> float:
        """Cutoff ``f_c`` (Hz) of the reference low-pass, 1 .. 20 Hz."""
        return self._fc

    @bandwidth_hz.setter
    def bandwidth_hz(self, value: float) -> None:
        if not (math.isfinite(value) and 1.0 <= value <= 20.0):
            raise ValueError(f"bandwidth_hz must be in [1, 20] Hz, got {value!r}")
        self._fc = float(value)
        self._cache.clear()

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

    def reset(self, x0: float = 0.0) -> None:
        """Rest at ``x_r = x0``."""
        self._x = [float(x0), float(x0)]

    def step(self, x_ref: float, dt: float) -> tuple[float, float]:
        """Advance by ``dt`` with ``x_ref`` held; returns ``(x_r, dx_r)`` at the end."""
        E = self._cache.get(dt)
        if E is None:
            _positive("dt", dt)
            A, B = self.matrices()
            M = np.zeros((3, 3))
            M[:2, :2] = A
            M[:2, 2] = B
            E = self._cache[dt] = expm(M * dt)
        x1, x2 = self._x
        self._x = [
            E[0, 0] * x1 + E[0, 1] * x2 + E[0, 2] * x_ref,
            E[1, 0] * x1 + E[1, 1] * x2 + E[1, 2] * x_ref,
        ]
        return self.output()

    def output(self) -> tuple[float, float]:
        """``(x_r, dx_r)`` now."""
        x1, x2 = self._x
        return x2, (x1 - x2) / self.T_d

    def get_state(self) -> tuple[float, float]:
        """``(x1, x_r)``."""
        return tuple(self._x)

    def set_state(self, state: tuple[float, float]) -> None:
        """Restore :meth:`get_state`."""
        x1, x2 = (float(v) for v in state)
        self._x = [x1, x2]
