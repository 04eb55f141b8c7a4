"""Excitation signals a rig owner runs before identifying: multisine and APRBS, within limits.

Actuator (:func:`actuator_excitation`): a position reference ``w(t)`` for the report's
validation loop, the P controller ``u = k_p (w - x_r)`` with ``k_p = 120 V/m`` (report Fig. 9;
the open loop integrates and would drift to an end stop). It is an APRBS of steps around
mid-stroke (amplitude ``step_amplitude``, holds of ``hold`` s: excites the flow gain on both
edges, the friction and the load) plus a Schroeder-phased multisine of ``sine_rms`` over
``band`` Hz (the dynamics). The defaults, +-15 mm steps and 1 mm rms over 0.5..40 Hz, keep the
rod 25 mm off both end stops and the P controller's voltage below the 10 V limit; the signal is
checked to stay inside the stroke with ``margin``.

Damper (:func:`damper_excitation`): the strut displacement of a multisine with a flat velocity
spectrum over ``band`` Hz, scaled so that ``|v| <= v_peak`` and ``|x| <= x_peak``, and an APRBS of
each valve current command over ``0..i_max``: the velocity spans both curves' knees, the currents
the map between its hard and soft curves and the lags.
"""

from __future__ import annotations

import numpy as np

__all__ = ["aprbs", "actuator_excitation", "damper_excitation", "multisine"]


def multisine(duration: float, dt: float, band: tuple[float, float], lines: int = 40,
              amplitudes=None, seed: int = 0) -> np.ndarray:
    """Sum of ``lines`` sines on the record's frequency grid (``k / duration``), log-spaced over
    ``band`` (Hz), Schroeder phases (low crest factor), unit rms unless ``amplitudes(f)`` is given
    (then those amplitudes, unscaled). The seed rotates the phases."""
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    f_lo, f_hi = band
    if not 0 < f_lo < f_hi < 0.5 / dt:
        raise ValueError(f"multisine band {band} Hz must lie inside (0, {0.5 / dt:g}) Hz (Nyquist)")
    grid = np.unique(np.round(np.geomspace(f_lo, f_hi, lines) * duration).astype(int))
    grid = grid[grid > 0]
    freqs = grid / duration
    k = np.arange(freqs.size)
    phases = -np.pi * k * (k + 1) / freqs.size + 2 * np.pi * np.random.default_rng(seed).random()
    amp = np.ones(freqs.size) if amplitudes is None else np.asarray(amplitudes(freqs), float)
    y = (amp[:, None] * np.sin(2 * np.pi * freqs[:, None] * t[None, :] + phases[:, None])).sum(axis=0)
    return y / np.std(y) if amplitudes is None else y


def aprbs(duration: float, dt: float, low: float, high: float, hold: tuple[float, float], seed: int = 0) -> np.ndarray:
    """Amplitude-modulated pseudo-random binary sequence: levels uniform in ``low..high``, each
    held a uniform ``hold[0]..hold[1]`` s."""
    rng = np.random.default_rng(seed)
    n = int(round(duration / dt))
    out = np.empty(n)
    i = 0
    while i < n:
        length = max(1, int(round(rng.uniform(*hold) / dt)))
        out[i:i + length] = rng.uniform(low, high)
        i += length
    return out


def actuator_excitation(duration: float, stroke: float, dt: float = 1e-3, step_amplitude: float = 0.015,
                        hold: tuple[float, float] = (0.15, 0.5), sine_rms: float = 1e-3,
                        band: tuple[float, float] = (0.5, 40.0), margin: float = 0.01,
                        seed: int = 0) -> np.ndarray:
    """Position reference ``w`` (m) every ``dt`` s for the P controller (module docstring); starts
    and ends at mid-stroke; ValueError if it leaves ``margin .. stroke - margin``."""
    mid = 0.5 * stroke
    steps = aprbs(duration, dt, -step_amplitude, step_amplitude, hold, seed)
    steps[: int(round(hold[0] / dt))] = 0.0
    w = mid + steps + sine_rms * multisine(duration, dt, band, seed=seed)
    w[-int(round(hold[0] / dt)):] = mid
    if w.min() < margin or w.max() > stroke - margin:
        raise ValueError(f"actuator excitation reaches {w.min() * 1e3:.1f}..{w.max() * 1e3:.1f} mm, outside "
                         f"{margin * 1e3:g}..{(stroke - margin) * 1e3:g} mm: lower step_amplitude or sine_rms")
    return w


def damper_excitation(duration: float, dt: float = 1e-3, v_peak: float = 0.6, x_peak: float = 0.04,
                      band: tuple[float, float] = (0.5, 12.0), i_max: float = 1.6,
                      hold: tuple[float, float] = (0.05, 0.4), seed: int = 0) -> dict[str, np.ndarray]:
    """Strut displacement ``x`` (m), velocity ``v`` (m/s) and current commands ``i_c_cmd``,
    ``i_r_cmd`` (A) every ``dt`` s (module docstring)."""
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    x = multisine(duration, dt, band, amplitudes=lambda f: 1.0 / f, seed=seed)
    x -= x.mean()
    v = np.gradient(x, dt)
    scale = min(v_peak / np.max(np.abs(v)), x_peak / np.max(np.abs(x)))
    ramp = np.clip(t / 0.2, 0.0, 1.0) * np.clip((t[-1] - t) / 0.2, 0.0, 1.0)  # fade in and out
    ramp = ramp * ramp * (3 - 2 * ramp)
    x = scale * x * ramp
    return {"x": x, "v": np.gradient(x, dt),
            "i_c_cmd": aprbs(duration, dt, 0.0, i_max, hold, seed + 1),
            "i_r_cmd": aprbs(duration, dt, 0.0, i_max, hold, seed + 2)}

