"""`PersistentExecutor._execute` as one numba-compiled loop over flat tables.

This is the persistent control of `control.py`, decision for decision, without a Python call
per decision: the hierarchy is `compiled.Tables` (one row per activity, per operator, per goal
variable), the learners' trees are `approximators.tree_arrays.Trees`, the world is its compiled
`step` (`hierarl.worlds.kernel`), and every random draw is from the run's own
`numpy.random.Generator` (numba draws from its bit generator exactly as numpy does, so the
stream is the Python loop's; `hierarl._bitgen` draws from the generator's own C functions).

The recursion of `_execute` becomes an explicit stack of frames (`compiled.Run`'s `frame`
rows), one per active invocation, each in one of three phases: DECIDE (test the loop
condition, choose and apply an operator, or push the child's frame), POST (the application is
over: reward and Q update), AFTER (progress, exclusions and patience). All of a trial's state
is in arrays, so the loop can stop anywhere and go on later: it returns CHECK after an update
whose leaf is due for its split test (Python runs the split search, then calls again),
DIVERGED where `ActivityLearner.update` would raise, and DONE when the root's frame returns.

Every expression follows its Python original in order and rounding (no `fastmath`); the
docstrings name the Python each function reproduces. Helpers take the few arrays they use,
never a whole tuple (a compiled call counts a reference to every array it is passed).

Compiled by `hierarl._numba.kernel`: cached on disk and recompiled when any module of the
compiled loop changes (numba alone would notice only this function's own changes).
"""

import math

from hierarl._numba import kernel

from hierarl._bitgen import integers, random
from hierarl.approximators._kernels import tree_learn, trees_predict
from hierarl.worlds.kernel import call_step

__all__ = ["run", "begin", "DONE", "CHECK", "DIVERGED",
           "STEPS", "DECISIONS", "FINISHED", "DEPTH", "INVOKED"]

_jit = kernel  # cached, no GIL, no reference counting

# what `_run` returns
DONE, CHECK, DIVERGED = 0, 1, 2
# a frame's phase
DECIDE, POST, AFTER = 0, 1, 2
# slots of `counters`
STEPS, DECISIONS, FINISHED, DEPTH, INVOKED = range(5)
# columns of `caps`
_MAX_STEPS, _MAX_DECISIONS, _ROOT = range(3)
# columns of `act` (one row per activity)
(N_OPS, N_PARAMS, N_GOAL, SLACK, N_OTHER, N_FEATURES, SCALED, EVERY_OPERATOR, EXCLUDE,
 PATIENCE, REWARD, BOUND_TRIALS, DECAY_TRIALS) = range(13)
# columns of `actf`
TOLERANCE, TERMINAL, GAMMA, LIMIT, BOUND, EPSILON, FINAL_EPSILON = range(7)
# columns of `ops` (activity, operator): effector number or -1, child or -1, its tree
EFFECTOR, CHILD, TREE = range(3)
# columns of `binds` (activity, operator, child's parameter): its kind, the parent's slot
KIND, SLOT = range(2)
# a parameter's kind: a number, Maximize, Minimize, the parent's own parameter
NUMBER, MAXIMIZE, MINIMIZE, PARENT = range(4)
# columns of `rules` (activity, goal variable): rule kind, delta's variable or param's slot,
# the goal variable; of `rulef`: const value or delta's k, bounds, the variable's tolerance
RULE, INDEX, GOAL_VAR = range(3)
VALUE, LO, HI, SLACK_TOL = range(4)
# a rule's kind (`compile_goal`'s "const", "delta", "param")
CONST, DELTA, PARAM = range(3)
# columns of `scaling` (activity, feature)
OFFSET, SCALE = range(2)
# columns of a frame's ints (`fi`) and floats (`ff`)
ACT, ROOT_FRAME, FAILS, PHASE, OP, STEPS_BEFORE, TRIED_START, TRIED_COUNT = range(8)
DIST, BEST, OLD, NEW = range(4)


@_jit
def _copy(target, source):
    """`target[:] = source` (a slice assignment between arrays needs reference counting)."""
    for i in range(source.shape[0]):
        target[i] = source[i]


