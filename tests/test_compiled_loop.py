"""The compiled decision loop (`hierarl.activities.compiled`): the same records as the Python
loop, the same Q functions after them, resumable, and the Python loop wherever it cannot run.

The loop's pieces are checked against the Python they replace, bit for bit: `math.fsum` of
products, the generator's draws, the gripper's transition, the trees' predictions and updates
(split checks included). Skipped where numba is not installed."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

numba = pytest.importorskip("numba")

import hierarl as hr  # noqa: E402
from hierarl import (EpsilonGreedy, GripperBlock, Hierarchy, PersistentExecutor, QSpec,  # noqa: E402
                     Softmax, StepwiseExecutor)
from hierarl.activities import HierarchicalQ  # noqa: E402
from hierarl._bitgen import addresses, integers, random  # noqa: E402
from hierarl.approximators import ObliqueLinearTree  # noqa: E402
from hierarl.approximators._kernels import (fsum_products, tree_learn,  # noqa: E402
                                            trees_predict)
from hierarl.approximators.tree_arrays import TreeArrays  # noqa: E402
from hierarl.worlds.kernel import STEP_SIGNATURE, call_step  # noqa: E402
from hierarl.errors import DivergenceError, SpecError  # noqa: E402
from hierarl.examples import obtain  # noqa: E402
from hierarl.experiments import TrialRun  # noqa: E402


def _records(spec, loop, trials, seed=0, world=None, **kw):
    world = world or GripperBlock()
    result = hr.run_trials(world, obtain(world), trials=trials, seed=seed, spec=spec,
                           loop=loop, **kw)
    return [{k: v for k, v in r.items() if k != "wall_seconds"} for r in result.records], result


def _q_state(executor) -> list:
    """Every tree's structure and numbers, for comparing what two runs learned."""
    out = []
    for node in executor.nodes.values():
        for tree in node.learner.approximators:
            stack = [tree._root]
            while stack:
                n = stack.pop()
                if n.normal is not None:
                    out.append(("split", n.normal.tolist(), n.offset))
                    stack += [n.right, n.left]
                else:
                    out.append(("leaf", n.coef.tolist(), n.intercept, n.size, n.pos,
                                n.countdown, n.buf_x[:n.size].tolist(),
                                n.buf_y[:n.size].tolist(), n.buf_t[:n.size].tolist()))
            out.append(("clock", tree._clock))
        out.append(("past", node.learner._past))
    return out


PRESETS = {"faithful": QSpec.utgoff_cohen_1998, "default": QSpec}


# ------------------------------------------------------------------ identical records


