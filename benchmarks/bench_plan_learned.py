"""Decision time of the plan-learned agent's induced policy against planning, per step.

Run as `python benchmarks/bench_plan_learned.py [--trials N]` (about twenty seconds). Every
ratio compares two measurements taken in this run. Targets print as PASS / MISS and never fail
the script.

A `PlanLearnedAgent` with the gripper's declared table is trained for `--trials` trials
(default 300, seed 0). Then, on the states of one plan from every start state of the gripper
world toward the paper's goal (gripping 1, block elevation 20):

(a) planning per step: the wall time of `MeansEnds.plan` from every start state over the
    steps of those plans (the cost of a planned decision, amortised over its plan);
(b) the induced policy: `InducedPolicy.decide` on the mapped state of each of those plans'
    states (mapping included), decisions per second; and the agent's whole policy step
    without the world (`decide` + the table's prediction + its memoised progress check);
ratios (b) / (a). Target (issue 19): the policy's decisions >= 10x faster than planning per
step. Also printed: the share of the trained agent's last 100 trials' steps the policy chose.
"""

from __future__ import annotations

import argparse
import time

from _timing import best_of, positive_int

from hierarl.domains.gripper import GripperBlock
from hierarl.experiments.trials import TrialRun
from hierarl.planner import PlanLearned

GOAL = {"gripping": 1, "block_elevation": 20}
TARGET = 10.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=positive_int, default=300)
    args = parser.parse_args()

    run = TrialRun(GripperBlock(), PlanLearned("declared"), args.trials, 0, max_steps=1000)
    while not run.done:
        run.step()
    agent = run.agent
    last = run.records[-100:]
    share = sum(r["info"]["policy_steps"] for r in last) / sum(r["steps"] for r in last)
    mapped, policy = agent.policy(GOAL)
    goal = tuple(GOAL.values())
    world = GripperBlock()
    starts = list(world.start_states())
    plans = [agent.planner.plan(s, GOAL) for s in starts]
    states = [s for plan in plans for s in [plan.start] + [st.predicted for st in plan.steps[:-1]]]
    n_steps = sum(len(p) for p in plans)

    planning = best_of(lambda: [agent.planner.plan(s, GOAL) for s in starts], repeats=3)
    per_planned = planning / n_steps
    deciding = best_of(lambda: [policy.decide(mapped.map(s, goal)) for s in states])
    per_decision = deciding / len(states)

    def policy_step(s):
        op, _ = policy.decide(mapped.map(s, goal))
        predicted = agent.table.predict(s, op)
        return agent._estimate(predicted, GOAL) < agent._estimate(s, GOAL)

    stepping = best_of(lambda: [policy_step(s) for s in states])
    per_step = stepping / len(states)

    print(f"trained {args.trials} trials; policy chose {share:.1%} of the last 100 trials' "
          f"steps; {len(policy.rules())} rules")
    print(f"(a) MeansEnds.plan: {len(starts):,} plans, {n_steps:,} steps, "
          f"{1e6 * per_planned:.2f} us per planned step ({1 / per_planned:,.0f} steps/s)")
    ratio = per_planned / per_decision
    print(f"(b) InducedPolicy.decide (mapping included): {1e6 * per_decision:.2f} us per "
          f"decision ({1 / per_decision:,.0f}/s); ratio to planning per step {ratio:.1f}x "
          f"[{'PASS' if ratio >= TARGET else 'MISS'} >= {TARGET:g}x]")
    ratio_step = per_planned / per_step
    print(f"    the agent's policy step (decide + predict + progress check): "
          f"{1e6 * per_step:.2f} us ({1 / per_step:,.0f}/s); ratio to planning per step "
          f"{ratio_step:.1f}x")


if __name__ == "__main__":
    main()
