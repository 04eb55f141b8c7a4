"""Ride metrics from logged signals: ISO 2631-1 W_k comfort weighting, wheel-load and deflection
figures, energies, measured frequency responses and the analytic linear quarter car to compare
them with.

Sign conventions: ``wheel_load`` (tire force) is positive in compression, so lift-off is
``wheel_load <= 0``; suspension deflection is ``z_body - z_wheel`` (positive in rebound).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Mapping

import numpy as np
from scipy.signal import bilinear, coherence, csd, sosfilt, welch

__all__ = [
    "WK",
    "WkParameters",
    "FORCE_LIMIT_BAND",
    "wk_analog_response",
    "iso2631_wk_filter",
    "weighted_acceleration",
    "SIGNALS",
    "RideMetrics",
    "FrequencyResponse",
    "frequency_response",
    "QuarterCarResponse",
    "quarter_car_response",
]


def _check(ok: bool, name: str, valid: str, value: object) -> None:
    """Raise the one-line ValueError that names the parameter and its valid range."""
    if not ok:
        raise ValueError(f"{name} must be {valid}, got {value!r}")


# --- ISO 2631-1 W_k ----------------------------------------------------------------------------

@dataclass(frozen=True)
class WkParameters:
    """Corner frequencies (Hz) and quality factors of a weighting of ISO 2631-1:1997 Table A.2."""

    f1: float = 0.4
    """Band-limiting high-pass, second-order Butterworth (standard)."""
    f2: float = 100.0
    """Band-limiting low-pass, second-order Butterworth (standard)."""
    f3: float = 12.5
    """Acceleration-velocity transition, numerator corner (standard)."""
    f4: float = 12.5
    """Acceleration-velocity transition, denominator corner (standard)."""
    q4: float = 0.63
    f5: float = 2.37
    """Upward step, numerator corner (standard)."""
    q5: float = 0.91
    f6: float = 3.35
    """Upward step, denominator corner (standard)."""
    q6: float = 0.91


WK = WkParameters()
"""W_k: vertical whole-body vibration of a seated or standing person (ISO 2631-1)."""

_Q_BUTTERWORTH = 1.0 / math.sqrt(2.0)


def _wk_sections(p: WkParameters) -> list[tuple[list[float], list[float], float]]:
    """Analog second-order sections ``(b, a, prewarp frequency Hz)`` of H_h, H_l, H_t, H_s."""
    w1, w2, w3, w4, w5, w6 = (2 * math.pi * f for f in (p.f1, p.f2, p.f3, p.f4, p.f5, p.f6))
    q = _Q_BUTTERWORTH
    return [
        ([1.0, 0.0, 0.0], [1.0, w1 / q, w1**2], p.f1),  # H_h = s^2 / (s^2 + s w1/Q + w1^2)
        ([0.0, 0.0, w2**2], [1.0, w2 / q, w2**2], p.f2),  # H_l = w2^2 / (s^2 + s w2/Q + w2^2)
        # H_t = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)
        ([0.0, w4**2 / w3, w4**2], [1.0, w4 / p.q4, w4**2], p.f4),
        # H_s = (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2) * (w5/w6)^2
        ([1.0, w5 / p.q5, w5**2], [1.0, w6 / p.q6, w6**2], p.f6),
    ]


def wk_analog_response(f: float | np.ndarray, params: WkParameters = WK) -> np.ndarray:
    """Complex analog W_k response H_h H_l H_t H_s at frequencies ``f`` (Hz)."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    h = np.ones_like(s)
    for b, a, _ in _wk_sections(params):
        h = h * np.polyval(b, s) / np.polyval(a, s)
    return h


def iso2631_wk_filter(fs: float, params: WkParameters = WK) -> np.ndarray:
    """Digital W_k filter for sample rate ``fs`` (Hz) as second-order sections (scipy ``sos``).

    Each analog section is discretised by the bilinear transform prewarped at its own corner
    frequency, so every corner lands exactly where the standard puts it. ``fs`` must exceed
    twice the 100 Hz band limit. Measured for fs = 250 .. 4000 Hz: within 2.5 % of the analog
    magnitude up to min(80 Hz, fs/10), within 1 dB up to fs/10 (tested).
    """
    _check(isinstance(fs, (int, float)) and math.isfinite(fs) and fs > 2 * params.f2, "fs",
           f"> {2 * params.f2:g} Hz (twice the W_k band limit)", fs)
    sos = []
    for b, a, f_warp in _wk_sections(params):
        w = 2 * math.pi * f_warp
        fs_warped = w / (2 * math.tan(w / (2 * fs)))
        bz, az = bilinear(b, a, fs=fs_warped)
        sos.append(np.concatenate([bz / az[0], az / az[0]]))
    return np.array(sos)


