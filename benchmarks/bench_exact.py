"""What pinned arithmetic costs: `hierarl.approximators.exact` against the numpy/BLAS/LAPACK
calls it replaced, at the sizes an ATI uses.

Run as `python benchmarks/bench_exact.py` (about ten seconds). Each line is the best-of-5 time
per call of the exact version and of numpy's, measured in this run, and their ratio (above 1:
exact is slower). Sizes: a 7-feature dot (the hot path, every decision: one per operator's
prediction, two per update), least squares on a 200 x 7 buffer (the split test, twice per
check of a leaf), one 8 x 8 solve (EM), a batch of 240 such solves (the threshold scan), and a
7 x 7 symmetric eigendecomposition (the principal Hessian directions).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import best_of  # noqa: E402

from hierarl.approximators import exact  # noqa: E402


def _per_call(fn, n: int) -> float:
    def loop():
        for _ in range(n):
            fn()
    return best_of(loop) / n


def main() -> None:
    rng = np.random.default_rng(0)
    c, x = rng.standard_normal(7), rng.standard_normal(7)
    buf, y = rng.standard_normal((200, 7)), rng.standard_normal(200)
    buf -= buf.mean(axis=0)
    m = rng.standard_normal((20, 8))
    g, b = m.T @ m + np.eye(8), rng.standard_normal(8)
    gb, bb = np.broadcast_to(g, (240, 8, 8)).copy(), np.broadcast_to(b, (240, 8)).copy()
    sym = g[:7, :7]
    cases = [
        ("dot, 7 features (hot path)", lambda: exact.dot(c, x), lambda: c.dot(x), 20000),
        ("lstsq 200 x 7, rcond 1e-6", lambda: exact.lstsq(buf, y, 1e-6),
         lambda: np.linalg.lstsq(buf, y, rcond=1e-6), 300),
        ("solve 8 x 8", lambda: exact.solve_spd(g, b), lambda: np.linalg.solve(g, b), 2000),
        ("240 batched solves 8 x 8", lambda: exact.solve_spd(gb, bb),
         lambda: np.linalg.solve(gb, bb[:, :, None]), 100),
        ("eigh 7 x 7", lambda: exact.eigh(sym), lambda: np.linalg.eigh(sym), 300),
    ]
    print(f"{'operation':32s} {'exact':>10s} {'numpy':>10s} {'ratio':>7s}")
    for name, ours, theirs, n in cases:
        t_ours, t_theirs = _per_call(ours, n), _per_call(theirs, n)
        print(f"{name:32s} {t_ours * 1e6:8.1f} us {t_theirs * 1e6:8.1f} us {t_ours / t_theirs:7.2f}")


if __name__ == "__main__":
    main()
