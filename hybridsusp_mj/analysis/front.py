"""Pareto fronts of a configuration's controller in the full rig: a constrained NSGA-II search
(Optuna) over the controller's parameters, each candidate judged on the same road samples.

Problem (physics.md section 5, as two objectives): minimise the W_k-weighted RMS body
acceleration ``a_w`` (``body_acc_wk_rms``) and the RMS dynamic wheel load over the static one
(``wheel_load_ratio_rms``), subject to (each constraint feasible at <= 0, :data:`CONSTRAINTS`)

* no time at the travel stops: ``stop_share``;
* dynamic travel (RMS about its mean) no worse than passive's on the same samples:
  ``deflection_rms / passive's - 1``;
* the series actuator inside its stroke: ``actuator_end_share`` (time within 1 mm of an end);
* the parallel force inside its limit: ``active_force_limit_share`` (time at the 4 kN limit).

The valve currents need no constraint: the run loop clips every current to the CVD's
``[0, i_max]``, so no candidate can leave that range.

Samples (common random numbers): the road spec's own seed ``s`` gives the search samples
``s, s+1, ..., s+K-1`` and the held-out samples ``s+1000, ..., s+1000+K-1``; every candidate runs
on the same K roads, so differences between candidates carry no road-to-road noise. A
candidate's figures are the means over its samples; ``body_acc_wk_rms_se`` is the standard error
of ``a_w`` over them (sample standard deviation / sqrt K). Measured on class C at 20 m/s, 12
samples of 20 s (1 s discarded): the sample-to-sample spread of ``a_w`` is 1.1 % of the mean for
passive, 2.7 % for the skyhook damper, 2.9 % for the hybrid, 1.5 % for fully active; 40 s samples
give 1.1 % and 2.6 %, 10 s ones 3.8 % and 6.3 %. So the defaults, :data:`DEFAULT_SAMPLES` = 8
samples of :data:`DEFAULT_DURATION` = 20 s, put the standard error at about 1 % or below; on the
front points of a budget-8 search of every concept they gave 0.4 % (passive) to 0.7 % of a_w.

Study: one Optuna study per configuration, controller and road (:func:`study_name`) in any
Optuna storage (SQLite file by default), so an interrupted search resumes and several workers
share one. Each batch asks one population (:data:`POPULATION` trials, one NSGA-II generation),
runs all its samples through the executor and tells each candidate the moment its last sample
is done; an interruption marks the batch's unfinished trials failed, and a later run fails the
trials that a dead worker of this host left running. The budget counts the candidates that were
evaluated (complete or failed in their simulation) or are running. A fresh study's first
candidates are the controller's defaults and, where its box holds one, its passive corner
(:data:`~hybridsusp_mj.analysis.tuning.PASSIVE_EQUIVALENT`), so a family that contains passive
reaches it; they count once evaluated (an interrupted first batch enqueues them again). One run at
a time uses a storage (:func:`storage_lock`: a second is refused), so every candidate is evaluated
once and the published budget is what the studies hold. The passive configuration is the study of
one trial with no parameters: the reference of the travel constraint and a point of every
front. The published front (:func:`front_trials`: feasible, non-dominated on the search
samples) is re-run on the held-out samples, whose figures it is reported with.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import math
import os
import socket
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hybridsusp_mj.analysis.tuning import (
    LOG_SCALE_PARAMETERS,
    PASSIVE_EQUIVALENT,
    EvalTask,
    default_params,
    evaluate,
    search_space,
)
from hybridsusp_mj.suspension import CONFIGURATIONS

__all__ = [
    "DEFAULT_BUDGET", "DEFAULT_DURATION", "DEFAULT_SAMPLES", "POPULATION", "HELD_OUT_OFFSET", "CONSTRAINTS",
    "FrontSettings", "front_settings", "open_storage", "storage_lock", "open_study", "pareto_front", "front_trials",
    "summarise", "search", "run_fronts",
]

DEFAULT_BUDGET = 64
"""Candidates per configuration: four generations of :data:`POPULATION`."""
DEFAULT_SAMPLES = 8
DEFAULT_DURATION = 20.0
"""Simulated seconds per road sample (module docstring: standard error of a_w about 1 %)."""
DISCARD = 1.0
"""Start-up seconds the metrics leave out of each sample (of a sample shorter than twice this, its
first half: front.json's ``discard`` is what the evaluations used)."""
POPULATION = 16
"""NSGA-II population: the candidates of one batch."""
HELD_OUT_OFFSET = 1000
"""Held-out seeds start this far above the search seeds."""
OBJECTIVES = ("body_acc_wk_rms", "wheel_load_ratio_rms")
CONSTRAINTS = ("stop_share", "deflection_rms", "actuator_end_share", "active_force_limit_share")
"""Metrics each constraint is made of, in order (module docstring)."""
PUBLISHED = ("body_acc_wk_rms", "body_acc_rms", "wheel_load_ratio_rms", "deflection_rms", "deflection_mean",
             "mean_power_W",
             "body_acc_wk_rms_se", "wheel_load_ratio_rms_se")
"""Figures of a front point."""
POWERS = ("rod_mean_power", "rod_net_power", "active_mean_power", "active_net_power", "damper_mean_power",
          "hydraulic_mean_power", "active_supply_mean_power")
"""Power figures of a front point where its concept has them (docs/power.md): each actuator's
positive and net mechanical power, the damper's dissipation, each supply's."""

Progress = Callable[[str, int], Callable[[int], None] | None]
"""``progress(label, total)``: a callback given the index of each item done, or None."""


@dataclass(frozen=True)
class FrontSettings:
    """What defines one front: configuration, controller, road and its samples, searched box."""

    configuration: str
    controller: str
    road: str
    """Canonical spec of the base road; its seed is the first search sample's."""
    samples: int
    duration: float
    space: dict[str, tuple[float, float]]

    @property
    def label(self) -> str:
        own = self.controller == CONFIGURATIONS[self.configuration]
        return self.configuration if own else f"{self.configuration}:{self.controller}"

    def seeds(self, held_out: bool = False) -> list[int]:
        first = _road(self.road).seed + (HELD_OUT_OFFSET if held_out else 0)
        return list(range(first, first + self.samples))

    def roads(self, held_out: bool = False) -> list[str]:
        road = _road(self.road)
        return [dataclasses.replace(road, seed=s).spec() for s in self.seeds(held_out)]

    def tasks(self, params: dict[str, float], held_out: bool = False) -> list[EvalTask]:
        """One simulation per sample road, all with ``params``."""
        return [EvalTask(self.configuration, road, self.duration, dict(params), "hydraulic", DISCARD,
                         self.controller) for road in self.roads(held_out)]

    def describe(self) -> dict[str, Any]:
        """JSON-able form (stored with the study; a resumed study must match it)."""
        return {"configuration": self.configuration, "controller": self.controller, "road": self.road,
                "samples": self.samples, "duration": self.duration, "discard": DISCARD,
                "space": {k: list(v) for k, v in self.space.items()}, "seeds": self.seeds(),
                "held_out_seeds": self.seeds(True), "log_scale": sorted(self.log_scale())}

    def log_scale(self) -> set[str]:
        """The searched parameters sampled log-uniformly (cost weights with a positive box)."""
        return {k for k, (lo, _) in self.space.items() if k in LOG_SCALE_PARAMETERS and lo > 0}


def _road(spec: str):
    from hybridsusp_mj.roads import parse_road_spec

    return parse_road_spec(spec)


def random_road(spec: str, duration: float):
    """The road of ``spec`` if it is random (it has a seed) and does not repeat within
    ``duration``; one-line ValueError otherwise."""
    road = _road(spec)
    if "seed" not in {f.name for f in dataclasses.fields(road)}:
        raise ValueError(f"road {spec!r} is not random: a front needs road samples drawn from seeds "
                         "(an iso or noise road)")
    if duration > road.period:
        raise ValueError(f"road {spec!r} repeats after {road.period:g} s, shorter than the {duration:g} s "
                         "samples: give it a longer duration=")
    return road


def check_space(space: dict[str, tuple[float, float]]) -> None:
    """ValueError unless every range is finite and not empty (low < high)."""
    for name, (low, high) in space.items():
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ValueError(f"parameter range {name}={low:g}:{high:g} is not finite")
        if not low < high:
            raise ValueError(f"parameter range {name}={low:g}:{high:g} is empty (low must be < high)")


def _check_limits(controller: str, space: dict[str, tuple[float, float]]) -> None:
    """ValueError unless every box lies within the limits the controller declares for it (a
    negative gain: the wrong sign)."""
    from hybridsusp_mj.control import load_controller

    instance = load_controller(controller)
    for name, (low, high) in space.items():
        limits = getattr(instance, "limits", {}).get(name)
        if limits is not None and not (limits.contains(low) and limits.contains(high)):
            raise ValueError(f"parameter range {name}={low:g}:{high:g} leaves {type(instance).__name__}'s "
                             f"{name} limits {limits}")


def front_settings(configuration: str, controller: str | None = None, road: str = "iso:C:20",
                   samples: int = DEFAULT_SAMPLES, duration: float = DEFAULT_DURATION,
                   ranges: dict[str, tuple[float, float]] | None = None) -> FrontSettings:
    """Checked settings of one front; ``ranges`` replace the boxes of the parameters they name."""
    from hybridsusp_mj.scenario import Scenario

    if configuration not in CONFIGURATIONS:
        raise ValueError(f"unknown configuration {configuration!r}; one of {', '.join(CONFIGURATIONS)}")
    controller = controller or CONFIGURATIONS[configuration]
    if not (isinstance(samples, int) and samples >= 2):
        raise ValueError(f"a front needs at least 2 road samples (for a standard error), got {samples!r}")
    base = random_road(road, duration)
    # the configuration must take the controller: refused here, not in every worker
    Scenario(scene=configuration, road=road, duration=duration, configuration=configuration,
             controller=controller).make_simulator()
    space = dict(search_space(configuration, controller))
    space.update({k: v for k, v in (ranges or {}).items() if k in space})
    check_space(space)
    _check_limits(controller, space)
    return FrontSettings(configuration, controller, base.spec(), samples, float(duration), space)


# --- storage and studies ------------------------------------------------------------------------

STORAGE_ATTEMPTS = 3
"""Tries to open a storage: a process creating the same new database's tables at the same
moment makes the first fail (alembic's version row), the next finds them made."""


def open_storage(url: str):
    """The Optuna storage at ``url`` (an RDB URL: ``sqlite:///path``, ``postgresql://...``);
    one-line ValueError where it cannot be opened."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    for attempt in range(STORAGE_ATTEMPTS):
        try:
            return optuna.storages.RDBStorage(url)
        except Exception as exc:  # noqa: BLE001 - SQLAlchemy's and the drivers' errors are many kinds
            if attempt + 1 == STORAGE_ATTEMPTS or not _creation_race(exc):
                raise ValueError(f"storage {url!r} cannot be opened: {' '.join(str(exc).split())[:300]}") from None
            time.sleep(0.2 * (attempt + 1))


def _creation_race(exc: Exception) -> bool:
    """Whether ``exc`` is another process's creating the tables at the same time."""
    from sqlalchemy.exc import IntegrityError, OperationalError

    return isinstance(exc, IntegrityError) or (isinstance(exc, OperationalError) and (
        "already exists" in str(exc) or "locked" in str(exc)))


def _sqlite_file(url: str) -> Path | None:
    """The database file of an ``sqlite:///path`` URL (None for other storages, in memory)."""
    from sqlalchemy.engine import make_url

    try:
        parsed = make_url(url)
    except Exception:  # noqa: BLE001 - open_storage says why the URL is bad
        return None
    database = parsed.database
    if not parsed.drivername.startswith("sqlite") or not database or database == ":memory:":
        return None
    return Path(database)


@contextlib.contextmanager
def storage_lock(url: str) -> Iterator[None]:
    """Held for a whole run on the storage at ``url``: a second run on the same SQLite file is
    refused (one-line ValueError) instead of evaluating the same candidates and publishing a
    budget the studies do not hold; the lock is an advisory ``flock`` of ``FILE.lock`` beside
    the database (left there), so it also orders the creation of a new file's tables. Other
    storages are shared by several hosts: :func:`search` refuses a study that another live
    worker is evaluating."""
    path = _sqlite_file(url)
    if path is None:
        yield
        return
    lock = path.with_name(path.name + ".lock")
    try:
        handle = open(lock, "a+b")  # noqa: SIM115 - held until the block ends
    except OSError as exc:
        raise ValueError(f"storage {url!r} cannot be opened: {lock}: {exc.strerror or exc}") from None
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ValueError(f"storage {path} is in use by another hybridsusp front run; wait for it to end "
                             "or give another --storage (or --out)") from None
        yield
    finally:
        handle.close()  # closing releases the lock


def study_name(settings: FrontSettings) -> str:
    return f"front {settings.configuration} {settings.controller} {settings.road}"


def open_study(storage, settings: FrontSettings, seed: int = 0):
    """The front's study in ``storage``, created or resumed (ValueError where a study of that
    name was made with other settings). The sampler's seed is ``seed`` plus the trials already
    there, so a resumed search does not repeat the draws of its first run."""
    import optuna

    name = study_name(settings)
    existing = {s.study_name: s for s in optuna.get_all_study_summaries(storage, include_best_trial=False)}
    trials = existing[name].n_trials if name in existing else 0
    sampler = optuna.samplers.NSGAIISampler(population_size=POPULATION, seed=seed + trials)
    study = optuna.create_study(storage=storage, study_name=name, directions=["minimize", "minimize"],
                                sampler=sampler, load_if_exists=True)
    stored = study.user_attrs.get("settings")
    if stored is None:
        study.set_user_attr("settings", settings.describe())
    elif stored != settings.describe():
        differ = sorted(k for k, v in settings.describe().items() if stored.get(k) != v)
        raise ValueError(f"study {name!r} in the storage was made with other settings ({', '.join(differ)}); "
                         "use another --storage or --out")
    return study


def _worker() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        pass
    return True


def reclaim_abandoned(study) -> int:
    """Fail the trials that a worker of this host left running and that no live process owns
    (an interrupted or killed search), and those no worker ever named; returns how many.
    ValueError if another live worker is evaluating candidates of the study (a second run on the
    same storage)."""
    from optuna.trial import TrialState

    host, own = socket.gethostname(), os.getpid()
    count, others = 0, set()
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        worker = str(trial.user_attrs.get("worker", ""))
        worker_host, _, pid = worker.rpartition(":")
        # no worker named: the process died between Optuna's ask and naming itself
        if not worker or worker_host == host and pid.isdigit() and (int(pid) == own or not _alive(int(pid))):
            study.tell(trial.number, state=TrialState.FAIL)
            count += 1
        else:
            others.add(worker or "unknown")
    if others:
        raise ValueError(f"study {study.study_name!r} has candidates running in another worker "
                         f"({', '.join(sorted(others))}); one run at a time per storage (give another --storage)")
    return count


# --- evaluations --------------------------------------------------------------------------------

def summarise(outs: list[dict[str, Any]]) -> dict[str, Any]:
    """One candidate's figures from its samples' :func:`~hybridsusp_mj.analysis.tuning.evaluate`
    results: the mean of every metric, the standard errors of a_w and of the wheel load, the mean
    supply power on one basis (``supply_mean_power``: the series hydraulics' or the fully active
    actuator's, 0 for a concept with neither) and each sample's a_w; ``{"error": ...}`` if a
    sample failed."""
    errors = [o["error"] for o in outs if "error" in o]
    if errors:
        return {"error": errors[0]}
    runs = [o["metrics"] for o in outs]
    keys = [k for k in runs[0] if all(k in r for r in runs)]
    out: dict[str, Any] = {k: float(np.mean([r[k] for r in runs])) for k in keys}
    for key in OBJECTIVES:
        values = np.array([r[key] for r in runs])
        out[f"{key}_se"] = float(values.std(ddof=1) / math.sqrt(len(values)))
    if all("discard" in o for o in outs):
        out["discard"] = max(o["discard"] for o in outs)
    out["mean_power_W"] = out.get("supply_mean_power", 0.0)
    out["samples_body_acc_wk_rms"] = [float(r["body_acc_wk_rms"]) for r in runs]
    return out


def constraint_values(summary: dict[str, Any], passive: dict[str, Any]) -> dict[str, float]:
    """:data:`CONSTRAINTS` of a candidate (feasible at <= 0), travel relative to ``passive``'s
    (so that NSGA-II's sum of violations adds shares to shares, not metres)."""
    return {"stop_share": summary["stop_share"],
            "deflection_rms": summary["deflection_rms"] / passive["deflection_rms"] - 1.0,
            "actuator_end_share": summary.get("actuator_end_share", 0.0),
            "active_force_limit_share": summary.get("active_force_limit_share", 0.0)}


def run_jobs(executor: Executor, jobs: list[tuple[Any, list[EvalTask]]],
             done: Callable[[Any, list[dict[str, Any]]], None]) -> None:
    """Every job's tasks through ``executor`` at once; ``done(key, outs)`` the moment a job's
    last task is back (outs in task order)."""
    futures, results = {}, {}
    for key, tasks in jobs:
        results[key] = [None] * len(tasks)
        for k, task in enumerate(tasks):
            futures[executor.submit(evaluate, task)] = (key, k)
    left = {key: len(tasks) for key, tasks in jobs}
    for future in as_completed(futures):
        key, k = futures[future]
        results[key][k] = future.result()
        left[key] -= 1
        if left[key] == 0:
            done(key, results.pop(key))


def _counted(trial) -> bool:
    """A candidate that was evaluated: complete, or failed in its simulation."""
    from optuna.trial import TrialState

    return trial.state == TrialState.COMPLETE or (trial.state == TrialState.FAIL and "error" in trial.user_attrs)


def search(study, settings: FrontSettings, budget: int, executor: Executor, passive: dict[str, Any] | None,
           progress: Progress | None = None) -> int:
    """Evaluate candidates until ``budget`` of them are in the study (module docstring), against
    ``passive``'s travel (None: the candidate is its own reference, the passive configuration);
    returns how many this call evaluated."""
    from optuna.distributions import FloatDistribution
    from optuna.trial import TrialState

    if not (isinstance(budget, int) and budget >= 1):
        raise ValueError(f"budget must be an integer >= 1, got {budget!r}")
    budget = budget if settings.space else 1
    reclaim_abandoned(study)
    log_scale = settings.log_scale()
    distributions = {k: FloatDistribution(lo, hi, log=k in log_scale) for k, (lo, hi) in settings.space.items()}
    if settings.space:
        defaults = default_params(settings.configuration, settings.controller)
        first = {k: min(max(defaults[k], lo), hi) for k, (lo, hi) in settings.space.items()}
        starts = [first]
        passive_corner = PASSIVE_EQUIVALENT.get(settings.controller)
        if passive_corner is not None and budget > 1:
            corner = {k: passive_corner.get(k, first[k]) for k in settings.space}
            if all(lo <= corner[k] <= hi for k, (lo, hi) in settings.space.items()):  # only within the box
                starts.append(corner)
        trials = study.get_trials(deepcopy=False)
        for start in starts:  # a new study's, or the ones an interruption left unevaluated
            if not any((t.params or t.system_attrs.get("fixed_params")) == start
                       and (_counted(t) or t.state in (TrialState.RUNNING, TrialState.WAITING)) for t in trials):
                study.enqueue_trial(start)

    def taken() -> int:
        """Candidates evaluated or being evaluated (an enqueued one is not yet taken)."""
        trials = study.get_trials(deepcopy=False)
        return sum(_counted(t) or t.state == TrialState.RUNNING for t in trials)

    remaining = max(0, budget - taken())
    shown = progress(f"search {settings.label}", remaining) if progress and remaining else None
    evaluated = 0
    while (size := min(POPULATION, budget - taken())) > 0:
        batch = {}

        def told(number: int, outs: list[dict[str, Any]], batch: dict = batch) -> None:
            nonlocal evaluated
            trial = batch.pop(number)
            summary = summarise(outs)
            if "error" in summary:
                trial.set_user_attr("error", summary["error"])
                study.tell(trial, state=TrialState.FAIL)
            else:
                trial.set_user_attr("metrics", summary)
                for name, value in constraint_values(summary, passive or summary).items():
                    trial.set_constraint(name, value)
                study.tell(trial, [summary[k] for k in OBJECTIVES])
            if shown is not None:
                shown(evaluated)
            evaluated += 1

        try:
            for _ in range(size):
                trial = study.ask(distributions)
                trial.set_user_attr("worker", _worker())
                batch[trial.number] = trial
            run_jobs(executor, [(n, settings.tasks(t.params)) for n, t in batch.items()], told)
        except BaseException:  # an interruption: what finished is told, the rest marked failed
            for trial in batch.values():
                trial.set_user_attr("interrupted", True)
                study.tell(trial, state=TrialState.FAIL)
            raise
    return evaluated


def pareto_front(values: list[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point dominates (both objectives minimised; a point
    dominates another when it is no worse in both and better in one), in the input order."""
    order = sorted(range(len(values)), key=lambda i: values[i])
    kept, best, k = [], math.inf, 0
    while k < len(order):
        group = [i for i in order[k:] if values[i] == values[order[k]]]  # identical points together
        if values[order[k]][1] < best:
            kept += group
        best = min(best, values[order[k]][1])
        k += len(group)
    return sorted(kept)


def front_trials(trials) -> list:
    """Complete, feasible (every constraint <= 0) trials that no other such trial dominates,
    by a_w; of trials with the same parameters (NSGA-II draws a box corner again) the first."""
    from optuna.trial import TrialState

    feasible = [t for t in trials if t.state == TrialState.COMPLETE
                and all(v <= 0.0 for v in t.constraints.values())]
    feasible = list({tuple(sorted(t.params.items())): t for t in reversed(feasible)}.values())[::-1]
    kept = [feasible[i] for i in pareto_front([tuple(t.values) for t in feasible])]
    return sorted(kept, key=lambda t: t.values[0])


# --- the whole study --------------------------------------------------------------------------

def _point(settings: FrontSettings, trial, held_out: dict[str, Any], passive_held_out: dict[str, Any]):
    search_figures = trial.user_attrs["metrics"]
    point = {"configuration": settings.configuration, "controller": settings.controller,
             "controller_params": dict(trial.params), "scene": settings.configuration,
             "road": settings.road, "duration": settings.duration}
    point.update({k: held_out[k] for k in PUBLISHED})
    point.update({k: held_out[k] for k in POWERS if k in held_out})
    point["front"] = {
        "label": settings.label, "trial": trial.number, "held_out": True, "seeds": settings.seeds(True),
        "samples_body_acc_wk_rms": held_out["samples_body_acc_wk_rms"],
        "constraints": constraint_values(held_out, passive_held_out),
        "search": {"seeds": settings.seeds(), **{k: search_figures[k] for k in PUBLISHED},
                   "samples_body_acc_wk_rms": search_figures["samples_body_acc_wk_rms"],
                   "constraints": dict(trial.constraints)},
    }
    return point


def run_fronts(settings_list: list[FrontSettings], storage, executor: Executor, budget: int = DEFAULT_BUDGET,
               seed: int = 0, progress: Progress | None = None) -> dict[str, Any]:
    """The fronts of every settings (one road; repeated labels once), passive's first; the
    ``front.json`` content."""
    roads = {s.road for s in settings_list}
    if len(roads) != 1:
        raise ValueError(f"one road per call of run_fronts, got {sorted(roads)}")
    first = settings_list[0]
    passive = front_settings("passive", road=first.road, samples=first.samples, duration=first.duration)
    labels = {s.label: s for s in settings_list if s.configuration != "passive"}
    ordered = [passive, *labels.values()]
    studies = [open_study(storage, s, seed) for s in ordered]
    search(studies[0], passive, 1, executor, None, progress)
    (reference,) = [t for t in studies[0].get_trials(deepcopy=False) if t.user_attrs.get("metrics")]
    for study, settings in zip(studies[1:], ordered[1:]):
        search(study, settings, budget, executor, reference.user_attrs["metrics"], progress)
    # passive is the reference, published whether or not it meets the constraints (a rough road's stops)
    fronts = [[reference]] + [front_trials(study.get_trials(deepcopy=False)) for study in studies[1:]]
    jobs = [((k, t.number), ordered[k].tasks(t.params, held_out=True))
            for k, (study, front) in enumerate(zip(studies, fronts))
            for t in front if f"held_out {t.number}" not in study.user_attrs]
    shown = progress("held-out samples", len(jobs)) if progress and jobs else None
    count = 0

    def stored(key: tuple[int, int], outs: list[dict[str, Any]]) -> None:
        nonlocal count
        studies[key[0]].set_user_attr(f"held_out {key[1]}", summarise(outs))
        if shown is not None:
            shown(count)
        count += 1

    run_jobs(executor, jobs, stored)
    held_out = [{t.number: study.user_attrs[f"held_out {t.number}"] for t in front}
                for study, front in zip(studies, fronts)]
    passive_held_out = held_out[0][reference.number]
    if "error" in passive_held_out:
        raise RuntimeError(f"passive failed on a held-out sample: {passive_held_out['error']}")
    # a point whose simulation fails on a held-out sample is not published (counted in "studies")
    points = [_point(settings, t, held[t.number], passive_held_out)
              for settings, front, held in zip(ordered, fronts, held_out) for t in front
              if "error" not in held[t.number]]
    summary = {}
    for settings, study, front in zip(ordered, studies, fronts):
        trials = study.get_trials(deepcopy=False)
        summary[settings.label] = {
            "configuration": settings.configuration, "controller": settings.controller,
            "study": study.study_name, "evaluated": sum(map(_counted, trials)),
            "feasible": sum(_counted(t) and t.state.name == "COMPLETE" and all(
                v <= 0.0 for v in t.constraints.values()) for t in trials),
            "failed": sum("error" in t.user_attrs for t in trials), "front": len(front),
            "failed_held_out": sum("error" in h for h in held_out[ordered.index(settings)].values()),
            "space": {k: list(v) for k, v in settings.space.items()}}
    discard = reference.user_attrs["metrics"].get("discard", DISCARD)  # (a study from before it was kept)
    return {"road": first.road, "samples": first.samples, "duration": first.duration, "discard": discard,
            "seeds": first.seeds(), "held_out_seeds": first.seeds(True), "budget": budget,
            "passive": {"search": reference.user_attrs["metrics"], "held_out": passive_held_out},
            "studies": summary, "points": points}