def weighted_acceleration(a: np.ndarray, fs: float, params: WkParameters = WK) -> np.ndarray:
    """Acceleration ``a`` (m/s^2, sampled at ``fs`` Hz) weighted by W_k (causal filter, zero start)."""
    return sosfilt(iso2631_wk_filter(fs, params), np.asarray(a, dtype=float))


# --- ride metrics ------------------------------------------------------------------------------

SIGNALS = {
    "time": "s, uniformly sampled (required)",
    "body_acc": "body vertical acceleration (its mean over each sample's period), m/s^2",
    "wheel_load": "tire force on the road, N, positive in compression",
    "static_wheel_load": "static tire force, N (scalar, > 0)",
    "deflection": "suspension deflection z_body - z_wheel from its static value, m",
    "deflection_min": "bump-stop deflection, m (scalar, < 0)",
    "deflection_max": "rebound-stop deflection, m (scalar, > 0)",
    "actuator_stroke": "series actuator rod position, m",
    "actuator_stroke_min": "lower end of the series actuator's stroke, m (scalar)",
    "actuator_stroke_max": "upper end of the series actuator's stroke, m (scalar)",
    "active_force": "force of the parallel force actuator, N",
    "active_force_limit": "force limit of the parallel force actuator, N (scalar, > 0)",
    "valve_voltage": "servo valve input, V",
    "hydraulic_power": "hydraulic power drawn from the supply, W",
    "damper_power": "power dissipated in the damper F_d * v, W",
    "active_power": "mechanical power delivered by a force actuator, F_a v, W",
    "rod_power": "mechanical power the series cylinder delivers to its rod, A p_c dx_r, W",
    "active_supply_power": "supply power of the fully active actuator (hybridsusp_mj.power), W",
}
"""Signal names :meth:`RideMetrics.from_signals` reads, with units; other keys are ignored."""


FORCE_LIMIT_BAND = 0.01
"""A force counts as at its limit within this share of it: an actuator with a lag reaches a
demand clipped to the limit only asymptotically."""


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


