"""The published result of Utgoff & Cohen (1998) and the improved default, at full length.

Slow (a few minutes on 2 cores): run with `python -m pytest -m slow`.
"""

import pytest

from hierarl.experiments.reproduction import summarize, utgoff_cohen_1998

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def rows():
    return {r["config"]: r for r in summarize(utgoff_cohen_1998(seeds=5, trials=2000, jobs=2))}


def test_faithful_preset_settles_near_two_like_the_paper(rows):
    paper = rows["paper"]
    assert 1.4 <= paper["last_blocks_mean"] <= 2.6
    assert paper["falls"]
    assert paper["failures_after_500"] == 0


def test_default_beats_the_paper(rows):
    assert rows["default"]["last_blocks_mean"] <= 1.2
    # once learned, a failure is rare: at most 1 in 5,000 trials after trial 500 (a root
    # Lift/Lower oscillation under gamma 0 can still reach the step cap; docs/design-notes.md)
    assert rows["default"]["failures_after_500"] <= 5 * 1500 / 5000


def test_stepwise_control_learns_worse_than_persistent(rows):
    assert rows["paper-stepwise"]["last_blocks_mean"] > rows["paper"]["last_blocks_mean"]
    assert all(s > p for s, p in zip(rows["paper-stepwise"]["per_seed"], rows["paper"]["per_seed"]))
