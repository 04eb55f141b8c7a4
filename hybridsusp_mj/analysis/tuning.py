"""Seeded search over a configuration's controller parameters.

Problem (docs/physics.md section 8): minimise the ISO 2631-1 W_k-weighted RMS body acceleration
``a_w`` on one road, subject to

* ride safety no worse than the passive configuration on the same road (same seed, same duration):
  ``r = wheel_load_ratio_rms <= r_passive``;
* the deflection within its limits: ``stop_share == 0`` (no sample at or beyond a stop).

Constraint handling (penalty, in units of the passive comfort ``a_p`` so the weights are
dimensionless)::

    J = a_w + a_p * (PENALTY_WHEEL_LOAD * max(0, r / r_p - 1) + PENALTY_STOPS * stop_share)

A candidate is *feasible* when both constraints hold exactly (no tolerance); the best result is
the feasible candidate with the lowest ``J`` (for a feasible one ``J == a_w``), or, if none is
feasible, the lowest ``J`` overall (``TuningResult.feasible`` is then False). With
``PENALTY_WHEEL_LOAD = 20`` a 5 % wheel-load excess costs one passive ``a_w``, more than any
controller can gain. A run that fails (diverges, raises) scores ``FAILED_OBJECTIVE``.

Search (reproducible from ``seed``; the candidate list never depends on the executor or its
number of workers, and every simulation is deterministic):

1. candidate 0 is the controller's current defaults (the search never reports worse than them);
2. about half the budget: a scrambled Latin hypercube over the parameter box :data:`SPACES`
   (``scipy.stats.qmc.LatinHypercube(seed=...)``);
3. the rest: Gaussian steps (sigma 0.12 of each range, clipped to the box) around the best
   candidate of steps 1-2, drawn from ``numpy.random.default_rng(seed)``.

Each stage is evaluated as one batch through ``executor.map(evaluate, tasks)``; ``evaluate`` is
a top-level function of picklable :class:`EvalTask` s, so any ``concurrent.futures.Executor``
works (the default is a ``ProcessPoolExecutor`` with ``os.cpu_count()`` workers).
"""

from __future__ import annotations

import math
import os
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Callable

import numpy as np

from hybridsusp_mj.suspension import CONFIGURATIONS

__all__ = [
    "SPACES",
    "CONTROLLER_SPACES",
    "LOG_SCALE_PARAMETERS",
    "OPTIMAL_CONTROLLERS",
    "search_space",
    "PASSIVE_EQUIVALENT",
    "PENALTY_WHEEL_LOAD",
    "PENALTY_STOPS",
    "FAILED_OBJECTIVE",
    "EvalTask",
    "evaluate",
    "objective",
    "is_feasible",
    "Evaluation",
    "TuningResult",
    "tune",
    "default_params",
]

PENALTY_WHEEL_LOAD = 20.0
"""Penalty weight per unit relative excess of the RMS wheel-load ratio over the passive one."""
PENALTY_STOPS = 1000.0
"""Penalty weight per unit share of samples at a travel stop (0.1 % of samples: one a_p)."""
FAILED_OBJECTIVE = 1e6
"""Objective of a run that failed (diverged or raised)."""

SPACES: dict[str, dict[str, tuple[float, float]]] = {
    "passive": {},
    "semi_active": {"c_sky": (0.0, 8000.0), "c_ground": (0.0, 4000.0), "passive_share": (0.0, 1.0)},
    "slow_active": {"c_sky": (0.0, 15000.0), "k_comp": (0.0, 1.0)},
    "hybrid": {
        "c_sky": (0.0, 15000.0),
        "k_comp": (0.0, 1.0),
        "c_sky_damper": (0.0, 6000.0),
        "c_ground": (0.0, 5000.0),
        "c_ground_comfort": (0.0, 5000.0),
        "travel_threshold": (0.3, 0.95),
        "load_threshold": (0.2, 0.9),
    },
    "fully_active": {"c_sky": (0.0, 15000.0), "c_ground": (0.0, 5000.0)},
}
"""Searched parameters of each configuration's default controller and their (low, high) box;
fields not named (e.g. the actuator's stop ``margin``) keep their defaults."""

