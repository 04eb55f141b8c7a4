"""Executors for sweeps: spec parsing, and a tuning run on a local Dask cluster.

The Dask part is the optional extra ``hybridsusp-mj[cluster]``; its tests skip without it.
"""

import os
import sys
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor

import pytest

from hybridsusp_mj.analysis.executors import SerialExecutor, make_executor
from hybridsusp_mj.analysis.tuning import tune

TUNE = dict(road="iso:C:20", duration=1.0, budget=2, seed=5)


def _workers(ex: Executor) -> int:
    return ex._max_workers  # both pools keep their size here


@pytest.mark.parametrize(
    "spec, cls, workers",
    [
        (None, ProcessPoolExecutor, os.cpu_count() or 1),
        ("processes", ProcessPoolExecutor, os.cpu_count() or 1),
        ("processes:3", ProcessPoolExecutor, 3),
        (" Threads:2 ", ThreadPoolExecutor, 2),
        ("serial", SerialExecutor, None),
    ],
)
def test_make_executor_specs(spec, cls, workers):
    with make_executor(spec) as ex:
        assert type(ex) is cls
        if workers is not None:
            assert _workers(ex) == workers
        assert list(ex.map(abs, [-1, 2, -3])) == [1, 2, 3]


@pytest.mark.parametrize(
    "spec, words",
    [
        ("", "unknown executor"),
        ("pool:2", "unknown executor"),
        ("processes:0", ">= 1"),
        ("processes:x", ">= 1"),
        ("processes:", ">= 1"),
        ("threads", "number of threads"),
        ("threads:-2", ">= 1"),
        ("serial:2", "no argument"),
        ("dask:", "scheduler address"),
    ],
)
def test_make_executor_rejects_bad_specs(spec, words):
    with pytest.raises(ValueError, match=words):
        make_executor(spec)


def test_serial_executor_runs_at_once_and_reports_errors():
    calls = []
    ex = SerialExecutor()
    fut = ex.submit(calls.append, 1)
    assert calls == [1] and fut.done() and fut.result() is None
    bad = ex.submit(int, "x")
    assert isinstance(bad.exception(), ValueError)
    ex.shutdown()
    with pytest.raises(RuntimeError):
        ex.submit(abs, 1)


def test_dask_without_the_extra_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # makes `import distributed` fail
    with pytest.raises(ValueError, match=r"install hybridsusp-mj\[cluster\]"):
        make_executor("dask")


def test_dask_unreachable_scheduler_is_a_value_error():
    pytest.importorskip("distributed")
    import dask

    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        with pytest.raises(ValueError, match="cannot reach"):
            make_executor("dask:tcp://127.0.0.1:1")


@pytest.fixture(scope="module")
def reference():
    """The tuning run through the default executor (a process pool)."""
    pytest.importorskip("distributed")  # only the Dask tests use it
    return tune("semi_active", **TUNE)


@pytest.mark.slow
def test_tune_on_local_dask_cluster_matches_process_pool(reference):
    distributed = pytest.importorskip("distributed")
    # One single-threaded worker *process*: the tasks and results cross a real process boundary
    # through Dask's serialisation, as on a remote cluster. No dashboard, so no fixed port.
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        result = tune("semi_active", executor=client.get_executor(), **TUNE)
    assert [e.params for e in result.history] == [e.params for e in reference.history]
    assert [e.metrics for e in result.history] == [e.metrics for e in reference.history]
    assert result.passive_metrics == reference.passive_metrics
    assert result.params == reference.params and result.objective == reference.objective
    assert [e.stage for e in result.history] == ["default", "local"]


@pytest.mark.slow
def test_make_executor_dask_starts_and_closes_a_local_cluster(reference, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(os, "cpu_count", lambda: 1)  # one worker process per core: keep it to one
    ex = make_executor("dask")
    cluster = ex.cluster
    try:
        assert len(cluster.workers) == 1
        result = tune("semi_active", executor=ex, **TUNE)
    finally:
        ex.shutdown()
    assert result.to_dict() == reference.to_dict()
    assert ex.client.status == "closed" and cluster.status.name == "closed"
