"""The vectorised advection channel against `Advection.step`, and PPO's interaction rate on it,
in one run.

Run as `python benchmarks/bench_flow_vector.py [--steps N] [--ppo-episodes E]` (about a
minute at the defaults; needs the baselines extra for (c) and (d)). On `Advection(n_cells=100)`
(the flow tables' world):

(a) The baseline: `Advection.step(k)` over a pre-drawn random sequence of levels, timed in
    turn with each of (b) and (c) (best of 5 each), so a ratio compares rates under one load.
(b) `VecAdvection.step` of N = 1, 8, 64, 256 channels on pre-drawn levels: channel-steps per
    second (N per call) and the ratio to (a).
(c) `AdvectionVecEnv.step` of N = 1, 8, 64, 256 channels (SB3's VecEnv protocol, continuous
    actions, the Gaussian negative reward on all channels at once, observation scaling):
    the same rates and ratios, a new episode (forcing draws, the warm-up) every 100 steps
    included. Target: >= 20 x (a) at N = 64 (issue 17), reported for (b) and (c).
(d) PPO interactions (channel steps) per CPU second of `SB3Flow` through `TrialRun`, with
    n_envs = 1 and n_envs = 8, on one core (`torch.set_num_threads(1)`, as `SB3Agent` sets
    it), 512-step rollouts per channel, `--ppo-episodes` trials of 100 steps; the CPU hours a
    1 M-interaction run costs at that rate. CPU time is this process's, so it is compute time
    whatever else loads the machine; the wall-clock rate is printed beside it.
Ratios are of rates measured in this run, so they mean the same on a loaded machine.
"""

from __future__ import annotations

import argparse
import time
from typing import Callable

import numpy as np

from hierarl.domains.advection.vector import VecAdvection
from hierarl.domains.advection.world import Advection

from _timing import best_of, positive_int

CHANNELS = (1, 8, 64, 256)
REPEATS = 5


def _world() -> Advection:
    world = Advection(n_cells=100)
    world.reset(np.random.default_rng(0))
    return world


def scalar_loop(steps: int) -> Callable[[], None]:
    world = _world()
    levels = np.random.default_rng(1).integers(0, len(world.levels), steps).tolist()
    step = world.step

    def loop() -> None:
        for k in levels:
            step(k)

    return loop


def vector_loop(n: int, steps: int) -> Callable[[], None]:
    channels = VecAdvection(_world(), n)
    channels.reset([np.random.default_rng(i) for i in range(n)])
    levels = np.random.default_rng(1).integers(0, len(channels.world.levels), (steps, n))

    def loop() -> None:
        for row in levels:
            channels.step(row)

    return loop


def env_loop(n: int, steps: int) -> Callable[[], None]:
    from hierarl.baselines.flow_vec_env import AdvectionVecEnv
    from hierarl.shaping import CostReward

    env = AdvectionVecEnv(_world(), n, reward=CostReward("gaussian"), seed=0)
    env.reset()
    actions = np.random.default_rng(1).uniform(-1, 1, (steps, n, 1)).astype(np.float32)

    def loop() -> None:
        for a in actions:
            env.step(a)

    return loop


def paired_rates(base: Callable[[], None], base_steps: int, vector: Callable[[], None],
                 vector_steps: int) -> tuple[float, float]:
    """Steps per second of `base` and `vector`, each the best of `REPEATS` runs taken in
    turn, so that both see the same load."""
    best = [float("inf"), float("inf")]
    for _ in range(REPEATS):
        best[0] = min(best[0], best_of(base, 1))
        best[1] = min(best[1], best_of(vector, 1))
    return base_steps / best[0], vector_steps / best[1]


def ppo_rate(n_envs: int, episodes: int) -> tuple[float, float]:
    from hierarl.baselines import SB3Flow
    from hierarl.experiments.trials import TrialRun
    from hierarl.shaping import CostReward

    world = Advection(n_cells=100)
    run = TrialRun(world, SB3Flow(reward=CostReward("gaussian"), n_envs=n_envs), episodes,
                   [0, 0], max_steps=world.episode_steps)
    wall, cpu = time.perf_counter(), time.process_time()
    while not run.done:
        run.step()
    interactions = run.records[-1]["info"]["learned_steps"]
    return (interactions / (time.process_time() - cpu),
            interactions / (time.perf_counter() - wall))


def _verdict(n: int, rate: float, base: float) -> str:
    if n != 64:
        return ""
    return " PASS (>= 20 x)" if rate >= 20 * base else " MISS (< 20 x)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=positive_int, default=5_000)
    parser.add_argument("--ppo-episodes", type=positive_int, default=20)
    args = parser.parse_args()
    base = scalar_loop(args.steps * 4)

    def report(label: str, n: int, build: Callable[[int, int], Callable[[], None]]) -> None:
        steps = max(args.steps * 4 // n, 200)
        base_rate, rate = paired_rates(base, args.steps * 4, build(n, steps), n * steps)
        print(f"{label} N = {n:3d}: {rate:12,.0f} channel-steps/s = {rate / base_rate:6.2f} x "
              f"Advection.step's {base_rate:,.0f}{_verdict(n, rate, base_rate)}")

    for n in CHANNELS:
        report("(b) VecAdvection", n, vector_loop)
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        print("(c), (d) left out: Stable-Baselines3 is not installed (the baselines extra)")
        return
    for n in CHANNELS:
        report("(c) AdvectionVecEnv", n, env_loop)
    rates = {n: ppo_rate(n, args.ppo_episodes) for n in (1, 8)}
    for n, (cpu, wall) in rates.items():
        print(f"(d) PPO n_envs = {n}: {cpu:8,.0f} interactions per CPU second ({wall:,.0f} per "
              f"wall second; x{cpu / rates[1][0]:.2f} of n_envs = 1), "
              f"{1e6 / cpu / 3600:.2f} CPU h per 1 M interactions")


if __name__ == "__main__":
    main()
