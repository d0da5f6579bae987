"""Reproduce Utgoff & Cohen (1998), Figure 3, and measure the improved default beside it.

    python experiments/reproduce_utgoff_cohen_1998.py [--seeds 5] [--trials 2000] [--jobs 2]

Runs the Obtain hierarchy on GripperBlock for each configuration and seed (in parallel with
joblib; each run is seeded only by its seed, so results do not depend on the number of jobs),
then prints, per configuration, the mean over seeds of the last 10 blocks of 50 trials, the
per-seed values, the first block, and the number of failed (capped) trials from trial 500 on. With
`--out FILE` it also writes the numbers as JSON.

Configurations: `paper` (QSpec.utgoff_cohen_1998(), persistent control), `default` (QSpec(),
persistent control), `paper-stepwise` (the paper's spec under its first, stepwise control).
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from joblib import Parallel, delayed

from hierarl import GripperBlock, QSpec, run_trials
from hierarl.examples import obtain

CONFIGS = {
    "paper": (QSpec.utgoff_cohen_1998, "persistent"),
    "default": (QSpec, "persistent"),
    "paper-stepwise": (QSpec.utgoff_cohen_1998, "stepwise"),
}


def _one(config: str, seed: int, trials: int) -> dict:
    spec, executor = CONFIGS[config]
    world = GripperBlock()
    summary = run_trials(world, obtain(world), trials, seed, spec=spec(),
                         executor=executor).summary()
    return {"config": config, "seed": seed, "last10": summary["last_blocks_mean"],
            "first_block": summary["blocks"][0], "blocks": summary["blocks"],
            "failures_after_500": summary["failures_after_settled"],
            "steps_per_second": summary["steps_per_second"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--trials", type=int, default=2000)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=list(CONFIGS))
    parser.add_argument("--out", help="write the results as JSON here")
    args = parser.parse_args()
    runs = Parallel(n_jobs=args.jobs)(
        delayed(_one)(c, s, args.trials) for c in args.configs for s in range(args.seeds))
    print(f"{'config':16} {'last-10-block mean':>19} {'per seed':40} {'first':>6} {'failed>500':>10}")
    for c in args.configs:
        rs = [r for r in runs if r["config"] == c]
        per = " ".join(f"{r['last10']:.2f}" for r in rs)
        print(f"{c:16} {np.mean([r['last10'] for r in rs]):19.3f} {per:40} "
              f"{np.mean([r['first_block'] for r in rs]):6.2f} {sum(r['failures_after_500'] for r in rs):10d}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(runs, f, indent=1)


if __name__ == "__main__":
    main()
