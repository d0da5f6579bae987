"""`GripperBlock._transition` compiled (`hierarl.worlds.kernel`), for the compiled loop.

Line for line the Python transition, on the world's five float64 values changed in place: the
same no-op bounds, solid-block rules, grip-follows-arm and automatic grip, in the same order.
`tests/test_compiled_loop.py` checks it against `_transition` on every state and effector.
"""

from __future__ import annotations

import numba

from hierarl.worlds.kernel import STEP_SIGNATURE

__all__ = ["gripper_step"]


@numba.cfunc(STEP_SIGNATURE, cache=True, nopython=True)
def gripper_step(state_p, effector, params_p):
    state = numba.carray(state_p, 5)
    params = numba.carray(params_p, 2)
    a, g, h, d, z = state[0], state[1], state[2], state[3], state[4]
    w = params[0]
    solid = params[1] != 0.0
    if effector == 0:  # loc+1, toward the block
        if g < 0 and d > 0 and not (solid and d == 1 and a < w):
            d -= 1
    elif effector == 1:  # loc-1
        if g < 0 and d < 25:
            d += 1
    elif effector == 2:  # aperture+1: opening releases the block
        if a < 10:
            a += 1
            g, z = -1.0, 0.0
    elif effector == 3:  # aperture-1
        if g < 0 and a > 0 and not (solid and d == 0 and h == 0 and a <= w):
            a -= 1
    elif effector == 4:  # arm+1
        if h < 20:
            h += 1
    elif effector == 5:  # arm-1
        if h > 0 and not (solid and g < 0 and d == 0 and h == 1 and a < w):
            h -= 1
    if g > 0:
        z = h
    elif d == 0 and h == 0 and a == w:
        g = 1.0
    state[0], state[1], state[2], state[3], state[4] = a, g, h, d, z
