"""`FlatQAgent.run_trial` as one numba-compiled loop: a trial of tabular Q-learning without a
Python call per step.

A flat table's step is a few list operations, a generator draw and a world step, so the Python
loop (about 6 microseconds a step) is call overhead throughout; the built-in comparison's five
flat runs take 1.3 million steps each. This is that loop, step for step: the world's compiled
transition (`hierarl.worlds.kernel`), the hierarchy's compiled epsilon-greedy
(`_loop_kernel._epsilon_greedy`, for one activity row that holds the flat learner's schedule),
every draw from the run's own generator (`hierarl._bitgen`: the Python loop's stream), and
every expression in the Python loop's order and rounding (no `fastmath`): the row read as
float64 from the float32 table, the update in float64, stored rounded to float32, the next row
patched with the unrounded value after a no-op step. `hierarl.activities.flat` says when it
runs.

Compiled by `hierarl._numba.kernel`: cached on disk (the helpers it inlines are in modules
that key the cache).
"""

import math

from hierarl._numba import kernel

from hierarl.activities._loop_kernel import _epsilon_greedy
from hierarl.worlds.kernel import call_step

__all__ = ["run", "STEPS", "DONE", "DIVERGED", "ACTION"]

# slots of `out`
STEPS, DONE, DIVERGED, ACTION = range(4)


@kernel
def _row(state, strides, offset):
    """`FlatQAgent._row(state)` for a state of integers."""
    s = offset
    for i in range(state.shape[0]):
        s += int(state[i]) * strides[i]
    return s


@kernel
def _holds(state, goal_var, goal_value, goal_tol):
    """`World.goal_holds(state, goal)`: every goal variable within its tolerance."""
    for g in range(goal_var.shape[0]):
        if not abs(state[goal_var[g]] - goal_value[g]) <= goal_tol[g]:
            return False
    return True


@kernel
def _select(act, actf, q, q_pick, n, bitgen, trial):
    """`EpsilonGreedy.select(q.tolist(), rng, trial)`, a table poisoned with NaN included: a
    NaN first value is the greedy choice alone there (`max` keeps it, `list.count` finds it by
    identity), which the compiled comparisons would not see, so it is chosen through a row
    where it is the unique maximum (the draws then are the same)."""
    if q[0] == q[0]:
        return _epsilon_greedy(act, actf, 0, q, n, bitgen, trial)
    for m in range(n):
        q_pick[m] = 0.0
    q_pick[0] = 1.0
    return _epsilon_greedy(act, actf, 0, q_pick, n, bitgen, trial)


@kernel
def run(address, params, table, seen, state, before, strides, offset, goal_var, goal_value,
        goal_tol, act, actf, bitgen, trial, max_steps, alpha, gamma, reward, q, q_next, q_pick,
        out, out_value):
    """One trial from `state` (changed in place to the trial's last state), learning into
    `table` and `seen`; `out` gets the steps, whether the goal was reached, and, where an
    update would be non-finite (`FlatQAgent.run_trial`'s `DivergenceError`), 1 in DIVERGED with
    the effector in ACTION, its value in `out_value` and the state it was applied in in
    `before` (nothing stored, as in Python)."""
    n = table.shape[1]
    out[DIVERGED] = 0
    s = _row(state, strides, offset)
    seen[s] = 1
    for m in range(n):
        q[m] = table[s, m]
    steps = 0
    done = _holds(state, goal_var, goal_value, goal_tol)
    while not done and steps < max_steps:
        a = _select(act, actf, q, q_pick, n, bitgen, trial)
        for i in range(state.shape[0]):
            before[i] = state[i]
        call_step(address, state, a, params)
        steps += 1
        done = _holds(state, goal_var, goal_value, goal_tol)
        s_next = _row(state, strides, offset)
        seen[s_next] = 1
        for m in range(n):  # table[s_next].tolist()
            q_next[m] = table[s_next, m]
        best = q_next[0]
        for m in range(1, n):  # max(q_next)
            if q_next[m] > best:
                best = q_next[m]
        target = reward if done else reward + gamma * best
        value = q[a] + alpha * (target - q[a])
        if not math.isfinite(value):
            out[STEPS], out[DONE], out[DIVERGED], out[ACTION] = steps, done, 1, a
            out_value[0] = value
            return
        table[s, a] = value
        if s_next == s:  # a no-op step: the row just updated is also the next state's
            q_next[a] = value
        for m in range(n):
            q[m] = q_next[m]
        s = s_next
    out[STEPS], out[DONE] = steps, done