@pytest.mark.parametrize("preset", sorted(PRESETS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_compiled_loop_gives_the_python_loops_records(preset, seed):
    """The acceptance test: faithful and default configurations, three seeds, 300 trials
    each (thousands of split checks, some splits, every exploration draw) -- the same
    records, and the same trees and generator state after them."""
    spec = PRESETS[preset]()
    fast, fast_run = _records(spec, "compiled", 300, seed)
    slow, slow_run = _records(spec, "python", 300, seed)
    assert fast == slow
    assert fast_run.agent.loop_in_use() == ("compiled", None)
    assert _q_state(fast_run.agent) == _q_state(slow_run.agent)
    assert (fast_run.agent.rng.bit_generator.state == slow_run.agent.rng.bit_generator.state)
    assert any(t.n_leaves_ > 1 for n in fast_run.agent.nodes.values()
               for t in n.learner.approximators) or preset == "default"


@pytest.mark.parametrize("spec", [
    QSpec.paper_as_run(),
    QSpec.fast(),
    QSpec(gamma=0.9),
    QSpec(reward="step-cost", terminal_reward=2.0, patience=2),
    QSpec(state="mapped", operators="all", no_progress="exclude",
          exploration=EpsilonGreedy(0.1, final_epsilon=0.01, decay_trials=40)),
], ids=["paper-as-run", "fast", "gamma", "step-cost", "exclude-all"])
def test_every_supported_spec_field_gives_the_python_records(spec):
    fast, _ = _records(spec, "compiled", 120, seed=4)
    slow, _ = _records(spec, "python", 120, seed=4)
    assert fast == slow


def test_a_solid_narrow_block_gives_the_python_records():
    world = lambda: GripperBlock(block_width=2, solid=True)  # noqa: E731
    fast, _ = _records(QSpec(), "compiled", 80, seed=3, world=world())
    slow, _ = _records(QSpec(), "python", 80, seed=3, world=world())
    assert fast == slow


def test_divergence_is_the_same_error_at_the_same_trial():
    """A Q limit the rewards pass at once, and a q_bound passed in consecutive trials."""
    for spec in (QSpec(q_limit=3.0), QSpec(q_bound=2.0, q_bound_trials=3)):
        errors = []
        for loop in ("compiled", "python"):
            with pytest.raises(DivergenceError) as info:
                _records(spec, loop, 50)
            errors.append(str(info.value))
        assert errors[0] == errors[1]


def test_a_resumed_compiled_run_continues_as_the_uninterrupted_one(tmp_path):
    """A checkpoint pickles the Python trees (the compiled tables are rebuilt after the
    load): resumed, compiled or not, the run gives the uninterrupted run's records."""
    spec = QSpec.utgoff_cohen_1998()

    def make():
        world = GripperBlock()
        return TrialRun(world, HierarchicalQ(obtain(world), spec), trials=120, seed=5)

    whole = make()
    whole.run()
    part = make()
    for _ in range(70):
        part.step()
    part.save(tmp_path / "run.ckpt")
    assert pickle.loads(pickle.dumps(part.agent))._compiled is None
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_seconds"} for r in rs]  # noqa
    for loop in ("compiled", "python"):
        resumed = TrialRun.load(tmp_path / "run.ckpt")
        resumed.agent.loop = loop
        resumed.run()
        assert strip(resumed.records) == strip(whole.records)


def test_switching_loops_between_trials_changes_nothing():
    """Python trials in between (which invalidate the compiled tables) and compiled ones
    again: the learners stay one and the same."""
    world = GripperBlock()
    spec = QSpec.utgoff_cohen_1998()
    mixed = PersistentExecutor(Hierarchy(obtain(world), world), spec, np.random.default_rng(8))
    pure = PersistentExecutor(Hierarchy(obtain(world), world), spec, np.random.default_rng(8),
                              loop="python")
    starts = np.random.default_rng(1)
    for trial in range(60):
        mixed.loop = "python" if trial % 7 in (3, 4) else "compiled"
        start = world.reset(starts)
        a, b = mixed.run_trial(start, trial), pure.run_trial(start, trial)
        assert (a.steps, a.decisions, a.success, a.invocations) == (
            b.steps, b.decisions, b.success, b.invocations)
    assert _q_state(mixed) == _q_state(pure)


# ------------------------------------------------------------------------- fallback


@pytest.mark.parametrize("spec, obstructed, reason", [
    (QSpec(exploration=Softmax(0.1)), False, "EpsilonGreedy"),
    (QSpec(reward=lambda before, after, steps: before - after), False, "reward"),
    (QSpec(approximator=hr.LinearLMS), False, "ObliqueLinearTree"),
    (QSpec(), True, "World.kernel"),
], ids=["softmax", "callable-reward", "linear-lms", "world-without-kernel"])
def test_an_unsupported_configuration_runs_in_python_or_is_refused(spec, obstructed, reason):
    from hierarl.domains.gripper.obstructed import ObstructedGripper

    world = ObstructedGripper() if obstructed else GripperBlock()
    make = lambda loop: PersistentExecutor(Hierarchy(obtain(world), world), spec,  # noqa
                                           np.random.default_rng(0), loop=loop)
    auto = make("auto")
    used, why = auto.loop_in_use()
    assert used == "python" and reason in why
    with pytest.raises(SpecError, match="loop='compiled'"):
        make("compiled")
    fast, _ = _records(spec, "auto", 8, world=world)
    slow, _ = _records(spec, "python", 8, world=world)
    assert fast == slow


def test_without_numba_auto_is_python_and_compiled_is_refused(monkeypatch):
    from hierarl import _numba

    monkeypatch.setattr(_numba, "numba_missing", lambda: "numba is not available (test)")
    monkeypatch.setattr("hierarl.activities.compiled.numba_missing", _numba.numba_missing)
    world = GripperBlock()
    auto = PersistentExecutor(Hierarchy(obtain(world), world), QSpec(),
                              np.random.default_rng(0))
    assert auto.loop_in_use() == ("python", "numba is not available (test)")
    with pytest.raises(SpecError, match="numba is not available"):
        PersistentExecutor(Hierarchy(obtain(world), world), QSpec(), np.random.default_rng(0),
                           loop="compiled")


def test_the_stepwise_executor_and_a_bad_loop_name_are_refused():
    world = GripperBlock()
    with pytest.raises(SpecError, match="persistent control only"):
        StepwiseExecutor(Hierarchy(obtain(world), world), QSpec(), np.random.default_rng(0),
                         loop="compiled")
    with pytest.raises(SpecError, match="persistent"):
        HierarchicalQ(obtain, control="stepwise", loop="compiled")
    with pytest.raises(SpecError, match="valid values"):
        HierarchicalQ(obtain, loop="numba")
    assert StepwiseExecutor(Hierarchy(obtain(world), world), QSpec(),
                            np.random.default_rng(0)).loop == "auto"


def test_the_loop_is_no_part_of_a_runs_config():
    """Identical records, so the same run (its id is its config and seed) whichever loop;
    and `run_trials` takes `loop` for a hierarchy only."""
    configs = []
    for loop in ("auto", "python", "compiled"):
        world = GripperBlock()
        run = TrialRun(world, HierarchicalQ(obtain, QSpec(), loop=loop), trials=3, seed=1)
        configs.append(run.config)
    assert configs[0] == configs[1] == configs[2]
    with pytest.raises(SpecError, match="loop="):
        hr.run_trials(GripperBlock(), hr.FlatQ(), trials=1, loop="python")


def test_a_replaced_learner_is_noticed():
    """adopt_learners swaps the learners: the next compiled trial uses the new ones."""
    world = GripperBlock()
    spec = QSpec.utgoff_cohen_1998()
    trained, _ = _records(spec, "compiled", 40)
    _, run = _records(spec, "compiled", 40)
    fresh = PersistentExecutor(Hierarchy(obtain(world), world), spec, np.random.default_rng(3))
    fresh.run_trial(world.reset(np.random.default_rng(0)), 0)
    assert fresh.adopt_learners(run.agent)
    start = world.reset(np.random.default_rng(1))
    twin = pickle.loads(pickle.dumps(fresh))
    twin.loop = "python"
    a, b = fresh.run_trial(start, 40), twin.run_trial(start, 40)
    assert (a.steps, a.decisions, a.invocations) == (b.steps, b.decisions, b.invocations)


# ------------------------------------------------------------------------- the pieces


_floats = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=400, deadline=None)
@given(st.lists(st.tuples(_floats, _floats), min_size=1, max_size=12))
def test_fsum_products_is_math_fsum_bit_for_bit(pairs):
    a = np.array([p[0] for p in pairs])
    b = np.array([p[1] for p in pairs])
    try:
        with np.errstate(over="ignore"):
            expected = math.fsum((a * b).tolist())
    except (OverflowError, ValueError):
        expected = math.nan  # documented: where Python raises, the kernel returns nan
    got = fsum_products(a, 0, b, len(pairs), np.zeros(64))
    assert (got == expected and math.copysign(1, got) == math.copysign(1, expected)) or (
        math.isnan(got) and math.isnan(expected))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(-8, 8), min_size=2, max_size=9), st.integers(-60, 60),
       st.integers(0, 8))
