"""numba's on-disk kernel cache, dropped whole when any kernel source changed.

numba keys a cached function on its own file only, but a kernel that calls kernels of other
modules has their machine code inside: after an edit of ``hydraulics/valve.py`` the cached
``hydraulics/cylinder.py`` and ``compiled/loop.py`` kernels would still hold the old valve law.
A digest of every kernel module of the package (every module that uses numba), kept beside the
cache, invalidates all of them together. Only in-tree caches: a read-only install caches
elsewhere and its sources do not change; with ``NUMBA_CACHE_DIR`` the user keeps the cache.
"""

from __future__ import annotations

import hashlib
import importlib.util
from pathlib import Path

from hybridsusp_mj.atomic_files import write_text_atomic

__all__ = ["kernel_sources", "drop_stale_kernel_cache"]


def kernel_sources() -> list[Path]:
    """The package's modules that hold numba kernels (the plug-in folder included)."""
    root = Path(__file__).parent
    folders = [root]
    spec = importlib.util.find_spec("hybridsusp_mj.controllers")
    if spec is not None and spec.submodule_search_locations:
        folders += [Path(p) for p in spec.submodule_search_locations]
    files = {p.resolve() for folder in folders for p in folder.rglob("*.py")}
    return sorted(p for p in files if "numba" in p.read_text(encoding="utf-8"))


def drop_stale_kernel_cache() -> None:
    """Delete the cached kernels beside :func:`kernel_sources` when any of them changed."""
    import numba

    if numba.config.CACHE_DIR or numba.config.DISABLE_JIT:
        return
    sources = kernel_sources()
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()
    stamp = Path(__file__).parent / "__pycache__" / "kernels.sha256"
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return
        for folder in {p.parent / "__pycache__" for p in sources}:
            for path in list(folder.glob("*.nbi")) + list(folder.glob("*.nbc")):
                path.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        write_text_atomic(stamp, digest)
    except OSError:  # a read-only tree: nothing cached here to go stale
        pass
