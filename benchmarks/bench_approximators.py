"""Speed and accuracy of `ObliqueLinearTree` against the models it must beat.

Run as `python benchmarks/bench_approximators.py` (about ten seconds). Every ratio compares two
measurements taken in this run, printed beside the absolute rates, so it means the same on a
loaded or a faster machine.

(a) Hot-path speed on 7-dim inputs while the tree is one leaf, against `LinearLMS` (the plain NLMS
    unit the tree then is); ratio = the model's rate over LinearLMS's. Two streams: a nearly
    noise-free linear target, on which the split test stops at the fit tolerance, and a linear
    target buried in noise, on which every check runs the whole hyperplane search before the
    F-test refuses -- the worst case for a tree that stays one leaf, as the paper's did.
(b) Held-out MSE on oblique piecewise-linear targets: the tree (one online pass), one linear
    least-squares fit, and an axis-aligned model tree (CART partition, least squares in each
    leaf, fitted in batch) with the tree's leaf budget and with four times it; ratios are the
    other model's MSE over the tree's, so above 1 means the tree wins.
"""

from __future__ import annotations

import time

import numpy as np
from sklearn.tree import DecisionTreeRegressor

from hierarl.approximators import LinearLMS, ObliqueLinearTree

N_SPEED = 40_000
REPEATS = 5  # best of, interleaving the models, against other load on the machine
N_TRAIN, N_TEST = 20_000, 10_000


def _best_times(makers, xs, ys) -> tuple[list[float], list[float], list]:
    """Best `learn_one` and `predict_one` seconds over the stream for each model.

    Each repeat builds every model afresh and runs them one after another, so a burst of load
    from elsewhere hits all of them rather than one.
    """
    learn = [np.inf] * len(makers)
    predict = [np.inf] * len(makers)
    models: list = [None] * len(makers)
    for _ in range(REPEATS):
        for i, make in enumerate(makers):
            model = make()
            start = time.perf_counter()
            for x, y in zip(xs, ys):
                model.learn_one(x, y)
            learn[i] = min(learn[i], time.perf_counter() - start)
            start = time.perf_counter()
            for x in xs:
                model.predict_one(x)
            predict[i] = min(predict[i], time.perf_counter() - start)
            models[i] = model
    return learn, predict, models


def bench_speed() -> None:
    rng = np.random.default_rng(0)
    d = 7
    xs = list(rng.uniform(-1.0, 1.0, (N_SPEED, d)))
    w = rng.normal(size=d)
    signal = np.array([float(x @ w) for x in xs])
    print(f"(a) hot path, {d}-dim inputs, {N_SPEED} calls, best of {REPEATS}")
    print(f"    {'stream':<28}{'model':<16}{'learn_one/s':>12}{'ratio':>7}"
          f"{'predict_one/s':>15}{'ratio':>7}")
    makers = [
        lambda: LinearLMS(learning_rate=0.3, n_features=d),
        lambda: ObliqueLinearTree(learning_rate=0.3, n_features=d),
    ]
    for label, noise in [("linear, noise sd 0.01", 0.01), ("linear, noise sd 1 (worst)", 1.0)]:
        ys = [float(v) for v in signal + noise * rng.normal(size=N_SPEED)]
        learn, predict, models = _best_times(makers, xs, ys)
        names = ["LinearLMS", f"tree, {models[1].n_leaves_} leaf"]
        for i, name in enumerate(names):
            print(
                f"    {label if i == 0 else '':<28}{name:<16}{N_SPEED / learn[i]:>12,.0f}"
                f"{learn[0] / learn[i]:>7.2f}{N_SPEED / predict[i]:>15,.0f}"
                f"{predict[0] / predict[i]:>7.2f}"
            )