@dataclass(frozen=True)
class RideMetrics:
    """Ride comfort, safety, travel and energy figures of one run; ``None`` where a signal was
    not logged (omitted by :meth:`to_dict`)."""

    duration: float
    """Analysed time (s), after the discarded transient."""
    body_acc_rms: float | None = None
    """RMS body acceleration (m/s^2)."""
    body_acc_wk_rms: float | None = None
    """RMS of the W_k-weighted body acceleration (m/s^2), ISO 2631-1 a_w; needs fs > 200 Hz."""
    wheel_load_ratio_rms: float | None = None
    """RMS of the dynamic wheel load over the static wheel load (-)."""
    lift_off_share: float | None = None
    """Share of the samples with wheel_load <= 0 (-)."""
    deflection_rms: float | None = None
    """Dynamic travel: RMS of the deflection about its mean over the analysed time (m), the
    travel the linear bounds give (their model moves about its equilibrium)."""
    deflection_mean: float | None = None
    """Mean deflection (m): the offset the dynamic travel leaves out (a digressive damper's
    compression-rebound asymmetry lowers the body by some mm on a rough road)."""
    deflection_peak: float | None = None
    """Largest |deflection| (m), from the static position (what reaches a stop)."""
    stop_share: float | None = None
    """Share of the samples at or beyond a stop (needs both limits) (-)."""
    actuator_stroke_used: float | None = None
    """Max minus min actuator stroke (m)."""
    actuator_end_share: float | None = None
    """Share of the samples with the series actuator at or beyond an end of its stroke (needs
    both ends) (-)."""
    active_force_limit_share: float | None = None
    """Share of the samples with the parallel force within :data:`FORCE_LIMIT_BAND` of its
    limit (needs the limit) (-)."""
    valve_voltage_rms: float | None = None
    """RMS valve voltage (V)."""
    hydraulic_energy: float | None = None
    """Hydraulic energy drawn, integral of the supply power (J)."""
    hydraulic_mean_power: float | None = None
    """Hydraulic energy over the analysed time (W)."""
    damper_energy: float | None = None
    """Energy dissipated in the damper (J)."""
    active_energy: float | None = None
    """Energy a force actuator supplies without recuperation, integral of max(P, 0) (J)."""
    active_mean_power: float | None = None
    """Active energy over the analysed time (W): the force actuator's positive mechanical power."""
    active_net_power: float | None = None
    """Mean of the force actuator's mechanical power ``F_a v`` (W), recuperation counted."""
    rod_mean_power: float | None = None
    """Mean of the series cylinder's positive mechanical power on its rod, ``max(A p_c dx_r, 0)`` (W)."""
    rod_net_power: float | None = None
    """Mean of the series cylinder's mechanical power on its rod (W), the spring's return counted."""
    damper_mean_power: float | None = None
    """Damper energy over the analysed time (W)."""
    active_supply_mean_power: float | None = None
    """Mean supply power of the fully active actuator (W, :class:`~hybridsusp_mj.power.ActiveActuatorSupply`)."""
    supply_mean_power: float | None = None
    """The concept's supply power on one basis (W): the series hydraulics' plus the fully active
    actuator's, where the run has either (the CVD's valve currents are not counted)."""

    def to_dict(self) -> dict[str, float]:
        """The computed metrics only (no ``None``)."""
        return {k: v for k, v in asdict(self).items() if v is not None}

    @classmethod
    def from_signals(cls, signals: Mapping[str, object], discard: float = 0.0) -> RideMetrics:
        """Metrics from named signals (see :data:`SIGNALS`), dropping the first ``discard`` s.

        The W_k filter runs over the whole record before the transient is dropped, so its own
        start-up falls into the discarded part.
        """
        _check("time" in signals, "signals", "a mapping with a 'time' array", sorted(signals))
        t = np.asarray(signals["time"], dtype=float)
        _check(t.ndim == 1 and t.size >= 2, "time", "a 1-D array of >= 2 samples", t.shape)
        dt = np.diff(t)
        _check(bool(np.all(np.isfinite(t)) and dt.min() > 0 and np.ptp(dt) <= 1e-6 * dt.mean()),
               "time", "finite, increasing and uniformly sampled", f"steps {dt.min():g} .. {dt.max():g} s")
        _check(isinstance(discard, (int, float)) and 0 <= discard < t[-1] - t[0], "discard",
               f"in 0 .. {t[-1] - t[0]:g} s (the record length)", discard)
        fs = 1.0 / float(dt.mean())
        keep = t >= t[0] + discard - 0.5 * dt.mean()
        _check(int(keep.sum()) >= 2, "discard", "short enough to leave 2 samples", discard)
        tk = t[keep]

        def signal(name: str) -> np.ndarray | None:
            if name not in signals:
                return None
            x = np.asarray(signals[name], dtype=float)
            _check(x.shape == t.shape, name, f"an array of {t.size} samples like time", x.shape)
            _check(bool(np.all(np.isfinite(x))), name, "finite", "NaN/inf")
            return x

        def scalar(name: str) -> float | None:
            if name not in signals:
                return None
            v = float(signals[name])  # type: ignore[arg-type]
            _check(math.isfinite(v), name, "a finite number", v)
            return v

        out: dict[str, float] = {"duration": float(tk[-1] - tk[0] + dt.mean())}
        if (acc := signal("body_acc")) is not None:
            out["body_acc_rms"] = _rms(acc[keep])
            if fs > 2 * WK.f2:
                out["body_acc_wk_rms"] = _rms(weighted_acceleration(acc, fs)[keep])
        if (load := signal("wheel_load")) is not None:
            out["lift_off_share"] = float(np.mean(load[keep] <= 0.0))
            if (static := scalar("static_wheel_load")) is not None:
                _check(static > 0, "static_wheel_load", "> 0 N", static)
                out["wheel_load_ratio_rms"] = _rms(load[keep] - static) / static
        if (defl := signal("deflection")) is not None:
            d = defl[keep]
            out["deflection_mean"] = float(np.mean(d))
            out["deflection_rms"] = _rms(d - out["deflection_mean"])
            out["deflection_peak"] = float(np.max(np.abs(d)))
            lo, hi = scalar("deflection_min"), scalar("deflection_max")
            if lo is not None and hi is not None:
                _check(lo < hi, "deflection_min", f"< deflection_max ({hi})", lo)
                out["stop_share"] = float(np.mean((d <= lo) | (d >= hi)))
        if (stroke := signal("actuator_stroke")) is not None:
            out["actuator_stroke_used"] = float(np.ptp(stroke[keep]))
            lo, hi = scalar("actuator_stroke_min"), scalar("actuator_stroke_max")
            if lo is not None and hi is not None:
                _check(lo < hi, "actuator_stroke_min", f"< actuator_stroke_max ({hi})", lo)
                out["actuator_end_share"] = float(np.mean((stroke[keep] <= lo) | (stroke[keep] >= hi)))
        if (force := signal("active_force")) is not None and (limit := scalar("active_force_limit")) is not None:
            _check(limit > 0, "active_force_limit", "> 0 N", limit)
            out["active_force_limit_share"] = float(np.mean(np.abs(force[keep]) >= (1 - FORCE_LIMIT_BAND) * limit))
        if (volt := signal("valve_voltage")) is not None:
            out["valve_voltage_rms"] = _rms(volt[keep])
        if (hyd := signal("hydraulic_power")) is not None:
            out["hydraulic_energy"] = _trapezoid(hyd[keep], tk)
            out["hydraulic_mean_power"] = out["hydraulic_energy"] / out["duration"]
        if (damp := signal("damper_power")) is not None:
            out["damper_energy"] = _trapezoid(damp[keep], tk)
            out["damper_mean_power"] = out["damper_energy"] / out["duration"]
        if (act := signal("active_power")) is not None:
            out["active_energy"] = _trapezoid(np.maximum(act[keep], 0.0), tk)
            out["active_mean_power"] = out["active_energy"] / out["duration"]
            out["active_net_power"] = _trapezoid(act[keep], tk) / out["duration"]
        if (rod := signal("rod_power")) is not None:
            out["rod_mean_power"] = _trapezoid(np.maximum(rod[keep], 0.0), tk) / out["duration"]
            out["rod_net_power"] = _trapezoid(rod[keep], tk) / out["duration"]
        if (supply := signal("active_supply_power")) is not None:
            out["active_supply_mean_power"] = _trapezoid(supply[keep], tk) / out["duration"]
        supplies = [out[k] for k in ("hydraulic_mean_power", "active_supply_mean_power") if k in out]
        if supplies:
            out["supply_mean_power"] = float(sum(supplies))
        return cls(**out)


