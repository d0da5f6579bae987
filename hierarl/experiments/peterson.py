"""Peterson, Owens & Carroll (2001), Section 5, measured: wall avoidance shaped into wall following.

Per seed: one learner is trained on wall avoidance; then wall following is learned three ways
from the same start -- from scratch, by direct transfer of the avoidance Q values, and by
memory-guided exploration over them (W1 = 1, W2 = 0.1 decaying to 0 by 50,000 steps) -- each
with the same spec, world and a generator of its own (`[seed, method number]`), so the methods
differ only in how they use the old values. Recorded per block of 1,000 steps: the share of
steps spent wall following (the paper's Figures 1, 2, 6, 7) and the collisions.

Steps to criterion: the steps until the first `window` consecutive blocks in which at least
`criterion` of the steps are wall following; a run that never gets there counts as its whole
length and is reported as censored. The paper's figures: 20,000 (memory-guided), 50,000
(scratch), more than 200,000 (direct transfer).

The experiment engine's specs describe trial runs of a hierarchy toward a goal; this is one
continuing run per task with a transfer between them, so it is a runner of its own,
`hierarl reproduce peterson-2001 [--config NAME]`, with the run records as JSON.

Named configurations (`PETERSON_CONFIGS`):

* `room-10` (the default): the empty 10 x 10 room, sonar range 2, 30,000 avoidance steps,
  60,000 following steps, criterion 80 % over 3 blocks, alpha 0.2, gamma 0.9, epsilon 0.05.
  Measured, wall following from scratch is easy here: a robot that must keep moving meets a
  wall within a few steps, 27 % of the floor is in the +1 band, and it ends at 94 %.
* `sparse-walls`, chosen before it was measured, on the paper's grounds: (1) its learning
  curves (Figures 1, 6, 7) are drawn on an axis of the share wall following that ends at 60 %
  and run to 200,000 steps, so in its arena a robot spends much of its time away from walls
  and learning takes tens of thousands of steps -- here the room is 20 x 20 with the same robot
  and sonar range, so the +1 band is 14 % of the floor and from most of it no sonar sees a
  wall; (2) its criterion cannot be 80 % on such curves: 50 % over 3 blocks of 1,000 steps;
  (3) 150,000 following steps (scratch took 50,000 in the paper, direct transfer "more than
  200,000"); (4) the discount of its analysis, 0.95; (5) 50,000 avoidance steps, because a
  larger room has fewer collisions to learn from and the paper notes that shaping depends on
  how fully the first task was learned. alpha 0.2 and epsilon 0.05 stay (the paper's 0.5 is
  the best step size of its tabular decision task, not of the CMAC). Measured, it did not make
  the task hard: the avoidance learner already runs along the walls half the time there, and
  scratch reaches the criterion in 3,400 steps (experiments/README.md).
* `obstacle-field`: `room-10` in the random arena (a field of 8 boxes and discs per seed), the
  one setting where scratch took more than a few thousand steps and memory guidance was ahead
  on seeds 0-4; named after that observation, to be tested on fresh seeds (`first_seed`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hierarl.activities.exploration import EpsilonGreedy
from hierarl.errors import SpecError
from hierarl.experiments.stats import block_statistics
from hierarl.domains.navigation.tasks import (WALL_AVOIDANCE, WALL_FOLLOWING, navigation_learner,
                                              navigation_spec, run_task)
from hierarl.shaping.transfer import TRANSFERS, MemoryGuided, transfer_learner
from hierarl.domains.navigation.world import Navigation

__all__ = ["peterson_2001_run", "peterson_2001", "summarize_peterson", "plot_peterson",
           "PETERSON_CONFIGS"]

PUBLISHED_STEPS = {"memory-guided": "20,000", "scratch": "50,000", "direct": "> 200,000"}
"""The paper's steps to learn wall following, by method."""


PETERSON_CONFIGS: dict[str, dict[str, Any]] = {
    "room-10": {},
    "sparse-walls": {"size": 20.0, "avoidance_steps": 50_000, "following_steps": 150_000,
                     "criterion": 0.5, "gamma": 0.95},
    "obstacle-field": {"arena": "random"},
}
"""Named settings of `peterson_2001_run` (its keyword arguments; the reasons are in the module
docstring): `room-10` is its defaults."""


