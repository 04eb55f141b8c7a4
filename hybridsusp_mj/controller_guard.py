"""A wall-clock guard of a Python controller's calls, and the signals that pass through it.

A plug-in controller runs arbitrary Python inside a run: an ``update`` or ``reset`` that never
returns, or a module that loops at import, would hang the run (or a pool worker) for ever.
:class:`CallGuard` ends such a call with :class:`ControllerTimeout` once it has run
:func:`controller_timeout` seconds (``--controller-timeout``, default :data:`DEFAULT_TIMEOUT`).

How: while a guard watches (:meth:`CallGuard.watching`, around a whole run), a periodic real-time
timer (``SIGALRM``, every :func:`_interval` s) runs a handler that raises in the call if the same
call has been running for the timeout; a call itself costs two counter updates, no system call
(the control tick calls ``update`` a thousand times per simulated second). A controller that
catches the exception and goes on is hit again at the next alarm, and one that returns after it
still fails; one that catches it and keeps running for :data:`GRACE` more seconds ends the
process (exit 2, after one ``hybridsusp: error:`` line in a main process; a pool worker ends
silently and its pool reports it broken). Signals can only be handled in a process's main
thread: that is where the command line and process-pool workers run; calls from other threads
(``threads:N``, Dask workers) are not guarded. A call stuck inside a C extension that never
returns to Python is not ended either.

Ctrl-C and SIGTERM must stop a run, not be taken for a controller's failure:
:func:`from_signal` tells the exceptions of real signals (the command line's :class:`Interrupted`
and :class:`Terminated`) from a ``KeyboardInterrupt`` a controller raised itself.
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["DEFAULT_TIMEOUT", "TIMEOUT_VARIABLE", "ControllerTimeout", "Interrupted", "Terminated", "CallGuard",
           "controller_timeout", "from_signal", "guarded"]

DEFAULT_TIMEOUT = 10.0
"""Seconds one controller call (import, build, reset, update) may run."""
GRACE = 2.0
"""Seconds a call that caught the guard's exception may go on before the process ends."""
TIMEOUT_VARIABLE = "HYBRIDSUSP_CONTROLLER_TIMEOUT"
"""Environment variable with the timeout (the command line sets it; pool workers inherit it)."""


class ControllerTimeout(BaseException):
    """A guarded call ran past its timeout (a BaseException: a controller's ``except Exception``
    does not swallow it)."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) arrived, as the command line's handler raises it."""


class Terminated(BaseException):
    """SIGTERM arrived: raised in the main thread so that pools and result folders are closed."""


def controller_timeout() -> float:
    """The timeout of :data:`TIMEOUT_VARIABLE`, else :data:`DEFAULT_TIMEOUT` (ValueError unless a
    finite number > 0)."""
    text = os.environ.get(TIMEOUT_VARIABLE)
    if text is None:
        return DEFAULT_TIMEOUT
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{TIMEOUT_VARIABLE}={text!r}: the controller timeout must be a finite number > 0 s")
    return value


def from_signal(exc: BaseException) -> bool:
    """Whether ``exc`` is a real signal's: :class:`Interrupted`, :class:`Terminated`, or a
    ``KeyboardInterrupt`` where SIGINT has Python's own handler (there a real Ctrl-C cannot be
    told from one the code raised, and stopping is the safe reading)."""
    if isinstance(exc, (Interrupted, Terminated)):
        return True
    return (isinstance(exc, KeyboardInterrupt) and threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler)


def _interval(timeout: float) -> float:
    """Seconds between the watch's alarms: a call is ended between ``timeout`` and ``timeout``
    plus two intervals after it began."""
    return min(max(timeout / 10, 0.01), 0.5)


class CallGuard:
    """Ends a call that runs past ``timeout`` seconds (module docstring)."""

    def __init__(self, timeout: float | None = None, label: str = "") -> None:
        self.timeout = controller_timeout() if timeout is None else timeout
        self.label = label
        """The controller's name, for the message of a process that must end."""
        self.call_name: str | None = None
        """The call now running (``update``, ``reset``, ...), or None."""
        self.calls = 0
        self._seen = -1
        self._since = 0.0
        self._expired: str | None = None
        self._watching = False

    @contextmanager
    def watching(self) -> Iterator[None]:
        """The alarms on for the block (in the main thread; elsewhere, or nested, nothing)."""
        if self._watching or threading.current_thread() is not threading.main_thread():
            yield
            return
        previous = signal.signal(signal.SIGALRM, self._alarm)
        signal.siginterrupt(signal.SIGALRM, False)  # system calls restart (a sink's writes); sleeps still end
        interval = _interval(self.timeout)
        timer = signal.setitimer(signal.ITIMER_REAL, interval, interval)
        self._watching = True
        try:
            yield
        finally:
            signal.setitimer(signal.ITIMER_REAL, *timer)  # an outer guard's (or nothing: 0, 0)
            signal.signal(signal.SIGALRM, previous if previous is not None else signal.SIG_DFL)
            self._watching = False

    def _alarm(self, signum, frame) -> None:
        name = self.call_name
        if name is None:
            return
        if self.calls != self._seen:  # a call the last alarm did not see running
            self._seen, self._since = self.calls, time.monotonic()
            return
        elapsed = time.monotonic() - self._since
        if elapsed >= self.timeout + GRACE and self._expired is not None:
            _end_process(f"controller {self.label} did not return from {name} within {self.timeout:g} s "
                         f"(--controller-timeout) and caught the guard's exception; process ended")
        if elapsed >= self.timeout:
            self._expired = name
            raise ControllerTimeout(name)

    def call(self, name: str, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)`` as the call ``name``; :class:`ControllerTimeout` if it ran past the
        timeout (also when it caught the guard's exception and returned)."""
        self.calls += 1
        self.call_name = name
        self._expired = None
        try:
            result = fn(*args)
        finally:
            self.call_name = None
        if self._expired is not None:
            raise ControllerTimeout(self._expired)
        return result


def _end_process(message: str) -> None:
    """Exit 2 now (no cleanup can run while the controller holds the main thread)."""
    import multiprocessing

    if multiprocessing.parent_process() is None:
        os.write(2, f"hybridsusp: error: {message}\n".encode())
    os._exit(2)


def guarded(name: str, fn: Callable[..., Any], *args: Any, timeout: float | None = None, label: str = "") -> Any:
    """One guarded call ``fn(*args)`` with its own watch (a plug-in's import, its constructor)."""
    guard = CallGuard(timeout, label)
    with guard.watching():
        return guard.call(name, fn, *args)
