"""`Advection` world steps per second at 500 cells, against the bare numpy shift in one run.

Run as `python benchmarks/bench_advection.py [--steps N]` (a few seconds). Target: >= 20,000
world steps per second at 500 cells.

(a) The baseline: the floor of any CFL-1 upwind step, a loop of the bare shift `u[1:] = u[:-1]`
    and the two source additions on a 500-float array, nothing else. Best of 5.
(b) `Advection(500).step(k)` over a pre-drawn random sequence of actuator levels: the shift, the
    forcing (one sine), the probes, the window's L2 cost and the observation tuple. Best of 5.
(c) `Advection(500).apply(c)` with the oracle's `cancelling_control()` computed each step, the
    model-based controller's and the oracle's path.
Printed: each rate, and (b) and (c) as ratios to (a), so the ratio means the same on a loaded
machine.
"""

from __future__ import annotations

import argparse

import numpy as np

from hierarl.domains.advection.world import Advection

from _timing import best_of

REPEATS = 5


def best_rate(loop, steps: int) -> float:
    return steps / best_of(loop, REPEATS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50_000)
    parser.add_argument("--cells", type=int, default=500)
    args = parser.parse_args()
    n, cells = args.steps, args.cells

    u = np.zeros(cells)

    def bare() -> None:
        for _ in range(n):
            u[1:] = u[:-1]
            u[0] = 0.0
            u[50] += 0.1
            u[182] += 0.1

    world = Advection(cells)
    rng = np.random.default_rng(0)
    world.reset(rng)
    levels = rng.integers(0, len(world.levels), n).tolist()
    step, apply, oracle = world.step, world.apply, world.cancelling_control

    def discrete() -> None:
        for k in levels:
            step(k)

    def with_oracle() -> None:
        for _ in range(n):
            apply(oracle())

    base = best_rate(bare, n)
    rates = {"step(level)": best_rate(discrete, n), "apply(oracle)": best_rate(with_oracle, n)}
    print(f"bare shift + sources, {cells} cells: {base:,.0f} steps/s (baseline)")
    for name, rate in rates.items():
        verdict = "meets" if rate >= 20_000 else "MISSES"
        print(f"Advection({cells}).{name}: {rate:,.0f} steps/s = {rate / base:.2f} x baseline "
              f"({verdict} the 20,000/s target)")


if __name__ == "__main__":
    main()
