"""A numpy `Generator`'s draws in numba-compiled code, bit for bit numpy's.

numba can take a `Generator` argument, but boxing it costs about 25 microseconds per call in
Python, more than many calls of the compiled loop take. What a draw needs is the bit
generator's own C functions and state, which numpy publishes (`BitGenerator.ctypes`): passed
as addresses (`addresses`), compiled code calls them directly (`next_double`,
`next_uint32`), and `random` / `integers` are numpy's `Generator.random()` and
`Generator.integers(n)` on them -- the latter numpy's buffered bounded Lemire rejection
(`random_bounded_uint64_fill` for a range that fits 32 bits), so the stream advances exactly
as the Python loop's does, in the generator's own state (the Python object sees every draw).

Imported only where numba is installed (`hierarl._numba`).
"""

from __future__ import annotations

import ctypes

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from hierarl._numba import kernel

__all__ = ["addresses", "random", "integers", "STATE", "NEXT_DOUBLE", "NEXT_UINT32"]

# the slots of `addresses`
STATE, NEXT_DOUBLE, NEXT_UINT32 = range(3)

_UINT32_MAX = 0xFFFFFFFF


def addresses(rng: np.random.Generator) -> np.ndarray:
    """The bit generator's state and its `next_double` / `next_uint32` as int64 addresses,
    valid while `rng` lives."""
    c = rng.bit_generator.ctypes
    pointer = ctypes.c_void_p
    return np.array([c.state_address, ctypes.cast(c.next_double, pointer).value,
                     ctypes.cast(c.next_uint32, pointer).value], np.int64)


def _c_call(result: ir.Type, result_type: types.Type):
    """An intrinsic `f(function, state)` calling `result (*)(void *)` at address `function`."""

    @intrinsic
    def call(typingctx, function, state):
        if not (isinstance(function, types.Integer) and isinstance(state, types.Integer)):
            return None

        def codegen(context, builder, signature, args):
            void_p = ir.IntType(8).as_pointer()
            fn = builder.inttoptr(args[0], ir.FunctionType(result, [void_p]).as_pointer())
            return builder.call(fn, [builder.inttoptr(args[1], void_p)])

        return result_type(function, state), codegen

    return call


_next_double = _c_call(ir.DoubleType(), types.float64)
_next_uint32 = _c_call(ir.IntType(32), types.uint32)


@kernel
def random(bitgen):
    """`Generator.random()`: the bit generator's `next_double`."""
    return _next_double(bitgen[NEXT_DOUBLE], bitgen[STATE])


@kernel
def integers(bitgen, n):
    """`Generator.integers(n)` for 1 <= n <= 2**32: no draw for n == 1, else Lemire's
    multiply-and-reject on the bit generator's `next_uint32` (its buffered half-words)."""
    rng = np.uint64(n - 1)
    if rng == 0:
        return 0
    if rng == _UINT32_MAX:
        return np.int64(_next_uint32(bitgen[NEXT_UINT32], bitgen[STATE]))
    excl = np.uint64(rng + np.uint64(1))
    m = np.uint64(_next_uint32(bitgen[NEXT_UINT32], bitgen[STATE])) * excl
    leftover = m & np.uint64(_UINT32_MAX)
    if leftover < excl:
        threshold = (np.uint64(_UINT32_MAX) - rng) % excl
        while leftover < threshold:
            m = np.uint64(_next_uint32(bitgen[NEXT_UINT32], bitgen[STATE])) * excl
            leftover = m & np.uint64(_UINT32_MAX)
    return np.int64(m >> np.uint64(32))
