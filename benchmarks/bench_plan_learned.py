"""Decision time of the plan-learned agent's induced policy against planning, per step.

Run as `python benchmarks/bench_plan_learned.py [--trials N] [--table T] [--repeats R]` (about
a minute under load). Every ratio compares two measurements taken in this run, in CPU time
(`time.process_time`, best of `--repeats`: time spent waiting for a core on a loaded machine is
not counted). Targets print as PASS / MISS and never fail the script.

A `PlanLearnedAgent` with the gripper's declared (or `--table learned`) difference table is
trained for `--trials` trials (default 300, seed 0). Then, on the states of one plan from every
start state of the gripper world toward the paper's goal (gripping 1, block elevation 20):

(a) planning per step: `MeansEnds.plan` from every start state with the trained table, its
    memos (plans, estimates, successors) emptied before each plan, so that each plan is
    computed from nothing; CPU time summed over the plans and divided by the steps of those
    plans (a planned decision's cost, amortised over its plan);
(a2) the same plans with the memos emptied once before all of them: the plans share their
    estimates, as the plans a planner makes at one table version do (its cost after the table
    changed);
(a') the same calls answered from the memos (the trained planner's steady state on recurring
    start states: a dictionary lookup per plan), for scale;
(b) the induced policy: `InducedPolicy.decide` on the mapped state of each of those plans'
    states (mapping included), decisions per second; and the agent's whole policy step
    without the world (`decide` + the table's prediction + its memoised progress check);
ratios (a) / (b). Target (issue 19): the policy's decisions >= 10x faster than planning per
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
CLOCK = time.process_time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=positive_int, default=300)
    parser.add_argument("--table", choices=("declared", "learned"), default="declared")
    parser.add_argument("--repeats", type=positive_int, default=5)
    args = parser.parse_args()

    run = TrialRun(GripperBlock(), PlanLearned(args.table), args.trials, 0, max_steps=1000)
    while not run.done:
        run.step()
    agent = run.agent
    last = run.records[-100:]
    share = sum(r["info"]["policy_steps"] for r in last) / sum(r["steps"] for r in last)
    mapped, policy = agent.policy(GOAL)
    goal = tuple(GOAL.values())
    planner = agent.planner
    starts = list(GripperBlock().start_states())
    plans = [planner.plan(s, GOAL) for s in starts]
    states = [s for plan in plans for s in [plan.start] + [st.predicted for st in plan.steps[:-1]]]
    n_steps = sum(len(p) for p in plans)

    def plan_afresh() -> None:
        for s in starts:  # only the plan is timed, not the emptying of the memos
            planner._estimates, planner._successors, planner._plans = {}, {}, {}
            t0 = CLOCK()
            planner.plan(s, GOAL)
            spent[0] += CLOCK() - t0

    cold = []
    for _ in range(args.repeats):
        spent = [0.0]
        plan_afresh()
        cold.append(spent[0])
    per_planned = min(cold) / n_steps

    def plan_version() -> None:
        planner._estimates, planner._successors, planner._plans = {}, {}, {}
        for s in starts:
            planner.plan(s, GOAL)

    per_version = best_of(plan_version, args.repeats, CLOCK) / n_steps
    plans = [planner.plan(s, GOAL) for s in starts]  # the memos again, for (a')
    per_memo = best_of(lambda: [planner.plan(s, GOAL) for s in starts], args.repeats,
                       CLOCK) / n_steps
    deciding = best_of(lambda: [policy.decide(mapped.map(s, goal)) for s in states],
                       args.repeats, CLOCK)
    per_decision = deciding / len(states)

    def policy_step(s):
        op, _ = policy.decide(mapped.map(s, goal))
        predicted = agent.table.predict(s, op)
        return agent._estimate(predicted, GOAL) < agent._estimate(s, GOAL)

    per_step = best_of(lambda: [policy_step(s) for s in states], args.repeats, CLOCK) / len(states)

    print(f"{args.table} table, trained {args.trials} trials; policy chose {share:.1%} of the "
          f"last 100 trials' steps; {len(policy.rules())} rules (CPU time, best of "
          f"{args.repeats})")
    print(f"(a)  MeansEnds.plan, memos emptied: {len(starts):,} plans, {n_steps:,} steps, "
          f"{1e6 * per_planned:.2f} us per planned step ({1 / per_planned:,.0f} steps/s)")
    print(f"(a2) MeansEnds.plan, memos emptied once for all the plans: {1e6 * per_version:.2f} "
          f"us per planned step ({1 / per_version:,.0f} steps/s)")
    print(f"(a') MeansEnds.plan from its memos: {1e6 * per_memo:.3f} us per planned step "
          f"({1 / per_memo:,.0f} steps/s)")
    ratio = per_planned / per_decision
    print(f"(b)  InducedPolicy.decide (mapping included): {1e6 * per_decision:.2f} us per "
          f"decision ({1 / per_decision:,.0f}/s); ratio (a)/(b) {ratio:.1f}x "
          f"[{'PASS' if ratio >= TARGET else 'MISS'} >= {TARGET:g}x]; (a2)/(b) "
          f"{per_version / per_decision:.1f}x; (a')/(b) "
          f"{per_memo / per_decision:.2f}x")
    print(f"     the agent's policy step (decide + predict + progress check): "
          f"{1e6 * per_step:.2f} us ({1 / per_step:,.0f}/s); ratio (a) / it "
          f"{per_planned / per_step:.1f}x")


if __name__ == "__main__":
    main()
