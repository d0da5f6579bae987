"""What the transfer experiments cost before they are started: the navigation Q step and the
rod's Sarsa(lambda) step in CPU time, each as a ratio to its world's bare step in the same run,
and from them each spec's budget in CPU-minutes and in minutes on 2 cores.

Run from the repository root: `python benchmarks/bench_budget.py [--steps N] [SPEC ...]`
(about a minute at the defaults; SPEC: continuing-transfer specs, default every
`experiments/peterson_2001*.toml`).

Rates are CPU time (`time.process_time`), not wall time: on a machine shared with other work a
process's CPU seconds are what it costs, and a run of `jobs=2` on 2 otherwise idle cores takes
half its CPU-minutes (the engine's runs are independent). Ratios are to the bare step measured
in the same run, so they mean the same on a loaded or a faster machine.

(a) Per spec, in the arena of its first seed index: `Navigation.step` over a pre-drawn random
    effector sequence (the baseline); `run_task` learning wall following from scratch (a CMAC
    prediction per action, one update, the sonar vector, the reward), and through memory-guided
    exploration (the old task's CMAC predicts beside the new one). The spec's budget: every seed
    index x method runs `avoidance_steps` at the scratch rate and `following_steps` at its
    method's rate.
(b) `SarsaLambda` (lambda 0.9, traces of 60 steps) from uniform zeros on the Konidaris & Barto
    40 x 40 test task (seed 2006), primitive steps per CPU second over its first episode (capped
    at `--steps` x 10), against the rod's `step` plus `agent_space_ahead` (what the learner reads
    per step); the budget per million test steps.
"""

from __future__ import annotations

import argparse
import glob
import time

import numpy as np
from _timing import positive_int

from hierarl.activities import SarsaLambda
from hierarl.activities.exploration import EpsilonGreedy
from hierarl.domains.navigation.tasks import (WALL_AVOIDANCE, WALL_FOLLOWING,
                                              navigation_learner,
                                              navigation_spec, run_task)
from hierarl.domains.rod import generate_rod_task
from hierarl.experiments.procedures.continuing_transfer import ContinuingTransferSpec
from hierarl.experiments.spec import load_spec
from hierarl.shaping.transfer import transfer_learner


def _cpu_rate(fn, steps: int) -> float:
    """Steps per CPU second of `fn()`, which makes `steps` steps."""
    start = time.process_time()
    fn()
    return steps / (time.process_time() - start)


def _bare_rate(world, steps: int) -> float:
    rng = np.random.default_rng(0)
    world.reset(rng)
    effectors = rng.integers(0, len(world.effectors), steps).tolist()
    step, ahead = world.step, getattr(world, "agent_space_ahead", None)

    def bare():
        for e in effectors:
            step(e)

    def sensing():
        for e in effectors:
            ahead(step(e))

    return _cpu_rate(sensing if ahead is not None else bare, steps)


def navigation_rates(spec: ContinuingTransferSpec, steps: int) -> dict[str, float]:
    """CPU steps/s of the bare step and of wall following by each of the spec's methods."""
    world = spec.world(0)
    qspec = navigation_spec(spec.alpha, spec.gamma, EpsilonGreedy(spec.epsilon))
    rates = {"bare": _bare_rate(world, steps)}
    old = navigation_learner(world, qspec, "avoid")
    for name, method in spec.methods.items():
        learner = transfer_learner(navigation_learner(world, qspec, "follow"), old,
                                   method.transfer, method.guide())
        rng = np.random.default_rng(0)
        rates[name] = _cpu_rate(lambda: run_task(world, WALL_FOLLOWING, learner, steps, rng,
                                                 block=steps), steps)
    scratch = navigation_learner(world, qspec, "avoid")
    rates["avoidance"] = _cpu_rate(lambda: run_task(world, WALL_AVOIDANCE, scratch, steps,
                                                    np.random.default_rng(1), block=steps), steps)
    return rates


def spec_cpu_seconds(spec: ContinuingTransferSpec, rates: dict[str, float]) -> float:
    """CPU seconds of every cell of `spec` at `rates` (from `navigation_rates`)."""
    per_seed = sum(spec.avoidance_steps / rates["avoidance"] + spec.following_steps / rates[m]
                   for m in spec.methods)
    return spec.seeds * per_seed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=positive_int, default=5000)
    parser.add_argument("specs", nargs="*")
    args = parser.parse_args()
    paths = args.specs or sorted(glob.glob("experiments/peterson_2001*.toml"))
    print("(a) navigation, CPU steps/s (x the bare Navigation.step of the same arena):")
    for path in paths:
        spec = load_spec(path, model=ContinuingTransferSpec)
        rates = navigation_rates(spec, args.steps)
        bare = rates["bare"]
        methods = ", ".join(f"{m} {r:,.0f} ({r / bare:.2f} x)" for m, r in rates.items()
                            if m not in ("bare", "avoidance"))
        cpu = spec_cpu_seconds(spec, rates) / 60
        print(f"    {path}: {spec.arena} {spec.size:g} x {spec.size:g}, sonar "
              f"{spec.sonar_range:g}: bare step {bare:,.0f}; {methods}; "
              f"{spec.seeds} seeds x {len(spec.methods)} methods x "
              f"({spec.avoidance_steps:,} + {spec.following_steps:,}) steps: "
              f"{cpu:,.1f} CPU-min, {cpu / 2:,.1f} min on 2 cores")

    test = generate_rod_task(np.random.default_rng(2006), 40, "homing")
    bare = _bare_rate(test, 20 * args.steps)
    learner = SarsaLambda(goal_reward=1000.0)(test, np.random.default_rng(0), 10 * args.steps)
    start = time.process_time()
    outcome = learner.run_trial(test.start, 0)
    sarsa = outcome.steps / (time.process_time() - start)
    print(f"(b) rod: step + agent_space_ahead {bare:,.0f} CPU steps/s; SarsaLambda "
          f"{sarsa:,.0f} ({sarsa / bare:.3f} x; first episode {outcome.steps:,} steps, "
          f"{'reached' if outcome.success else 'capped'}): "
          f"{1e6 / sarsa / 60:.1f} CPU-min per million test steps")


if __name__ == "__main__":
    main()
