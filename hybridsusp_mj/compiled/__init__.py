"""The compiled run loop (:mod:`hybridsusp_mj.compiled.loop`) and what it needs: MuJoCo's C step
by address (:mod:`~hybridsusp_mj.compiled.mujoco_c`), the suspension as the loop's program
(:mod:`~hybridsusp_mj.compiled.program`), float helpers with CPython's semantics
(:mod:`~hybridsusp_mj.compiled.pyfloat`).

Kernels are ``@numba.njit(cache=True)``: scalars and named records in and out, no allocation,
no fastmath. They compile on first use and are cached on disk by numba; with
``NUMBA_DISABLE_JIT=1`` the same source runs as plain Python.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path

import numba

__all__ = ["drop_stale_kernel_cache", "kernels_cached"]


def drop_stale_kernel_cache(sources: Iterable[str | Path]) -> None:
    """Delete numba's on-disk cache beside ``sources`` when any of them changed.

    numba keys a cached function on its own file only, but the run loop inlines the kernels of
    the modules it imports: after an edit of the damper law it would load machine code with the
    old damper in it. A digest of all the sources, kept beside the loop's cache, invalidates the
    caches together. Only in-tree caches (a read-only install caches elsewhere and its sources
    do not change; with ``NUMBA_CACHE_DIR`` the user keeps the cache).
    """
    if numba.config.CACHE_DIR:
        return
    files = sorted({Path(s).resolve() for s in sources})
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in files)).hexdigest()
    stamp = files[0].parent / "__pycache__" / "kernels.sha256"
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return
        for folder in {p.parent / "__pycache__" for p in files}:
            for path in list(folder.glob("*.nbi")) + list(folder.glob("*.nbc")):
                path.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only tree: nothing cached here to go stale
        pass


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
