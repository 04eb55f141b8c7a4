"""Continuously variable damper (seed 2.2, 3.3): static map, its inverse, the lagged element.

Sign convention, used throughout: the strut velocity ``v > 0`` is extension (rebound), ``v < 0``
compression. The damper force ``F_d > 0`` resists extension, so a passive damper has
``F_d * v >= 0``. On the rig's strut slide joint (``q`` = strut length, positive = extension) the
generalized force is ``-F_d``. The compression valve current ``i_c`` acts for ``v < 0``, the
rebound valve current ``i_r`` for ``v > 0``; zero current is the hardest characteristic (the
fail-safe), more current is softer.

The seed models the damper as ``F_d = G_m(s) F_ds(v, i_d)`` and ``i_d = G_el(s) u``: a static
nonlinear map ``F_ds`` between two first-order lags. The seed gives no numbers; every default here
is an assumption of ``shared/design/physics.md`` section 3, to be replaced by a measured map
(:class:`TabulatedDamperMap` reads one from CSV).
"""

from __future__ import annotations

import csv
import math
from bisect import bisect_right
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Protocol, Sequence, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator

from hybridsusp_mj.forces import StepForce

__all__ = [
    "DigressiveCurve",
    "DamperMapParams",
    "DamperMap",
    "DamperCommand",
    "ParametricDamperMap",
    "TabulatedDamperMap",
    "DamperDynamicsParams",
    "ContinuouslyVariableDamper",
]

_CSV_HEADER = ("velocity_mps", "current_A", "force_N")

_tanh, _expm1, _isfinite = math.tanh, math.expm1, math.isfinite
_new = object.__new__


