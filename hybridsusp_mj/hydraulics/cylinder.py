"""The valve, tube and cylinder as a force element on the rig's series-actuator joint.

:class:`HydraulicCylinder` owns two one-element record arrays: :attr:`~HydraulicCylinder.constants`
(:data:`CONSTANTS`, what a step of size ``h`` needs) and :attr:`~HydraulicCylinder.state`
(:data:`STATE`, the oil column, the spool, the valve voltage and the step prepared for
commit). Its :meth:`~HydraulicCylinder.prepare` / :meth:`~HydraulicCylinder.commit` call the
kernels below on them, and the compiled run loop calls the same kernels on the same arrays.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np
from scipy.linalg import expm

from hybridsusp_mj.forces import StepForce
from hybridsusp_mj.hydraulics.params import HydraulicParams
from hybridsusp_mj.hydraulics.reference import equilibrium_state
from hybridsusp_mj.hydraulics.valve import valve_flow_and_slopes

__all__ = [
    "COMMITTED",
    "CONSTANTS",
    "STATE",
    "HydraulicCylinder",
    "cylinder_commit",
    "cylinder_prepare",
    "cylinder_set_u",
    "cylinder_valve_flow",
    "state_finite",
]

CONSTANTS = np.dtype([
    ("h", "f8"),  # physics step the step-dependent entries are for (NaN before the first)
    ("substeps", "i8"),
    ("substep_h", "f8"),  # h / substeps
    ("theta_min", "f8"),
    ("theta_span", "f8"),  # 1 - theta_min
    # the spool over one substep: [x_v, dx_v]_next = Phi [x_v, dx_v] + Gamma u
    ("phi_xx", "f8"), ("phi_xv", "f8"), ("phi_vx", "f8"), ("phi_vv", "f8"),
    ("gamma_x", "f8"), ("gamma_v", "f8"),
    ("substep_over_capacity", "f8"),  # substep_h / C_h
    ("substep_over_inductance", "f8"),  # substep_h / L_h
    ("mode_numerator", "f8"),  # beta A^2 h^2 of the oil-column mode Omega^2
    ("substep_beta", "f8"),  # substep_h * beta
    ("m_r", "f8"), ("V0", "f8"), ("A", "f8"),
    ("k_sv", "f8"), ("dp_lam", "f8"), ("p_V", "f8"), ("p_T", "f8"), ("p_cav", "f8"), ("u_max", "f8"),
    ("valve_linear", "b1"), ("p_0", "f8"),  # the valve law (valve.py): eq. 9 linear, else orifice
])
"""What :func:`cylinder_prepare` needs for one physics step, constant while ``h`` is."""

COMMITTED = ("p_c", "p_v", "q_c", "x_v", "dx_v", "u", "x_r", "dx_r")
"""The committed state, in :meth:`HydraulicCylinder.get_state` order."""

STATE = np.dtype([(name, "f8") for name in COMMITTED] + [
    ("prepared", "i8"),  # 1 between prepare and commit
    # the step prepare predicted at the velocity qd it was given ...
    ("next_p_c", "f8"), ("next_p_v", "f8"), ("next_q_c", "f8"), ("next_x_v", "f8"), ("next_dx_v", "f8"),
    # ... the slopes of the pressures and the tube flow in the step's end velocity ...
    ("p_c_slope", "f8"), ("p_v_slope", "f8"), ("q_c_slope", "f8"),
    ("prepared_qd", "f8"),  # ... and that velocity
])
"""The element's state: the committed ``p_c, p_v, q_c, x_v, dx_v, u`` (``x_r, dx_r`` the rod's
last position and velocity, for the signals) and the step between prepare and commit."""


@numba.njit(cache=True)
def _cavitating(constants, state, qd):
    """The step with ``p_c`` held at the cavitation floor: force ``A p_cav``, no extra damping,
    the tube by backward Euler. The substeps' spool positions are those of :func:`cylinder_prepare`
    (same operations from the committed spool state)."""
    c = constants[0]
    st = state[0]
    p_cav = c["p_cav"]
    capacity = c["substep_over_capacity"]
    inductance = c["substep_over_inductance"]
    u = st["u"]
    p_v = st["p_v"]
    q_c = st["q_c"]
    x_v = st["x_v"]
    dx_v = st["dx_v"]
    for _ in range(c["substeps"]):
        x_v, dx_v = (c["phi_xx"] * x_v + c["phi_xv"] * dx_v + c["gamma_x"] * u,
                     c["phi_vx"] * x_v + c["phi_vv"] * dx_v + c["gamma_v"] * u)
        q_v, dq_dp, _ = valve_flow_and_slopes(x_v, p_v, c["k_sv"], c["dp_lam"], c["p_V"], c["p_T"],
                                       c["valve_linear"], c["p_0"])
        gam = capacity / (1.0 - capacity * dq_dp)
        pv_star = p_v + gam * q_v
        q_c = (q_c + inductance * (pv_star - p_cav)) / (1.0 + inductance * gam)
        p_v = pv_star - gam * q_c
    st["prepared"] = 1
    st["next_p_c"] = p_cav
    st["next_p_v"] = p_v
    st["next_q_c"] = q_c
    st["next_x_v"] = x_v
    st["next_dx_v"] = dx_v
    st["p_c_slope"] = 0.0
    st["p_v_slope"] = 0.0
    st["q_c_slope"] = 0.0
    st["prepared_qd"] = qd
    return c["A"] * p_cav, 0.0


@numba.njit(cache=True)
def cylinder_prepare(constants, state, q, qd):
    """``(force, damping)`` of the step from the rod position ``q`` and velocity ``qd``: the
    force on the rod is ``force - damping * qd_next`` (see :class:`HydraulicCylinder`). Stores
    the predicted step in ``state`` for :func:`cylinder_commit`."""
    c = constants[0]
    st = state[0]
    n = c["substeps"]
    tm = c["theta_min"]
    capacity = c["substep_over_capacity"]
    inductance = c["substep_over_inductance"]
    V0 = c["V0"]
    A = c["A"]
    p_c = st["p_c"]
    p_v = st["p_v"]
    q_c = st["q_c"]
    x_v = st["x_v"]
    dx_v = st["dx_v"]
    u = st["u"]
    om2 = c["mode_numerator"] / (c["m_r"] * (V0 + A * (0.0 if 0.0 > q else q)))
    # th: theta of the step; per substep ha = h_s beta / V is the cylinder's pressure per oil
    # volume, w = gam / th the tube's (linearised with the valve's slope), den the q_c solve.
    th = tm + c["theta_span"] * om2 / (1.0 + om2)
    th1 = 1.0 - th
    s_pc = 0.0  # sensitivities of the states to qd_next
    s_pv = 0.0
    s_qc = 0.0
    f_sum = 0.0  # theta-weighted cylinder pressure summed over the substeps
    s_sum = 0.0
    x = q
    for _ in range(n):
        q_n, dq_n, _ = valve_flow_and_slopes(x_v, p_v, c["k_sv"], c["dp_lam"], c["p_V"], c["p_T"],
                                       c["valve_linear"], c["p_0"])
        x_v, dx_v = (c["phi_xx"] * x_v + c["phi_xv"] * dx_v + c["gamma_x"] * u,
                     c["phi_vx"] * x_v + c["phi_vv"] * dx_v + c["gamma_v"] * u)
        q_v, dq_dp, _ = valve_flow_and_slopes(x_v, p_v, c["k_sv"], c["dp_lam"], c["p_V"], c["p_T"],
                                       c["valve_linear"], c["p_0"])
        ha = c["substep_beta"] / (V0 + A * (x if x > 0.0 else 0.0))
        w = capacity / (1.0 - capacity * th * dq_dp)
        gam = th * w
        den = 1.0 + inductance * th * (gam + th * ha)
        pv_star = p_v + w * (th1 * (q_n - q_c) + th * q_v)
        pc_star = p_c + ha * th1 * q_c
        s_pvs = s_pv + w * th1 * (dq_n * s_pv - s_qc)
        s_pcs = s_pc + ha * th1 * s_qc
        f_sum += th1 * p_c
        s_sum += th1 * s_pc
        q_c = (
            q_c + inductance * (th1 * (p_v - p_c) + th * (pv_star - pc_star)) + inductance * th * ha * A * qd
        ) / den
        p_c = pc_star + ha * (th * q_c - A * qd)
        p_v = pv_star - gam * q_c
        s_qc = (s_qc + inductance * (th1 * (s_pv - s_pc) + th * (s_pvs - s_pcs)) + inductance * th * ha * A) / den
        s_pc = s_pcs + ha * (th * s_qc - A)
        s_pv = s_pvs - gam * s_qc
        f_sum += th * p_c
        s_sum += th * s_pc
        x += c["substep_h"] * qd
    if not p_c >= c["p_cav"]:
        return _cavitating(constants, state, qd)
    st["prepared"] = 1
    st["next_p_c"] = p_c
    st["next_p_v"] = p_v
    st["next_q_c"] = q_c
    st["next_x_v"] = x_v
    st["next_dx_v"] = dx_v
    st["p_c_slope"] = s_pc
    st["p_v_slope"] = s_pv
    st["q_c_slope"] = s_qc
    st["prepared_qd"] = qd
    f_sum /= n
    s_sum /= n
    return A * (f_sum - s_sum * qd), -A * s_sum


@numba.njit(cache=True)
def cylinder_commit(constants, state, q, qd):
    """Take the prepared step with the rod's new position ``q`` and velocity ``qd`` (the affine
    map of :func:`cylinder_prepare` at ``qd``; pressures held at or above the cavitation floor,
    NaN kept). Returns False, changing nothing, when no step was prepared."""
    st = state[0]
    if st["prepared"] == 0:
        return False
    dv = qd - st["prepared_qd"]
    floor = constants[0]["p_cav"]
    p_c = st["next_p_c"] + st["p_c_slope"] * dv
    p_v = st["next_p_v"] + st["p_v_slope"] * dv
    st["p_c"] = floor if floor > p_c else p_c
    st["p_v"] = floor if floor > p_v else p_v
    st["q_c"] = st["next_q_c"] + st["q_c_slope"] * dv
    st["x_v"] = st["next_x_v"]
    st["dx_v"] = st["next_dx_v"]
    st["x_r"] = q
    st["dx_r"] = qd
    st["prepared"] = 0
    return True


@numba.njit(cache=True)
def cylinder_set_u(constants, state, u):
    """Valve voltage ``u`` held from now on, clipped to ``+-u_max`` (``u`` not NaN)."""
    u_max = constants[0]["u_max"]
    lo = -u_max
    v = lo if lo > u else u
    state[0]["u"] = u_max if u_max < v else v


@numba.njit(cache=True)
def cylinder_valve_flow(constants, state):
    """Flow through the valve into the tube at the committed state (m^3/s)."""
    c = constants[0]
    st = state[0]
    return valve_flow_and_slopes(st["x_v"], st["p_v"], c["k_sv"], c["dp_lam"], c["p_V"], c["p_T"],
                                       c["valve_linear"], c["p_0"])[0]


@numba.njit(cache=True)
def state_finite(state):
    """Whether the committed state is finite (its sum, in :data:`COMMITTED` order, is)."""
    st = state[0]
    total = 0.0 + st["p_c"] + st["p_v"] + st["q_c"] + st["x_v"] + st["dx_v"] + st["u"] + st["x_r"] + st["dx_r"]
    return math.isfinite(total)


@functools.lru_cache(maxsize=64)
def _spool_matrices(h: float, par: HydraulicParams) -> tuple[float, float, float, float, float, float]:
    """Exact zero-order-hold discretisation of the spool (report eq. 2, rows 6-7) over ``h``:
    ``(phi_xx, phi_xv, phi_vx, phi_vv, gamma_x, gamma_v)``; kept, as every run configures the
    cylinder and a matrix exponential costs milliseconds."""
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
    Euler. Should the prediction miss (``qd_next`` far above ``qd``), that one step's force is
    the affine one and the committed pressure is clamped to the floor.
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
        self._params = params
        self.joint = joint
        self.constants = np.zeros(1, CONSTANTS)
        """The kernels' constants (:data:`CONSTANTS`), filled for a step by :meth:`configure`."""
        self.state = np.zeros(1, STATE)
        """The element's state (:data:`STATE`), advanced in place by the kernels."""
        c = self.constants
        c["h"] = math.nan
        c["substeps"] = substeps
        c["theta_min"] = float(theta_min)
        c["theta_span"] = 1.0 - float(theta_min)
        for name in ("m_r", "V0", "A", "k_sv", "dp_lam", "p_V", "p_T", "p_cav", "u_max"):
            c[name] = getattr(params, name)
        c["valve_linear"] = params.valve_law == "linear"
        c["p_0"] = params.p_0
        self._h = math.nan
        p = params.p_c0
        self.set_state(state if state is not None else (p, p, 0.0, 0.0, 0.0, 0.0, 0.5 * params.stroke, 0.0))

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
    def params(self) -> HydraulicParams:
        """The valve, tube and cylinder parameters."""
        return self._params

    @property
    def substeps(self) -> int:
        """Substeps of each physics step."""
        return int(self.constants["substeps"][0])

    @property
    def theta_min(self) -> float:
        """Smallest theta of the theta-method (where the oil-column mode is resolved)."""
        return float(self.constants["theta_min"][0])

    def configure(self, h: float) -> None:
        """Fill :attr:`constants` for physics steps of ``h`` (s)."""
        par = self._params
        c = self.constants
        hs = h / self.substeps
        c["h"] = h
        c["substep_h"] = hs
        for name, value in zip(("phi_xx", "phi_xv", "phi_vx", "phi_vv", "gamma_x", "gamma_v"),
                               _spool_matrices(hs, par)):
            c[name] = value
        c["substep_over_capacity"] = hs / par.C_h
        c["substep_over_inductance"] = hs / par.L_h
        c["mode_numerator"] = par.beta * par.A * par.A * h * h
        c["substep_beta"] = hs * par.beta
        self._h = h

    @property
    def u(self) -> float:
        """Valve voltage (V), held over each step; the setter clips to ``+-u_max``."""
        return float(self.state["u"][0])

    @u.setter
    def u(self, value: float) -> None:
        value = float(value)
        if math.isnan(value):
            raise ValueError("u must not be NaN")
        cylinder_set_u(self.constants, self.state, value)

    @property
    def pressure(self) -> float:
        """Committed cylinder pressure ``p_c`` (Pa)."""
        return float(self.state["p_c"][0])

    def prepare(self, t: float, h: float, q: float, qd: float) -> StepForce:
        """Affine force over the step ``t .. t+h`` given the rod position ``q`` and velocity ``qd``."""
        if h != self._h:
            self.configure(h)
        force, damping = cylinder_prepare(self.constants, self.state, float(q), float(qd))
        return StepForce(force=force, damping=damping)

    def commit(self, t: float, h: float, q: float, qd: float) -> None:
        """Take the step prepared last with the rod's new position ``q`` and velocity ``qd``."""
        if not cylinder_commit(self.constants, self.state, float(q), float(qd)):
            raise RuntimeError("commit() called without a preceding prepare()")

    def valve_flow(self) -> float:
        """Flow through the valve into the tube at the committed state (m^3/s)."""
        return float(cylinder_valve_flow(self.constants, self.state))

    def signals(self) -> dict[str, float]:
        """Committed signals, SI units.

        ``P_supply = p_V * max(q_v, 0)`` is the power drawn from the constant-pressure supply
        (flow to the tank is not credited; the tank is at ~``p_T``); ``P_mech = A p_c dx_r``
        the power delivered to the rod (negative when the spring drives the rod in).
        """
        p_c, p_v, q_c, x_v, dx_v, u, x_r, dx_r = self.get_state()
        q_v = self.valve_flow()
        par = self._params
        return {
            "p_c": p_c, "p_v": p_v, "q_c": q_c, "q_v": q_v, "x_v": x_v, "dx_v": dx_v, "u": u,
            "x_r": x_r, "dx_r": dx_r, "force": par.A * p_c,
            "P_supply": par.p_V * max(q_v, 0.0), "P_mech": par.A * p_c * dx_r,
        }

    def get_state(self) -> tuple[float, ...]:
        """``(p_c, p_v, q_c, x_v, dx_v, u, x_r, dx_r)``; the last two only feed :meth:`signals`."""
        return self.state.item(0)[:8]

    def set_state(self, state: tuple[float, ...]) -> None:
        """Restore a state from :meth:`get_state` (pressures must be >= ``p_cav``); drops a
        prepared step."""
        s = [float(v) for v in state]
        if len(s) != 8 or not all(math.isfinite(v) for v in s):
            raise ValueError(f"state must be 8 finite floats, got {state!r}")
        if min(s[0], s[1]) < self._params.p_cav:
            raise ValueError(f"state pressures must be >= p_cav = {self._params.p_cav} Pa")
        st = self.state
        for name, value in zip(COMMITTED, s):
            st[name] = value
        st["prepared"] = 0
        self.u = s[5]
