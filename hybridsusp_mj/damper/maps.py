"""Static damper maps ``F_ds(v, i_c, i_r)``: the protocol, its vectorised face, the parametric map.

Every evaluation goes through the kernels of :mod:`hybridsusp_mj.damper.law`, on the map's own
``law`` record and ``table`` nodes, so the arrays of the vectorised API, the element and the
compiled run loop evaluate one law.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hybridsusp_mj.damper import law as kernels
from hybridsusp_mj.damper.params import DamperCommand, DamperMapParams, DigressiveCurve

__all__ = ["DamperMap", "KernelMap", "ParametricDamperMap"]

_REASONS = np.array(kernels.REASONS)


@runtime_checkable
class DamperMap(Protocol):
    """Static damper characteristic ``F_ds(v, i_c, i_r)`` (sign convention: :mod:`.law`).

    The element and the compiled loop evaluate a map through its ``law`` record and ``table``
    nodes (:mod:`hybridsusp_mj.damper.law`); both maps of this package have them."""

    i_max: float
    """Maximum valve current (A); currents are clipped to [0, i_max]."""
    law: np.ndarray
    """The map as a 1-element :data:`~hybridsusp_mj.damper.law.MAP` record."""
    table: np.ndarray
    """Nodes of a tabulated map (float64; empty for the parametric map)."""

    def force(self, v: ArrayLike, i_c: ArrayLike, i_r: ArrayLike) -> NDArray[np.float64]:
        """Static damper force (N), vectorised with broadcasting."""

    def dforce_dv(self, v: ArrayLike, i_c: ArrayLike, i_r: ArrayLike) -> NDArray[np.float64]:
        """Slope ``dF_ds/dv`` (N s/m, >= 0); at ``v = 0`` the larger one-sided slope.

        The damper element uses it at ``v = 0``, where the secant ``F_ds / v`` is undefined.
        """

    def force_range(self, v: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(lowest, highest) static force (N) the damper can produce at ``v``."""

    def inverse(self, force_des: ArrayLike, v_est: ArrayLike) -> DamperCommand:
        """Currents giving ``force_des`` at ``v_est``, clipped to the feasible set."""


def _out(x: NDArray) -> NDArray:
    """0-d arrays to numpy scalars, others unchanged."""
    return x[()] if x.ndim == 0 else x


class KernelMap:
    """The vectorised :class:`DamperMap` API over the kernels; a subclass fills ``law``,
    ``table`` and ``i_max``."""

    i_max: float
    law: np.ndarray
    table: np.ndarray

    def _evaluate(self, kernel, v: ArrayLike, i_c: ArrayLike, i_r: ArrayLike) -> NDArray:
        v_, ic, ir = np.broadcast_arrays(np.asarray(v, dtype=float), np.asarray(i_c, dtype=float),
                                         np.asarray(i_r, dtype=float))
        out = np.empty(v_.shape)
        kernel(self.law, self.table, v_.ravel(), ic.ravel(), ir.ravel(), out.reshape(-1))
        return _out(out)

    def force(self, v: ArrayLike, i_c: ArrayLike, i_r: ArrayLike) -> NDArray[np.float64]:
        """Static damper force (N); exactly 0 at ``v = 0``; currents clipped to [0, i_max]."""
        return self._evaluate(kernels.forces, v, i_c, i_r)

    def dforce_dv(self, v: ArrayLike, i_c: ArrayLike, i_r: ArrayLike) -> NDArray[np.float64]:
        """Slope ``dF_ds/dv`` (N s/m); at ``v = 0`` the larger one-sided slope (conservative)."""
        return self._evaluate(kernels.slopes, v, i_c, i_r)

    def force_range(self, v: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(lowest, highest) force (N) over all currents at ``v``: the 0 A and i_max curves."""
        hard = np.asarray(self.force(v, 0.0, 0.0))
        soft = np.asarray(self.force(v, self.i_max, self.i_max))
        return _out(np.minimum(hard, soft)), _out(np.maximum(hard, soft))

    def inverse(self, force_des: ArrayLike, v_est: ArrayLike) -> DamperCommand:
        """Valve currents for ``force_des`` (N) at ``v_est`` (m/s), see :class:`DamperCommand`.

        Two scalars give Python floats, bool and str; arrays give arrays."""
        if np.ndim(force_des) == 0 and np.ndim(v_est) == 0:
            i_c, i_r, achieved, reason = kernels.inverse_command(
                self.law, self.table, float(force_des), float(v_est))
            saturated = reason != kernels.OK
            return DamperCommand(i_c=i_c, i_r=i_r, force_achievable=achieved,
                                 saturated=saturated, reason=kernels.REASONS[reason])
        f, v = np.broadcast_arrays(np.asarray(force_des, dtype=float), np.asarray(v_est, float))
        i_c, i_r, achieved = np.empty(f.shape), np.empty(f.shape), np.empty(f.shape)
        reason = np.empty(f.shape, dtype=np.int64)
        kernels.inverse_commands(self.law, self.table, f.ravel(), v.ravel(), i_c.reshape(-1),
                                 i_r.reshape(-1), achieved.reshape(-1), reason.reshape(-1))
        return DamperCommand(i_c=i_c, i_r=i_r, force_achievable=achieved,
                             saturated=reason != kernels.OK, reason=_REASONS[reason])

    def inverse_currents(self, force_des: float, v_est: float) -> tuple[float, float]:
        """``(i_c, i_r)`` of :meth:`inverse` for one sample: the controller's per-tick call."""
        return kernels.inverse_currents(self.law, self.table, float(force_des), float(v_est))


class ParametricDamperMap(KernelMap):
    """Analytic damper map from :class:`DamperMapParams`: smooth, passive, closed-form inverse."""

    def __init__(self, params: DamperMapParams = DamperMapParams()) -> None:
        self.law = np.zeros(1, kernels.MAP)
        self.table = np.zeros(0)
        self.params = params

    @property
    def params(self) -> DamperMapParams:
        """The map's parameters; assigning new ones rewrites ``law`` in place."""
        return self._params

    @params.setter
    def params(self, params: DamperMapParams) -> None:
        self._params = params
        self.i_max = params.i_max
        law = self.law[0]
        law["tabulated"] = False
        law["i_max"] = params.i_max
        law["current_shape"] = params.current_shape
        law["expm1_shape"] = math.expm1(-params.current_shape)
        for name, hard, soft in (("rebound", params.rebound_hard, params.rebound_soft),
                                 ("compression", params.compression_hard,
                                  params.compression_soft)):
            _set_curve(law[name]["hard"], hard)
            _set_curve(law[name]["soft"], soft)


def _set_curve(record: np.void, curve: DigressiveCurve) -> None:
    """Write ``curve`` into a :data:`~hybridsusp_mj.damper.law.CURVE` record."""
    record["c_high"] = curve.c_high
    record["blowoff_force"] = (curve.c_low - curve.c_high) * curve.v_knee
    record["v_knee"] = curve.v_knee
    record["slope_drop"] = curve.c_low - curve.c_high
