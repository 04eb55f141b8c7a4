"""Parameters of the damper: its force-velocity curves, the map, the lags, and an inverse's result.

Every default is an assumption (``docs/physics.md`` sections 5 and 12; the report gives no
numbers), to be replaced by a measured map (:class:`~hybridsusp_mj.damper.TabulatedDamperMap`
reads one from CSV).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

__all__ = ["DamperCommand", "DamperDynamicsParams", "DamperMapParams", "DigressiveCurve"]


def finite_in(name: str, value: float, lo: float, hi: float, *, lo_open: bool = False) -> None:
    """Raise ValueError naming ``name`` unless ``value`` is finite and in the range."""
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        bracket = "(" if lo_open else "["
        raise ValueError(f"{name} must be in {bracket}{lo}, {hi}], got {value!r}")


@dataclass(frozen=True)
class DigressiveCurve:
    """One force-velocity curve magnitude ``M(s)``, ``s = |v|``: a smooth blow-off (knee) form.

    ``M(s) = c_high s + (c_low - c_high) v_knee tanh(s / v_knee)``: slope ``c_low`` at ``s = 0``
    blending into the lower high-speed slope ``c_high`` above the knee, which lies near the
    blow-off force ``(c_low - c_high) v_knee``. ``M`` is odd-extendable, analytic, increasing and
    concave (digressive) for ``c_low >= c_high >= 0``, and it grows with each of the three
    parameters, so one curve lies above another when its parameters are all at least as large.
    """

    c_low: float
    """Low-speed damping slope at v = 0 (N s/m)."""
    c_high: float
    """High-speed slope above the knee (N s/m), 0 <= c_high <= c_low."""
    v_knee: float
    """Knee (blow-off) velocity (m/s)."""

    def __post_init__(self) -> None:
        finite_in("c_low", self.c_low, 0.0, 1e9, lo_open=True)
        finite_in("c_high", self.c_high, 0.0, self.c_low)
        finite_in("v_knee", self.v_knee, 0.0, 10.0, lo_open=True)

    def magnitude(self, speed: NDArray[np.float64]) -> NDArray[np.float64]:
        """Force magnitude (N) at the speed ``|v|`` (m/s): the closed form of the docstring."""
        return self.c_high * speed + (self.c_low - self.c_high) * self.v_knee * np.tanh(
            speed / self.v_knee
        )

    def slope(self, speed: NDArray[np.float64]) -> NDArray[np.float64]:
        """``dM/ds`` (N s/m) at the speed ``|v|``; at least ``c_high``."""
        th = np.tanh(speed / self.v_knee)
        return self.c_high + (self.c_low - self.c_high) * (1.0 - th * th)

    def scaled(self, factor: float) -> DigressiveCurve:
        """The same shape with both slopes multiplied by ``factor``."""
        return replace(self, c_low=self.c_low * factor, c_high=self.c_high * factor)


@dataclass(frozen=True)
class DamperMapParams:
    """Parameters of :class:`~hybridsusp_mj.damper.ParametricDamperMap`.

    Source: all values are assumptions (docs/physics.md section 12; the report gives no numbers):
    0..1.6 A per valve, digressive curves, rebound twice as hard as compression, at 0.5 m/s about
    5.0 kN rebound hard (0 A) and 0.80 kN rebound soft (1.6 A); compression 2.5 kN / 0.40 kN.

    Between the hard (0 A) and soft (``i_max``) curve of a direction the force blends as
    ``M = M_soft + w(i) (M_hard - M_soft)`` with the weight
    ``w(i) = (exp(-k i/i_max) - exp(-k)) / (1 - exp(-k))`` (``k = current_shape``; ``k = 0`` is
    linear): ``w(0) = 1``, ``w(i_max) = 0``, strictly decreasing, so the force is strictly
    decreasing in current for ``v != 0``; ``k > 0`` makes the first milliamperes count most, as
    in proportional pilot valves.
    """

    i_max: float = 1.6
    """Maximum valve current (A), the softest setting; 0 A is the hardest."""
    current_shape: float = 1.0
    """Curvature ``k`` of the current weight (-), 0 = linear, in [0, 20]."""
    rebound_hard: DigressiveCurve = DigressiveCurve(c_low=25_000.0, c_high=3_000.0, v_knee=0.16)
    """Rebound (v > 0) curve at 0 A."""
    rebound_soft: DigressiveCurve = DigressiveCurve(c_low=3_500.0, c_high=800.0, v_knee=0.15)
    """Rebound curve at ``i_max``."""
    compression_hard: DigressiveCurve = DigressiveCurve(
        c_low=12_500.0, c_high=1_500.0, v_knee=0.16
    )
    """Compression (v < 0) curve at 0 A."""
    compression_soft: DigressiveCurve = DigressiveCurve(c_low=1_750.0, c_high=400.0, v_knee=0.15)
    """Compression curve at ``i_max``."""

    def __post_init__(self) -> None:
        finite_in("i_max", self.i_max, 0.0, 10.0, lo_open=True)
        finite_in("current_shape", self.current_shape, 0.0, 20.0)
        for name, hard, soft in (
            ("rebound", self.rebound_hard, self.rebound_soft),
            ("compression", self.compression_hard, self.compression_soft),
        ):
            if not (
                hard.c_low > soft.c_low
                and hard.c_high >= soft.c_high
                and hard.v_knee >= soft.v_knee
            ):
                raise ValueError(
                    f"{name}_hard must be harder than {name}_soft: need c_low greater, c_high and "
                    f"v_knee at least as large; got hard={hard}, soft={soft}"
                )

    def scaled(self, factor: float) -> DamperMapParams:
        """All four curves with their slopes times ``factor`` (e.g. a much harder damper)."""
        finite_in("factor", factor, 0.0, 1e6, lo_open=True)
        return replace(
            self,
            rebound_hard=self.rebound_hard.scaled(factor),
            rebound_soft=self.rebound_soft.scaled(factor),
            compression_hard=self.compression_hard.scaled(factor),
            compression_soft=self.compression_soft.scaled(factor),
        )


@dataclass(frozen=True)
class DamperDynamicsParams:
    """Time constants of the damper's lags (report eq. 16-17).

    Source: assumptions (docs/physics.md section 12; the report identifies them but gives no values).
    """

    T_el: float = 0.012
    """Electrical time constant of G_el: valve current response to its command (s)."""
    T_mech: float = 0.008
    """Mechanical time constant of G_m: damper force response to the static force (s)."""

    def __post_init__(self) -> None:
        finite_in("T_el", self.T_el, 0.0, 1.0, lo_open=True)
        finite_in("T_mech", self.T_mech, 0.0, 1.0, lo_open=True)


@dataclass(frozen=True)
class DamperCommand:
    """Result of :meth:`DamperMap.inverse`: valve currents for a desired force.

    Arrays when the inputs were arrays, scalars otherwise. ``reason`` is one of ``"ok"``,
    ``"wrong_sign"`` (``F_des * v < 0``: softest force), ``"too_hard"`` (beyond the 0 A curve),
    ``"too_soft"`` (below the ``i_max`` curve, includes ``F_des = 0`` while moving) and
    ``"zero_velocity"`` (``v = 0`` and ``F_des != 0``: only 0 N is possible, both valves soft).
    The valve of the inactive direction is set to ``i_max`` (soft), so a wrong velocity sign in
    the estimate gives the least force of the unwanted sign.
    """

    i_c: float | NDArray[np.float64]
    """Compression valve current (A)."""
    i_r: float | NDArray[np.float64]
    """Rebound valve current (A)."""
    force_achievable: float | NDArray[np.float64]
    """Static force (N) these currents give at ``v_est``."""
    saturated: bool | NDArray[np.bool_]
    """True where the desired force is outside the damper's feasible set."""
    reason: str | NDArray[np.str_]
    """Why, see the class docstring."""