def _finite_in(name: str, value: float, lo: float, hi: float, *, lo_open: bool = False) -> None:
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
        _finite_in("c_low", self.c_low, 0.0, 1e9, lo_open=True)
        _finite_in("c_high", self.c_high, 0.0, self.c_low)
        _finite_in("v_knee", self.v_knee, 0.0, 10.0, lo_open=True)

    def magnitude(self, speed: NDArray[np.float64]) -> NDArray[np.float64]:
        """Force magnitude (N) at the speed ``|v|`` (m/s)."""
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
    """Parameters of :class:`ParametricDamperMap`.

    Source: all values are assumptions of physics.md section 3 (the seed gives no numbers):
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
        _finite_in("i_max", self.i_max, 0.0, 10.0, lo_open=True)
        _finite_in("current_shape", self.current_shape, 0.0, 20.0)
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
        _finite_in("factor", factor, 0.0, 1e6, lo_open=True)
        return replace(
            self,
            rebound_hard=self.rebound_hard.scaled(factor),
            rebound_soft=self.rebound_soft.scaled(factor),
            compression_hard=self.compression_hard.scaled(factor),
            compression_soft=self.compression_soft.scaled(factor),
        )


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


def _plain_fields(cls: type, names: tuple[str, ...]) -> bool:
    """True if the frozen dataclass ``cls`` keeps exactly the fields ``names`` in its instance
    ``__dict__`` (no slots, no ``__post_init__``), so the hot path may fill the ``__dict__``
    directly instead of going through the generated ``__init__`` (one ``object.__setattr__``
    per field); the instance is then equal to, and indistinguishable from, a constructed one."""
    try:
        probe = _new(cls)
        probe.__dict__  # noqa: B018 - raises without a __dict__ (slots)
    except (AttributeError, TypeError):
        return False
    return (tuple(f.name for f in fields(cls)) == names
            and not hasattr(cls, "__post_init__"))


_FAST_COMMAND = _plain_fields(
    DamperCommand, ("i_c", "i_r", "force_achievable", "saturated", "reason"))
_FAST_STEP_FORCE = _plain_fields(StepForce, ("force", "damping"))


def _command(i_c, i_r, force_achievable, saturated, reason) -> DamperCommand:
    """``DamperCommand(...)`` without the per-field ``object.__setattr__`` of its ``__init__``."""
    if not _FAST_COMMAND:  # pragma: no cover - only if DamperCommand changes shape
        return DamperCommand(i_c=i_c, i_r=i_r, force_achievable=force_achievable,
                             saturated=saturated, reason=reason)
    cmd = _new(DamperCommand)
    d = cmd.__dict__
    d["i_c"] = i_c
    d["i_r"] = i_r
    d["force_achievable"] = force_achievable
    d["saturated"] = saturated
    d["reason"] = reason
    return cmd


def _step_force(force: float, damping: float) -> StepForce:
    """``StepForce(force, damping)`` the fast way (see :func:`_plain_fields`)."""
    if not _FAST_STEP_FORCE:  # pragma: no cover - only if StepForce changes shape
        return StepForce(force=force, damping=damping)
    sf = _new(StepForce)
    d = sf.__dict__
    d["force"] = force
    d["damping"] = damping
    return sf


@runtime_checkable
class DamperMap(Protocol):
    """Static damper characteristic ``F_ds(v, i_c, i_r)`` (sign convention: module docstring)."""

    i_max: float
    """Maximum valve current (A); currents are clipped to [0, i_max]."""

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


def _is_scalar(x: object) -> bool:
    """True for Python (and numpy float64) scalars, which take the scalar fast path."""
    return isinstance(x, (float, int))


class _MapBase:
    """Direction dispatch, clipping, feasible set and inverse shared by the damper maps.

    A subclass supplies, per direction (``rebound`` True for v > 0), the force magnitude
    ``_magnitude(rebound, speed, i)``, its slope in speed and ``_current_for(rebound, speed, m)``,
    the active-valve current giving the magnitude ``m`` (which lies within the feasible range).

    Scalar fast path: the damper element steps every 0.5 ms and the controller inverts the map
    every 1 ms, one sample at a time, where numpy's per-call overhead dominates. A subclass
    therefore also supplies the same three functions on plain floats (``_magnitude1``,
    ``_magnitude_slope1``, ``_current_for1``, written with ``math``); :meth:`force_scalar`,
    :meth:`dforce_dv_scalar` and :meth:`inverse` / :meth:`force` / :meth:`dforce_dv` on scalar
    inputs use them. They follow the array code operation by operation, so the two paths agree
    to a few ulp (``math`` and numpy may round ``tanh``/``expm1`` differently in the last bit).
    :meth:`inverse_currents` is the controller's variant of the scalar inverse: the same
    currents, bit for bit, as a plain ``(i_c, i_r)`` tuple without building a
    :class:`DamperCommand`. :class:`ParametricDamperMap` fuses these paths further (one call,
    both curves evaluated once, a per-valve weight memo) without changing any operation.
    """

    i_max: float

    def _magnitude(self, rebound: bool, speed: NDArray, i: NDArray) -> NDArray:
        raise NotImplementedError

    def _magnitude_slope(self, rebound: bool, speed: NDArray, i: NDArray) -> NDArray:
        raise NotImplementedError

    def _current_for(self, rebound: bool, speed: NDArray, m: NDArray) -> NDArray:
        raise NotImplementedError

    def _magnitude1(self, rebound: bool, speed: float, i: float) -> float:
        raise NotImplementedError

    def _magnitude_slope1(self, rebound: bool, speed: float, i: float) -> float:
        raise NotImplementedError

    def _current_for1(self, rebound: bool, speed: float, m: float) -> float:
        raise NotImplementedError

    def _clip1(self, i: float) -> float:
        """``np.clip(i, 0, i_max)`` on a float (NaN passes through)."""
        return 0.0 if i < 0.0 else (self.i_max if i > self.i_max else i)

    def _signed1(self, v: float, i_c: float, i_r: float) -> float:
        """:meth:`_signed` for floats with currents already clipped."""
        if v > 0.0:
            return self._magnitude1(True, v, i_r)
        if v < 0.0:
            return -self._magnitude1(False, -v, i_c)
        return v if v != v else 0.0  # NaN stays NaN, +-0 gives 0.0

    def force_scalar(self, v: float, i_c: float, i_r: float) -> float:
        """:meth:`force` for one sample, on plain floats (the fast path of the element)."""
        return self._signed1(v, self._clip1(i_c), self._clip1(i_r))

    def dforce_dv_scalar(self, v: float, i_c: float, i_r: float) -> float:
        """:meth:`dforce_dv` for one sample, on plain floats."""
        i_c, i_r = self._clip1(i_c), self._clip1(i_r)
        speed = abs(v)
        if v > 0.0:
            return self._magnitude_slope1(True, speed, i_r)
        if v < 0.0:
            return self._magnitude_slope1(False, speed, i_c)
        up = self._magnitude_slope1(True, speed, i_r)
        down = self._magnitude_slope1(False, speed, i_c)
        return down if down > up else up

    def _inverse1(self, f: float, v: float) -> DamperCommand:
        """:meth:`inverse` for one sample, on plain floats (same cases in the same order)."""
        if not (math.isfinite(f) and math.isfinite(v)):
            raise ValueError("force_des and v_est must be finite")
        i_max = self.i_max
        i_c = i_r = i_max
        if v == 0.0:
            reason = "ok" if f == 0.0 else "zero_velocity"
            saturated = f != 0.0
        else:
            rebound = v > 0.0
            speed = v if rebound else -v
            mag = abs(f)
            if f * v < 0.0:
                reason, saturated, active = "wrong_sign", True, i_max
            elif mag > self._magnitude1(rebound, speed, 0.0):
                reason, saturated, active = "too_hard", True, 0.0
            elif mag < self._magnitude1(rebound, speed, i_max):
                reason, saturated, active = "too_soft", True, i_max
            else:
                reason, saturated = "ok", False
                active = self._current_for1(rebound, speed, mag)
            if rebound:
                i_r = active
            else:
                i_c = active
        return _command(i_c, i_r, self._signed1(v, i_c, i_r), saturated, reason)

    def inverse_currents(self, force_des: float, v_est: float) -> tuple[float, float]:
        """``(i_c, i_r)`` of :meth:`inverse`, bit for bit, without building a DamperCommand.

        The controller's per-tick call: plain floats in, a plain tuple of floats out (no reason,
        no achievable force). Arrays are accepted too and give ``inverse``'s two arrays."""
        if type(force_des) is not float or type(v_est) is not float:
            if not (_is_scalar(force_des) and _is_scalar(v_est)):
                cmd = self.inverse(force_des, v_est)
                return cmd.i_c, cmd.i_r
            force_des, v_est = float(force_des), float(v_est)
        return self._inverse_currents1(force_des, v_est)

    def _inverse_currents1(self, f: float, v: float) -> tuple[float, float]:
        """:meth:`_inverse1`'s currents (same cases in the same order), on floats."""
        if not (_isfinite(f) and _isfinite(v)):
            raise ValueError("force_des and v_est must be finite")
        i_max = self.i_max
        if v == 0.0:
            return i_max, i_max
        rebound = v > 0.0
        speed = v if rebound else -v
        mag = abs(f)
        if f * v < 0.0:
            active = i_max
        elif mag > self._magnitude1(rebound, speed, 0.0):
            active = 0.0
        elif mag < self._magnitude1(rebound, speed, i_max):
            active = i_max
        else:
            active = self._current_for1(rebound, speed, mag)
        return (i_max, active) if rebound else (active, i_max)

    def _inputs(self, v: ArrayLike, i_c: ArrayLike, i_r: ArrayLike) -> tuple[NDArray, ...]:
        v_, ic, ir = np.broadcast_arrays(
            np.asarray(v, dtype=float), np.asarray(i_c, dtype=float), np.asarray(i_r, dtype=float)
        )
        return v_, np.clip(ic, 0.0, self.i_max), np.clip(ir, 0.0, self.i_max)

    def _signed(self, v: NDArray, i_c: NDArray, i_r: NDArray) -> NDArray:
        out = np.where(np.isnan(v), np.nan, 0.0)
        up, down = v > 0, v < 0
        if up.any():
            out[up] = self._magnitude(True, v[up], i_r[up])
        if down.any():
            out[down] = -self._magnitude(False, -v[down], i_c[down])
        return out

    def force(self, v: ArrayLike, i_c: ArrayLike, i_r: ArrayLike) -> NDArray[np.float64]:
        """Static damper force (N); exactly 0 at ``v = 0``; currents clipped to [0, i_max]."""
        if _is_scalar(v) and _is_scalar(i_c) and _is_scalar(i_r):
            return np.float64(self.force_scalar(float(v), float(i_c), float(i_r)))
        return _out(self._signed(*self._inputs(v, i_c, i_r)))

    def dforce_dv(self, v: ArrayLike, i_c: ArrayLike, i_r: ArrayLike) -> NDArray[np.float64]:
        """Slope ``dF_ds/dv`` (N s/m); at ``v = 0`` the larger one-sided slope (conservative)."""
        if _is_scalar(v) and _is_scalar(i_c) and _is_scalar(i_r):
            return np.float64(self.dforce_dv_scalar(float(v), float(i_c), float(i_r)))
        v_, ic, ir = self._inputs(v, i_c, i_r)
        speed = np.abs(v_)
        up = self._magnitude_slope(True, speed, ir)
        down = self._magnitude_slope(False, speed, ic)
        return _out(np.where(v_ > 0, up, np.where(v_ < 0, down, np.maximum(up, down))))

    def force_range(self, v: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(lowest, highest) force (N) over all currents at ``v``: the 0 A and i_max curves."""
        v_ = np.asarray(v, dtype=float)
        hard = self._signed(v_, np.zeros(v_.shape), np.zeros(v_.shape))
        soft = self._signed(v_, np.full(v_.shape, self.i_max), np.full(v_.shape, self.i_max))
        return _out(np.minimum(hard, soft)), _out(np.maximum(hard, soft))

    def inverse(self, force_des: ArrayLike, v_est: ArrayLike) -> DamperCommand:
        """Valve currents for ``force_des`` (N) at ``v_est`` (m/s), see :class:`DamperCommand`.

        Two scalars take the scalar fast path (fields are then Python floats, bool and str)."""
        if type(force_des) is float and type(v_est) is float:  # the per-tick call
            return self._inverse1(force_des, v_est)
        if _is_scalar(force_des) and _is_scalar(v_est):
            return self._inverse1(float(force_des), float(v_est))
        f, v = np.broadcast_arrays(np.asarray(force_des, dtype=float), np.asarray(v_est, float))
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(v))):
            raise ValueError("force_des and v_est must be finite")
        zeros, full = np.zeros(v.shape), np.full(v.shape, self.i_max)
        hard = np.abs(self._signed(v, zeros, zeros))
        soft = np.abs(self._signed(v, full, full))
        mag = np.abs(f)
        moving = v != 0
        wrong = f * v < 0
        zero_v = ~moving & (f != 0)
        too_hard = moving & ~wrong & (mag > hard)
        too_soft = moving & ~wrong & (mag < soft)
        ok = moving & ~(wrong | too_hard | too_soft)
        active = full.copy()
        active[too_hard] = 0.0
        for rebound, sel in ((True, ok & (v > 0)), (False, ok & (v < 0))):
            if sel.any():
                active[sel] = self._current_for(rebound, np.abs(v[sel]), mag[sel])
        i_r = np.where(v > 0, active, self.i_max)
        i_c = np.where(v < 0, active, self.i_max)
        reason = np.select(
            [zero_v, wrong, too_hard, too_soft],
            ["zero_velocity", "wrong_sign", "too_hard", "too_soft"],
            "ok",
        )
        return DamperCommand(
            i_c=_out(i_c),
            i_r=_out(i_r),
            force_achievable=_out(self._signed(v, i_c, i_r)),
            saturated=_out(~ok & ~(~moving & (f == 0))),
            reason=_out(reason),
        )


class ParametricDamperMap(_MapBase):
    """Analytic damper map from :class:`DamperMapParams`: smooth, passive, closed-form inverse."""

    def __init__(self, params: DamperMapParams = DamperMapParams()) -> None:
        self.params = params

    @property
    def params(self) -> DamperMapParams:
        """The map's parameters; assigning new ones also updates ``i_max``."""
        return self._params

    @params.setter
    def params(self, params: DamperMapParams) -> None:
        self._params = params
        self.i_max = params.i_max
        # Constants of the scalar path: per direction (hard, soft) curves as
        # (c_high, (c_low - c_high) v_knee, v_knee, c_low - c_high), grouped as the array code.
        def consts(c: DigressiveCurve) -> tuple[float, float, float, float]:
            return (c.c_high, (c.c_low - c.c_high) * c.v_knee, c.v_knee, c.c_low - c.c_high)

        self._k1 = {True: (consts(params.rebound_hard), consts(params.rebound_soft)),
                    False: (consts(params.compression_hard), consts(params.compression_soft))}
        self._em1 = math.expm1(-params.current_shape)
        # Fused hot path (force_scalar, dforce_dv_scalar, _inverse1, _inverse_currents1): the
        # same constants flat per direction, (hard c_high, (c_low-c_high) v_knee, v_knee,
        # c_low-c_high, then the soft curve's four).
        self._r8 = sum(self._k1[True], ())
        self._c8 = sum(self._k1[False], ())
        # Per-current weight memo, one per valve, as one (current, weight) tuple each (a single
        # attribute, so a reader never pairs a current with another current's weight). The
        # element evaluates the map twice per step (prepare, commit) with the same currents, and
        # a held command settles to an exactly constant current.
        self._wm_c = self._wm_r = (math.nan, math.nan)
        self._w0 = self._weight1(0.0)  # 1.0, as _weight1 gives it
        self._wmax = self._weight1(params.i_max)  # 0.0, as _weight1 gives it

    def _curves(self, rebound: bool) -> tuple[DigressiveCurve, DigressiveCurve]:
        p = self.params
        return (p.rebound_hard, p.rebound_soft) if rebound else (p.compression_hard,
                                                                  p.compression_soft)

    def weight(self, i: ArrayLike) -> NDArray[np.float64]:
        """Current weight ``w(i)`` in [0, 1]: 1 at 0 A (hard), 0 at ``i_max`` (soft)."""
        x = np.clip(np.asarray(i, dtype=float), 0.0, self.i_max) / self.i_max
        k = self.params.current_shape
        if k == 0.0:
            return _out(1.0 - x)
        return _out((np.expm1(-k * x) - math.expm1(-k)) / -math.expm1(-k))

    def _weight_inverse(self, w: NDArray) -> NDArray:
        k = self.params.current_shape
        w = np.clip(w, 0.0, 1.0)
        x = 1.0 - w if k == 0.0 else -np.log1p(-w * math.expm1(-k) + math.expm1(-k)) / k
        return np.clip(x, 0.0, 1.0) * self.i_max

    def _magnitude(self, rebound: bool, speed: NDArray, i: NDArray) -> NDArray:
        hard, soft = self._curves(rebound)
        m_soft = soft.magnitude(speed)
        return m_soft + self.weight(i) * (hard.magnitude(speed) - m_soft)

    def _magnitude_slope(self, rebound: bool, speed: NDArray, i: NDArray) -> NDArray:
        hard, soft = self._curves(rebound)
        s_soft = soft.slope(speed)
        return s_soft + self.weight(i) * (hard.slope(speed) - s_soft)

    def _current_for(self, rebound: bool, speed: NDArray, m: NDArray) -> NDArray:
        hard, soft = self._curves(rebound)
        m_soft = soft.magnitude(speed)
        return self._weight_inverse((m - m_soft) / (hard.magnitude(speed) - m_soft))

    # -- scalar path: the array formulas above, on floats ------------------------------------
    def _weight1(self, i: float) -> float:
        i_max = self.i_max
        x = (0.0 if i < 0.0 else (i_max if i > i_max else i)) / i_max  # _clip1, inlined
        k = self._params.current_shape
        if k == 0.0:
            return 1.0 - x
        em = self._em1
        return (math.expm1(-k * x) - em) / -em

    def _weight_memo1(self, rebound: bool, i: float) -> float:
        """:meth:`_weight1` through the valve's one-entry memo (same value, bit for bit)."""
        if rebound:
            key, w = self._wm_r
            if i != key:  # also NaN: recomputed, never stored as a hit
                w = self._weight1(i)
                self._wm_r = (i, w)
        else:
            key, w = self._wm_c
            if i != key:
                w = self._weight1(i)
                self._wm_c = (i, w)
        return w

    def force_scalar(self, v: float, i_c: float, i_r: float) -> float:
        """:meth:`force` for one sample: ``_signed1(v, clip(i_c), clip(i_r))`` fused into one
        call, the same operations in the same order, with the weight memo."""
        if v > 0.0:
            key, w = self._wm_r
            if i_r != key:
                w = self._weight1(i_r)
                self._wm_r = (i_r, w)
            hc, ha, hv, _, sc, sa, sv, _ = self._r8
            m_soft = sc * v + sa * _tanh(v / sv)
            return m_soft + w * (hc * v + ha * _tanh(v / hv) - m_soft)
        if v < 0.0:
            key, w = self._wm_c
            if i_c != key:
                w = self._weight1(i_c)
                self._wm_c = (i_c, w)
            hc, ha, hv, _, sc, sa, sv, _ = self._c8
            s = -v
            m_soft = sc * s + sa * _tanh(s / sv)
            return -(m_soft + w * (hc * s + ha * _tanh(s / hv) - m_soft))
        return v if v != v else 0.0  # NaN stays NaN, +-0 gives 0.0

    def dforce_dv_scalar(self, v: float, i_c: float, i_r: float) -> float:
        """:meth:`dforce_dv` for one sample (fused like :meth:`force_scalar`)."""
        if v > 0.0:
            return self._slope_w1(self._r8, v, self._weight_memo1(True, i_r))
        if v < 0.0:
            return self._slope_w1(self._c8, -v, self._weight_memo1(False, i_c))
        up = self._slope_w1(self._r8, abs(v), self._weight_memo1(True, i_r))
        down = self._slope_w1(self._c8, abs(v), self._weight_memo1(False, i_c))
        return down if down > up else up

    @staticmethod
    def _slope_w1(k8: tuple, speed: float, w: float) -> float:
        """:meth:`_magnitude_slope1` with the weight given."""
        hc, _, hv, hd, sc, _, sv, sd = k8
        th = _tanh(speed / sv)
        s_soft = sc + sd * (1.0 - th * th)
        th = _tanh(speed / hv)
        return s_soft + w * (hc + hd * (1.0 - th * th) - s_soft)

    def _active1(self, mag: float, m_soft: float, diff: float) -> float:
        """:meth:`_current_for1` with the soft magnitude and hard - soft already evaluated."""
        w = (mag - m_soft) / diff
        w = 0.0 if w < 0.0 else (1.0 if w > 1.0 else w)
        k = self._params.current_shape
        if k == 0.0:
            x = 1.0 - w
        else:
            em = self._em1
            x = -math.log1p(-w * em + em) / k
        return (0.0 if x < 0.0 else (1.0 if x > 1.0 else x)) * self.i_max

    def _inverse_currents1(self, f: float, v: float) -> tuple[float, float]:
        """:meth:`_MapBase._inverse_currents1` fused: both curves evaluated once per call."""
        if not (_isfinite(f) and _isfinite(v)):
            raise ValueError("force_des and v_est must be finite")
        i_max = self.i_max
        if v == 0.0 or f * v < 0.0:
            return i_max, i_max
        if v > 0.0:
            k8, speed = self._r8, v
        else:
            k8, speed = self._c8, -v
        hc, ha, hv, _, sc, sa, sv, _ = k8
        mag = abs(f)
        m_soft = sc * speed + sa * _tanh(speed / sv)
        diff = hc * speed + ha * _tanh(speed / hv) - m_soft
        if mag > m_soft + self._w0 * diff:
            active = 0.0
        elif mag < m_soft + self._wmax * diff:
            active = i_max
        else:
            active = self._active1(mag, m_soft, diff)
        return (i_max, active) if v > 0.0 else (active, i_max)

    def _inverse1(self, f: float, v: float) -> DamperCommand:
        """:meth:`_MapBase._inverse1` fused: both curves evaluated once per call."""
        if not (_isfinite(f) and _isfinite(v)):
            raise ValueError("force_des and v_est must be finite")
        i_max = self.i_max
        if v == 0.0:
            if f == 0.0:
                return _command(i_max, i_max, 0.0, False, "ok")
            return _command(i_max, i_max, 0.0, True, "zero_velocity")
        rebound = v > 0.0
        if rebound:
            hc, ha, hv, _, sc, sa, sv, _ = self._r8
            speed = v
        else:
            hc, ha, hv, _, sc, sa, sv, _ = self._c8
            speed = -v
        mag = abs(f)
        m_soft = sc * speed + sa * _tanh(speed / sv)
        diff = hc * speed + ha * _tanh(speed / hv) - m_soft
        if f * v < 0.0:
            reason, saturated, active = "wrong_sign", True, i_max
            m = m_soft + self._wmax * diff
        else:
            hard = m_soft + self._w0 * diff
            if mag > hard:
                reason, saturated, active, m = "too_hard", True, 0.0, hard
            else:
                soft = m_soft + self._wmax * diff
                if mag < soft:
                    reason, saturated, active, m = "too_soft", True, i_max, soft
                else:
                    reason, saturated = "ok", False
                    active = self._active1(mag, m_soft, diff)
                    m = m_soft + self._weight1(active) * diff
        if rebound:
            return _command(i_max, active, m, saturated, reason)
        return _command(active, i_max, -m, saturated, reason)

    def _magnitude1(self, rebound: bool, speed: float, i: float) -> float:
        (hc, ha, hv, _), (sc, sa, sv, _) = self._k1[rebound]
        m_soft = sc * speed + sa * math.tanh(speed / sv)
        return m_soft + self._weight1(i) * (hc * speed + ha * math.tanh(speed / hv) - m_soft)

    def _magnitude_slope1(self, rebound: bool, speed: float, i: float) -> float:
        (hc, _, hv, hd), (sc, _, sv, sd) = self._k1[rebound]
        th = math.tanh(speed / sv)
        s_soft = sc + sd * (1.0 - th * th)
        th = math.tanh(speed / hv)
        return s_soft + self._weight1(i) * (hc + hd * (1.0 - th * th) - s_soft)

    def _current_for1(self, rebound: bool, speed: float, m: float) -> float:
        (hc, ha, hv, _), (sc, sa, sv, _) = self._k1[rebound]
        m_soft = sc * speed + sa * math.tanh(speed / sv)
        w = (m - m_soft) / (hc * speed + ha * math.tanh(speed / hv) - m_soft)
        w = 0.0 if w < 0.0 else (1.0 if w > 1.0 else w)
        k = self._params.current_shape
        if k == 0.0:
            x = 1.0 - w
        else:
            em = self._em1
            x = -math.log1p(-w * em + em) / k
        return (0.0 if x < 0.0 else (1.0 if x > 1.0 else x)) * self.i_max


@dataclass(frozen=True)
class _DirectionTable:
    """One direction of a tabulated map: magnitudes on a speed x current grid, PCHIP in speed."""

    speeds: NDArray[np.float64]
    """Speed nodes (m/s), starting at 0."""
    currents: NDArray[np.float64]
    """Current nodes (A), starting at 0, strictly increasing."""
    magnitudes: NDArray[np.float64]
    """Force magnitudes (N), shape (speeds, currents), row 0 all zero."""
    interp: PchipInterpolator = field(init=False, repr=False)
    slope_end: NDArray[np.float64] = field(init=False, repr=False)
    scalar: tuple = field(init=False, repr=False, compare=False)
    """Plain-float copies for the scalar path: (breakpoints, currents, end slope per column,
    PCHIP coefficients ``[interval][column] = (c0, c1, c2, c3)``, highest power first as in
    scipy's PPoly)."""

    def __post_init__(self) -> None:
        interp = PchipInterpolator(self.speeds, self.magnitudes, axis=0)
        object.__setattr__(self, "interp", interp)
        object.__setattr__(self, "slope_end", interp(self.speeds[-1], 1))
        coef = np.asarray(interp.c).reshape(interp.c.shape[0], interp.c.shape[1], -1)
        if coef.shape[0] != 4:
            raise AssertionError("PCHIP pieces should be cubic")
        object.__setattr__(self, "scalar", (
            [float(x) for x in interp.x],
            [float(c) for c in self.currents],
            [float(d) for d in self.slope_end],
            [tuple(tuple(float(c) for c in coef[:, k, col]) for col in range(coef.shape[2]))
             for k in range(coef.shape[1])],
        ))

    # -- scalar path: scipy's PPoly evaluation (power sum, interval search) on floats --------
    def _piece1(self, speed: float) -> tuple[tuple, float, float]:
        """(coefficients of the PCHIP piece, offset in it, linear extension) at ``speed``."""
        x, _, _, coef = self.scalar
        s_end = x[-1]
        s = s_end if speed > s_end else speed
        k = bisect_right(x, s) - 1
        k = 0 if k < 0 else (len(x) - 2 if k > len(x) - 2 else k)
        extra = speed - s_end
        return coef[k], s - x[k], (extra if extra > 0.0 else 0.0)

    @staticmethod
    def _value1(c: tuple, col: int, dx: float) -> float:
        c0, c1, c2, c3 = c[col]
        z2 = dx * dx
        return c3 + c2 * dx + c1 * z2 + c0 * (z2 * dx)

    @staticmethod
    def _deriv1(c: tuple, col: int, dx: float) -> float:
        c0, c1, c2, _ = c[col]
        return c2 + c1 * dx * 2.0 + c0 * (dx * dx) * 3.0

    def _bracket1(self, i: float) -> tuple[int, float]:
        """Current interval ``j`` and blend weight ``t`` of :meth:`blend` for one current."""
        cur = self.scalar[1]
        j = bisect_right(cur, i) - 1
        j = 0 if j < 0 else (len(cur) - 2 if j > len(cur) - 2 else j)
        return j, (i - cur[j]) / (cur[j + 1] - cur[j])

    def magnitude1(self, speed: float, i: float) -> float:
        """``blend(columns(speed), i)`` for one sample."""
        c, dx, extra = self._piece1(speed)
        end = self.scalar[2]
        j, t = self._bracket1(i)
        lo = self._value1(c, j, dx) + extra * end[j]
        hi = self._value1(c, j + 1, dx) + extra * end[j + 1]
        return lo + t * (hi - lo)

    def slope1(self, speed: float, i: float) -> float:
        """``blend(column_slopes(speed), i)`` for one sample."""
        j, t = self._bracket1(i)
        if speed > self.scalar[0][-1]:
            end = self.scalar[2]
            lo, hi = end[j], end[j + 1]
        else:
            c, dx, _ = self._piece1(speed)
            lo, hi = self._deriv1(c, j, dx), self._deriv1(c, j + 1, dx)
        return lo + t * (hi - lo)

    def current_for1(self, speed: float, m: float) -> float:
        """:meth:`current_for` for one sample (all columns, as the array code counts them)."""
        c, dx, extra = self._piece1(speed)
        _, cur, end, _ = self.scalar
        z2 = dx * dx
        z3 = z2 * dx
        cols = [c3 + c2 * dx + c1 * z2 + c0 * z3 + extra * e
                for (c0, c1, c2, c3), e in zip(c, end)]
        j = sum(1 for x in cols if x > m) - 1
        j = 0 if j < 0 else (len(cur) - 2 if j > len(cur) - 2 else j)
        lo, hi = cols[j], cols[j + 1]
        t = (lo - m) / (lo - hi)
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        return cur[j] + t * (cur[j + 1] - cur[j])

    def columns(self, speed: NDArray) -> NDArray:
        """Magnitudes of every current column at ``speed``; linear beyond the last node."""
        s_end = self.speeds[-1]
        inside = self.interp(np.minimum(speed, s_end))
        extra = np.maximum(speed - s_end, 0.0)[..., None] * self.slope_end
        return inside + extra

    def column_slopes(self, speed: NDArray) -> NDArray:
        """``dM/ds`` of every current column at ``speed``."""
        s_end = self.speeds[-1]
        return np.where((speed > s_end)[..., None], self.slope_end,
                        self.interp(np.minimum(speed, s_end), 1))

    def blend(self, cols: NDArray, i: NDArray) -> NDArray:
        """Linear interpolation of per-column values in current."""
        c = self.currents
        j = np.clip(np.searchsorted(c, i, side="right") - 1, 0, len(c) - 2)
        t = (i - c[j]) / (c[j + 1] - c[j])
        lo = np.take_along_axis(cols, j[..., None], axis=-1)[..., 0]
        hi = np.take_along_axis(cols, (j + 1)[..., None], axis=-1)[..., 0]
        return lo + t * (hi - lo)

    def current_for(self, speed: NDArray, m: NDArray) -> NDArray:
        """Current giving magnitude ``m``: exact inverse of the linear blend (columns decrease)."""
        cols = self.columns(speed)
        c = self.currents
        j = np.clip(np.sum(cols > m[..., None], axis=-1) - 1, 0, len(c) - 2)
        lo = np.take_along_axis(cols, j[..., None], axis=-1)[..., 0]
        hi = np.take_along_axis(cols, (j + 1)[..., None], axis=-1)[..., 0]
        t = np.clip((lo - m) / (lo - hi), 0.0, 1.0)
        return c[j] + t * (c[j + 1] - c[j])


class TabulatedDamperMap(_MapBase):
    """Damper map from a measured grid: PCHIP in velocity, linear in current.

    PCHIP keeps each current's curve monotone in velocity and passes exactly through 0 N at
    ``v = 0``; linear interpolation in current keeps the order of the curves at the nodes; the
    constructor also checks the order between velocity nodes. Beyond the last velocity node the
    curves continue linearly with their end slope; currents are clipped to [0, i_max].

    CSV layout (long format, one file for both directions)::

        # comment lines start with '#'
        velocity_mps,current_A,force_N
        -0.5,0.0,-2503.2
        ...
        0.5,1.6,803.9

    Rows with ``v > 0`` are rebound (current = ``i_r``), ``v < 0`` compression (current = ``i_c``);
    rows may come in any order; per direction the rows must form a full velocity x current grid
    whose currents start at 0 A, with the same largest current in both directions. Rows at
    ``v = 0`` are optional and must have ``force_N = 0``. The table must be finite, passive
    (``F v >= 0``), non-decreasing in velocity and strictly decreasing in current.
    """

    def __init__(
        self,
        velocity: ArrayLike,
        current: ArrayLike,
        force: ArrayLike,
        *,
        row_ids: Sequence[str] | None = None,
        source: str = "table",
    ) -> None:
        """Build from long-format columns; errors name ``source`` and ``row_ids`` (default
        ``"row 1"``, ``"row 2"``, ...)."""
        v, i, f = (np.asarray(a, dtype=float).ravel() for a in (velocity, current, force))
        if not len(v) == len(i) == len(f):
            raise ValueError(f"{source}: velocity, current and force must have equal lengths")
        ids = list(row_ids) if row_ids is not None else [f"row {k + 1}" for k in range(len(v))]
        if len(ids) != len(v):
            raise ValueError(f"{source}: row_ids must name every row")
        self.source = source

        def where(k: int) -> str:
            return f"{ids[k]} (v={float(v[k])!r} m/s, i={float(i[k])!r} A, F={float(f[k])!r} N)"

        for k in range(len(v)):
            if not (np.isfinite(v[k]) and np.isfinite(i[k]) and np.isfinite(f[k])):
                raise ValueError(f"{source} {where(k)}: values must be finite")
            if i[k] < 0:
                raise ValueError(f"{source} {where(k)}: current must be >= 0 A")
            if v[k] == 0 and f[k] != 0:
                raise ValueError(f"{source} {where(k)}: force must be 0 N at v = 0")
            if f[k] * v[k] < 0:
                raise ValueError(f"{source} {where(k)}: not passive, force must have the sign "
                                 f"of v")
        tables = []
        for rebound in (True, False):
            sel = np.flatnonzero(v > 0 if rebound else v < 0)
            name = "rebound (v > 0)" if rebound else "compression (v < 0)"
            if len(sel) == 0:
                raise ValueError(f"{source}: no {name} rows")
            tables.append(self._direction(name, np.abs(v[sel]), i[sel], np.abs(f[sel]),
                                          [where(k) for k in sel], source))
        self._rebound, self._compression = tables
        if self._rebound.currents[-1] != self._compression.currents[-1]:
            raise ValueError(
                f"{source}: largest current differs between rebound "
                f"({self._rebound.currents[-1]} A) and compression "
                f"({self._compression.currents[-1]} A)"
            )
        self.i_max = float(self._rebound.currents[-1])

    @staticmethod
    def _direction(name: str, speed: NDArray, cur: NDArray, mag: NDArray, rows: list[str],
                   source: str) -> _DirectionTable:
        speeds, currents = np.unique(speed), np.unique(cur)
        if len(currents) < 2 or currents[0] != 0.0:
            raise ValueError(f"{source}: {name} currents must start at 0 A and have at least two "
                             f"values, got {currents.tolist()}")
        grid = np.full((len(speeds), len(currents)), np.nan)
        row_at: dict[tuple[int, int], int] = {}
        for k in range(len(speed)):
            a, b = np.searchsorted(speeds, speed[k]), np.searchsorted(currents, cur[k])
            if (a, b) in row_at:
                raise ValueError(f"{source} {rows[k]}: duplicates {rows[row_at[(a, b)]]}")
            row_at[(a, b)] = k
            grid[a, b] = mag[k]
        missing = np.argwhere(np.isnan(grid))
        if len(missing):
            a, b = missing[0]
            raise ValueError(f"{source}: {name} grid incomplete, no row for "
                             f"|v|={float(speeds[a])!r} m/s at i={float(currents[b])!r} A "
                             f"({len(missing)} missing)")
        for a in range(len(speeds)):
            for b in range(len(currents)):
                here = f"{source} {rows[row_at[(a, b)]]}"
                if a > 0 and grid[a, b] < grid[a - 1, b]:
                    raise ValueError(f"{here}: force magnitude decreases with speed, below "
                                     f"{rows[row_at[(a - 1, b)]]}")
                if b > 0 and grid[a, b] >= grid[a, b - 1]:
                    raise ValueError(f"{here}: force magnitude must decrease strictly with "
                                     f"current, not below {rows[row_at[(a, b - 1)]]}")
        table = _DirectionTable(np.concatenate([[0.0], speeds]), currents,
                                np.vstack([np.zeros(len(currents)), grid]))
        fine = np.linspace(0.0, table.speeds[-1], 16 * len(table.speeds))[1:]
        cols = table.columns(fine)
        bad = np.argwhere(np.diff(cols, axis=-1) >= 0)
        if len(bad):
            s, b = bad[0]
            raise ValueError(f"{source}: {name} interpolated curves for "
                             f"i={float(currents[b])!r} A and {float(currents[b + 1])!r} A cross "
                             f"near |v|={fine[s]:.4g} m/s; add velocity nodes there")
        return table

    def _table(self, rebound: bool) -> _DirectionTable:
        return self._rebound if rebound else self._compression

    def _magnitude(self, rebound: bool, speed: NDArray, i: NDArray) -> NDArray:
        t = self._table(rebound)
        return t.blend(t.columns(speed), i)

    def _magnitude_slope(self, rebound: bool, speed: NDArray, i: NDArray) -> NDArray:
        t = self._table(rebound)
        return np.maximum(t.blend(t.column_slopes(speed), i), 0.0)

    def _current_for(self, rebound: bool, speed: NDArray, m: NDArray) -> NDArray:
        return self._table(rebound).current_for(speed, m)

    def _magnitude1(self, rebound: bool, speed: float, i: float) -> float:
        return (self._rebound if rebound else self._compression).magnitude1(speed, i)

    def _magnitude_slope1(self, rebound: bool, speed: float, i: float) -> float:
        x = (self._rebound if rebound else self._compression).slope1(speed, i)
        return 0.0 if x < 0.0 else x

    def _current_for1(self, rebound: bool, speed: float, m: float) -> float:
        return (self._rebound if rebound else self._compression).current_for1(speed, m)

    def rows(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Long-format (velocity, current, force) of the grid nodes, compression first."""
        out = []
        for rebound in (False, True):
            t = self._table(rebound)
            sign = 1.0 if rebound else -1.0
            order = slice(1, None) if rebound else slice(len(t.speeds) - 1, 0, -1)
            sp, cu = np.meshgrid(t.speeds[order], t.currents, indexing="ij")
            out.append((sign * sp.ravel(), cu.ravel(), sign * t.magnitudes[order].ravel()))
        return tuple(np.concatenate(parts) for parts in zip(*out))  # type: ignore[return-value]

    @classmethod
    def sample(cls, damper_map: DamperMap, velocities: ArrayLike,
               currents: ArrayLike) -> TabulatedDamperMap:
        """Tabulate ``damper_map`` at speeds ``velocities`` (> 0, used for both directions)."""
        sp = np.asarray(velocities, dtype=float).ravel()
        cu = np.asarray(currents, dtype=float).ravel()
        if not np.all(sp > 0):
            raise ValueError("velocities must be speeds > 0 m/s (both directions are sampled)")
        v = np.concatenate([-sp[::-1], sp])
        vv, ii = np.meshgrid(v, cu, indexing="ij")
        return cls(vv.ravel(), ii.ravel(), damper_map.force(vv, ii, ii).ravel(),
                   source=f"sample of {type(damper_map).__name__}")

    def to_csv(self, path: Path | str) -> None:
        """Write the grid in the CSV layout of the class docstring (full float precision)."""
        with open(path, "w", newline="") as fh:
            fh.write("# hybridsusp_mj damper map: v > 0 rebound (current = i_r), "
                     "v < 0 compression (current = i_c); SI units\n")
            w = csv.writer(fh)
            w.writerow(_CSV_HEADER)
            for row in zip(*self.rows()):
                w.writerow([repr(float(x)) for x in row])

    @classmethod
    def from_csv(cls, path: Path | str) -> TabulatedDamperMap:
        """Read and validate a map in the CSV layout; errors name the file line."""
        cols: list[list[float]] = [[], [], []]
        lines: list[str] = []
        header_seen = False
        with open(path, newline="") as fh:
            for n, row in enumerate(csv.reader(fh), start=1):
                if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
                    continue
                cells = [c.strip() for c in row]
                if not header_seen:
                    if tuple(cells) != _CSV_HEADER:
                        raise ValueError(f"{path} line {n}: header must be "
                                         f"{','.join(_CSV_HEADER)}, got {','.join(cells)}")
                    header_seen = True
                    continue
                if len(cells) != 3:
                    raise ValueError(f"{path} line {n}: expected 3 columns, got {len(cells)}")
                try:
                    values = [float(c) for c in cells]
                except ValueError:
                    raise ValueError(f"{path} line {n}: not a number in {row}") from None
                for col, x in zip(cols, values):
                    col.append(x)
                lines.append(f"line {n}")
        if not header_seen:
            raise ValueError(f"{path}: no header line {','.join(_CSV_HEADER)}")
        return cls(*cols, row_ids=lines, source=str(path))


@dataclass(frozen=True)
class DamperDynamicsParams:
    """Time constants of the damper's lags (seed eq. 16-17).

    Source: assumptions of physics.md section 3 (the seed identifies them but gives no values).
    """

    T_el: float = 0.012
    """Electrical time constant of G_el: valve current response to its command (s)."""
    T_mech: float = 0.008
    """Mechanical time constant of G_m: damper force response to the static force (s)."""

    def __post_init__(self) -> None:
        _finite_in("T_el", self.T_el, 0.0, 1.0, lo_open=True)
        _finite_in("T_mech", self.T_mech, 0.0, 1.0, lo_open=True)


class ContinuouslyVariableDamper:
    """The damper as a :class:`~hybridsusp_mj.forces.JointForceElement` on the strut joint.

    Inputs: valve current commands ``i_c*, i_r*`` (A, clipped to [0, i_max]); the power
    electronics' voltage inputs are proportional to the currents, so commanding the current is
    the same up to that gain. States: the two valve currents (``G_el``), the damper force
    ``F_d`` (``G_m`` acting on ``F_ds(v, i)``). Starts unpowered: 0 A (hardest), ``F_d = 0``.

    Step from ``t`` to ``t + h`` (``a = h / T_mech``):

    * currents: exact zero-order-hold solution ``i+ = i* + (i - i*) exp(-h / T_el)``;
    * force: implicit Euler ``F+ = (F + a F_ds(v+, i+)) / (1 + a)``. :meth:`prepare` linearises
      ``F_ds(v+) ~ F_ds(v) + c (v+ - v)`` with the secant slope ``c = F_ds(v, i+) / v >= 0``
      (``dF_ds/dv`` at ``v = 0``). The joint force is then
      ``-F+ = force - damping v+`` with ``force = -(F + a (F_ds(v) - c v)) / (1 + a)
      = -F / (1 + a)`` and ``damping = a c / (1 + a) >= 0``, which MuJoCo integrates
      implicitly, so the hardest setting on a light rod is stable at ``h = 0.5 ms`` and beyond.
      :meth:`commit` then evaluates ``F+`` with the actual new velocity.
    * ``lag=False`` (no ``G_m``, the limit ``a -> inf``): ``F+ = F_ds(v+, i+)``, so
      ``force = 0``, ``damping = c``.

    Why the secant and not the tangent ``dF_ds/dv``: a digressive curve is concave in ``|v|``,
    so the tangent line has an intercept ``F_ds - c v`` of the sign of ``v``. When stiff damping
    on a light mass reverses the velocity within one step, that line gives a force of the wrong
    sign and pumps energy in (a +-1 m/s limit cycle with a 100x harder map at 0.5 ms). The
    secant passes through the origin, so the force over every step is passive; the two differ
    by ``O(h)`` per step, the order of implicit Euler itself.

    The lag stores energy like the spring of a Maxwell element: right after a velocity reversal
    ``F_d v`` is briefly negative; the static map itself is passive.

    Hot path: ``exp(-h/T_el)``, ``a`` and ``1 + a`` are cached on ``h`` (dropped when
    ``dynamics`` is assigned; ``h`` is validated whenever it changes), and the map's weight memo
    lets ``commit`` reuse the per-current work of ``prepare``; results are bit-identical to
    recomputing everything.
    """

    def __init__(
        self,
        damper_map: DamperMap,
        dynamics: DamperDynamicsParams = DamperDynamicsParams(),
        *,
        joint: str = "strut",
        lag: bool = True,
    ) -> None:
        self.map = damper_map
        self.dynamics = dynamics  # also resets the per-step-size constants
        self.joint = joint
        self.lag = lag
        # Plain floats, not arrays: prepare/commit run every physics step (scalar fast path).
        self._i_c = self._i_r = 0.0  # valve currents, A
        self._cmd_c = self._cmd_r = 0.0  # their commands, A
        self._f = 0.0  # F_d, N
        self._v = 0.0  # strut velocity at the last commit, m/s

    @property
    def dynamics(self) -> DamperDynamicsParams:
        """The lags' time constants; assigning new ones drops the cached step constants."""
        return self._dynamics

    @dynamics.setter
    def dynamics(self, dynamics: DamperDynamicsParams) -> None:
        self._dynamics = dynamics
        self._h = None  # step size of the cached constants below; None: none cached

    def _set_step(self, h: float) -> None:
        """Validate ``h`` and cache its constants: ``exp(-h/T_el)``, ``a = h/T_mech``, ``1 + a``.

        Cached on ``h``: a fixed-step simulation computes them once; they are the same
        expressions as before, so every step rounds exactly as if they were recomputed."""
        if not 0.0 < h <= 1.0:  # also NaN
            _finite_in("h", h, 0.0, 1.0, lo_open=True)
        dyn = self._dynamics
        self._e = math.exp(-h / dyn.T_el)
        self._a = a = h / dyn.T_mech
        self._opa = 1.0 + a
        self._h = h

    @property
    def map(self) -> DamperMap:
        """The static map ``F_ds``."""
        return self._map

    @map.setter
    def map(self, damper_map: DamperMap) -> None:
        self._map = damper_map
        # Maps of this module have float fast paths; any other DamperMap goes through numpy.
        force = getattr(damper_map, "force_scalar", None)
        slope = getattr(damper_map, "dforce_dv_scalar", None)
        self._force1 = force if force is not None else (
            lambda v, i_c, i_r: float(damper_map.force(v, i_c, i_r)))
        self._slope1 = slope if slope is not None else (
            lambda v, i_c, i_r: float(damper_map.dforce_dv(v, i_c, i_r)))

    def set_command(self, i_c: float, i_r: float) -> None:
        """Set the valve current commands (A), clipped to [0, i_max]; held until changed."""
        i_c, i_r = float(i_c), float(i_r)
        if not (math.isfinite(i_c) and math.isfinite(i_r)):
            raise ValueError(f"valve current commands must be finite, got {[i_c, i_r]}")
        i_max = self._map.i_max
        self._cmd_c = 0.0 if i_c < 0.0 else (i_max if i_c > i_max else i_c)
        self._cmd_r = 0.0 if i_r < 0.0 else (i_max if i_r > i_max else i_r)

    def _currents_after(self, h: float) -> tuple[float, float]:
        if h != self._h:
            self._set_step(h)
        e = self._e
        c, r = self._cmd_c, self._cmd_r
        return c + (self._i_c - c) * e, r + (self._i_r - r) * e

    def prepare(self, t: float, h: float, q: float, qd: float) -> StepForce:
        """Linearised joint force ``-F_d`` over the step (see the class docstring)."""
        # Hot path (every physics step): _currents_after and the StepForce inlined.
        if h != self._h:
            self._set_step(h)
        e = self._e
        c = self._cmd_c
        i_c = c + (self._i_c - c) * e
        c = self._cmd_r
        i_r = c + (self._i_r - c) * e
        if qd != 0.0:
            c = self._force1(qd, i_c, i_r) / qd
        else:
            c = self._slope1(qd, i_c, i_r)
        if not self.lag:
            return _step_force(0.0, c)
        opa = self._opa
        if not _FAST_STEP_FORCE:  # pragma: no cover - only if StepForce changes shape
            return StepForce(force=-self._f / opa, damping=self._a * c / opa)
        sf = _new(StepForce)
        d = sf.__dict__
        d["force"] = -self._f / opa
        d["damping"] = self._a * c / opa
        return sf

    def commit(self, t: float, h: float, q: float, qd: float) -> None:
        """Advance currents and ``F_d`` to ``t + h`` with the new strut velocity ``qd``."""
        if h != self._h:
            self._set_step(h)
        e = self._e
        c = self._cmd_c
        self._i_c = i_c = c + (self._i_c - c) * e
        c = self._cmd_r
        self._i_r = i_r = c + (self._i_r - c) * e
        f_s = self._force1(qd, i_c, i_r)
        if self.lag:
            self._f = (self._f + self._a * f_s) / self._opa
        else:
            self._f = f_s
        self._v = float(qd)

    def signals(self) -> dict[str, float]:
        """F_d, F_ds (N), i_c, i_r and their commands (A), v (m/s), P_diss = F_d v (W)."""
        return {
            "F_d": self._f,
            "F_ds": self._force1(self._v, self._i_c, self._i_r),
            "i_c": self._i_c,
            "i_r": self._i_r,
            "i_c_cmd": self._cmd_c,
            "i_r_cmd": self._cmd_r,
            "v": self._v,
            "P_diss": self._f * self._v,
        }

    def get_state(self) -> tuple[float, ...]:
        """(i_c, i_r, F_d, v, i_c_cmd, i_r_cmd)."""
        return (self._i_c, self._i_r, self._f, self._v, self._cmd_c, self._cmd_r)

    def set_state(self, state: tuple[float, ...]) -> None:
        """Restore a tuple from :meth:`get_state`."""
        if len(state) != 6 or not all(math.isfinite(x) for x in state):
            raise ValueError(f"state must be 6 finite numbers (see get_state), got {state!r}")
        self._i_c, self._i_r, self._f, self._v, self._cmd_c, self._cmd_r = (
            float(x) for x in state)
