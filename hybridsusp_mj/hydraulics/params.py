"""Parameters of the hydraulic series actuator (report section 3.1, Table 1) and its spring load."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["VALVE_LAWS", "HydraulicParams", "LinearSpringLoad", "check_positive"]

VALVE_LAWS = ("orifice", "linear")
"""The valve flow laws of :mod:`~hybridsusp_mj.hydraulics.valve`."""


def check_positive(name: str, value: float) -> None:
    """Raise ``ValueError`` unless ``value`` is finite and > 0."""
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")


@dataclass(frozen=True)
class HydraulicParams:
    """Parameters of the valve, tube and cylinder, SI units.

    Sources: report Table 1 for ``p_V .. l_t`` and ``u_max``; report text (eq. 5) for ``p_c0``;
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
    """Cylinder pressure at the suspension equilibrium (Pa), report text before eq. 5."""
    dp_lam: float = 1e5
    """Laminar transition of the orifice law (Pa); assumption, << the 65..133 bar in use."""
    p_cav: float = 1e4
    """Cavitation floor, absolute (Pa); assumption (vapour/air release near 0 bar abs)."""
    k_stop: float = 1e8
    """End-stop stiffness of the reference model (N/m); assumption (stiff steel stop)."""
    d_stop: float = 6e4
    """End-stop damping of the reference model (N s/m); assumption (about critical)."""
    valve_law: str = "orifice"
    """Valve flow law (valve.py): "orifice" (report eq. 4) or "linear" (report eq. 9, the
    flow proportional to the open edge's pressure drop, equal to the orifice's at ``p_0``)."""

    def __post_init__(self) -> None:
        for name in (
            "p_V", "p_T", "beta", "rho", "k_sv", "K_v", "T_v", "d_v", "A", "V0", "m_r",
            "stroke", "A_t", "l_t", "u_max", "g", "dp_lam", "p_cav", "k_stop",
        ):
            check_positive(name, getattr(self, name))
        for name in ("d_r", "d_stop"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if self.valve_law not in VALVE_LAWS:
            raise ValueError(f"valve_law must be one of {VALVE_LAWS}, got {self.valve_law!r}")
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
        """Reference pressure difference ``p_V - p_c0`` (Pa), report eq. 5."""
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
    """Load on the rod, ``F_c(x_r) = c_c x_r + F_c0`` pushing it in (report eq. 2 text)."""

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