def _axis_model_tree(x, y, max_leaves: int):
    """An axis-aligned model tree: CART's partition with a least-squares linear fit per leaf."""
    cart = DecisionTreeRegressor(
        max_leaf_nodes=max(max_leaves, 2), min_samples_leaf=2 * (x.shape[1] + 1), random_state=0
    ).fit(x, y)
    leaves = cart.apply(x)
    fits = {leaf: _lstsq(x[leaves == leaf], y[leaves == leaf]) for leaf in np.unique(leaves)}

    def predict(xq: np.ndarray) -> np.ndarray:
        out = np.empty(xq.shape[0])
        where = cart.apply(xq)
        for leaf, (coef, intercept) in fits.items():
            mask = where == leaf
            out[mask] = xq[mask] @ coef + intercept
        return out

    return predict, cart.get_n_leaves()


def _lstsq(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    a = np.column_stack([x, np.ones(x.shape[0])])
    beta = np.linalg.lstsq(a, y, rcond=None)[0]
    return beta[:-1], float(beta[-1])


def _targets(rng: np.random.Generator):
    """Oblique piecewise-linear targets on [-1, 1]^3, none of whose boundaries is axis-aligned."""
    d = 3

    def unit(v):
        return v / np.linalg.norm(v)

    a = unit(np.array([1.0, 1.0, 1.0]))
    c = unit(np.array([1.0, -2.0, 0.5]))
    w1, w2 = rng.normal(size=d), rng.normal(size=d)
    u1, u2, u3 = (unit(rng.normal(size=d)) for _ in range(3))

    def jump(x):
        return np.where(x @ c > 0.2, x @ w1 + 1, x @ w2 - 1)

    def max3(x):
        return np.maximum(np.maximum(x @ u1, x @ u2 + 0.3), x @ u3 - 0.3)

    return d, [
        ("kink |a.x|, a=(1,1,1)/sqrt3", lambda x: np.abs(x @ a)),
        ("jump: two planes across c.x=0.2", jump),
        ("max of three planes", max3),
    ]


def bench_accuracy() -> None:
    rng = np.random.default_rng(1)
    d, targets = _targets(rng)
    print(f"\n(b) held-out MSE, {d}-dim inputs, {N_TRAIN} training samples with noise sd 0.01, "
          f"{N_TEST} noise-free test samples; L = the tree's leaves")
    print(f"    {'target':<34}{'tree':>10}{'L':>4}{'linear':>10}{'axis@L':>10}{'axis@4L':>10}"
          f"{'linear/tree':>13}{'axis@L/tree':>13}{'axis@4L/tree':>14}")
    for label, f in targets:
        x = rng.uniform(-1.0, 1.0, (N_TRAIN, d))
        y = f(x) + 0.01 * rng.normal(size=N_TRAIN)
        xt = rng.uniform(-1.0, 1.0, (N_TEST, d))
        yt = f(xt)
        tree = ObliqueLinearTree(learning_rate=0.3, random_state=0).fit(x, y)
        mse_tree = float(np.mean((tree.predict(xt) - yt) ** 2))
        coef, intercept = _lstsq(x, y)
        mse_lin = float(np.mean((xt @ coef + intercept - yt) ** 2))
        budget = tree.n_leaves_
        same, _ = _axis_model_tree(x, y, budget)
        more, _ = _axis_model_tree(x, y, 4 * budget)
        mse_same = float(np.mean((same(xt) - yt) ** 2))
        mse_more = float(np.mean((more(xt) - yt) ** 2))
        print(
            f"    {label:<34}{mse_tree:>10.2e}{budget:>4}{mse_lin:>10.2e}{mse_same:>10.2e}"
            f"{mse_more:>10.2e}{mse_lin / mse_tree:>13.1f}{mse_same / mse_tree:>13.1f}"
            f"{mse_more / mse_tree:>14.1f}"
        )


if __name__ == "__main__":
    start = time.perf_counter()
    bench_speed()
    bench_accuracy()
    print(f"\ntotal {time.perf_counter() - start:.1f} s")
