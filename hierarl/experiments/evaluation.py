"""One evaluation protocol: test a trained agent without changing it.

A probe runs test episodes from given start states by a *copy* of the agent, retargeted to the
test task, and throws the copy away: whatever the copy does, the learner goes on exactly as it
would have without the test (same table, same generator, same records). By default the copy
acts greedily with learning paused (`Agent.evaluate(start, rng)`, which an agent offers when it
can); `learn=True` instead lets the copy run ordinary trials -- exploring and learning within
each episode as the learner would at that point -- for agents without a greedy mode and for
the ablation that tests "as learning". Failures count at the step cap, as in trials, and where
the world has a step oracle the mean efficiency (steps / minimum steps) is given too; where it
has a `trial_measure` (`Advection`'s cost reduction, `ScoredAdvection`'s test reward), the mean
of each entry over the test episodes (`measure`).

A world with hidden state (`World.fully_observed` False: `Advection`'s wave field) cannot be
set to a start from an observation; its test episodes are given as `Resets`: each starts where
a reset of the copy's world puts it, drawn from a generator seeded afresh at every probe, so
every probe of a run (and of every agent given the same seed) tests the same episodes -- the
thesis's "standardised" test episodes.

Used by the curriculum procedure (periodic tests in the target task) and by any procedure that
measures a trained agent between phases.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Mapping, Sequence, Union

import numpy as np

from hierarl.agent import Agent
from hierarl.errors import SpecError
from hierarl.experiments.trials import efficiency_of
from hierarl.worlds.base import World

__all__ = ["probe", "Resets"]


@dataclass(frozen=True)
class Resets:
    """`episodes` test episodes, each started by a reset of the test's world from one
    generator seeded with `seed` (entropy words, `seeds.entropy`) afresh at every probe."""

    episodes: int
    seed: tuple[int, ...]

    def __post_init__(self) -> None:
        if isinstance(self.episodes, bool) or not isinstance(self.episodes, int) \
                or self.episodes < 1:
            raise SpecError(f"Resets.episodes must be an integer >= 1, got {self.episodes!r}")


Starts = Union[Sequence[tuple], Resets]


def probe(agent: Agent, world: World, starts: Starts, *, max_steps: int,
          rng: np.random.Generator, trial: int = 0, learn: bool = False,
          goal: "Mapping | None" = None) -> dict:
    """Test episodes of a copy of `agent` on `world` (toward `goal`, default the agent's own)
    from each of `starts` (start states, or `Resets`): the success rate, the mean steps (a
    failure counted at `max_steps`), how the copy acted (`"greedy"` or `"learning"`) and,
    where the world measures its trials, the mean of each measure (`measure`)."""
    resets = isinstance(starts, Resets)
    if not resets and not starts:
        raise SpecError("a probe needs at least one start state")
    if not resets and not world.fully_observed:
        raise SpecError(f"{world.name} has hidden state, so a test cannot start from a given "
                        f"state; give the probe Resets(episodes, seed)")
    twin = copy.deepcopy(agent)
    twin.retarget(copy.deepcopy(world), goal)
    twin.max_steps = max_steps
    evaluate = None if learn else getattr(twin, "evaluate", None)
    if not learn and evaluate is None:
        raise SpecError(f"{type(agent).__name__} has no greedy evaluation with learning "
                        f"paused (an `evaluate(start, rng)` method); test it with learning "
                        f"on (learn=True, a spec's `test_learning = true`)")
    draw = np.random.default_rng(list(starts.seed)) if resets else None
    steps, successes, efficiencies, returns, measures = [], 0, [], [], []
    for k in range(starts.episodes if resets else len(starts)):
        start = twin.world.reset(draw) if resets else starts[k]
        optimal = twin.world.min_steps(start, twin.root_goal(start))
        outcome = evaluate(start, rng) if evaluate else twin.run_trial(start, trial)
        successes += outcome.success
        steps.append(outcome.steps if outcome.success else max_steps)
        efficiencies.append(efficiency_of(steps[-1], optimal))
        returns.append(outcome.info.get("return"))
        measures.append(twin.world.trial_measure())
    result = {"success_rate": successes / len(steps), "mean_steps": float(np.mean(steps)),
              "test": "learning" if learn else "greedy"}
    if None not in efficiencies:  # a world with a step oracle
        result["mean_efficiency"] = float(np.mean(efficiencies))
    if None not in returns:  # the mean undiscounted return, where the agent reports one
        result["mean_return"] = float(np.mean(returns))
    if None not in measures:  # a world that measures its trials
        result["measure"] = {name: _mean([m[name] for m in measures]) for name in measures[0]}
    return result


def _mean(values: list) -> "float | None":
    """The mean of the values that were measured (None where none was: Advection's cost
    reduction before control can have reached the window)."""
    known = [v for v in values if v is not None]
    return float(np.mean(known)) if known else None
