"""Go-to-goal navigation in the comparison: specs, hierarchy builders, the built-in TOML."""

import tomllib
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from hierarl.activities import HierarchicalQ, QSpec
from hierarl.approximators import LinearLMS
from hierarl.examples import AGENTS
from hierarl.experiments import TrialRun
from hierarl.experiments.compare import ComparisonSpec
from hierarl.domains.navigation import NavigationSpec
from hierarl.experiments.spec import LatticePlannerSpec
from hierarl.domains.navigation.planner import LatticePlanner
from hierarl.domains.navigation import AppearingObstacles
from hierarl.worlds import Element, Navigation

TOML = Path(__file__).resolve().parents[1] / "experiments" / "compare_navigation.toml"


def test_the_navigation_spec_builds_the_arena_and_appearing_obstacles():
    assert isinstance(NavigationSpec(arena="empty").build(), Navigation)
    world = NavigationSpec(obstacles=({"x": 5.0, "y": 5.0, "radius": 0.5},
                                      {"x": 2.0, "y": 2.0, "width": 1.0, "height": 0.5}),
                           appears=3).build()
    assert isinstance(world, AppearingObstacles) and world.appears == 3
    assert world.pending == (Element("disc", x=5.0, y=5.0, radius=0.5),
                             Element("box", x=2.0, y=2.0, width=1.0, height=0.5))


def test_a_bad_navigation_field_is_reported_at_its_path():
    with pytest.raises(ValidationError, match="arena"):
        NavigationSpec(arena="maze")
    with pytest.raises(ValidationError, match="radius"):
        NavigationSpec(obstacles=({"x": 5.0, "y": 5.0, "radius": -1.0},))


def test_the_builtin_navigation_comparison_parses_with_its_three_agents_and_case():
    spec = ComparisonSpec.model_validate(tomllib.loads(TOML.read_text()))
    assert set(spec.agents) == {"hierarchy (go-to-goal)", "flat GoTo", "planner (lattice)"}
    assert isinstance(spec.agents["planner (lattice)"], LatticePlannerSpec)
    case = spec.adaptation.cases[0]
    assert case.change.name == "obstacle added" and case.change.world.obstacles
    assert "APPROXIMATE" in spec.description


@pytest.mark.parametrize("name", ["go-to-goal", "go-to-goal-flat"])
def test_the_go_to_goal_hierarchies_run_trials_toward_the_goal_disc(name):
    world = Navigation("random", n_obstacles=4, seed=1)
    root = AGENTS[name](world)
    assert root.goal == {"goal_gap": 0}
    run = TrialRun(world, HierarchicalQ(root), trials=2, seed=0, max_steps=60)
    records = [run.step() for _ in range(2)]
    assert all(r["steps"] <= 60 and r["min_steps"] is not None for r in records)


def _go_to_goal_late(seed: int) -> list[dict]:
    """Trials 31-60 of the go-to-goal hierarchy (linear units) among six obstacles."""
    world = Navigation("random", n_obstacles=6, seed=0)
    run = TrialRun(world, HierarchicalQ(AGENTS["go-to-goal"](world), QSpec(approximator=LinearLMS)),
                   trials=60, seed=seed, max_steps=500)
    return [run.step() for _ in range(60)][30:]


def test_the_go_to_goal_hierarchy_learns_to_reach_the_goal_among_obstacles():
    """The regression behind the redesign: the compass-move hierarchy never reached its goal.

    One seed, so a bound on what any seed does, not on what seed 0 happens to do: over seeds
    0-13, trials 31-60 succeed 25 to 30 times with a median efficiency of 1.2 to 1.9 (the old
    bound of 27 successes failed at seeds 7 and 10). The compass-move regression succeeds 0
    times. The typical figures are the slow test's, over eight seeds."""
    late = _go_to_goal_late(seed=0)
    assert sum(r["success"] for r in late) >= 20
    assert np.median([r["efficiency"] for r in late]) < 3.0


@pytest.mark.slow
def test_the_go_to_goal_hierarchy_reaches_the_goal_in_nine_of_ten_late_trials_over_eight_seeds():
    """Over seeds 0-7 (measured: 95 % of trials 31-60 succeed, seed medians of efficiency
    1.2-1.9, median of them 1.5)."""
    lates = [_go_to_goal_late(seed) for seed in range(8)]
    assert np.mean([r["success"] for late in lates for r in late]) >= 0.9
    assert np.median([np.median([r["efficiency"] for r in late]) for late in lates]) < 2.0


def test_the_lattice_planner_spec_loads_the_factory():
    factory = LatticePlannerSpec(cell=0.1).factory()
    assert isinstance(factory, LatticePlanner) and factory.cell == 0.1