@_jit
def _distance(act, rules, rulef, a, state, goal):
    """`MappedState.distance(state, goal)` of activity `a`."""
    n = act[a, N_GOAL]
    if act[a, SLACK]:  # sum(max(abs(s_i - g_i) - tol_i, 0.0) ...)
        total = 0.0
        for g in range(n):
            term = abs(state[rules[a, g, GOAL_VAR]] - goal[g]) - rulef[a, g, SLACK_TOL]
            total += term if not (0.0 > term) else 0.0
        return total
    if n == 1:
        return abs(state[rules[a, 0, GOAL_VAR]] - goal[0])
    if n == 2:
        return (abs(state[rules[a, 0, GOAL_VAR]] - goal[0])
                + abs(state[rules[a, 1, GOAL_VAR]] - goal[1]))
    total = 0.0
    for g in range(n):
        total += abs(state[rules[a, g, GOAL_VAR]] - goal[g])
    return total


@_jit
def _features(act, rules, other_var, scaling, a, state, goal, x):
    """`MappedState.map(state, goal)` of activity `a`, into `x`."""
    n = 0
    for m in range(act[a, N_OTHER]):
        x[n] = state[other_var[a, m]]
        n += 1
    for g in range(act[a, N_GOAL]):
        d = state[rules[a, g, GOAL_VAR]] - goal[g]
        x[n] = d if d > 0.0 else 0.0
        x[n + 1] = -d if d < 0.0 else 0.0
        n += 2
    if act[a, SCALED]:  # x -= offset; x *= scale
        for m in range(n):
            x[m] = (x[m] - scaling[a, m, OFFSET]) * scaling[a, m, SCALE]


@_jit
def _bind(act, ops, binds, bind_value, a, k, kind, value, out_kind, out_value):
    """`_Op.child_params(params)` of operator `k` of `a`, invoked with (`kind`, `value`)."""
    for p in range(act[ops[a, k, CHILD], N_PARAMS]):
        source = binds[a, k, p, KIND]
        if source == PARENT:
            out_kind[p] = kind[binds[a, k, p, SLOT]]
            out_value[p] = value[binds[a, k, p, SLOT]]
        else:
            out_kind[p] = source
            out_value[p] = bind_value[a, k, p]


@_jit
def _goal(act, rules, rulef, c, state, kind, value, goal):
    """`_Node.goal(state, params)` of activity `c` (`resolve_goal`), into `goal`."""
    for g in range(act[c, N_GOAL]):
        lo, hi = rulef[c, g, LO], rulef[c, g, HI]
        rule = rules[c, g, RULE]
        if rule == CONST:
            goal[g] = rulef[c, g, VALUE]
        elif rule == DELTA:  # min(max(state[i] + k, lo), hi)
            v = state[rules[c, g, INDEX]] + rulef[c, g, VALUE]
            v = lo if lo > v else v
            goal[g] = hi if hi < v else v
        else:  # a Param: a bound's end, or the number clipped
            p = rules[c, g, INDEX]
            if kind[p] == MAXIMIZE:
                goal[g] = hi
            elif kind[p] == MINIMIZE:
                goal[g] = lo
            else:
                v = value[p]
                v = lo if lo > v else v
                goal[g] = hi if hi < v else v


@_jit
def _epsilon_greedy(act, actf, a, q, n, bitgen, trial):
    """`EpsilonGreedy.select(q[:n], rng, trial)` of activity `a`'s learner."""
    best = q[0]
    for m in range(1, n):  # max(q): the first of the largest
        if q[m] > best:
            best = q[m]
    ties = 0
    choice = -1
    for m in range(n):
        if q[m] == best:
            if ties == 0:
                choice = m
            ties += 1
    if ties > 1:  # greedy(q, rng): one of the tied, uniformly
        pick = integers(bitgen, ties)
        for m in range(n):
            if q[m] == best:
                if pick == 0:
                    choice = m
                    break
                pick -= 1
    eps = actf[a, EPSILON]
    if act[a, DECAY_TRIALS] > 0:  # epsilon_at(trial)
        frac = trial / act[a, DECAY_TRIALS]
        frac = 1.0 if 1.0 < frac else frac
        eps = actf[a, EPSILON] + frac * (actf[a, FINAL_EPSILON] - actf[a, EPSILON])
    if n > 1 and random(bitgen) < eps:
        other = integers(bitgen, n - 1)
        return other + (1 if other >= choice else 0)
    return choice