def test_fsum_products_settles_ties_and_cancellations_as_fsum(mantissas, scale, cancel):
    """Small integers times powers of two: exact ties and total cancellation, where the
    fast path must hand over to Shewchuk's algorithm."""
    a = np.array(mantissas, float) * 2.0 ** scale
    a[-1] -= a[:cancel].sum() if cancel < len(a) else 0.0
    b = np.ldexp(1.0, np.arange(len(a)) % 3 - 1)
    expected = math.fsum((a * b).tolist())
    got = fsum_products(a, 0, b, len(a), np.zeros(64))
    assert got == expected and math.copysign(1, got) == math.copysign(1, expected)


@numba.njit
def _draw_all(bitgen, ns, out):
    for i in range(ns.shape[0]):
        out[i] = random(bitgen) if ns[i] == 0 else integers(bitgen, ns[i])


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32), st.lists(st.one_of(st.just(0), st.integers(1, 70),
                                                 st.integers(1, 2**32)), max_size=60))
def test_compiled_draws_are_the_generators_draws(seed, ns):
    """random() (n = 0 here) and integers(n), mixed: the same values and the same state
    after, so the compiled loop's stream is the Python loop's."""
    compiled, reference = np.random.default_rng(seed), np.random.default_rng(seed)
    out = np.zeros(len(ns))
    _draw_all(addresses(compiled), np.array(ns, np.int64), out)
    expected = [reference.random() if n == 0 else float(reference.integers(n)) for n in ns]
    assert out.tolist() == expected
    assert compiled.bit_generator.state == reference.bit_generator.state


@numba.njit
def _step_all(address, states, effectors, params):
    for i in range(states.shape[0]):
        call_step(address, states[i], effectors[i], params)


