"""Speed of Stable-Baselines3 PPO on the advection world against our Q-learner and the
model-based controller, in one run.

Run as `python benchmarks/bench_flow_ppo.py [--episodes N] [--seeds S]` (needs the baselines
extra; about a minute at the defaults, 20 episodes x 2 seeds on one core). On
`Advection(n_cells=100)` (100-step episodes, the world of experiments/flow_control.toml) each
agent runs through `TrialRun` on the same forcing sequence (seed k is `[0, k]`): PPO with a
continuous actuator (`SB3Flow`, Gaussian negative cost, 512-step rollouts), the
one-activity Q-learner of the flow table (`hierarl.domains.advection.hierarchies.cancel_belief`: an
ObliqueLinearTree per level, the belief critic) and the `CancellingController`. Printed per
agent: world steps per CPU second of this process (torch runs on one thread, so CPU time is
compute time whatever else loads the machine; wall-clock rates beside), its ratio to the
Q-learner's in this run, and the CPU seconds one 20,000-interaction run of the reward-shape
table costs at that rate. Each episode's rate includes `Advection.trial_measure` (two
reference episodes simulated for the cost reduction), as in every measured run. No target:
it is a measurement.
"""

from __future__ import annotations

import argparse
import time

from hierarl.baselines import SB3Flow
from hierarl.domains.advection.hierarchies import cancel_belief
from hierarl.experiments.trials import TrialRun
from hierarl.domains.advection.controller import CancellingController
from hierarl.shaping import CostReward
from hierarl.domains.advection.world import Advection

AGENTS = {"PPO (SB3)": lambda world: SB3Flow(reward=CostReward("gaussian")),
          "Q (tree, belief)": cancel_belief,
          "controller": lambda world: CancellingController()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seeds", type=int, default=2)
    args = parser.parse_args()
    rows = {}
    for label, build in AGENTS.items():
        steps = wall = cpu = 0.0
        for k in range(args.seeds):
            world = Advection(n_cells=100)
            run = TrialRun(world, build(world), args.episodes, [0, k],
                           max_steps=world.episode_steps)
            w0, c0 = time.perf_counter(), time.process_time()
            while not run.done:
                run.step()
            wall += time.perf_counter() - w0
            cpu += time.process_time() - c0
            steps += sum(r["steps"] for r in run.records)
        rows[label] = (steps / cpu, steps / wall)
    q_rate = rows["Q (tree, belief)"][0]
    print(f"{args.episodes} episodes x {args.seeds} seeds, Advection(n_cells=100), "
          f"100-step episodes")
    for label, (rate, wall_rate) in rows.items():
        print(f"{label:18s} {rate:10,.0f} steps per CPU second ({wall_rate:,.0f} per wall "
              f"second; x{rate / q_rate:.3f} of the Q-learner), {20_000 / rate:,.1f} CPU s "
              f"per 20,000-interaction run")


if __name__ == "__main__":
    main()