_LQ_WEIGHTS = {"wheel_load_weight": (0.1, 10.0), "travel_weight": (0.01, 3.0), "control_weight": (0.03, 30.0)}

_SAFETY_WEIGHTS = {"safety_wheel_load_weight": (0.5, 20.0), "safety_travel_weight": (0.05, 10.0)}

_HYBRID_LQ = {**_LQ_WEIGHTS, "damper_control_weight": (0.03, 30.0), "passive_share": (0.0, 1.0)}

CONTROLLER_SPACES: dict[str, dict[str, tuple[float, float]]] = {
    "semi-active-lq": {**_LQ_WEIGHTS, "passive_share": (0.0, 1.0)},
    "active-lqr": _LQ_WEIGHTS,
    "slow-active-lq": _LQ_WEIGHTS,
    "hybrid-lq": _HYBRID_LQ,
    "hybrid-adaptive": {**_HYBRID_LQ, **_SAFETY_WEIGHTS, "load_threshold": (0.1, 0.8),
                        "travel_threshold": (0.2, 0.9)},
}
"""Searched parameters of controllers other than a configuration's default (``controller=``).
The LQ controllers' are the linear design's normalised weights ``(q_t, q_s)`` around their
points at passive's wheel load and travel, and the weight on their inputs (which trades actuator
motion, and so power, for comfort); the hybrid's also its damper's weight and passive share,
whose corner (its largest weight, share 1) comes near the slow-active law."""

PASSIVE_EQUIVALENT: dict[str, dict[str, float]] = {
    "skyhook": {"passive_share": 1.0},
    "semi-active-lq": {"passive_share": 1.0},
    "actuator-skyhook": {"c_sky": 0.0, "k_comp": 0.0},
    "active-skyhook": {"c_sky": 0.0, "c_ground": 0.0},
}
"""The corner of a controller's box where it is the passive setting (the CVD at the passive
current; for the slow-active law the actuator held at its operating point, for the fully active
one no force): a front search evaluates it first, so a family that holds passive reaches at
least passive."""

LOG_SCALE_PARAMETERS = frozenset(_LQ_WEIGHTS) | frozenset(_SAFETY_WEIGHTS) | {"damper_control_weight"}
"""Parameters whose box spans decades (cost weights): a search samples them log-uniformly."""

OPTIMAL_CONTROLLERS = {
    "slow_active": "slow-active-lq",
    "fully_active": "active-lqr",
    "hybrid": "hybrid-lq",
}
"""Each configuration's controller designed on its linear bound's plant and cost
(:mod:`hybridsusp_mj.controllers.lqr`), where it has one."""


def search_space(configuration: str, controller: str | None = None) -> dict[str, tuple[float, float]]:
    """The searched box of ``controller`` (default: the configuration's own controller)."""
    if controller is None or controller == CONFIGURATIONS[configuration]:
        return SPACES[configuration]
    if controller not in CONTROLLER_SPACES:
        raise ValueError(f"no search space for controller {controller!r}; known: {sorted(CONTROLLER_SPACES)}")
    return CONTROLLER_SPACES[controller]


def default_params(configuration: str, controller: str | None = None) -> dict[str, float]:
    """The controller's current values of the searched parameters."""
    from hybridsusp_mj.control import load_controller

    ctrl = load_controller(controller or CONFIGURATIONS[configuration])
    return {name: float(getattr(ctrl, name)) for name in search_space(configuration, controller)}


# --- one evaluation ----------------------------------------------------------------------------

@dataclass(frozen=True)
class EvalTask:
    """One simulation to run (picklable)."""

    configuration: str
    road: str
    duration: float
    params: dict[str, float] = field(default_factory=dict)
    actuator_mode: str = "hydraulic"
    discard: float = 1.0
    controller: str | None = None


