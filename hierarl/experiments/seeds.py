"""Named seed streams: every random stream of an experiment derived from its seed and names.

A stream is identified by the experiment's seed and a path of *names* -- a curriculum's name,
a run index, "learner", "test-starts" -- never by a position in a list, so that adding an entry
to a spec, or reordering its entries, leaves every other entry's numbers unchanged. Integer
names (run and seed indices) are entropy words as they are, so `stream(seed, k)` is
`SeedSequence([seed, k])`, the stream the trial procedure has always used; any other name is
hashed to a 128-bit word, which no index of a realistic experiment can equal.
"""

from __future__ import annotations

import hashlib
from typing import Annotated, Union

import numpy as np
from pydantic import Field

from hierarl.errors import SpecError

__all__ = ["Name", "MAX_SEEDS", "SeedCount", "entropy", "stream", "generator"]

Name = Union[int, str]

MAX_SEEDS = 10_000
"""The most seeds a spec may ask for: beyond it a typo (`seeds = 1000000000`) would expand into
more cells than memory holds before the first run, and no statistic here needs more."""

SeedCount = Annotated[int, Field(ge=1, le=MAX_SEEDS)]
"""The `seeds` field of every spec: how many seed indices 0 .. seeds-1 each entry runs."""


def _word(name: Name) -> int:
    if isinstance(name, bool) or not isinstance(name, (int, np.integer, str)):
        raise SpecError(f"a seed stream is named by integers and strings, got {name!r}")
    if isinstance(name, str):
        return int.from_bytes(hashlib.sha256(name.encode()).digest()[:16], "big")
    if name < 0:
        raise SpecError(f"an integer seed-stream name must be >= 0, got {name}")
    return int(name)


def entropy(seed: int, *names: Name) -> list[int]:
    """The entropy words of the stream `names` under `seed` (what `TrialRun` takes as seed)."""
    return [_word(seed), *map(_word, names)]


def stream(seed: int, *names: Name) -> np.random.SeedSequence:
    """The `SeedSequence` of the stream `names` under the experiment seed `seed`."""
    return np.random.SeedSequence(entropy(seed, *names))


def generator(seed: int, *names: Name) -> np.random.Generator:
    """A generator drawing from `stream(seed, *names)`."""
    return np.random.default_rng(stream(seed, *names))
