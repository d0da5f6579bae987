"""Conformance checks for worlds and agent factories, after scikit-learn's `check_estimator`.

`check_world(world)` and `check_agent_factory(factory, world)` hold every world and every
method to the contracts the rest of hierarl relies on, so that a new world or agent (a
third-party domain's included) is tested by the same suite as the built-in ones; the test suite
runs them over every registered domain and agent kind (`tests/test_conformance.py`). Each
check raises `AssertionError` naming the world or agent and what broke.

World contract: a seeded `reset` draws the same start; the same effectors from the same state
lead to the same states; `model` predicts `step`, and so does a compiled transition
(`World.kernel`) where the world offers one; the oracle agrees with breadth-first search
where the world is discrete and small; a pickled world steps as the original does; bad input
is a `WorldError`. Agent contract: `supports` answers None or a reason, and a refused world is a
`SpecError` before any trial; the same seed gives the same records; a run pickled after a
trial continues to the same records; `retarget` keeps its agent running on the new task; bad
arguments are `SpecError`s.
"""

from __future__ import annotations

import copy
import pickle
from typing import TYPE_CHECKING, Sequence

import numpy as np

from hierarl.errors import SpecError, WorldError

if TYPE_CHECKING:
    from hierarl.agent import AgentFactory
    from hierarl.worlds.base import World

__all__ = ["check_world", "check_agent_factory"]

_BFS_LIMIT = 60_000
"""Largest state space (product of the variables' value counts) whose oracle is compared
with breadth-first search; larger ones are checked on fewer states, or not at all."""


def _states(world: "World", seed: int, n: int) -> list[tuple]:
    """`n` states a seeded walk of random effectors visits from seeded starts."""
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(n):
        state = world.reset(rng)
        for _ in range(int(rng.integers(0, 6))):
            state = world.step(int(rng.integers(len(world.effectors))))
        states.append(state)
    return states


def _size(world: "World") -> float:
    if not all(v.discrete for v in world.space):
        return float("inf")
    return float(np.prod([v.high - v.low + 1 for v in world.space]))


