"""What the benchmark scripts share: the best-of-N wall time of a call, and the argparse type of
a positive count. Imported as a sibling module (`python benchmarks/bench_x.py` puts this folder
first on the path)."""

from __future__ import annotations

import argparse
import time
from typing import Callable


def best_of(fn: Callable[[], object], repeats: int = 5) -> float:
    """The shortest wall time of `repeats` calls of `fn`, in seconds: the least disturbed by
    other work on the machine."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def positive_int(text: str) -> int:
    """An argparse `type` for counts: an integer >= 1, or a usage error naming the value."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value
