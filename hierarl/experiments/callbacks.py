"""One callback protocol for what watches an experiment: progress lines, policy files, tests.

After Stable-Baselines3's `BaseCallback`: an object with one method per moment, each a no-op
by default, so a callback overrides only the moments it cares about and the engine calls every
moment unconditionally. `CallbackList` runs several in order.

The moments, in the order the engine reaches them:

* `on_start(total, complete)`: the cells are counted; `complete` of `total` are already in the
  store and will be skipped.
* `before_commit(outcome)`: a cell came back and is about to be committed. Whatever a callback
  writes here (a comparison's policy file) exists once the cell counts as complete, so a kill
  in between leaves the cell to be recomputed, not the file missing.
* `on_result(outcome)`: the cell is committed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

if TYPE_CHECKING:
    from hierarl.experiments.engine import RunOutcome

__all__ = ["Callback", "CallbackList"]


class Callback:
    """A no-op at every moment; subclass and override the moments you need."""

    def on_start(self, total: int, complete: int) -> None:
        """The experiment's cells are counted; `complete` of them will be skipped."""

    def before_commit(self, outcome: "RunOutcome") -> None:
        """A cell is back from its worker and not yet committed to its store."""

    def on_result(self, outcome: "RunOutcome") -> None:
        """A cell is committed to its store."""


class CallbackList(Callback):
    """Several callbacks, each told of every moment in order."""

    def __init__(self, callbacks: Sequence[Callback]):
        self.callbacks = list(callbacks)

    def on_start(self, total: int, complete: int) -> None:
        for c in self.callbacks:
            c.on_start(total, complete)

    def before_commit(self, outcome: "RunOutcome") -> None:
        for c in self.callbacks:
            c.before_commit(outcome)

    def on_result(self, outcome: "RunOutcome") -> None:
        for c in self.callbacks:
            c.on_result(outcome)
