"""`TileCoder` hot-path speed, one sample at a time, as ratios to `LinearLMS` in the same run.

Run from the repository root: `python benchmarks/bench_tile.py [--samples N]`.

(a) `learn_one` per second with the paper's layout (10 layers x 3 bins, 8 inputs: the sonar
readings, dense table of 655,360 weights) on a stream of fresh random inputs, each one new (no
cached tiles), as a ratio to `LinearLMS.learn_one` on the same stream. Target >= 80,000/s.
(b) The same with hashed tiles (`memory_size=2**16`). (c) A Q-learning step's pair,
`predict_one(x)` then `learn_one(x, y)` on the same `x`, where the second reuses the tiles.
(d) A Q-learning step of the navigation tasks on fresh states: every operator's coder predicts
at the state, one learns -- 5 coders (one per action), and 10 for memory-guided exploration
(the old task's 5 beside them) -- with the coders sharing one tiling (a state's tiles computed
once per step) as a ratio to the same coders each with a tiling of its own (the tiles
computed once per coder, as before the tiling was shared), in the same run.
Targets print PASS / MISS and never fail the script: speed depends on the machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hierarl.approximators import LinearLMS, TileCoder
from hierarl.approximators.tile import _TileGrid

TARGET = 80_000


def _learn_rate(model, X, y) -> float:
    learn = model.learn_one
    t0 = time.perf_counter()
    for x, t in zip(X, y):
        learn(x, t)
    return len(X) / (time.perf_counter() - t0)


def _pair_rate(model, X, y) -> float:
    learn, predict = model.learn_one, model.predict_one
    t0 = time.perf_counter()
    for x, t in zip(X, y):
        predict(x)
        learn(x, t)
    return len(X) / (time.perf_counter() - t0)


def _q_step_rate(coders, X, y) -> float:
    predictors, n = [c.predict_one for c in coders], min(5, len(coders))
    t0 = time.perf_counter()
    for x, t in zip(X, y):
        q = [predict(x) for predict in predictors]
        a = max(range(n), key=q.__getitem__)
        coders[a].learn_one(x, t)
    return len(X) / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100_000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    X = list(rng.random((args.samples, 8)))
    y = [float(v) for v in rng.standard_normal(args.samples)]
    paper = TileCoder.layout("peterson-2001")
    base = _learn_rate(LinearLMS(learning_rate=0.1, n_features=8), X, y)
    print(f"baseline LinearLMS.learn_one: {base:,.0f}/s")
    for label, model, rate_of in [
        ("(a) learn_one, dense", paper(learning_rate=0.1, n_features=8), _learn_rate),
        ("(b) learn_one, hashed 2**16", paper(learning_rate=0.1, n_features=8,
                                              memory_size=1 << 16), _learn_rate),
        ("(c) predict_one + learn_one", paper(learning_rate=0.1, n_features=8), _pair_rate),
    ]:
        rate = rate_of(model, X, y)
        verdict = "" if label.startswith("(c)") else \
            f" target >= {TARGET:,}: {'PASS' if rate >= TARGET else 'MISS'}"
        print(f"{label}: {rate:,.0f}/s ({rate / base:.2f} x LinearLMS){verdict}")
    steps = X[: max(len(X) // 5, 1)]
    for n, label in [(5, "one Q function, 5 actions"), (10, "memory-guided, 5 + 5 old")]:
        shared = [paper(learning_rate=0.1, n_features=8) for _ in range(n)]
        private = [paper(learning_rate=0.1, n_features=8) for _ in range(n)]
        for coder in private:  # a tiling of its own each, as every coder had before
            coder._tile_grid = _TileGrid(*coder._tile_grid._args)
        own = _q_step_rate(private, steps, y)
        one = _q_step_rate(shared, steps, y)
        print(f"(d) Q step, {label}: shared tiling {one:,.0f} steps/s, a tiling per coder "
              f"{own:,.0f} steps/s: {one / own:.2f} x")


if __name__ == "__main__":
    main()