@_jit
def _holds(act, actf, ops, binds, bind_value, rules, rulef, a, k, state, kind, value):
    """`_Node.holds(state, op.child_params(params))` for operator `k` of `a` invoked with
    (`kind`, `value`): `_bind`, `_goal` and `_distance` of the child in one pass, with no
    scratch (the distance's sum in order from 0.0, which is `_distance`'s in every case)."""
    c = ops[a, k, CHILD]
    total = 0.0
    for g in range(act[c, N_GOAL]):
        lo, hi = rulef[c, g, LO], rulef[c, g, HI]
        rule = rules[c, g, RULE]
        if rule == CONST:
            target = rulef[c, g, VALUE]
        elif rule == DELTA:
            v = state[rules[c, g, INDEX]] + rulef[c, g, VALUE]
            v = lo if lo > v else v
            target = hi if hi < v else v
        else:
            p = rules[c, g, INDEX]
            source = binds[a, k, p, KIND]
            if source == PARENT:
                source, v = kind[binds[a, k, p, SLOT]], value[binds[a, k, p, SLOT]]
            else:
                v = bind_value[a, k, p]
            if source == MAXIMIZE:
                target = hi
            elif source == MINIMIZE:
                target = lo
            else:
                v = lo if lo > v else v
                target = hi if hi < v else v
        term = abs(state[rules[c, g, GOAL_VAR]] - target)
        if act[c, SLACK]:
            term -= rulef[c, g, SLACK_TOL]
            term = term if not (0.0 > term) else 0.0
        total += term
    return total <= actf[c, TOLERANCE]


@_jit
def _unsatisfied(act, actf, ops, binds, bind_value, rules, rulef, a, state, kind, value, cand):
    """`QSpec.operators="unsatisfied"`: the effectors of `a` and the sub-activities whose goal
    does not already hold, into `cand`; their number."""
    n = 0
    for k in range(act[a, N_OPS]):
        if ops[a, k, CHILD] >= 0 and _holds(act, actf, ops, binds, bind_value, rules, rulef,
                                            a, k, state, kind, value):
            continue
        cand[n] = k
        n += 1
    return n


@_jit
def _without(cand, n, tried_mask, entry):
    """`_choose`'s exclusions: the candidates not applied at this state yet, or, where that
    leaves none, all of them with the state's exclusions cleared; their number. `cand` is
    written over only where kept, so it is whole again if none is."""
    mask = tried_mask[entry]
    m = 0
    for i in range(n):
        if not (mask >> cand[i]) & 1:
            cand[m] = cand[i]
            m += 1
    if m > 0:
        return m
    tried_mask[entry] = 0  # every candidate was tried here without progress: start over
    return n


@_jit
def _same(rows, e, state):
    """Whether row `e` of `rows` equals `state` (a tuple key's `==`)."""
    for i in range(state.shape[0]):
        if rows[e, i] != state[i]:
            return False
    return True


@_jit
def _find_tried(tried_state, start, count, state):
    """The entry of a frame's exclusions for `state` (`tried.get(state)`), or -1."""
    for e in range(start, start + count):
        if _same(tried_state, e, state):
            return e
    return -1


@_jit
def _past_bound(actf, bound_trials, past, out_value, a, old, target, trial):
    """`ActivityLearner._out_of_bounds`: True (the value in `out_value`) where it raises
    `DivergenceError`; else this trial counts toward `q_bound_trials`."""
    bound, limit = actf[a, BOUND], actf[a, LIMIT]
    value = old if (-bound <= target and target <= bound) else target
    if not (-limit <= target and target <= limit and -limit <= old and old <= limit):
        out_value[0] = old if (-limit <= target and target <= limit) else target
        return True
    last, run = past[a, 0], past[a, 1]
    if trial != last:
        run = run + 1 if trial == last + 1 else 1
        past[a, 0] = trial
        past[a, 1] = run
        if run >= bound_trials:
            out_value[0] = value
            return True
    return False


@_jit
def _enter(act, rules, rulef, invocations, order, counters, fi, ff, goal, state, a, root):
    """`_execute`'s start: push a frame for `a` (its goal and parameters already in the new
    frame's rows), count the invocation, measure the distance."""
    f = counters[DEPTH]
    counters[DEPTH] = f + 1
    if invocations[a] == 0:
        order[counters[INVOKED]] = a
        counters[INVOKED] += 1
    invocations[a] += 1
    fi[f, ACT] = a
    fi[f, ROOT_FRAME] = root
    fi[f, FAILS] = 0
    fi[f, PHASE] = DECIDE
    fi[f, TRIED_START] = 0 if f == 0 else fi[f - 1, TRIED_START] + fi[f - 1, TRIED_COUNT]
    fi[f, TRIED_COUNT] = 0
    dist = _distance(act, rules, rulef, a, state, goal[f])
    ff[f, DIST] = dist
    ff[f, BEST] = dist