def evaluate(task: EvalTask) -> dict[str, Any]:
    """Run ``task``; returns ``{"metrics": {...}, "discard": s}`` (the start-up the metrics left
    out: ``task.discard``, or half a shorter run) or ``{"error": "..."}`` (never raises)."""
    from hybridsusp_mj.scenario import Scenario, metrics_discard_used, run_scenario

    try:
        scenario = Scenario(
            scene=task.configuration if task.configuration != "passive" else "passive",
            road=task.road,
            duration=task.duration,
            configuration=task.configuration,
            controller=task.controller,
            controller_params=dict(task.params),
            actuator_mode=task.actuator_mode,
            discard=task.discard,
        )
        result = run_scenario(scenario, out_root=None)
        metrics = result.metrics
        bad = [k for k, v in metrics.items() if not math.isfinite(v)]
        if bad:
            return {"error": f"non-finite metrics: {', '.join(bad)}"}
        return {"metrics": metrics, "discard": metrics_discard_used(task.discard, result.recording.time)}
    except Exception as exc:  # noqa: BLE001 - a failed candidate is scored, not fatal
        return {"error": f"{type(exc).__name__}: {exc}"}


def objective(metrics: dict[str, float] | None, passive: dict[str, float]) -> float:
    """Penalised objective ``J`` (module docstring); ``FAILED_OBJECTIVE`` without metrics."""
    if metrics is None:
        return FAILED_OBJECTIVE
    a_p = passive["body_acc_wk_rms"]
    excess = max(0.0, metrics["wheel_load_ratio_rms"] / passive["wheel_load_ratio_rms"] - 1.0)
    return float(
        metrics["body_acc_wk_rms"]
        + a_p * (PENALTY_WHEEL_LOAD * excess + PENALTY_STOPS * metrics.get("stop_share", 0.0))
    )


def is_feasible(metrics: dict[str, float] | None, passive: dict[str, float]) -> bool:
    """Both constraints hold: wheel-load ratio <= the passive one, no sample at a stop."""
    return (
        metrics is not None
        and metrics["wheel_load_ratio_rms"] <= passive["wheel_load_ratio_rms"]
        and metrics.get("stop_share", 0.0) == 0.0
    )


@dataclass(frozen=True)
class Evaluation:
    params: dict[str, float]
    metrics: dict[str, float] | None
    objective: float
    feasible: bool
    stage: str
    """"default", "lhs" or "local"."""
    error: str | None = None


@dataclass(frozen=True)
class TuningResult:
    configuration: str
    params: dict[str, float]
    """Best parameters (the controller's keyword parameters)."""
    metrics: dict[str, float] | None
    objective: float
    feasible: bool
    passive_metrics: dict[str, float]
    history: list[Evaluation]
    seed: int
    road: str
    duration: float
    budget: int
    actuator_mode: str
    space: dict[str, tuple[float, float]]

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "history"}
        out["space"] = {k: list(v) for k, v in self.space.items()}
        out["history"] = [asdict(e) for e in self.history]
        return out


# --- the search --------------------------------------------------------------------------------

def _candidates_lhs(space: dict[str, tuple[float, float]], n: int, seed: int) -> list[dict[str, float]]:
    if n <= 0 or not space:
        return []
    from scipy.stats import qmc

    unit = qmc.LatinHypercube(d=len(space), seed=seed).random(n)
    lo = np.array([b[0] for b in space.values()])
    hi = np.array([b[1] for b in space.values()])
    return [dict(zip(space, map(float, lo + u * (hi - lo)))) for u in unit]


def _candidates_local(space, centre: dict[str, float], n: int, rng: np.random.Generator,
                      sigma: float = 0.12) -> list[dict[str, float]]:
    lo = np.array([b[0] for b in space.values()])
    hi = np.array([b[1] for b in space.values()])
    c = np.array([centre[k] for k in space])
    out = []
    for _ in range(n):
        x = np.clip(c + sigma * (hi - lo) * rng.standard_normal(len(space)), lo, hi)
        out.append(dict(zip(space, map(float, x))))
    return out


def _run_batch(executor: Executor, tasks: list[EvalTask], done: Callable[[], None]) -> list[dict[str, Any]]:
    """The tasks' outputs in order; ``done`` is called after each."""
    outs = []
    for out in executor.map(evaluate, tasks):
        outs.append(out)
        done()
    return outs