@pytest.mark.parametrize("width, solid", [(4, False), (4, True), (2, True), (0, False)])
def test_the_gripper_kernel_is_its_transition_on_every_state(width, solid):
    world = GripperBlock(block_width=width, solid=solid)
    states = np.array([(a, g, h, d, z if g > 0 else 0) for a in range(11) for g in (-1, 1)
                       for h in range(21) for d in range(26) for z in (h,)], float)
    effectors = np.arange(states.shape[0] * 6, dtype=np.int64) % 6
    states = np.repeat(states, 6, axis=0)
    expected = [world._transition(tuple(int(v) for v in s), int(e))
                for s, e in zip(states.tolist(), effectors.tolist())]
    kernel = world.kernel()
    _step_all(kernel.address, states, effectors, kernel.params)
    assert [kernel.state(s) for s in states] == expected


@numba.cfunc(STEP_SIGNATURE)
def _stuck(state, effector, params):
    """A broken transition: nothing ever moves."""


def test_check_world_catches_a_kernel_that_is_not_the_transition(monkeypatch):
    from hierarl.checks import check_world
    from hierarl.worlds.kernel import WorldKernel

    world = GripperBlock()
    check_world(world)
    wrong = WorldKernel(_stuck, world.kernel().params)
    monkeypatch.setattr(GripperBlock, "kernel", lambda self: wrong)
    with pytest.raises(AssertionError, match="its kernel steps"):
        check_world(world)


def test_variants_that_change_the_transition_have_no_kernel():
    from hierarl.domains.gripper.fetch import FetchGripper
    from hierarl.domains.gripper.obstructed import ObstructedGripper

    assert GripperBlock().kernel() is not None
    assert ObstructedGripper().kernel() is None and FetchGripper().kernel() is None


@numba.njit
def _learn_stream(t, j, xs, ys, partials, due):
    """Learn (xs, ys) in tree `j` until a split check is due; the samples used."""
    for i in range(xs.shape[0]):
        leaf = tree_learn(t.tree, t.learning_rate, t.node, t.split, t.leaf, t.intercept,
                          t.coef, t.buf_x, t.buf_y, t.buf_t, j, xs[i], ys[i], partials)
        if leaf >= 0:
            due[0] = leaf
            return i + 1
    due[0] = -1
    return xs.shape[0]


@numba.njit
def _predict_all(t, js, xs, q, partials):
    for i in range(xs.shape[0]):
        trees_predict(t.tree, t.node, t.split, t.leaf, t.intercept, t.coef, js, js.shape[0],
                      xs[i], q[i], partials)


@pytest.mark.parametrize("seed", [0, 1])
def test_tree_arrays_learn_split_and_predict_as_the_trees(seed):
    """Two sets of trees fed one stream with an oblique kink (so they split): one by
    `learn_one`, one by the kernels with the Python split check at every due leaf. The same
    trees after, and the same predictions everywhere."""
    rng = np.random.default_rng(seed)
    xs = rng.uniform(-1, 1, (3000, 4))
    ys = np.abs(xs @ np.array([1.0, -2.0, 0.5, 0.0])) + (xs[:, 3] > 0.2) * 3.0
    make = lambda: [ObliqueLinearTree(learning_rate=0.5, n_features=4,  # noqa: E731
                                      check_every=50, min_samples_split=50, buffer_size=100)
                    for _ in range(3)]
    python, compiled = make(), make()
    arrays = TreeArrays(compiled)
    partials, due = np.zeros(64), np.zeros(1, np.int64)
    for j in range(3):
        for x, y in zip(xs[j::3], ys[j::3]):
            python[j].learn_one(x, y)
        done, stream = 0, (np.ascontiguousarray(xs[j::3]), np.ascontiguousarray(ys[j::3]))
        while done < stream[0].shape[0]:
            done += _learn_stream(arrays.arrays, j, stream[0][done:], stream[1][done:],
                                  partials, due)
            if due[0] >= 0:
                arrays.check(j, int(due[0]))
    arrays.save_dirty()
    assert any(t.n_leaves_ > 1 for t in python)
    for p, c in zip(python, compiled):
        assert [(n.tolist(), o) for n, o in p.splits_] == [(n.tolist(), o) for n, o in c.splits_]
    probe = rng.uniform(-1.5, 1.5, (500, 4))
    q = np.zeros((500, 3))
    _predict_all(arrays.arrays, np.arange(3), probe, q, partials)
    expected = [[t.predict_one(x) for t in python] for x in probe]
    assert q.tolist() == expected
    assert [[t.predict_one(x) for t in compiled] for x in probe] == expected
