"""The compiled backend: the same physics step as :class:`~hybridsusp_mj.simulator.Simulator`
with a :class:`~hybridsusp_mj.configurations.Suspension`, run by one numba kernel that calls
MuJoCo's C library directly, so that no Python runs between physics steps.

The velocity estimators (:mod:`hybridsusp_mj.estimation`) and the built-in controllers
(:mod:`hybridsusp_mj.controllers`) are written once, as kernels their classes call and the loop
inlines. The other Python classes (elements, position controller) stay the
reference implementation and the public interface. Each has a kernel here that repeats its
arithmetic operation for operation, so the two backends give bit-identical trajectories
(``tests/test_compiled.py`` checks every kernel against its class, and whole runs against the
Python backend). A change to a class's arithmetic must be made in its kernel too; those tests
fail until it is.

Conventions shared by the kernel modules:

* ``pack_<thing>(obj, ...) -> (params, state)``: two contiguous ``float64`` arrays built from the
  Python object (``params`` constant for a run, ``state`` what the kernel advances), or ``None``
  where the object is not supported (the run then stays on the Python backend);
  ``unpack_<thing>(obj, state)`` writes the state back, so that the object's ``get_state()``,
  ``signals()`` and checkpoints are exactly those of the Python backend.
* ``<thing>_<method>(params, state, ...)``: ``@numba.njit(cache=True)`` kernels, scalars in and
  out, no allocation, no fastmath (IEEE arithmetic in Python's order).
"""

import hashlib as _hashlib
from pathlib import Path as _Path


def _drop_stale_kernel_cache() -> None:
    """Delete numba's on-disk cache of these kernels when any module they inline changed.

    numba keys a cached function on its own file only, but :func:`loop.advance` inlines the
    kernels of the sibling modules, the estimators and the built-in controllers (whose
    dispatcher inlines the controller modules' kernels): after an edit of ``damper.py`` it would
    load machine code with the old damper in it. A digest of all those sources, kept beside this
    package's cache, invalidates the caches of their folders together. (Only the in-tree caches;
    a read-only install caches elsewhere and its sources do not change.)
    """
    import hybridsusp_mj.controllers as _controllers

    folder = _Path(__file__).parent
    sources = sorted(folder.glob("*.py")) + [folder.parent / "estimation.py"]
    sources += sorted(_Path(_controllers.__file__).parent.glob("*.py"))
    digest = _hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()
    stamp = folder / "__pycache__" / "kernels.sha256"
    try:
        if stamp.exists() and stamp.read_text() == digest:
            return
        for cache in sorted({p.parent / "__pycache__" for p in sources}):
            for path in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
                path.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only tree: nothing cached here to go stale
        pass


_drop_stale_kernel_cache()