def tune(
    configuration: str,
    *,
    road: str = "iso:C:20",
    duration: float = 8.0,
    budget: int = 12,
    seed: int = 0,
    executor: Executor | None = None,
    actuator_mode: str = "hydraulic",
    discard: float = 1.0,
    space: dict[str, tuple[float, float]] | None = None,
    passive_metrics: dict[str, float] | None = None,
    controller: str | None = None,
    progress: Callable[[float], None] | None = None,
) -> TuningResult:
    """Seeded search of ``configuration``'s controller parameters (module docstring).

    ``budget`` counts controller evaluations (the passive reference run comes on top, unless
    ``passive_metrics`` is given, e.g. shared between configurations on the same road and
    duration). ``space`` overrides :data:`SPACES`. ``actuator_mode="servo"`` tunes on the cheap
    closed-loop actuator model (slow_active, hybrid), whose result need not carry over to the
    hydraulic actuator. ``progress`` is called with the fraction of the runs done after each run.
    """
    if configuration not in CONFIGURATIONS:
        raise ValueError(f"unknown configuration {configuration!r}; one of {', '.join(CONFIGURATIONS)}")
    if not (isinstance(budget, int) and budget >= 1):
        raise ValueError(f"budget must be an integer >= 1, got {budget!r}")
    if not (isinstance(seed, int) and seed >= 0):
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    space = dict(search_space(configuration, controller) if space is None else space)
    runs = (budget if space else 1) + (passive_metrics is None)
    finished = []

    def done() -> None:
        finished.append(1)
        if progress is not None:
            progress(len(finished) / runs)

    own = executor is None
    if own:
        executor = ProcessPoolExecutor(max_workers=os.cpu_count() or 1)
    try:
        def task(params: dict[str, float]) -> EvalTask:
            return EvalTask(configuration, road, duration, params, actuator_mode, discard, controller)

        defaults = default_params(configuration, controller) if space else {}
        defaults = {k: v for k, v in defaults.items() if k in space}
        stage1 = [("default", defaults)] + [
            ("lhs", p) for p in _candidates_lhs(space, (budget + 1) // 2 - 1, seed)
        ]
        stage1 = stage1[:budget] if space else stage1[:1]
        first = [task(p) for _, p in stage1]
        if passive_metrics is None:
            first = [EvalTask("passive", road, duration, {}, "hydraulic", discard)] + first
        outs = _run_batch(executor, first, done)
        if passive_metrics is None:
            ref = outs.pop(0)
            if "metrics" not in ref:
                raise RuntimeError(f"passive reference run failed: {ref['error']}")
            passive_metrics = ref["metrics"]

        history: list[Evaluation] = []

        def record(stage: str, params: dict[str, float], out: dict[str, Any]) -> None:
            m = out.get("metrics")
            history.append(Evaluation(params, m, objective(m, passive_metrics), is_feasible(m, passive_metrics),
                                      stage, out.get("error")))

        for (stage, p), out in zip(stage1, outs):
            record(stage, p, out)
        n_local = budget - len(history) if space else 0
        if n_local > 0:
            centre = min(history, key=lambda e: (not e.feasible, e.objective)).params
            rng = np.random.default_rng(seed)
            local = _candidates_local(space, centre, n_local, rng)
            for p, out in zip(local, _run_batch(executor, [task(p) for p in local], done)):
                record("local", p, out)
    except BaseException as exc:  # an interruption: the finished evaluations go with it (``exc.partial``)
        done = locals().get("history", [])
        exc.partial = {"tuning": "partial", "configuration": configuration, "budget": budget,
                       "evaluations": [asdict(e) for e in done]}
        raise
    finally:
        if own:
            executor.shutdown()
    best = min(history, key=lambda e: (not e.feasible, e.objective))
    return TuningResult(
        configuration=configuration,
        params=best.params,
        metrics=best.metrics,
        objective=best.objective,
        feasible=best.feasible,
        passive_metrics=passive_metrics,
        history=history,
        seed=seed,
        road=road,
        duration=duration,
        budget=budget,
        actuator_mode=actuator_mode,
        space=space,
    )