# --- frequency responses -----------------------------------------------------------------------

@dataclass(frozen=True)
class FrequencyResponse:
    """Estimated frequency response: frequencies (Hz), complex H1 and magnitude-squared coherence."""

    f: np.ndarray
    h: np.ndarray
    coherence: np.ndarray


def frequency_response(x: np.ndarray, y: np.ndarray, fs: float,
                       nperseg: int = 4096) -> FrequencyResponse:
    """H1 estimate ``S_xy / S_xx`` of the response from input ``x`` to output ``y`` (Welch, Hann,
    50 % overlap). H1 is unbiased by noise on the output; coherence shows where it is trustworthy.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    _check(x.ndim == 1 and x.shape == y.shape, "output", f"a 1-D array like the input {x.shape}",
           y.shape)
    _check(isinstance(fs, (int, float)) and math.isfinite(fs) and fs > 0, "fs", "> 0 Hz", fs)
    _check(isinstance(nperseg, int) and 8 <= nperseg <= x.size, "nperseg", f"an integer in 8 .. {x.size}",
           nperseg)
    f, pxx = welch(x, fs=fs, nperseg=nperseg)
    _, pxy = csd(x, y, fs=fs, nperseg=nperseg)
    _, cxy = coherence(x, y, fs=fs, nperseg=nperseg)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = pxy / pxx
    return FrequencyResponse(f, h, cxy)


@dataclass(frozen=True)
class QuarterCarResponse:
    """Linear quarter-car responses at ``f`` (Hz) per unit road input ``per`` (velocity or
    displacement): body acceleration, dynamic tire force (+ compression), deflection z_s - z_u."""

    f: np.ndarray
    per: str
    body_acc: np.ndarray
    tire_force: np.ndarray
    deflection: np.ndarray


def quarter_car_response(f: float | np.ndarray, ms: float, mu: float, ks: float, cs: float,
                         kt: float, ct: float = 0.0, per: str = "velocity") -> QuarterCarResponse:
    """Analytic transfer functions of the linear 2-DOF quarter car from the road input.

    ``ms``/``mu`` sprung/unsprung mass (kg), ``ks``/``cs`` suspension stiffness (N/m) and damping
    (N s/m) at the wheel, ``kt``/``ct`` tire stiffness and damping; ``per`` ``"velocity"``
    (units per m/s) or ``"displacement"`` (per m). With B = cs s + ks, T = ct s + kt::

        Z_s/Z_r = B T / D,   D = (ms s^2 + B)(mu s^2 + B + T) - B^2,
        F_t/Z_r = T (1 - Z_u/Z_r) = s^2 T (ms mu s^2 + (ms + mu) B) / D,
        (Z_s - Z_u)/Z_r = -ms s^2 T / D

    Every response carries a factor s^2, so the per-velocity forms (one s fewer) are finite at
    f = 0.
    """
    for name, value in (("ms", ms), ("mu", mu), ("ks", ks), ("kt", kt)):
        _check(math.isfinite(value) and value > 0, name, "> 0", value)
    for name, value in (("cs", cs), ("ct", ct)):
        _check(math.isfinite(value) and value >= 0, name, ">= 0", value)
    _check(per in ("velocity", "displacement"), "per", "'velocity' or 'displacement'", per)
    f = np.asarray(f, dtype=float)
    s = 2j * np.pi * f
    b, tire = cs * s + ks, ct * s + kt
    den = (ms * s**2 + b) * (mu * s**2 + b + tire) - b**2
    s_n = s**2 if per == "displacement" else s
    return QuarterCarResponse(
        f, per,
        body_acc=s_n * b * tire / den,
        tire_force=s_n * tire * (ms * mu * s**2 + (ms + mu) * b) / den,
        deflection=-ms * s_n * tire / den,
    )
