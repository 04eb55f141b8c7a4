"""The compiled run loop (:mod:`hybridsusp_mj.compiled.loop`) and what it needs: MuJoCo's C step
by address (:mod:`~hybridsusp_mj.compiled.mujoco_c`), the suspension as the loop's program
(:mod:`~hybridsusp_mj.compiled.program`), float helpers with CPython's semantics
(:mod:`~hybridsusp_mj.compiled.pyfloat`).

Kernels are ``@numba.njit(cache=True)``: scalars and named records in and out, no allocation,
no fastmath. They compile on first use and are cached on disk by numba
(:mod:`hybridsusp_mj.kernel_cache` drops the cache when a kernel source changed); with
``NUMBA_DISABLE_JIT=1`` the same source runs as plain Python.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["kernels_cached"]


def kernels_cached() -> bool:
    """Whether the run loop is compiled in this process or cached on disk (else its first call
    compiles it: tens of seconds)."""
    from hybridsusp_mj.compiled.loop import advance

    if advance.signatures:
        return True
    try:
        return Path(advance._cache._cache_file._index_path).exists()
    except AttributeError:  # another numba's internals: assume cached rather than say wrongly
        return True