@_jit
def run(step, world_params, t, trees, r, bitgen, trial):
    """Run the trial in `r` until it ends (DONE), a split check is due (CHECK: tree and leaf
    in `r.out`), or a learner diverges (DIVERGED: activity and operator in `r.out`, the value
    in `r.out_value`); call again after CHECK to go on. `step` is the address of the world's
    transition (`hierarl.worlds.kernel`), `bitgen` the run's generator (`hierarl._bitgen`)."""
    caps, act, actf, ops = t.caps, t.act, t.actf, t.ops
    binds, bind_value, rules, rulef = t.binds, t.bind_value, t.rules, t.rulef
    other_var, scaling = t.other_var, t.scaling
    tree, learning_rate, node, split = trees.tree, trees.learning_rate, trees.node, trees.split
    leaf, intercept, coef = trees.leaf, trees.intercept, trees.coef
    buf_x, buf_y, buf_t = trees.buf_x, trees.buf_y, trees.buf_t
    state, counters, fi, ff = r.state, r.counters, r.fi, r.ff
    goals, kinds, values, xs = r.goal, r.param_kind, r.param_value, r.x
    state_before, tried_state, tried_mask = r.state_before, r.tried_state, r.tried_mask
    q, q_sub, cand, partials = r.q, r.q_sub, r.cand, r.partials
    root_a, root_goal = caps[_ROOT], r.root_goal
    max_steps, max_decisions = caps[_MAX_STEPS], caps[_MAX_DECISIONS]
    while counters[DEPTH] > 0:
        f = counters[DEPTH] - 1
        a = fi[f, ACT]
        goal = goals[f]
        phase = fi[f, PHASE]
        if phase == DECIDE:
            if not (ff[f, DIST] > actf[a, TOLERANCE] and counters[FINISHED] == 0
                    and counters[STEPS] < max_steps and counters[DECISIONS] < max_decisions):
                counters[DEPTH] = f  # return
                continue
            x = xs[f]
            _features(act, rules, other_var, scaling, a, state, goal, x)
            n_ops = act[a, N_OPS]
            trees_predict(tree, node, split, leaf, intercept, coef, ops[a, :, TREE], n_ops, x,
                          q, partials)
            entry = -1  # `tried.get(state) if tried else None`
            if act[a, EXCLUDE] and fi[f, TRIED_COUNT] > 0:
                entry = _find_tried(tried_state, fi[f, TRIED_START], fi[f, TRIED_COUNT], state)
            excluded = entry >= 0 and tried_mask[entry] != 0
            if act[a, EVERY_OPERATOR] and not excluded:
                i = _epsilon_greedy(act, actf, a, q, n_ops, bitgen, trial)
            else:  # `_choose`
                if act[a, EVERY_OPERATOR]:
                    for k in range(n_ops):
                        cand[k] = k
                    n = n_ops
                else:
                    n = _unsatisfied(act, actf, ops, binds, bind_value, rules, rulef, a, state,
                                     kinds[f], values[f], cand)
                if n == 0:
                    i = -1
                else:
                    if excluded:
                        n = _without(cand, n, tried_mask, entry)
                    if n == n_ops:
                        i = _epsilon_greedy(act, actf, a, q, n_ops, bitgen, trial)
                    else:
                        for m in range(n):
                            q_sub[m] = q[cand[m]]
                        i = cand[_epsilon_greedy(act, actf, a, q_sub, n, bitgen, trial)]
            if i < 0:
                counters[DEPTH] = f  # no candidate: return
                continue
            fi[f, OP] = i
            ff[f, OLD] = q[i]
            counters[DECISIONS] += 1
            fi[f, STEPS_BEFORE] = counters[STEPS]
            _copy(state_before[f], state)
            fi[f, PHASE] = POST
            e = ops[a, i, EFFECTOR]
            if e >= 0:  # a primitive step; the trial ends as soon as the root goal holds
                call_step(step, state, e, world_params)
                counters[STEPS] += 1
                if _distance(act, rules, rulef, root_a, state, root_goal) <= actf[root_a, TOLERANCE]:
                    counters[FINISHED] = 1
            else:  # the child's frame, its parameters and goal resolved here
                child = ops[a, i, CHILD]
                _bind(act, ops, binds, bind_value, a, i, kinds[f], values[f], kinds[f + 1],
                      values[f + 1])
                _goal(act, rules, rulef, child, state, kinds[f + 1], values[f + 1], goals[f + 1])
                _enter(act, rules, rulef, r.invocations, r.order, counters, fi, ff, goals,
                       state, child, 0)
            continue
        if phase == POST:  # reward, target and update (`ActivityLearner.update`)
            steps = counters[STEPS] - fi[f, STEPS_BEFORE]
            new = _distance(act, rules, rulef, a, state, goal)
            reached = new <= actf[a, TOLERANCE]
            if act[a, REWARD] == 0:
                reward = ff[f, DIST] - new  # distance reduction
            else:
                reward = -float(steps)  # step cost
            if reached:
                target = reward + actf[a, TERMINAL]
            elif actf[a, GAMMA] > 0.0:  # reward + gamma ** max(steps, 1) * max(Q(x_next))
                _features(act, rules, other_var, scaling, a, state, goal, r.x_next)
                trees_predict(tree, node, split, leaf, intercept, coef, ops[a, :, TREE],
                              act[a, N_OPS], r.x_next, q_sub, partials)
                best = q_sub[0]
                for k in range(1, act[a, N_OPS]):
                    if q_sub[k] > best:
                        best = q_sub[k]
                target = reward + math.pow(actf[a, GAMMA], float(max(steps, 1))) * best
            else:
                target = reward
            old, bound, i = ff[f, OLD], actf[a, BOUND], fi[f, OP]
            if not (-bound <= target and target <= bound and -bound <= old and old <= bound):
                if _past_bound(actf, act[a, BOUND_TRIALS], r.past, r.out_value, a, old,
                               target, trial):
                    r.out[0] = a
                    r.out[1] = i
                    return DIVERGED
            ff[f, NEW] = new
            fi[f, PHASE] = AFTER
            j = ops[a, i, TREE]
            due = tree_learn(tree, learning_rate, node, split, leaf, intercept, coef, buf_x,
                             buf_y, buf_t, j, xs[f], target, partials)
            if due >= 0:
                r.out[0] = j
                r.out[1] = due
                return CHECK
            continue
        # AFTER: progress resets patience and exclusions; else a failure counts
        new = ff[f, NEW]
        ff[f, DIST] = new
        fi[f, PHASE] = DECIDE
        if new < ff[f, BEST]:
            ff[f, BEST] = new
            fi[f, FAILS] = 0
            fi[f, TRIED_COUNT] = 0
            continue
        if act[a, EXCLUDE]:  # tried.setdefault(state_before, set()).add(op)
            start, count = fi[f, TRIED_START], fi[f, TRIED_COUNT]
            e = _find_tried(tried_state, start, count, state_before[f])
            if e < 0:
                e = start + count
                _copy(tried_state[e], state_before[f])
                tried_mask[e] = 0
                fi[f, TRIED_COUNT] = count + 1
            tried_mask[e] |= 1 << fi[f, OP]
        if not fi[f, ROOT_FRAME]:
            fi[f, FAILS] += 1
            if fi[f, FAILS] >= act[a, PATIENCE]:
                counters[DEPTH] = f
    return DONE


@_jit
def begin(t, r):
    """`run_trial`'s start: the root's goal at the start state, and the root's frame unless
    the goal already holds (then the trial is over at once)."""
    act, rules, rulef = t.act, t.rules, t.rulef
    counters, root_goal = r.counters, r.root_goal
    counters[:] = 0
    r.invocations[:] = 0
    root_a = t.caps[_ROOT]
    r.param_kind[0, :] = 0
    r.param_value[0, :] = 0.0
    _goal(act, rules, rulef, root_a, r.state, r.param_kind[0], r.param_value[0], root_goal)
    if _distance(act, rules, rulef, root_a, r.state, root_goal) <= t.actf[root_a, TOLERANCE]:
        counters[FINISHED] = 1
        return
    _copy(r.goal[0], root_goal)
    _enter(act, rules, rulef, r.invocations, r.order, counters, r.fi, r.ff, r.goal, r.state,
           root_a, 1)
