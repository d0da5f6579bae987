"""The compiled trial loop of `FlatQAgent` (`hierarl.activities._flat_kernel`): the Python
loop's records, table and visited states, bit for bit; the same divergence from a poisoned
table; resumable; and the Python loop wherever it cannot run. Skipped where numba is not
installed."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

pytest.importorskip("numba")

from hierarl import DivergenceError, FlatQ, GripperBlock  # noqa: E402
from hierarl.activities import EpsilonGreedy, Softmax  # noqa: E402
from hierarl.domains.gripper.obstructed import ObstructedGripper  # noqa: E402
from hierarl.experiments.trials import TrialRun  # noqa: E402
from hierarl.shaping.rewards import CostReward  # noqa: E402


def _run(world, spec, trials, seed, loop, max_steps=1000):
    run = TrialRun(world, spec, trials, seed, max_steps=max_steps)
    run.agent.loop = loop
    run.run()
    records = [{k: v for k, v in r.items() if k != "wall_seconds"} for r in run.records]
    return records, run.agent


SPECS = {
    "comparison": FlatQ(alpha=1.0),
    "default": FlatQ(),
    "constant-epsilon": FlatQ(gamma=0.9, exploration=EpsilonGreedy(0.1)),
    "pessimistic": FlatQ(alpha=0.5, initial_value=-5.0),
    "greedy": FlatQ(exploration=EpsilonGreedy(0.0)),
}


@pytest.mark.parametrize("name", sorted(SPECS))
@pytest.mark.parametrize("seed", [0, 3])
def test_the_compiled_loop_gives_the_python_loops_records_table_and_states(name, seed):
    world = lambda: GripperBlock(block_width=3, solid=True) if seed else GripperBlock()  # noqa
    fast, compiled = _run(world(), SPECS[name], 60, seed, "auto", max_steps=400)
    slow, python = _run(world(), SPECS[name], 60, seed, "python", max_steps=400)
    assert compiled._compiled_loop(), "the compiled loop ran"
    assert fast == slow
    assert np.array_equal(compiled.q, python.q)
    assert compiled.seen == python.seen
    assert compiled.rng.random() == python.rng.random()  # the same stream, drawn as far
    assert compiled.world.state == python.world.state


@pytest.mark.parametrize("poison", ["every value", "first effector", "all but the first"])
@pytest.mark.parametrize("epsilon", [0.0, 0.5])
def test_a_poisoned_table_fails_alike_in_both_loops(poison, epsilon):
    """NaN in the table (from outside: learning never stores one) is chosen, compared and
    propagated as the Python loop does, to the same DivergenceError or the same trial."""
    outcomes = []
    for loop in ("python", "auto"):
        world = GripperBlock()
        agent = FlatQ(exploration=EpsilonGreedy(epsilon))(world, np.random.default_rng(0), 100)
        agent.loop = loop
        columns = {"every value": slice(None), "first effector": 0,
                   "all but the first": slice(1, None)}[poison]
        agent.q[:, columns] = np.nan
        try:
            outcome = agent.run_trial((4, -1, 6, 10, 0), 7)
            outcomes.append((outcome.steps, outcome.success))
        except DivergenceError as error:
            outcomes.append((str(error), error.trial))
        outcomes[-1] += (world.state, agent.rng.random())
    assert outcomes[0] == outcomes[1]


def test_a_resumed_run_continues_as_the_uninterrupted_one(tmp_path):
    """A checkpoint leaves the compiled loop's arrays out; the resumed run builds them again
    on the new table and generator."""
    whole, _ = _run(GripperBlock(), FlatQ(alpha=1.0), 40, 5, "auto", max_steps=300)
    part = TrialRun(GripperBlock(), FlatQ(alpha=1.0), 40, 5, max_steps=300)
    for _ in range(25):
        part.step()
    assert part.agent._compiled
    part.save(tmp_path / "run.ckpt")
    assert pickle.loads(pickle.dumps(part.agent))._compiled == {}
    resumed = TrialRun.load(tmp_path / "run.ckpt")
    resumed.run()
    assert [{k: v for k, v in r.items() if k != "wall_seconds"}
            for r in resumed.records] == whole


def test_a_changed_goal_is_compiled_anew():
    """`retarget` between trials (an adaptation experiment): the loop is rebuilt for the new
    goal, and the trials after it are the Python loop's."""
    agents = {}
    for loop in ("python", "auto"):
        run = TrialRun(GripperBlock(), FlatQ(alpha=1.0), 30, 2, max_steps=300)
        run.agent.loop = loop
        for trial in range(30):
            if trial == 15:
                run.retarget(run.world, {"gripping": 1, "block_elevation": 10})
            run.step()
        agents[loop] = run
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_seconds"} for r in rs]  # noqa
    assert strip(agents["auto"].records) == strip(agents["python"].records)
    assert agents["auto"].agent._compiled["loop"].identity[1] == (
        ("gripping", 1.0), ("block_elevation", 10.0))


@pytest.mark.parametrize("spec, world", [
    (FlatQ(exploration=Softmax(0.5)), GripperBlock),
    (FlatQ(reward=CostReward("linear", "negative")), GripperBlock),
    (FlatQ(), ObstructedGripper),
], ids=["softmax", "shaped-reward", "world-without-kernel"])
def test_what_it_cannot_compile_runs_in_python(spec, world):
    agent = spec(world(), np.random.default_rng(0), 50)
    assert not agent._compiled_loop()
    fast, _ = _run(world(), spec, 6, 1, "auto", max_steps=200)
    slow, _ = _run(world(), spec, 6, 1, "python", max_steps=200)
    assert fast == slow
