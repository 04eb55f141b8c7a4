"""Python's ``max`` and ``min`` of two floats for kernels: numba's built-ins differ on NaN and
signed zeros, these return what CPython returns (the first argument unless the second wins)."""

# ruff: noqa: FURB136 - the conditionals are the point
import numba

__all__ = ["py_max", "py_min"]


@numba.njit(cache=True)
def py_max(a, b):
    """Python's ``max(a, b)`` on floats."""
    return b if b > a else a


@numba.njit(cache=True)
def py_min(a, b):
    """Python's ``min(a, b)`` on floats."""
    return b if b < a else a
