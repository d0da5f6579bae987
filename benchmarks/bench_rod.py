"""`RodPositioning` (Konidaris & Barto 2006): the oracle's time, the step rate with the beacon
sensors read every step, and the Sarsa(lambda) learner's rate on the 40x40 test task.

Run as `python benchmarks/bench_rod.py` (about half a minute). Every rate is printed beside a
baseline measured in the same run, so the ratios mean the same on a loaded or faster machine.

(a) The breadth-first oracle on the 40x40 test task (seed 2006, the experiment's test task):
    `goal_depths`, one backward BFS over the transition table giving the steps-to-goal of all
    60,516 poses, best of 5, against the base class's generic forward BFS (`bfs_min_steps`,
    Python over `_transition`) from the start pose; target < 0.5 s.
(b) `step` plus `agent_space_ahead` (the 4 x 5 beacon readings in each action direction) per
    step over a pre-drawn random effector sequence, best of 5, against `GripperBlock.step`'s
    raw rate; target >= 40,000 steps/s.
(c) `SarsaLambda` (lambda 0.9, traces of 60 steps) learning its first episode of the test task
    from uniform zeros, primitive steps per second, against `FlatQ` (one-step Q-learning on the
    same table) over the same number of steps: the price of the traces.
"""

from __future__ import annotations

import time

import numpy as np
from _timing import best_of

from hierarl.activities import FlatQ, SarsaLambda
from hierarl.domains.rod import generate_rod_task
from hierarl.worlds import GripperBlock

N_STEPS = 500_000


def step_rate(world, sense: bool) -> float:
    rng = np.random.default_rng(0)
    world.reset(rng)
    effectors = rng.integers(0, len(world.effectors), N_STEPS).tolist()
    step = world.step
    ahead = getattr(world, "agent_space_ahead", None)

    def sensing():
        for e in effectors:
            ahead(step(e))

    def bare():
        for e in effectors:
            step(e)

    return N_STEPS / best_of(sensing if sense else bare)


def main() -> None:
    test = generate_rod_task(np.random.default_rng(2006), 40, "homing")
    goal = test.default_goal

    def table_bfs():
        test._depths = None
        test.goal_depths()

    t_table = best_of(table_bfs)
    t_generic = best_of(lambda: test.bfs_min_steps(test.start, goal), repeats=2)
    assert test.min_steps(test.start, goal) == test.bfs_min_steps(test.start, goal)
    print(f"(a) 40x40 BFS, all {test.n_states:,} poses: {t_table * 1e3:.1f} ms (target < 500 ms); "
          f"generic BFS from the start only: {t_generic * 1e3:.1f} ms; "
          f"ratio {t_generic / t_table:.1f}x")

    rod = step_rate(test, sense=True)
    grip = step_rate(GripperBlock(), sense=False)
    print(f"(b) rod step + beacon sensing: {rod:,.0f} steps/s (target >= 40,000); "
          f"GripperBlock.step: {grip:,.0f} steps/s; ratio {rod / grip:.2f}")

    rates = {}
    for name, agent in (("sarsa", SarsaLambda(goal_reward=1000.0)),
                        ("flat", FlatQ(exploration=SarsaLambda().exploration))):
        learner = agent(test, np.random.default_rng(0), 200_000)
        start = time.perf_counter()
        outcome = learner.run_trial(test.start, 0)
        rates[name] = outcome.steps / (time.perf_counter() - start)
        print(f"    {name}: first episode {outcome.steps:,} steps "
              f"({'reached' if outcome.success else 'capped'}), {rates[name]:,.0f} steps/s")
    print(f"(c) SarsaLambda {rates['sarsa']:,.0f} steps/s, FlatQ {rates['flat']:,.0f} steps/s; "
          f"ratio {rates['sarsa'] / rates['flat']:.2f}")


if __name__ == "__main__":
    main()
