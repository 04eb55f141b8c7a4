"""One-element structured arrays that kernels address by field name (``st = state[0];
st.body_vel = ...``).

:func:`new_record` gives a plain structured ``ndarray`` when numba compiles the kernels: numba's
dispatcher types it on its fast path (0.7 us a call, measured), where a ``numpy.recarray`` takes
the slow one (3.3 us). Under ``NUMBA_DISABLE_JIT=1`` the kernels run as Python, where only a
``recarray``'s element has attribute access, so it gives that view. Python code reads fields as
``state["body_vel"][0]`` or all of them as ``state.item()``, which work on both.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["new_record"]


def new_record(dtype: np.dtype, values: tuple | None = None) -> np.ndarray:
    """A zeroed (or ``values``-filled) one-element array of ``dtype`` for kernels (module docstring)."""
    array = np.zeros(1, dtype)
    if values is not None:
        array[0] = values
    return array.view(np.recarray) if numba.config.DISABLE_JIT else array
