"""MuJoCo's C entry points for numba kernels: ``mj_step1`` and ``mj_step2`` called by address.

The kernels receive the functions' addresses and the ``mjModel*`` / ``mjData*`` pointers as
plain integers (``MjModel._address``), which keeps them cacheable (no process-specific constant
is compiled in) and cheap to call from Python. The library is the one the ``mujoco`` bindings
loaded, so the kernels step the very ``MjModel``/``MjData`` the Python objects wrap. With
``NUMBA_DISABLE_JIT=1`` the same call goes through ``ctypes``, so the kernels run as plain Python.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import mujoco
from llvmlite import ir
from numba import config, types
from numba.extending import intrinsic

__all__ = ["call_model_data", "step_functions"]


@functools.cache
def _library() -> ctypes.CDLL:
    folder = Path(mujoco.__file__).parent
    candidates = sorted(folder.glob("libmujoco.so*")) + sorted(folder.glob("libmujoco*.dylib"))
    if not candidates:
        raise RuntimeError(f"MuJoCo's shared library not found in {folder}")
    # RTLD_NOLOAD would be stricter; dlopen of the path the bindings loaded returns their handle.
    return ctypes.CDLL(str(candidates[0]))


@functools.cache
def step_functions() -> tuple[int, int]:
    """Addresses of ``mj_step1`` and ``mj_step2``."""
    lib = _library()
    return (ctypes.cast(lib.mj_step1, ctypes.c_void_p).value,
            ctypes.cast(lib.mj_step2, ctypes.c_void_p).value)


@intrinsic
def call_model_data(typingctx, function, model, data):
    """``((void (*)(const mjModel*, mjData*)) function)(model, data)`` on integer addresses."""
    if not all(isinstance(a, types.Integer) for a in (function, model, data)):
        return None
    sig = types.void(function, model, data)

    def codegen(context, builder, signature, args):
        pointer = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [pointer, pointer])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(fn, [builder.inttoptr(args[1], pointer), builder.inttoptr(args[2], pointer)])
        return context.get_dummy_value()

    return sig, codegen


if config.DISABLE_JIT:
    _STEP = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)

    def call_model_data(function, model, data):  # noqa: F811 - the intrinsic, as plain Python
        """``((void (*)(const mjModel*, mjData*)) function)(model, data)`` through ctypes."""
        _STEP(int(function))(int(model), int(data))
