"""Executors for sweeps (:func:`hybridsusp_mj.analysis.tuning.tune`,
:func:`hybridsusp_mj.analysis.compare.run_comparison`).

Both take any :class:`concurrent.futures.Executor`; :func:`make_executor` builds one from a short
spec (the CLI's ``--executor SPEC``):

``None`` / ``"processes"``
    :class:`~concurrent.futures.ProcessPoolExecutor` with ``os.cpu_count()`` workers (the default).
``"processes:N"`` / ``"threads:N"``
    a process / thread pool of ``N`` workers.
``"serial"``
    :class:`SerialExecutor`: every call runs at once in the calling process (debugging, pdb).
``"dask"``
    a Dask ``LocalCluster`` (one single-threaded worker process per core) through
    ``Client.get_executor()``.
``"dask:ADDRESS"``
    an existing Dask scheduler, e.g. ``dask:tcp://10.0.0.5:8786``; its workers need the same
    hybridsusp-mj installed, because tasks refer to its functions by name.

Dask is the optional extra ``hybridsusp-mj[cluster]`` and is imported only for a ``dask`` spec.
The results never depend on the executor (every simulation is deterministic and the candidate
lists are fixed by the seed). Close the returned executor (``with make_executor(spec) as ex:``);
for ``dask`` specs that also closes the client and any LocalCluster it started.
:func:`executor_scope` does that in a ``with`` block and, when the block raises (Ctrl-C, the
command line's SIGTERM), ends a process pool's workers at once; process-pool workers ignore
Ctrl-C (the parent stops them) and, on Linux, get SIGTERM when their parent dies.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from collections.abc import Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from contextlib import contextmanager

__all__ = ["SerialExecutor", "make_executor", "executor_scope", "EXECUTOR_SPECS"]

WORKER_STOP_TIMEOUT = 5.0
"""Seconds a terminated pool worker gets to exit before it is killed."""

_PR_SET_PDEATHSIG = 1


def _worker_init(parent: int) -> None:
    """In each pool worker: Ctrl-C is the parent's to handle (it stops the pool); SIGTERM ends the
    worker at once, as the operating system does by default (a forked worker would otherwise
    inherit the CLI's handler and unwind Python and its extensions mid-simulation, which can
    abort in a C destructor); and on Linux the worker gets SIGTERM when its parent dies, however
    it died (no orphan workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
        except (OSError, AttributeError):
            pass  # no prctl: the parent's executor_scope still stops its workers
        if os.getppid() != parent:  # the parent died before prctl took effect
            os._exit(1)


EXECUTOR_SPECS = "processes, processes:N, threads:N, serial, dask, dask:ADDRESS"


class SerialExecutor(Executor):
    """Runs each submitted call immediately, in the calling thread (for debugging)."""

    def __init__(self) -> None:
        self._shutdown = False

    def submit(self, fn, /, *args, **kwargs) -> Future:
        if self._shutdown:
            raise RuntimeError("cannot schedule new futures after shutdown")
        future: Future = Future()
        try:
            result = fn(*args, **kwargs)
        except Exception as exc:  # noqa: BLE001 - delivered through the future, as a pool would
            future.set_exception(exc)
        else:
            future.set_result(result)
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._shutdown = True


class _DaskExecutor(Executor):
    """``Client.get_executor()`` whose shutdown also closes the client (and its LocalCluster)."""

    def __init__(self, client, cluster=None) -> None:
        self.client = client
        self.cluster = cluster
        # pure=False: every submit runs, as with any concurrent.futures executor.
        self._inner = client.get_executor(pure=False)

    def submit(self, fn, /, *args, **kwargs) -> Future:
        return self._inner.submit(fn, *args, **kwargs)

    def map(self, fn, *iterables, timeout=None, chunksize=1):
        return self._inner.map(fn, *iterables, timeout=timeout)  # one client.map for the batch

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        try:
            self._inner.shutdown(wait=wait and not cancel_futures)
        finally:
            try:
                self.client.close()
            finally:
                if self.cluster is not None:
                    self.cluster.close()


def _count(kind: str, arg: str) -> int:
    try:
        n = int(arg)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"executor {kind}:{arg}: the number of workers must be a whole number >= 1")
    return n


def _dask(address: str | None) -> Executor:
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ValueError("the dask executor needs Dask: install hybridsusp-mj[cluster]") from None
    if address is None:
        cluster = LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1,
                               dashboard_address=None)
        try:
            return _DaskExecutor(Client(cluster), cluster)
        except BaseException:
            cluster.close()
            raise
    try:
        client = Client(address)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"executor dask:{address}: cannot reach the scheduler ({exc})") from None
    return _DaskExecutor(client)


def make_executor(spec: str | None = None) -> Executor:
    """An executor for ``spec`` (module docstring); ``ValueError`` for an unknown or bad spec."""
    if spec is None:
        spec = "processes"
    kind, sep, arg = spec.strip().partition(":")
    kind, arg = kind.strip().lower(), arg.strip()
    if kind == "dask":
        if sep and not arg:
            raise ValueError("executor dask: give a scheduler address after 'dask:' or use 'dask'")
        return _dask(arg or None)
    if kind in ("processes", "threads"):
        if kind == "threads" and not sep:
            raise ValueError("executor threads: give the number of threads, e.g. threads:4")
        n = _count(kind, arg) if sep else (os.cpu_count() or 1)
        if kind == "processes":
            return ProcessPoolExecutor(max_workers=n, initializer=_worker_init, initargs=(os.getpid(),))
        return ThreadPoolExecutor(max_workers=n)
    if kind == "serial":
        if sep:
            raise ValueError(f"executor {spec!r}: 'serial' takes no argument")
        return SerialExecutor()
    raise ValueError(f"unknown executor {spec!r}; one of {EXECUTOR_SPECS}")


def stop_now(executor: Executor) -> None:
    """Cancel what has not started and end a process pool's workers now (terminate, then kill
    after :data:`WORKER_STOP_TIMEOUT`)."""
    processes = list((getattr(executor, "_processes", None) or {}).values())  # ProcessPoolExecutor's own
    for process in processes:
        process.terminate()
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.join(WORKER_STOP_TIMEOUT)
        if process.is_alive():
            process.kill()
            process.join(WORKER_STOP_TIMEOUT)


@contextmanager
def executor_scope(spec: str | None = None) -> Iterator[Executor]:
    """:func:`make_executor` for a ``with`` block: closed normally at its end, stopped at once
    (:func:`stop_now`) when the block raises, a KeyboardInterrupt or a signal's exception included."""
    executor = make_executor(spec)
    try:
        yield executor
    except BaseException:
        stop_now(executor)
        raise
    executor.shutdown()
