"""The compiled backend: the same physics step as :class:`~hybridsusp_mj.simulator.Simulator`
with a :class:`~hybridsusp_mj.configurations.Suspension`, run by one numba kernel that calls
MuJoCo's C library directly, so that no Python runs between physics steps.

The Python classes (elements, position controller, estimators, built-in controllers) stay the
reference implementation and the public interface. Each has a kernel here that repeats its
arithmetic operation for operation, so the two backends give bit-identical trajectories
(``tests/test_compiled.py`` checks every kernel against its class, and whole runs against the
Python backend). A change to a class's arithmetic must be made in its kernel too; those tests
fail until it is. The hydraulic cylinder and its position controller have no twin here: their
classes call their own kernels (:mod:`hybridsusp_mj.hydraulics`), and the loop runs those
kernels on the objects' own record arrays.

Conventions shared by the kernel modules:

* ``pack_<thing>(obj, ...) -> (params, state)``: two contiguous ``float64`` arrays built from the
  Python object (``params`` constant for a run, ``state`` what the kernel advances), or ``None``
  where the object is not supported (the run then stays on the Python backend);
  ``unpack_<thing>(obj, state)`` writes the state back, so that the object's ``get_state()``,
  ``signals()`` and checkpoints are exactly those of the Python backend.
* ``<thing>_<method>(params, state, ...)``: ``@numba.njit(cache=True)`` kernels, scalars in and
  out, no allocation, no fastmath (IEEE arithmetic in Python's order).
"""

from hybridsusp_mj.kernel_cache import drop_stale_kernel_cache as _drop_stale_kernel_cache

_drop_stale_kernel_cache()
