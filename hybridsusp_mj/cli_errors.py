"""One line per failed command: MuJoCo's own log kept off the terminal and out of the user's
folder, Python's numerical warnings held until the command's end, and the exception's line.

MuJoCo prints ``WARNING: Nan, Inf or huge value ...`` and appends it to ``MUJOCO_LOG.TXT`` in the
working folder; the simulator reads the same warnings from ``MjData.warning`` and says where and
why a run diverged, so :func:`quiet_mujoco_log` switches MuJoCo's console and file logging off
for the command (its log configuration, ``mujoco.MjLogConfig``: no ``mjcb_*`` or
``mju_user_warning`` callback). numpy's and scipy's ``RuntimeWarning`` s before an error say the
same thing worse: :func:`held_warnings` drops them when the command fails and prints each once,
as one ``hybridsusp: warning:`` line, when it succeeds.
"""

from __future__ import annotations

import contextlib
import sys
import warnings
from collections.abc import Iterator

__all__ = ["quiet_mujoco_log", "held_warnings", "error_line"]


@contextlib.contextmanager
def quiet_mujoco_log() -> Iterator[None]:
    """MuJoCo's console and file log off for the block (restored after)."""
    import mujoco

    previous = mujoco.MjLogConfig.get()
    quiet = mujoco.MjLogConfig.get()
    quiet.logto_console = False
    quiet.logto_file = False
    quiet.set()
    try:
        yield
    finally:
        previous.set()


@contextlib.contextmanager
def held_warnings() -> Iterator[None]:
    """Python warnings raised in the block: dropped if it raises, else one line each at its end."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    for text in dict.fromkeys(f"{w.category.__name__}: {' '.join(str(w.message).split())}" for w in caught):
        print(f"hybridsusp: warning: {text}", file=sys.stderr)


def error_line(exc: BaseException) -> str:
    """The ``hybridsusp: error: ...`` line of a user mistake, a missing file, a diverged run or a
    controller's error (a diverged run's begins ``simulation diverged:``)."""
    from hybridsusp_mj.simulator import SimulationDiverged

    message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
    one_line = " ".join(str(message).split())  # MuJoCo's XML errors span several lines
    kind = "error: simulation diverged" if isinstance(exc, SimulationDiverged) else "error"
    return f"hybridsusp: {kind}: {one_line}"
