"""A world's transition as compiled code: what the compiled decision loop steps a world with.

The compiled loop (`hierarl.activities.compiled`) runs a whole trial without returning to
Python, so it cannot call `World.step`. A world that wants the compiled loop offers
`World.kernel()`: a `WorldKernel` whose `step` is the world's `_transition` as a numba `cfunc`
of `STEP_SIGNATURE` -- `step(state, effector, params)`, the state a pointer to the world's
float64 values, changed in place, `params` to the world's settings -- that gives exactly the
state `_transition` gives (a world's tests check it over its states and effectors). Write it
at module level with `cache=True` (`numba.carray` turns the pointers into arrays), as
`hierarl.domains.gripper.kernel` does.

The loop calls `step` through its address (`call_step`), so one compiled loop (cached on disk
by numba) serves every world and no Python runs between a trial's decisions. Imported only
where numba is installed (`hierarl._numba`); a world's `kernel()` imports its kernel lazily and
returns None without numba.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["STEP_SIGNATURE", "WorldKernel", "call_step"]

STEP_SIGNATURE = types.void(types.CPointer(types.float64), types.int64,
                            types.CPointer(types.float64))
"""`step(state, effector, params) -> None`: apply effector number `effector` to `state`."""


@dataclass(frozen=True)
class WorldKernel:
    """A world's compiled transition and its settings.

    Fields
    ------
    step : numba cfunc
        Of `STEP_SIGNATURE`.
    params : float64 array
        The world's settings `step` reads (a gripper's block width and solidity).
    integer : bool
        The world's states are tuples of Python ints (converted back so when a compiled trial
        hands the world its final state); else tuples of floats.
    """

    step: object
    params: np.ndarray
    integer: bool = True

    @property
    def address(self) -> int:
        """Where `step` is, for `call_step`."""
        return self.step.address

    def state(self, values: np.ndarray) -> tuple:
        """The world's state tuple from the compiled loop's array."""
        return tuple(int(v) for v in values.tolist()) if self.integer else tuple(values.tolist())

    def apply(self, state: tuple, effector: int) -> tuple:
        """The state `step` leads to from `state` under `effector`, called from Python (through
        the cfunc's ctypes face): what `check_world` compares with the world's own `step`."""
        values = np.array(state, dtype=np.float64)
        params = np.ascontiguousarray(self.params, dtype=np.float64)
        pointer = ctypes.POINTER(ctypes.c_double)
        self.step.ctypes(values.ctypes.data_as(pointer), int(effector),
                         params.ctypes.data_as(pointer))
        return self.state(values)


@intrinsic
def call_step(typingctx, address, state, effector, params):
    """`step(state, effector, params)` of the `STEP_SIGNATURE` function at `address`, on two
    C-ordered float64 arrays (`effector` an int64)."""
    if not (isinstance(address, types.Integer) and effector == types.int64
            and isinstance(state, types.Array) and isinstance(params, types.Array)):
        return None

    def codegen(context, builder, signature, args):
        double_p = ir.DoubleType().as_pointer()
        fn = builder.inttoptr(args[0], ir.FunctionType(
            ir.VoidType(), [double_p, ir.IntType(64), double_p]).as_pointer())
        state_data = context.make_array(signature.args[1])(context, builder, args[1]).data
        params_data = context.make_array(signature.args[3])(context, builder, args[3]).data
        builder.call(fn, [state_data, args[2], params_data])
        return context.get_dummy_value()

    return types.void(address, state, effector, params), codegen
