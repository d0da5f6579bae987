"""One evaluation protocol: test a trained agent without changing it.

A probe runs test episodes from given start states by a *copy* of the agent, retargeted to the
test task, and throws the copy away: whatever the copy does, the learner goes on exactly as it
would have without the test (same table, same generator, same records). By default the copy
acts greedily with learning paused (`Agent.evaluate(start, rng)`, which an agent offers when it
can); `learn=True` instead lets the copy run ordinary trials -- exploring and learning within
each episode as the learner would at that point -- for agents without a greedy mode and for
the ablation that tests "as learning". Failures count at the step cap, as in trials, and where
the world has a step oracle the mean efficiency (steps / minimum steps) is given too.

Used by the curriculum procedure (periodic tests in the target task) and by any procedure that
measures a trained agent between phases.
"""

from __future__ import annotations

import copy
from typing import Mapping, Sequence

import numpy as np

from hierarl.agent import Agent
from hierarl.errors import SpecError
from hierarl.experiments.trials import efficiency_of
from hierarl.worlds.base import World

__all__ = ["probe"]


def probe(agent: Agent, world: World, starts: Sequence[tuple], *, max_steps: int,
          rng: np.random.Generator, trial: int = 0, learn: bool = False,
          goal: "Mapping | None" = None) -> dict:
    """Test episodes of a copy of `agent` on `world` (toward `goal`, default the agent's own)
    from each of `starts`: the success rate, the mean steps (a failure counted at
    `max_steps`) and how the copy acted (`"greedy"` or `"learning"`)."""
    if not starts:
        raise SpecError("a probe needs at least one start state")
    twin = copy.deepcopy(agent)
    twin.retarget(copy.deepcopy(world), goal)
    twin.max_steps = max_steps
    evaluate = None if learn else getattr(twin, "evaluate", None)
    if not learn and evaluate is None:
        raise SpecError(f"{type(agent).__name__} has no greedy evaluation with learning "
                        f"paused (an `evaluate(start, rng)` method); test it with learning "
                        f"on (learn=True, a spec's `test_learning = true`)")
    steps, successes, efficiencies, returns = [], 0, [], []
    for start in starts:
        optimal = twin.world.min_steps(start, twin.root_goal(start))
        outcome = evaluate(start, rng) if evaluate else twin.run_trial(start, trial)
        successes += outcome.success
        steps.append(outcome.steps if outcome.success else max_steps)
        efficiencies.append(efficiency_of(steps[-1], optimal))
        returns.append(outcome.info.get("return"))
    result = {"success_rate": successes / len(starts), "mean_steps": float(np.mean(steps)),
              "test": "learning" if learn else "greedy"}
    if None not in efficiencies:  # a world with a step oracle
        result["mean_efficiency"] = float(np.mean(efficiencies))
    if None not in returns:  # the mean undiscounted return, where the agent reports one
        result["mean_return"] = float(np.mean(returns))
    return result
