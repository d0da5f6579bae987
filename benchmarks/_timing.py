"""What the benchmark scripts share: the best-of-N time of a call (wall or CPU), and the argparse
type of a positive count. Imported as a sibling module (`python benchmarks/bench_x.py` puts this folder
first on the path)."""

from __future__ import annotations

import argparse
import time
from typing import Callable


def best_of(fn: Callable[[], object], repeats: int = 5,
            clock: Callable[[], float] = time.perf_counter) -> float:
    """The shortest time of `repeats` calls of `fn` by `clock`, in seconds: the least disturbed
    by other work on the machine. `clock=time.process_time` counts this process's CPU only,
    which a loaded machine disturbs less than the wall clock (time spent waiting for a core
    is not counted)."""
    best = float("inf")
    for _ in range(repeats):
        start = clock()
        fn()
        best = min(best, clock() - start)
    return best


def positive_int(text: str) -> int:
    """An argparse `type` for counts: an integer >= 1, or a usage error naming the value."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value
