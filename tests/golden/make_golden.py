"""Write the golden learner runs that `tests/test_golden.py` compares fresh runs to.

    python tests/golden/make_golden.py

from the repository root (with `PYTHONPATH=.` if hierarl is installed from elsewhere). It
rewrites `tests/golden/obtain-<preset>.jsonl`: the records of `hierarl trials gripper --agent
obtain --spec <preset> --trials 150 --seed 0` without their wall-clock field, one JSON object a
line. Regenerate only on purpose -- when a change is meant to change what the learner computes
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


def golden_records(preset: str) -> list[dict]:
    """The records of the golden run of `preset`, wall time left out, as JSON would hold them
    (so a stored file and a fresh run compare like for like)."""
    from hierarl.domains import make_world
    from hierarl.experiments.spec import agent_spec
    from hierarl.experiments.trials import TrialRun

    entry = agent_spec("obtain", preset=preset, executor="persistent")
    run = TrialRun(make_world("gripper"), entry.factory(), GOLDEN_TRIALS, GOLDEN_SEED,
                   max_steps=1000, config={"spec_name": preset})
    records = run.run().records
    return [json.loads(json.dumps({k: v for k, v in r.items() if k != "wall_seconds"},
                                  sort_keys=True)) for r in records]


def main() -> None:
    for preset in GOLDEN_PRESETS:
        path = golden_path(preset)
        path.write_text("".join(json.dumps(r, sort_keys=True) + "\n"
                                for r in golden_records(preset)))
        print(f"wrote {path.relative_to(GOLDEN_DIR.parent.parent)}")


if __name__ == "__main__":
    main()
