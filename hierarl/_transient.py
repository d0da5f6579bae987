"""Memos that a pickle leaves out: a checkpoint holds what a run learned, not what it can
recompute.

A memo (a mapped-state cache, a planner's estimates and plans) refills within a few trials, yet
after a long run it can be most of a pickle's bytes and time: the `MappedState` memo was 2.2 of
3.3 MB and 1.1 of 1.5 s of a checkpoint after 1,000 trials (issue 15). A class that derives
from `Transient` names its memo attributes in `_transient`; pickling writes each as an empty
container of its own type (None stays None: a memo that is off), and the unpickled object
refills it lazily, exactly as a fresh one does. The memo must therefore be a pure cache: what
it returns must not depend on whether an entry was computed now or remembered.
"""

from __future__ import annotations

from typing import ClassVar

__all__ = ["Transient"]


class Transient:
    """Mixin: `__getstate__` writes the attributes named in `_transient` emptied."""

    _transient: ClassVar[tuple[str, ...]] = ()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for name in self._transient:
            memo = state.get(name)
            if memo is not None:
                state[name] = type(memo)()
        return state
