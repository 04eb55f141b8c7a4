"""The fit shared by the actuator and the damper: weighted simulation-error least squares with
bounds (``scipy.optimize.least_squares``, trust-region reflective), its uncertainty, and the
refusal of parameters the data do not determine.

Each channel's residuals (simulated minus measured) are divided by a scale: first the channel's
standard deviation (an NRMS weighting, so no channel needs a noise figure), then, refitted from
that solution, the rms of its own residuals, so that every channel's weighted residuals have unit
variance and ``s^2`` is the residuals' mean square per degree of freedom. A parameter that
:func:`~hybridsusp_mj.identification.uncertainty.unidentified` names is refused: fixed at its
start value, said why, and the rest refitted.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from hybridsusp_mj.identification.data import Record
from hybridsusp_mj.identification.uncertainty import correlations, covariance, unidentified

__all__ = ["FitResult", "Identification", "Parameter", "fit_parameters"]

_FAILED = 1e3
"""Weighted residual put where a simulation was not finite (a wall the trust region backs off)."""


@dataclass(frozen=True)
class Parameter:
    """A free parameter: its start value (the report's, or the user's) and its bounds."""

    name: str
    start: float
    lower: float
    upper: float

    def __post_init__(self) -> None:
        if not (self.lower <= self.start <= self.upper and self.lower < self.upper):
            raise ValueError(f"parameter {self.name}: start {self.start:g} must lie in its bounds "
                             f"[{self.lower:g}, {self.upper:g}]")


@dataclass
class FitResult:
    """Fitted values, standard errors and correlations of the parameters kept free; those refused
    with the reason; the channel scales and the fit's counts."""

    names: list[str]
    values: np.ndarray
    se: np.ndarray
    corr: np.ndarray
    parameters: dict[str, Parameter]
    refused: dict[str, str] = field(default_factory=dict)
    scales: dict[str, float] = field(default_factory=dict)
    s2: float = math.nan
    dof: int = 0
    evaluations: int = 0
    message: str = ""

    def value(self, name: str) -> float:
        """The fitted value, or the start value of a refused parameter."""
        return float(self.values[self.names.index(name)]) if name in self.names else self.parameters[name].start

    def all_values(self) -> dict[str, float]:
        return {name: self.value(name) for name in self.parameters}


def fit_parameters(residuals: Callable[[dict[str, float]], dict[str, np.ndarray]], parameters: list[Parameter],
                   scales: dict[str, float], nuisance: int = 0, max_nfev: int = 200) -> FitResult:
    """Fit ``parameters`` so that ``residuals(values)`` (per channel, simulated minus measured)
    are least squares; ``scales`` are the channels' first scales (their standard deviations),
    ``nuisance`` the parameters eliminated inside ``residuals`` (they cost degrees of freedom)."""
    by_name = {p.name: p for p in parameters}
    free = list(parameters)
    fixed = {p.name: p.start for p in parameters}
    refused: dict[str, str] = {}
    x_scale = np.array([abs(p.start) if p.start != 0 else max(abs(p.lower), abs(p.upper)) for p in parameters])
    x_scale = dict(zip(by_name, x_scale))
    evaluations = 0
    current = dict(fixed)
    channel_scales = dict(scales)

    def run(free: list[Parameter], start: dict[str, float], weights: dict[str, float]):
        nonlocal evaluations
        sc = np.array([x_scale[p.name] for p in free])

        def fun(x):
            values = {**start, **{p.name: float(v) for p, v in zip(free, x * sc)}}
            parts = residuals(values)
            r = np.concatenate([parts[c] / weights[c] for c in weights])
            r[~np.isfinite(r)] = _FAILED
            return r

        x0 = np.array([start[p.name] for p in free]) / sc
        lo = np.array([p.lower for p in free]) / sc
        hi = np.array([p.upper for p in free]) / sc
        res = least_squares(fun, np.clip(x0, lo, hi), bounds=(lo, hi), method="trf", diff_step=1e-6,
                            x_scale=1.0, max_nfev=max_nfev)
        evaluations += res.nfev + res.njev * len(free)
        values = {**start, **{p.name: float(v) for p, v in zip(free, res.x * sc)}}
        return res, values, sc

    for _ in range(len(parameters) + 2):
        if not free:
            break
        res, current, sc = run(free, current, channel_scales)
        parts = residuals(current)
        channel_scales = {c: float(np.sqrt(np.mean(parts[c] ** 2))) or channel_scales[c] for c in channel_scales}
        res, current, sc = run(free, current, channel_scales)
        n = res.fun.size
        dof = max(n - len(free) - nuisance, 1)
        s2 = float(res.fun @ res.fun) / dof
        jac = res.jac * (1.0 / sc)[None, :]  # per physical unit of each parameter
        cov, null = covariance(jac, s2)
        names = [p.name for p in free]
        values = np.array([current[nm] for nm in names])
        bad = unidentified(names, values, cov, null)
        for p in free:
            span = p.upper - p.lower
            if p.name not in bad and min(current[p.name] - p.lower, p.upper - current[p.name]) < 1e-6 * span:
                bad[p.name] = (f"it ran to its bound ({current[p.name]:.4g} in [{p.lower:.4g}, {p.upper:.4g}]): "
                               "the data do not hold it inside")
        if not bad:
            break
        refused.update(bad)
        free = [p for p in free if p.name not in bad]
        current = dict(fixed)  # the rest again from the start, away from where the refused ones led
        channel_scales = dict(scales)
    if not free:
        return FitResult(names=[], values=np.empty(0), se=np.empty(0), corr=np.empty((0, 0)), parameters=by_name,
                         refused=refused, scales=channel_scales, evaluations=evaluations,
                         message="no parameter is identified from these data")
    return FitResult(names=names, values=values, se=np.sqrt(np.diag(cov)), corr=correlations(cov),
                     parameters=by_name, refused=refused, scales=channel_scales, s2=s2, dof=dof,
                     evaluations=evaluations, message=str(res.message))


@dataclass
class Identification:
    """A fit and what it predicts: per channel the simulated signal, NRMS on the fitted and the
    held-out samples, residual whiteness, and notes in words (the model's parameters are the
    subclass's)."""

    fit: FitResult
    record: Record
    simulated: dict[str, np.ndarray]
    fit_mask: np.ndarray
    holdout_mask: np.ndarray
    nrms_fit: dict[str, float]
    nrms_holdout: dict[str, float]
    whiteness: dict[str, dict]
    notes: list[str]
