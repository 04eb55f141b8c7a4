"""What an identification writes: ``parameters.toml`` (the fitted values as a scenario file
that ``hybridsusp run --scenario`` reads), ``identification.json`` (every number, the refusals
and the notes), and the figures."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from hybridsusp_mj.atomic_files import write_text_atomic
from hybridsusp_mj.identification.fit import FitResult

__all__ = ["fit_summary", "toml_table", "write_results"]


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return json.dumps(value)
    return repr(float(value))


def toml_table(header: str, values: dict[str, Any]) -> str:
    """One TOML table ``[header]`` of numbers and strings (what the scenario files hold)."""
    return f"[{header}]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in values.items())


def fit_summary(fit: FitResult) -> dict[str, Any]:
    """The parameters (start, bounds, value, standard error, identified or why not), their
    correlations and the fit's counts, JSON-able (a non-finite number becomes null)."""
    def num(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    params = {}
    for name, p in fit.parameters.items():
        entry = {"start": p.start, "lower": p.lower, "upper": p.upper, "value": fit.value(name)}
        if name in fit.names:
            i = fit.names.index(name)
            entry.update(identified=True, standard_error=num(fit.se[i]),
                         relative_standard_error=num(fit.se[i] / abs(fit.values[i])) if fit.values[i] else None)
        else:
            entry.update(identified=False, reason=fit.refused.get(name, ""))
        params[name] = entry
    return {
        "parameters": params,
        "correlations": {"names": fit.names, "matrix": [[num(c) for c in row] for row in fit.corr]},
        "channel_scales": fit.scales, "s2": num(fit.s2), "degrees_of_freedom": fit.dof,
        "evaluations": fit.evaluations, "optimizer": fit.message,
    }


def write_results(out: Path, summary: dict[str, Any], toml_text: str) -> None:
    """``identification.json`` and ``parameters.toml`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "identification.json", json.dumps(summary, indent=1, allow_nan=False) + "\n")
    write_text_atomic(out / "parameters.toml", toml_text)
