"""What a fit's Jacobian and residuals say about its parameters and its model.

Covariance ``s^2 (J^T J)^-1`` (``J`` the Jacobian of the weighted residuals, ``s^2`` their
mean square per degree of freedom), computed through the SVD so that a rank-deficient ``J``
gives infinite standard errors instead of noise; correlations; which parameters the data do not
determine (:func:`unidentified`); NRMS; and the whiteness of the residuals, the sign of a model
that lacks something the data hold (:func:`whiteness`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["MAX_RELATIVE_SE", "RANK_TOLERANCE", "covariance", "correlations", "nrms", "unidentified", "whiteness"]

MAX_RELATIVE_SE = 0.5
"""A parameter whose standard error exceeds this share of its value is not identified."""
RANK_TOLERANCE = 1e-8
"""Singular values of the column-normalised Jacobian below this share of the largest count as zero."""
CORRELATION_LIMIT = 0.999
"""Two parameters correlated beyond this are not separately identified."""


def covariance(jac: np.ndarray, s2: float) -> tuple[np.ndarray, list[np.ndarray]]:
    """``s2 (J^T J)^-1`` by the SVD of the column-normalised ``J`` (a pseudo-inverse) and the
    null directions (unit vectors over the parameters) of its singular values below
    :data:`RANK_TOLERANCE`; a parameter with a zero column is a null direction of its own."""
    norms = np.linalg.norm(jac, axis=0)
    p = jac.shape[1]
    null = [np.eye(p)[i] for i in np.nonzero(~(norms > 0))[0]]
    norms = np.where(norms > 0, norms, 1.0)
    _, sv, vt = np.linalg.svd(jac / norms, full_matrices=False)
    good = sv > RANK_TOLERANCE * sv[0]
    cov = (vt[good].T / sv[good] ** 2) @ vt[good] * s2 / np.outer(norms, norms)
    null += [vt[k] for k in np.nonzero(~good)[0] if not any(abs(vt[k] @ n) > 0.99 for n in null)]
    return cov, null


def correlations(cov: np.ndarray) -> np.ndarray:
    """Correlation matrix of ``cov`` (NaN where a variance is infinite or zero)."""
    sd = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    corr[~np.isfinite(corr)] = np.nan
    return corr


def unidentified(names: list[str], values: np.ndarray, cov: np.ndarray,
                 null: list[np.ndarray]) -> dict[str, str]:
    """The parameters the data do not determine, each with the reason in words: per null
    direction the parameter leading it (the others in it then carry the combination); a standard
    error above :data:`MAX_RELATIVE_SE` of the value; a correlation beyond
    :data:`CORRELATION_LIMIT` with another (the one with the larger relative error goes)."""
    out: dict[str, str] = {}
    for direction in null:
        lead = int(np.argmax(np.abs(direction)))
        partners = [names[i] for i in np.nonzero(np.abs(direction) > 0.1)[0] if i != lead]
        out[names[lead]] = ("the data do not excite it" if not partners else
                            f"only its combination with {', '.join(partners)} is in the data (rank-deficient Jacobian)")
    se = np.sqrt(np.diag(cov))
    rel = se / np.maximum(np.abs(values), 1e-300)
    for i, name in enumerate(names):
        if name not in out and rel[i] > MAX_RELATIVE_SE:
            out[name] = (f"relative standard error {100 * rel[i]:.0f} % > {100 * MAX_RELATIVE_SE:.0f} %: "
                         "the data barely excite it")
    corr = correlations(cov)
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            if names[i] in out or names[j] in out or not abs(corr[i, j]) > CORRELATION_LIMIT:
                continue
            worse, other = (i, j) if rel[i] >= rel[j] else (j, i)
            out[names[worse]] = (f"correlation {corr[i, j]:+.4f} with {names[other]}: the data determine "
                                 "only a combination of the two")
    return out


def nrms(simulated: np.ndarray, measured: np.ndarray) -> float:
    """``rms(simulated - measured) / std(measured)``, the normalisation of MATLAB's goodnessOfFit."""
    return float(np.sqrt(np.mean((simulated - measured) ** 2)) / np.std(measured))


def whiteness(residuals: list[np.ndarray], lags: int = 20) -> dict[str, float]:
    """Largest ``|autocorrelation|`` of the residuals over lags ``1..lags`` (each piece on its own,
    pooled), and the 99 % limit ``2.58 / sqrt(N)`` that white residuals stay under."""
    num = np.zeros(lags)
    den = 0.0
    count = 0
    for r in residuals:
        r = r - r.mean()
        den += float(r @ r)
        count += r.size
        for k in range(1, lags + 1):
            if r.size > k:
                num[k - 1] += float(r[:-k] @ r[k:])
    rho = num / den if den > 0 else np.zeros(lags)
    worst = int(np.argmax(np.abs(rho)))
    return {"max_abs_autocorrelation": float(abs(rho[worst])), "at_lag": worst + 1,
            "limit_99": 2.58 / math.sqrt(max(count, 1))}
