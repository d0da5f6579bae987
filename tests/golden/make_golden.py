"""Write the golden learner runs that `tests/test_golden.py` compares fresh runs to.

    python tests/golden/make_golden.py

from the repository root (with `PYTHONPATH=.` if hierarl is installed from elsewhere). It
rewrites `tests/golden/obtain-<preset>.jsonl`: the records of `hierarl trials gripper --agent
obtain --spec <preset> --trials 150 --seed 0` without their wall-clock field, one JSON object a
line; and `obtain-<preset>.q.json`: every activity's learned Q at the end of the run, for every
operator, at a fixed probe input. The records change only when a last-bit difference has grown
into another choice; the Q values show any difference at all (JSON writes a float's shortest
exact repr, so they compare exactly). Regenerate only on purpose -- when a change is meant to change what the learner computes
(its arithmetic, its random draws, the world) -- and say so in the commit: the files are the
evidence that a seed gives the same run on every install.
"""

from __future__ import annotations

import json
from pathlib import Path

GOLDEN_DIR = Path(__file__).resolve().parent
GOLDEN_PRESETS = ("utgoff-cohen-1998", "default")  # the paper's ATI (it splits), and the default
GOLDEN_TRIALS = 150
GOLDEN_SEED = 0


def golden_path(preset: str) -> Path:
    return GOLDEN_DIR / f"obtain-{preset}.jsonl"


def golden_run(preset: str) -> tuple[list[dict], dict[str, dict[str, float]]]:
    """The golden run of `preset`: its records (wall time left out) and its final Q values
    (`{activity: {operator: Q(probe)}}`, probe = `linspace(-1, 1, n_features)`), both as JSON
    would hold them, so a stored file and a fresh run compare like for like."""
    import numpy as np

    from hierarl.domains import make_world
    from hierarl.experiments.spec import agent_spec
    from hierarl.experiments.trials import TrialRun

    entry = agent_spec("obtain", preset=preset, executor="persistent")
    run = TrialRun(make_world("gripper"), entry.factory(), GOLDEN_TRIALS, GOLDEN_SEED,
                   max_steps=1000, config={"spec_name": preset})
    records = [{k: v for k, v in r.items() if k != "wall_seconds"} for r in run.run().records]
    q = {}
    for name, node in sorted(run.agent.nodes.items()):
        learner = node.learner
        probe = np.linspace(-1.0, 1.0, node.mapped.n_features)
        q[name] = dict(zip(learner.operator_names, learner.q_values(probe)))
    return json.loads(json.dumps(records, sort_keys=True)), json.loads(json.dumps(q))


def q_path(preset: str) -> Path:
    return GOLDEN_DIR / f"obtain-{preset}.q.json"


def main() -> None:
    for preset in GOLDEN_PRESETS:
        records, q = golden_run(preset)
        golden_path(preset).write_text("".join(json.dumps(r, sort_keys=True) + "\n"
                                               for r in records))
        q_path(preset).write_text(json.dumps(q, indent=1, sort_keys=True) + "\n")
        for path in (golden_path(preset), q_path(preset)):
            print(f"wrote {path.relative_to(GOLDEN_DIR.parent.parent)}")


if __name__ == "__main__":
    main()
