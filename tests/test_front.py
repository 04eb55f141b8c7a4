"""``hybridsusp front`` on a tiny budget: non-dominated filtering against its definition,
constraint handling, the figures of a candidate from its samples, common random numbers, resuming
after an interruption without re-running a finished evaluation, and the published points
re-running as they are through ``run --scenario`` and ``compare --params``."""

import contextlib
import io
import json
import os
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor, wait

import numpy as np
import pytest
from optuna.distributions import FloatDistribution
from optuna.trial import TrialState, create_trial

from hybridsusp_mj.analysis import front
from hybridsusp_mj.cli import main

SAMPLES, DURATION = 2, 3.0


def _dominated(p, q) -> bool:
    """``q`` dominates ``p``: no worse in both objectives and better in one (the definition)."""
    return q[0] <= p[0] and q[1] <= p[1] and (q[0] < p[0] or q[1] < p[1])


@pytest.mark.parametrize("seed", range(20))
def test_pareto_front_is_the_set_no_point_dominates(seed):
    rng = np.random.default_rng(seed)
    points = [tuple(map(float, p)) for p in rng.integers(0, 6, size=(int(rng.integers(1, 30)), 2))]  # ties
    brute = [i for i, p in enumerate(points) if not any(_dominated(p, q) for q in points)]
    assert front.pareto_front(points) == brute


def _trial(values, constraints, state=TrialState.COMPLETE, c=None):
    c = c if c is not None else (values[0] if values else 0.0)
    return create_trial(state=state, values=values if state == TrialState.COMPLETE else None,
                        params={"c": c}, distributions={"c": FloatDistribution(0.0, 2.0)},
                        system_attrs={f"constraints:{k}": v for k, v in constraints.items()})


def test_an_infeasible_point_never_reaches_the_front():
    feasible = {"stop_share": 0.0, "deflection_rms": -1e-4}
    trials = [
        _trial([1.0, 0.20], feasible),
        _trial([0.9, 0.25], feasible),
        _trial([0.5, 0.10], {"stop_share": 1e-3, "deflection_rms": -1e-4}),  # dominates all, at a stop
        _trial([0.6, 0.12], {"stop_share": 0.0, "deflection_rms": 2e-4}),  # more travel than passive
        _trial([1.1, 0.21], feasible),  # dominated by the first
        _trial(None, {}, state=TrialState.FAIL),
    ]
    assert [tuple(t.values) for t in front.front_trials(trials)] == [(0.9, 0.25), (1.0, 0.20)]


def test_a_candidate_drawn_twice_is_on_the_front_once():
    feasible = {"stop_share": 0.0, "deflection_rms": -1e-4}
    trials = [_trial([1.0, 0.20], feasible, c=2.0), _trial([0.9, 0.25], feasible), _trial([1.0, 0.20], feasible, c=2.0)]
    kept = front.front_trials(trials)
    assert [(tuple(t.values), t.params["c"]) for t in kept] == [((0.9, 0.25), 0.9), ((1.0, 0.20), 2.0)]
    assert kept[1] is trials[0]


def test_summarise_takes_means_and_the_standard_error_over_samples():
    runs = [{"body_acc_wk_rms": a, "wheel_load_ratio_rms": w, "supply_mean_power": p, "active_mean_power": 0.0}
            for a, w, p in [(1.0, 0.2, 100.0), (1.2, 0.1, 300.0), (1.4, 0.3, 200.0)]]
    out = front.summarise([{"metrics": r} for r in runs])
    assert out["body_acc_wk_rms"] == pytest.approx(1.2)
    # sample standard deviation 0.2 over sqrt(3) samples
    assert out["body_acc_wk_rms_se"] == pytest.approx(0.2 / np.sqrt(3))
    assert out["wheel_load_ratio_rms_se"] == pytest.approx(0.1 / np.sqrt(3))
    assert out["mean_power_W"] == pytest.approx(200.0)  # the supply's on one basis (docs/power.md)
    no_supply = [{"metrics": {k: v for k, v in r.items() if k != "supply_mean_power"}} for r in runs]
    assert front.summarise(no_supply)["mean_power_W"] == 0.0  # passive, semi-active
    assert out["samples_body_acc_wk_rms"] == [1.0, 1.2, 1.4]
    assert front.summarise([{"metrics": runs[0]}, {"error": "diverged"}]) == {"error": "diverged"}


class Recording(ThreadPoolExecutor):
    """One thread; keeps every task it was given."""

    def __init__(self):
        super().__init__(max_workers=1)
        self.tasks = []

    def submit(self, fn, /, *args, **kwargs):
        self.tasks.append(args[0])
        return super().submit(fn, *args, **kwargs)


