"""Screen candidate reaching tasks for the curriculum thesis's protocol by how hard they are for
its learner without a curriculum: when `DQNJoints` (sparse reward by default) first succeeds
in a greedy test from the fixed start, and when it succeeds for good, before a whole
curriculum comparison is spent on the task.

Run from the repository root: `python benchmarks/screen_arm_reach_task.py TASK [--seeds N]
[--first-seed K] [--budget B] [--reward sparse|shaped] [--walk E]`, TASK a JSON table of
`CurriculumSpec` arm fields (`links`, `resolution`, `limit`, `target`, `radius`, `start`).
Each seed index k is the procedure's own run of a curriculum `none_sparse = [{}]` (its named
seed streams, spec seed 0: the same learner as seed index k of a spec with that task), 50-step
episodes, a greedy test every 50 training episodes. One test episode per test point: from the
one fixed start the world and the greedy policy are deterministic, so the spec's 20 are that
episode repeated. Printed per seed: the first test point that succeeds, the first after which
every test point succeeds ("for good"; never: none), the success at the end, the share of
test points that succeed, and CPU seconds (a 250,000-transition run of a 4-joint arm is ~70 s);
first, the oracle's shortest path from the start and, with `--walk E`, the share of E uniformly
random 50-step episodes from the start that reach the goal (no learning; a lower bound on how
often exploration alone finds it).

`experiments/curriculum_reach_thesis_hard.toml` was chosen with it (its comments list the
candidates and what this printed for them).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from _timing import positive_int

from hierarl.experiments.procedures.curriculum import CurriculumCell, CurriculumSpec

EPISODE = 50
"""Steps per episode (the thesis's final reaching task)."""


def task_spec(task: dict, budget: int, reward: str) -> CurriculumSpec:
    """The thesis's protocol on `task` with no curriculum, one test episode per test point."""
    return CurriculumSpec(name="screen", learner="dqn-joints", reward=reward, budget=budget,
                          test_every_episodes=50, test_episodes=1, max_steps=EPISODE, seeds=1,
                          curricula={"none_sparse": [{}]}, **task)


def screen(spec: CurriculumSpec, index: int) -> dict:
    """Seed index `index` of `spec`'s one curriculum: its greedy successes over the run."""
    result, _ = CurriculumCell.of(spec, "none_sparse", index).execute([])
    curve = result["curve"]
    success = [p["success_rate"] > 0 for p in curve]
    good = next((curve[j]["transitions"] for j in range(len(curve)) if all(success[j:])), None)
    return {"first": next((p["transitions"] for p, s in zip(curve, success) if s), None),
            "good": good, "final": success[-1], "share": float(np.mean(success))}


def walk_rate(spec: CurriculumSpec, episodes: int, seed: int = 0) -> float:
    """The share of uniformly random `EPISODE`-step episodes from the start reaching the goal."""
    world, rng = spec.target_world(), np.random.default_rng(seed)
    goal, effectors, hits = world.default_goal, len(world.effectors), 0
    for _ in range(episodes):
        world.set_state(world.start)
        hits += any(world.goal_holds(world.step(int(rng.integers(effectors))), goal)
                    for _ in range(EPISODE))
    return hits / episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", help="JSON: links, resolution, limit, target, radius, start")
    parser.add_argument("--seeds", type=positive_int, default=2)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--budget", type=positive_int, default=250_000)
    parser.add_argument("--reward", choices=("sparse", "shaped"), default="sparse")
    parser.add_argument("--walk", type=int, default=0, help="random episodes (0: none)")
    args = parser.parse_args()
    spec = task_spec(json.loads(args.task), args.budget, args.reward)
    world = spec.target_world()
    print(f"{args.task}: the oracle's shortest path {world.min_steps(world.start, world.default_goal)}"
          + (f", random {EPISODE}-step episodes reaching the goal {walk_rate(spec, args.walk):.4f}"
             if args.walk > 0 else ""), flush=True)
    for k in range(args.first_seed, args.first_seed + args.seeds):
        start = time.process_time()
        r = screen(spec, k)
        first, good = ("never" if v is None else f"{v:,}" for v in (r["first"], r["good"]))
        print(f"  seed {k}: first success {first}, for good {good}, at the end {'yes' if r['final'] else 'no'}, test points "
              f"succeeding {r['share']:.2f} ({time.process_time() - start:.0f} CPU s)", flush=True)


if __name__ == "__main__":
    main()
