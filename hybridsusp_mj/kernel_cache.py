"""numba's on-disk kernel cache, dropped whole when any kernel source changed.

numba keys a cached function on its own file only, but a kernel that calls kernels of other
modules has their machine code inside: after an edit of ``hydraulics/valve.py`` the cached
``hydraulics/cylinder.py`` and ``compiled/loop.py`` kernels would still hold the old valve law.
A digest of the sources of every kernel package, kept beside the cache, invalidates all of
them together. (Only the in-tree cache; a read-only install caches elsewhere and its sources
do not change.)
"""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["KERNEL_PACKAGES", "drop_stale_kernel_cache"]

KERNEL_PACKAGES = ("compiled", "hydraulics")
"""The subpackages of :mod:`hybridsusp_mj` that hold numba kernels."""

_checked = False


def drop_stale_kernel_cache() -> None:
    """Delete the cached kernels of :data:`KERNEL_PACKAGES` when any of their sources changed
    (checked once per process)."""
    global _checked
    if _checked:
        return
    _checked = True
    root = Path(__file__).parent
    folders = [root / name for name in KERNEL_PACKAGES]
    sources = sorted(p for folder in folders for p in folder.glob("*.py"))
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()
    stamp = root / "__pycache__" / "kernels.sha256"
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return
        for folder in folders:
            cache = folder / "__pycache__"
            for path in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
                path.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only tree: nothing cached here to go stale
        pass