class Interrupting(Recording):
    """Runs the first ``n`` tasks; the rest never finish, and once the ``n`` are done Ctrl-C arrives."""

    def __init__(self, n):
        super().__init__()
        self.n, self.started, self.pending = n, [], []

    def _interrupt(self):
        wait(self.started)
        time.sleep(0.2)
        for future in self.pending:
            future.set_exception(KeyboardInterrupt())

    def submit(self, fn, /, *args, **kwargs):
        if len(self.tasks) < self.n:
            self.started.append(super().submit(fn, *args, **kwargs))
            return self.started[-1]
        self.tasks.append(args[0])
        if not self.pending:
            threading.Thread(target=self._interrupt, daemon=True).start()
        self.pending.append(Future())
        return self.pending[-1]


def _cli(*argv, cwd):
    err, out = io.StringIO(), io.StringIO()
    here = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            code = main(["--quiet", *argv])
    finally:
        os.chdir(here)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def resumed(tmp_path_factory):
    """Budget 2; a trial left running by a dead worker; budget 4 interrupted after one more
    candidate; budget 4 again; then the command line on the same storage."""
    folder = tmp_path_factory.mktemp("front")
    storage = front.open_storage(f"sqlite:///{folder / 'front.db'}")
    settings = front.front_settings("hybrid", road="iso:C:20:seed=3", samples=SAMPLES, duration=DURATION)
    runs = {}
    with Recording() as executor:
        front.run_fronts([settings], storage, executor, budget=2)
        runs["first"] = executor.tasks
    study = front.open_study(storage, settings)
    first = {t.number: (t.params, t.values) for t in study.get_trials()}
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    left = study.ask({k: FloatDistribution(*v) for k, v in settings.space.items()})
    left.set_user_attr("worker", f"{socket.gethostname()}:{int(dead.stdout)}")
    executor = Interrupting(SAMPLES)
    with pytest.raises(KeyboardInterrupt):
        front.run_fronts([settings], storage, executor, budget=4)
    executor.shutdown()
    runs["interrupted"] = executor.tasks
    with Recording() as executor:
        result = front.run_fronts([settings], storage, executor, budget=4)
        runs["resumed"] = executor.tasks
    code, out, err = _cli("front", "hybrid", "--road", "iso:C:20:seed=3", "--samples", str(SAMPLES), "--duration",
                          str(DURATION), "--budget", "4", "--executor", "threads:1", "--out", str(folder), "--json",
                          cwd=folder)
    assert code == 0, err
    return {"folder": folder, "settings": settings, "study": front.open_study(storage, settings), "first": first,
            "left": left.number, "runs": runs, "result": result, "cli": json.loads(out)}


@pytest.mark.slow
def test_resume_keeps_every_finished_evaluation_and_reruns_none(resumed):
    study, settings = resumed["study"], resumed["settings"]
    trials = study.get_trials()
    for number, (params, values) in resumed["first"].items():  # the first run's trials as they were
        assert (trials[number].params, trials[number].values) == (params, values)
    assert trials[resumed["left"]].state == TrialState.FAIL  # left running by a dead worker
    interrupted = [t for t in trials if t.user_attrs.get("interrupted")]
    assert len(interrupted) == 1 and interrupted[0].state == TrialState.FAIL
    assert [t.state for t in trials].count(TrialState.COMPLETE) == 4  # the budget: 2 + 1 told before Ctrl-C + 1
    # after the interruption only the one missing candidate ran, on the search samples
    search_roads = set(settings.roads())
    resumed_search = [t for t in resumed["runs"]["resumed"] if t.road in search_roads]
    assert len(resumed_search) == SAMPLES
    # the command line on the same storage evaluates nothing new: its front is the resumed one
    assert resumed["cli"]["points"] == resumed["result"]["points"]


@pytest.mark.slow
def test_every_candidate_runs_on_the_same_samples_and_held_out_ones_differ(resumed):
    settings = resumed["settings"]
    assert settings.seeds() == [3, 4] and settings.seeds(held_out=True) == [1003, 1004]
    tasks = [t for run in resumed["runs"].values() for t in run]
    by_candidate = {}
    for task in tasks:
        by_candidate.setdefault((task.configuration, json.dumps(task.params, sort_keys=True)), []).append(task.road)
    search, held_out = set(settings.roads()), set(settings.roads(held_out=True))
    assert not search & held_out
    for roads in by_candidate.values():  # each candidate: exactly the K search roads, maybe the K held-out ones
        assert set(roads) in (search, search | held_out, held_out), roads
    passive = [set(r) for (c, _), r in by_candidate.items() if c == "passive"]
    assert passive == [search | held_out]