def peterson_2001_run(seed: int, *, arena: str = "empty", size: float = 10.0,
                      sonar_range: float = 2.0, avoidance_steps: int = 30_000,
                      following_steps: int = 60_000, block: int = 1000, criterion: float = 0.8,
                      window: int = 3, alpha: float = 0.2, gamma: float = 0.9,
                      epsilon: float = 0.05, guide: MemoryGuided = MemoryGuided()) -> dict[str, Any]:
    """One seed: wall avoidance, then wall following by every transfer method."""
    spec = navigation_spec(alpha, gamma, EpsilonGreedy(epsilon))
    world = Navigation(arena, seed=seed, size=size, sonar_range=sonar_range)
    old = navigation_learner(world, spec, "avoid")
    avoidance = run_task(world, WALL_AVOIDANCE, old, avoidance_steps,
                         np.random.default_rng([seed, len(TRANSFERS)]), block=block)
    methods = {}
    for i, method in enumerate(TRANSFERS):
        learner = transfer_learner(navigation_learner(world, spec, "follow"), old, method, guide)
        record = run_task(world, WALL_FOLLOWING, learner, following_steps,
                          np.random.default_rng([seed, i]), block=block)
        reached = record.steps_to(criterion, window)
        methods[method] = {"following": record.following, "collisions": record.collisions,
                           "steps_to_criterion": reached if reached is not None else following_steps,
                           "censored": reached is None}
    return {"seed": seed, "arena": arena, "size": size, "sonar_range": sonar_range,
            "block": block, "criterion": criterion, "window": window,
            "avoidance": {"collisions": avoidance.collisions, "following": avoidance.following},
            "methods": methods}


def peterson_2001(seeds: int = 5, jobs: int = 2, config: str = "room-10", first_seed: int = 0,
                  **kwargs: Any) -> list[dict[str, Any]]:
    """`peterson_2001_run` for seeds `first_seed` .. `first_seed + seeds - 1` under the named
    configuration `config` (`PETERSON_CONFIGS`; `kwargs` override its settings), on `jobs`
    worker processes."""
    from joblib import Parallel, delayed

    if config not in PETERSON_CONFIGS:
        raise SpecError(f"peterson-2001 config={config!r}; valid configurations are "
                        f"{sorted(PETERSON_CONFIGS)}")
    settings = {**PETERSON_CONFIGS[config], **kwargs}
    runs = Parallel(n_jobs=jobs)(delayed(peterson_2001_run)(s, **settings)
                                 for s in range(first_seed, first_seed + seeds))
    for run in runs:
        run["config"] = config
    return runs


def summarize_peterson(runs: list[dict[str, Any]], confidence: float = 0.95) -> list[dict[str, Any]]:
    """Per method: mean steps to criterion over seeds with a bootstrap interval, the censored
    runs, the final wall-following share and the paper's figure."""
    rows = []
    for method in TRANSFERS:
        steps = np.array([[r["methods"][method]["steps_to_criterion"]] for r in runs], float)
        if len(runs) > 1 and np.ptp(steps) > 0:  # a bootstrap of equal values is degenerate
            stats = block_statistics(steps, confidence, rng=0, block=1)[0]
            low, high = stats.mean_low, stats.mean_high
        else:
            low = high = float(steps[0, 0])
        last = [np.mean(r["methods"][method]["following"][-10:]) for r in runs]
        rows.append({"method": method, "steps_mean": float(steps.mean()), "steps_low": low,
                     "steps_high": high, "per_seed": [int(v) for v in steps[:, 0]],
                     "censored": sum(r["methods"][method]["censored"] for r in runs),
                     "final_following": float(np.mean(last)),
                     "paper": PUBLISHED_STEPS[method]})
    return rows


def plot_peterson(runs: list[dict[str, Any]], path: str) -> None:
    """The share of steps spent wall following against steps, mean over seeds with the range
    of the seeds shaded, one line per method (the paper's Figures 1, 2, 6 and 7 in one)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    block = runs[0]["block"]
    for method in TRANSFERS:
        curves = np.array([r["methods"][method]["following"] for r in runs]) * 100
        steps = block * np.arange(1, curves.shape[1] + 1)
        ax.plot(steps, curves.mean(axis=0), label=method)
        ax.fill_between(steps, curves.min(axis=0), curves.max(axis=0), alpha=0.2)
    ax.axhline(runs[0]["criterion"] * 100, color="gray", ls=":", lw=1, label="criterion")
    ax.set_xlabel("wall-following steps")
    ax.set_ylabel("% of steps wall following")
    ax.set_ylim(0, 100)
    ax.set_title(f"Wall following after wall avoidance ({len(runs)} seeds, "
                 f"{runs[0].get('config', runs[0]['arena'])})")
    ax.legend(loc="lower right")
    fig.savefig(path, dpi=100)