def check_world(world: "World", *, seed: int = 0, n_states: int = 12) -> None:
    """Check `world` against the world contract (see the module docstring)."""
    who = f"{world.name} ({world!r})"
    names = [e.name for e in world.effectors]
    assert len(set(names)) == len(names), f"{who}: effector names repeat: {names}"
    assert [e.index for e in world.effectors] == list(range(len(names))), \
        f"{who}: effector indices are not 0..{len(names) - 1}"

    # determinism: a seeded reset, then the same effectors, give the same states
    a, b = copy.deepcopy(world), copy.deepcopy(world)
    starts = (a.reset(np.random.default_rng(seed)), b.reset(np.random.default_rng(seed)))
    assert starts[0] == starts[1], f"{who}: reset under one seed drew {starts[0]} and {starts[1]}"
    world.space.validate(starts[0])
    pushes = np.random.default_rng(seed + 1).integers(len(names), size=20)
    for e in pushes:
        sa, sb = a.step(int(e)), b.step(int(e))
        assert sa == sb, f"{who}: {names[e]} led one copy to {sa}, the other to {sb}"
        world.space.validate(sa)

    # the model predicts the step from states a seeded walk visits, where the state vector is
    # the whole state; a world with hidden state refuses to predict with a WorldError
    if world.fully_observed:
        for state in _states(copy.deepcopy(world), seed, n_states):
            for e in range(len(names)):
                probe = copy.deepcopy(world)
                probe.set_state(state)
                predicted, stepped = probe.model(state, e), probe.step(e)
                assert predicted == stepped, \
                    f"{who}: model({state}, {names[e]}) = {predicted} but step gives {stepped}"
    else:
        try:
            a.model(a.state, 0)
        except WorldError:
            pass
        else:
            raise AssertionError(f"{who}: declares hidden state (fully_observed = False) but "
                                 f"its model predicts from an observation")

    # a compiled transition (`World.kernel`, for the compiled decision loop) steps as `step`
    kernel = world.kernel()
    if kernel is not None:
        for state in _states(copy.deepcopy(world), seed + 3, n_states):
            for e in range(len(names)):
                probe = copy.deepcopy(world)
                probe.set_state(state)
                compiled, stepped = kernel.apply(state, e), probe.step(e)
                assert compiled == stepped, \
                    f"{who}: its kernel steps {state} under {names[e]} to {compiled}, " \
                    f"step to {stepped}"

    # the oracle against breadth-first search, where the world is discrete and small
    goal = world.default_goal
    if goal is not None and all(n in world.space for n in goal) and _size(world) <= _BFS_LIMIT:
        probe = copy.deepcopy(world)
        for state in _states(copy.deepcopy(world), seed + 2, max(3, n_states // 3)):
            oracle, bfs = probe.min_steps(state, goal), probe.bfs_min_steps(state, goal)
            assert oracle == bfs, f"{who}: min_steps({state}) = {oracle}, BFS finds {bfs}"
            assert (oracle == 0) == probe.goal_holds(state, goal), \
                f"{who}: min_steps({state}) = {oracle} but goal_holds says otherwise"

    # a pickled world steps as the original does
    world.reset(np.random.default_rng(seed))
    copied = pickle.loads(pickle.dumps(world))
    assert repr(copied) == repr(world), f"{who}: unpickled as {copied!r}"
    for e in pushes[:5]:
        assert world.step(int(e)) == copied.step(int(e)), f"{who}: an unpickled copy diverges"

    # bad input is a WorldError
    for bad in ("no such effector", len(names), -1):
        try:
            world.effector(bad)
        except WorldError:
            continue
        raise AssertionError(f"{who}: effector({bad!r}) was not refused with a WorldError")
    for bad in (tuple(world.space.low)[:-1], tuple(np.asarray(world.space.high) + 1)):
        try:
            world.set_state(bad)
        except WorldError:
            continue
        raise AssertionError(f"{who}: set_state({bad}) was not refused with a WorldError")


def _records(factory: "AgentFactory", world: "World", trials: int, seed: int,
             max_steps: int) -> tuple[list[dict], object]:
    from hierarl.experiments.trials import TrialRun

    run = TrialRun(copy.deepcopy(world), factory, trials, seed, max_steps=max_steps)
    while not run.done:
        run.step()
    return _comparable(run.records), run


def _comparable(records: Sequence[dict]) -> list[dict]:
    """Records without what measures time, which no seed fixes."""
    def clean(value: object) -> object:
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items() if "seconds" not in k}
        return value
    return [clean(r) for r in records]


def check_agent_factory(factory: "AgentFactory", world: "World", *, trials: int = 3,
                        max_steps: int = 60, seed: int = 0) -> str | None:
    """Check `factory` on `world` against the agent contract (see the module docstring).

    Returns None when the factory supports the world and passed, or the reason it gave for
    not supporting it (after checking that a run is then refused with that reason)."""
    from hierarl.agent import AgentFactory
    from hierarl.experiments.trials import TrialRun

    who = f"agent {getattr(factory, 'name', factory)!r} on {world.name}"
    assert isinstance(factory, AgentFactory), f"{who}: not an AgentFactory"
    assert isinstance(factory.name, str) and factory.name, f"{who}: name is not a string"
    reason = factory.supports(world)
    assert reason is None or (isinstance(reason, str) and reason), \
        f"{who}: supports() answered {reason!r}, neither None nor a reason"
    if reason is not None:
        try:
            TrialRun(copy.deepcopy(world), factory, 1, seed, max_steps=max_steps)
        except SpecError as exc:
            assert reason in str(exc), f"{who}: refused with {exc}, not its reason {reason!r}"
            return reason
        raise AssertionError(f"{who}: supports() refused ({reason}) but a run was built")

    # the same seed, the same records
    first, run = _records(factory, world, trials, seed, max_steps)
    again, _ = _records(factory, world, trials, seed, max_steps)
    assert first == again, f"{who}: two runs under seed {seed} recorded different trials"
    assert isinstance(factory.describe(run.agent), dict) and "agent" in run.config, \
        f"{who}: describe() does not describe the agent for the run's config"

    # a run pickled after one trial continues to the same records
    resumed = TrialRun(copy.deepcopy(world), factory, trials, seed, max_steps=max_steps)
    resumed.step()
    resumed = pickle.loads(pickle.dumps(resumed))
    while not resumed.done:
        resumed.step()
    assert _comparable(resumed.records) == first, \
        f"{who}: a run resumed from a pickle after trial 0 recorded different trials"

    # retarget: the agent keeps running on the new task, and says what it kept
    kept = run.retarget(copy.deepcopy(world))
    assert isinstance(kept, list) and all(isinstance(k, str) for k in kept), \
        f"{who}: retarget returned {kept!r}, not a list of names"
    start = run.world.reset(np.random.default_rng(seed))
    goal = run.agent.root_goal(start)
    assert isinstance(goal, dict) and goal, f"{who}: root_goal after retarget is {goal!r}"
    run.trials += 1
    record = run.step()
    assert record["goal"] == {k: float(v) for k, v in goal.items()}, \
        f"{who}: after retarget the trial pursued {record['goal']}, root_goal says {goal}"

    # bad arguments are SpecErrors
    for bad in ({"trials": 0}, {"max_steps": 0}):
        try:
            kwargs = {"trials": 1, "max_steps": max_steps, **bad}
            TrialRun(copy.deepcopy(world), factory, kwargs.pop("trials"), seed, **kwargs)
        except SpecError:
            continue
        raise AssertionError(f"{who}: TrialRun with {bad} was not refused with a SpecError")
    return None