@pytest.mark.slow
def test_front_json_points_carry_held_out_figures(resumed):
    result = resumed["cli"]
    assert result["road"] == "iso:class=C,speed=20.0,seed=3,duration=60.0"
    assert result["seeds"] == [3, 4] and result["held_out_seeds"] == [1003, 1004]
    assert result["points"][0]["configuration"] == "passive"
    study_trials = {t.number: t for t in resumed["study"].get_trials()}
    for point in result["points"]:
        for key in ("body_acc_wk_rms", "body_acc_rms", "wheel_load_ratio_rms", "deflection_rms", "mean_power_W",
                    "body_acc_wk_rms_se"):
            assert isinstance(point[key], float) and np.isfinite(point[key]), key
        assert isinstance(point["controller_params"], dict) and point["front"]["held_out"] is True
        samples = point["front"]["samples_body_acc_wk_rms"]
        assert point["body_acc_wk_rms"] == pytest.approx(np.mean(samples), rel=1e-12)
        assert point["body_acc_wk_rms_se"] == pytest.approx(np.std(samples, ddof=1) / np.sqrt(SAMPLES), rel=1e-9)
        assert all(v <= 0 for v in point["front"]["search"]["constraints"].values())
        if point["configuration"] == "hybrid":
            trial = study_trials[point["front"]["trial"]]
            assert point["controller_params"] == trial.params
            assert point["front"]["search"]["body_acc_wk_rms"] == pytest.approx(trial.values[0], rel=1e-12)
            assert point["mean_power_W"] > 0  # the hydraulic supply's power
    for name in ("front.json", "front.csv", "front.png"):
        assert (resumed["folder"] / name).stat().st_size > 0
    rows = (resumed["folder"] / "front.csv").read_text().splitlines()
    assert len(rows) == 1 + len(result["points"])


@pytest.mark.slow
def test_a_point_reruns_through_run_scenario_and_compare_params(resumed, tmp_path):
    point = next(p for p in resumed["cli"]["points"] if p["configuration"] == "hybrid")
    path = tmp_path / "point.json"
    path.write_text(json.dumps(point))
    code, out, err = _cli("run", "hybrid", "--scenario", str(path), "--out", "runs", "--json", cwd=tmp_path)
    assert code == 0, err
    # the point's road and duration are its first search sample's: the same simulation
    assert json.loads(out)["body_acc_wk_rms"] == pytest.approx(point["front"]["search"]["samples_body_acc_wk_rms"][0],
                                                               rel=1e-12)
    code, _, err = _cli("compare", "--params", str(path), "--duration", "0.5", "--no-frequency", "--executor",
                        "serial", "--out", "compare", cwd=tmp_path)
    assert code == 0, err
    params = json.loads((tmp_path / "compare" / "comparison.json").read_text())["_meta"]["params"]["hybrid"]
    assert params == {"controller": point["controller"], **point["controller_params"]}


@pytest.mark.slow
def test_a_study_with_other_settings_is_refused(resumed):
    storage = front.open_storage(f"sqlite:///{resumed['folder'] / 'front.db'}")
    other = front.front_settings("hybrid", road="iso:C:20:seed=3", samples=SAMPLES + 1, duration=DURATION)
    with pytest.raises(ValueError, match="other settings"):
        front.open_study(storage, other)


SHORT = 0.5
"""Seconds per sample of the budget, discard and storage tests: shorter than twice the discard."""


def _counted(study) -> list:
    return [t for t in study.get_trials() if t.state == TrialState.COMPLETE
            or (t.state == TrialState.FAIL and "error" in t.user_attrs)]


def test_budget_one_evaluates_the_defaults_and_short_samples_record_the_discard_used(tmp_path):
    """``--budget 1``: the enqueued defaults are the one candidate evaluated (not counted as taken
    before they ran); 0.5 s samples leave their first half out, and front.json says how much."""
    from hybridsusp_mj.analysis.tuning import default_params
    from hybridsusp_mj.scenario import Scenario, metrics_discard_used, run_scenario

    storage = front.open_storage(f"sqlite:///{tmp_path / 'front.db'}")
    settings = front.front_settings("semi_active", road="iso:C:20:seed=5", samples=SAMPLES, duration=SHORT)
    with Recording() as executor:
        result = front.run_fronts([settings], storage, executor, budget=1)
    (trial,) = _counted(front.open_study(storage, settings))
    assert trial.params == default_params("semi_active") and result["studies"]["semi_active"]["evaluated"] == 1
    recording = run_scenario(Scenario(scene="passive", road=settings.roads()[0], duration=SHORT, discard=front.DISCARD),
                             out_root=None).recording
    used = metrics_discard_used(front.DISCARD, recording.time)
    assert 0 < used < front.DISCARD
    assert result["discard"] == pytest.approx(used, rel=1e-12)


def test_an_interrupted_first_batch_evaluates_the_defaults_on_resume(tmp_path):
    from hybridsusp_mj.analysis.tuning import default_params

    storage = front.open_storage(f"sqlite:///{tmp_path / 'front.db'}")
    road = "iso:C:20:seed=7"
    passive = front.front_settings("passive", road=road, samples=SAMPLES, duration=SHORT)
    settings = front.front_settings("semi_active", road=road, samples=SAMPLES, duration=SHORT)
    with Recording() as executor:
        front.run_fronts([passive], storage, executor)
    executor = Interrupting(0)  # the first batch of semi_active: no candidate finishes
    with pytest.raises(KeyboardInterrupt):
        front.run_fronts([settings], storage, executor, budget=1)
    executor.shutdown()
    study = front.open_study(storage, settings)
    assert _counted(study) == [] and all(t.user_attrs.get("interrupted") for t in study.get_trials())
    with Recording() as executor:
        front.run_fronts([settings], storage, executor, budget=1)
    (trial,) = _counted(front.open_study(storage, settings))
    assert trial.params == default_params("semi_active")


def test_a_second_run_on_a_storage_in_use_is_refused_in_one_line(tmp_path):
    url = f"sqlite:///{tmp_path / 'front.db'}"
    with front.storage_lock(url):
        code, _, err = _cli("front", "semi_active", "--storage", url, "--samples", "2", "--duration", str(SHORT),
                            "--budget", "1", "--executor", "serial", "--out", "out", cwd=tmp_path)
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1 and "in use by another hybridsusp front run" in lines[0], err
    assert not (tmp_path / "out" / "front.json").exists()


def test_a_study_another_live_worker_evaluates_is_refused(tmp_path):
    """Storages without a file lock (a database server): a candidate running in another worker."""
    storage = front.open_storage(f"sqlite:///{tmp_path / 'front.db'}")
    settings = front.front_settings("passive", road="iso:C:20:seed=9", samples=SAMPLES, duration=SHORT)
    study = front.open_study(storage, settings)
    study.ask().set_user_attr("worker", "another-host:1")
    with pytest.raises(ValueError, match="running in another worker"):
        front.run_fronts([settings], storage, Recording())


def test_two_runs_started_together_on_a_new_storage(tmp_path):
    """Two processes on one new SQLite file: each ends in a front or in the one-line refusal, no
    table-creation race; the study holds the budget, each candidate evaluated once."""
    url = f"sqlite:///{tmp_path / 'shared.db'}"
    command = [sys.executable, "-m", "hybridsusp_mj.cli", "--quiet", "front", "semi_active", "--storage", url,
               "--road", "iso:C:20:seed=11", "--samples", "2", "--duration", str(SHORT), "--budget", "2",
               "--executor", "serial", "--json"]
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    procs = [subprocess.Popen(command + ["--out", f"out{k}"], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for k in range(2)]
    outcomes = [proc.communicate(timeout=300) + (proc.returncode,) for proc in procs]
    published = []
    for out, err, code in outcomes:
        if code == 0:
            published.append(json.loads(out))
        else:
            assert code == 2 and err.count("\n") == 1 and "in use by another hybridsusp front run" in err, err
    assert published
    settings = front.front_settings("semi_active", road="iso:C:20:seed=11", samples=2, duration=SHORT)
    trials = _counted(front.open_study(front.open_storage(url), settings))
    assert len(trials) == 2
    for result in published:
        assert result["budget"] == result["studies"]["semi_active"]["evaluated"] == 2


def test_a_running_trial_no_worker_named_is_reclaimed_and_another_hosts_refused():
    """A process killed between Optuna's ask and naming itself leaves a RUNNING trial with no
    worker: failed, not a lock on the study for good; a live worker elsewhere still refuses."""
    import optuna
    from optuna.trial import TrialState

    from hybridsusp_mj.analysis.front import reclaim_abandoned

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study()
    study.ask()
    assert reclaim_abandoned(study) == 1
    assert [t.state for t in study.get_trials()] == [TrialState.FAIL]
    study.ask().set_user_attr("worker", "another-host:1")
    with pytest.raises(ValueError, match="another-host:1"):
        reclaim_abandoned(study)
