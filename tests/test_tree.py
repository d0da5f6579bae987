"""`ObliqueLinearTree`: stays one linear unit on linear targets, splits obliquely where it must."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.base import clone
from sklearn.exceptions import NotFittedError

from hierarl.approximators.linear import LinearLMS
from hierarl.approximators.tree import ObliqueLinearTree


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _linear_fit_mse(x, y, xt, yt) -> float:
    """Held-out MSE of the best single linear least-squares fit to the training data."""
    beta = np.linalg.lstsq(np.column_stack([x, np.ones(len(x))]), y, rcond=None)[0]
    return float(np.mean((np.column_stack([xt, np.ones(len(xt))]) @ beta - yt) ** 2))


def _stream(model, x, y) -> None:
    for xi, yi in zip(x, y):
        model.learn_one(xi, float(yi))


# ---------------------------------------------------------------------- linear targets stay linear


@pytest.mark.parametrize("d", [1, 3, 7])
def test_linear_target_with_small_noise_stays_one_accurate_leaf(d):
    rng = np.random.default_rng(d)
    w, noise = rng.normal(size=d), 0.05
    x = rng.uniform(-1, 1, (5000, d))
    y = x @ w + 2.0 + noise * rng.normal(size=len(x))
    tree = ObliqueLinearTree(learning_rate=0.3).fit(x, y)
    assert tree.n_leaves_ == 1 and tree.depth_ == 0 and tree.splits_ == []
    xt = rng.uniform(-1, 1, (1000, d))
    assert np.mean((tree.predict(xt) - (xt @ w + 2.0)) ** 2) < noise**2


@pytest.mark.parametrize("noise", ["gaussian", "uniform", "student_t3"])
@pytest.mark.parametrize("d", [1, 2, 7])
def test_noisy_linear_target_never_splits(d, noise):
    """Noise as large as the signal makes every check run the full search; the F-test and the
    outlier trimming must still refuse, heavy tails included."""
    for seed in range(3):
        rng = np.random.default_rng(100 * d + seed)
        x = rng.uniform(-1, 1, (5000, d))
        eps = {
            "gaussian": rng.normal(size=len(x)),
            "uniform": rng.uniform(-2, 2, len(x)),
            "student_t3": rng.standard_t(3, size=len(x)),
        }[noise]
        tree = ObliqueLinearTree(learning_rate=0.3, random_state=seed)
        tree.fit(x, x @ rng.normal(size=d) + eps)
        assert tree.n_leaves_ == 1


def test_single_leaf_is_exactly_linear_lms():
    """While the tree is one leaf it is the paper's linear unit, to the last bit."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (3000, 5))
    y = np.sin(3 * x[:, 0]) + x[:, 1] ** 2  # nonlinear: only max_depth keeps it one leaf
    tree = ObliqueLinearTree(learning_rate=0.4, n_features=5, max_depth=0)
    lms = LinearLMS(learning_rate=0.4, n_features=5)
    _stream(tree, x, y)
    _stream(lms, x, y)
    assert tree.n_leaves_ == 1
    np.testing.assert_array_equal(tree.predict(x[:200]), lms.predict(x[:200]))


def test_max_leaves_one_never_splits_where_the_default_tree_does():
    """A kinked target the default tree splits within a few thousand samples: held at one leaf
    the tree takes every sample into its single NLMS unit and stays exactly `LinearLMS`."""
    rng = np.random.default_rng(4)
    x = rng.uniform(-1, 1, (20_000, 3))
    y = 3 * np.abs(x @ _unit(np.array([1.0, -1.0, 0.5])))
    free = ObliqueLinearTree(learning_rate=0.3, n_features=3)
    held = ObliqueLinearTree(learning_rate=0.3, n_features=3, max_leaves=1)
    lms = LinearLMS(learning_rate=0.3, n_features=3)
    for model in (free, held, lms):
        _stream(model, x, y)
    assert free.n_leaves_ >= 2
    assert held.n_leaves_ == 1 and held.depth_ == 0 and held.splits_ == []
    np.testing.assert_array_equal(held.predict(x[:300]), lms.predict(x[:300]))


def test_configured_fixes_parameters_checks_them_and_pickles():
    from hierarl.approximators import Configured

    factory = Configured(ObliqueLinearTree, max_leaves=1, buffer_size=150)
    tree = factory(learning_rate=0.3, n_features=4)
    assert isinstance(tree, ObliqueLinearTree)
    assert (tree.learning_rate, tree.max_leaves, tree.buffer_size) == (0.3, 1, 150)
    assert tree.predict_one(np.zeros(4)) == 0.0  # allocated for 4 features
    assert repr(factory) == "ObliqueLinearTree(max_leaves=1, buffer_size=150)"
    assert factory == Configured(ObliqueLinearTree, buffer_size=150, max_leaves=1)
    assert factory != Configured(ObliqueLinearTree, max_leaves=2)
    assert pickle.loads(pickle.dumps(factory)) == factory
    with pytest.raises(ValueError, match="max_leaves"):
        Configured(ObliqueLinearTree, max_leaves=0)
    with pytest.raises(TypeError, match="learning_rate"):
        Configured(ObliqueLinearTree, learning_rate=0.5)


# ---------------------------------------------------------------------- oblique targets split


@pytest.mark.parametrize("d", [2, 3, 4])
def test_kink_along_oblique_direction_splits_on_it(d):
    rng = np.random.default_rng(d)
    a = _unit(np.ones(d) + 0.3 * rng.normal(size=d))  # far from every axis
    x, xt = rng.uniform(-1, 1, (10_000, d)), rng.uniform(-1, 1, (4000, d))
    y, yt = np.abs(x @ a) + 0.01 * rng.normal(size=len(x)), np.abs(xt @ a)
    tree = ObliqueLinearTree(learning_rate=0.3).fit(x, y)
    assert tree.n_leaves_ >= 2
    normal, offset = tree.splits_[0]
    assert abs(normal @ a) > 0.99 and abs(offset) < 0.05
    mse = np.mean((tree.predict(xt) - yt) ** 2)
    assert mse < _linear_fit_mse(x, y, xt, yt) / 5


@pytest.mark.parametrize("d", [2, 3, 4])
def test_two_planes_across_oblique_boundary(d):
    """A jump between two different linear functions on either side of `c.x = 0.2`."""
    rng = np.random.default_rng(10 + d)
    c = _unit(np.ones(d) - 2.0 * (np.arange(d) % 2))
    w1, w2 = rng.normal(size=d), rng.normal(size=d)

    def f(z):
        return np.where(z @ c > 0.2, z @ w1 + 1.0, z @ w2 - 1.0)

    x, xt = rng.uniform(-1, 1, (10_000, d)), rng.uniform(-1, 1, (4000, d))
    y, yt = f(x), f(xt)
    tree = ObliqueLinearTree(learning_rate=0.3).fit(x, y)
    normal, offset = tree.splits_[0]
    assert abs(normal @ c) > 0.99 and abs(abs(offset) - 0.2) < 0.05
    mse = np.mean((tree.predict(xt) - yt) ** 2)
    assert mse < _linear_fit_mse(x, y, xt, yt) / 5


def test_split_improves_prediction_at_once():
    """Children start from least-squares fits on the buffer, so the split helps immediately
    instead of restarting from zero."""
    rng = np.random.default_rng(3)
    a = _unit(np.array([1.0, 2.0, -1.0]))
    x, xt = rng.uniform(-1, 1, (5000, 3)), rng.uniform(-1, 1, (2000, 3))
    y, yt = np.abs(x @ a), np.abs(xt @ a)
    tree = ObliqueLinearTree(learning_rate=0.3, n_features=3)
    for xi, yi in zip(x, y):
        before = np.mean((tree.predict(xt) - yt) ** 2) if tree.n_leaves_ == 1 else None
        tree.learn_one(xi, float(yi))
        if tree.n_leaves_ > 1:
            break
    assert tree.n_leaves_ == 2
    assert np.mean((tree.predict(xt) - yt) ** 2) < before / 10


def test_split_follows_a_boundary_that_moves():
    """Q-values change as learning goes on. A split whose children are both leaves is re-fitted
    on their pooled buffers, so it moves with the boundary instead of needing new leaves.

    Each seed's split must follow the boundary; the held-out error is judged on the mean of
    three seeds, because where within 0.05 of the boundary one run's last re-fit stops is a
    matter of which samples its buffers hold at the check."""
    c = _unit(np.array([1.0, 1.0]))

    def f(z, boundary):
        return np.where(z @ c > boundary, z @ np.array([1.0, 2.0]) + 1.0, -z[:, 0] - 1.0)

    mses = []
    for seed in (8, 9, 10):
        rng = np.random.default_rng(seed)
        early, late = rng.uniform(-1, 1, (3000, 2)), rng.uniform(-1, 1, (6000, 2))
        tree = ObliqueLinearTree(learning_rate=0.3, max_leaves=2)
        tree.fit(np.r_[early, late], np.r_[f(early, 0.4), f(late, -0.4)])
        normal, offset = tree.splits_[0]
        assert abs(normal @ c) > 0.99
        assert abs(np.sign(normal @ c) * offset - (-0.4)) < 0.05
        xt = rng.uniform(-1, 1, (2000, 2))
        mses.append(np.mean((tree.predict(xt) - f(xt, -0.4)) ** 2))
    assert np.mean(mses) < 0.02, mses


# ---------------------------------------------------------------------- limits


def _many_pieces(rng, n=6000):
    x = rng.uniform(-1, 1, (n, 2))
    return x, np.sin(4 * x[:, 0]) + np.abs(x @ _unit(np.array([1.0, -1.0]))) * 3


@pytest.mark.parametrize("max_leaves", [2, 3, 5])
def test_max_leaves_is_reached_and_respected(max_leaves):
    x, y = _many_pieces(np.random.default_rng(0))
    tree = ObliqueLinearTree(learning_rate=0.3, max_leaves=max_leaves, max_depth=10).fit(x, y)
    assert tree.n_leaves_ == max_leaves


@pytest.mark.parametrize("max_depth", [0, 1, 2])
def test_max_depth_is_respected(max_depth):
    x, y = _many_pieces(np.random.default_rng(1))
    tree = ObliqueLinearTree(learning_rate=0.3, max_depth=max_depth, max_leaves=64).fit(x, y)
    assert tree.depth_ == max_depth
    assert tree.n_leaves_ <= 2**max_depth


# ---------------------------------------------------------------------- determinism


def test_same_seed_and_data_give_the_same_tree():
    x, y = _many_pieces(np.random.default_rng(2))
    xt = np.random.default_rng(3).uniform(-1, 1, (500, 2))
    first = ObliqueLinearTree(learning_rate=0.3, random_state=7).fit(x, y)
    second = ObliqueLinearTree(learning_rate=0.3, random_state=7).fit(x, y)
    assert first.n_leaves_ > 1
    np.testing.assert_array_equal(first.predict(xt), second.predict(xt))
    # `fit` starts afresh, seed included.
    np.testing.assert_array_equal(first.fit(x, y).predict(xt), second.predict(xt))


def test_pickle_round_trip_keeps_predictions_and_learning():
    x, y = _many_pieces(np.random.default_rng(4))
    tree = ObliqueLinearTree(learning_rate=0.3).fit(x[:3000], y[:3000])
    copy = pickle.loads(pickle.dumps(tree))
    _stream(tree, x[3000:], y[3000:])
    _stream(copy, x[3000:], y[3000:])
    np.testing.assert_array_equal(tree.predict(x[:300]), copy.predict(x[:300]))


# ---------------------------------------------------------------------- scikit-learn conventions


def test_clone_gives_an_unfitted_copy_with_the_same_params():
    tree = ObliqueLinearTree(learning_rate=0.2, buffer_size=150, max_leaves=4, random_state=3)
    x, y = _many_pieces(np.random.default_rng(5), n=1000)
    tree.fit(x, y)
    twin = clone(tree)
    assert twin.get_params() == tree.get_params()
    assert not hasattr(twin, "n_features_in_")
    with pytest.raises(NotFittedError):
        twin.predict(x)
    with pytest.raises(NotFittedError):
        _ = twin.n_leaves_
    assert "ObliqueLinearTree" in repr(tree) and "max_leaves=4" in repr(tree)


def test_n_features_allocates_state_like_linear_lms():
    tree = ObliqueLinearTree(learning_rate=0.3, n_features=4)
    assert tree.n_features_in_ == 4 and tree.n_leaves_ == 1
    assert tree.predict_one(np.ones(4)) == 0.0
    assert clone(tree).n_features_in_ == 4


def test_learn_one_on_a_fresh_tree_allocates_state():
    tree = ObliqueLinearTree(learning_rate=1.0)
    tree.learn_one(np.array([1.0, 0.0]), 2.0)
    assert tree.n_features_in_ == 2
    assert 0.0 < tree.predict_one(np.array([1.0, 0.0])) <= 2.0


def test_batch_api_and_feature_count_checks():
    rng = np.random.default_rng(6)
    x = rng.uniform(-1, 1, (500, 3))
    y = x @ np.array([1.0, -2.0, 0.5])
    tree = ObliqueLinearTree(learning_rate=0.5, n_epochs=3)
    with pytest.raises(NotFittedError):
        tree.predict(x)
    assert tree.fit(x, y) is tree
    assert tree.predict(x).shape == (500,)
    assert tree.score(x, y) > 0.99
    with pytest.raises(ValueError):
        tree.predict(x[:, :2])
    with pytest.raises(ValueError):
        tree.partial_fit(x[:, :2], y)
    assert tree.partial_fit(x, y) is tree


@pytest.mark.parametrize(
    "params",
    [
        {"min_samples_split": 300, "buffer_size": 200},
        {"split_alpha": 0.0},
        {"max_leaves": 0},
        {"check_every": 0},
        {"learning_rate": 0.0},
        {"fit_tolerance": 1.0},
    ],
)
def test_invalid_params_raise_at_fit(params):
    x = np.zeros((10, 2))
    with pytest.raises(ValueError):
        ObliqueLinearTree(**params).fit(x, x[:, 0])


# ---------------------------------------------------------------------- invariants


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    d=st.integers(1, 5),
    kind=st.sampled_from(["kink", "smooth", "steps", "noise", "few_points"]),
    max_leaves=st.integers(1, 6),
    max_depth=st.integers(0, 4),
)
def test_structure_stays_within_limits_and_predictions_finite(seed, d, kind, max_leaves, max_depth):
    """Whatever the target (kinked, smooth, discontinuous, pure noise, or on a handful of
    repeated inputs, as mapped states are), the tree respects its limits and predicts finite
    values."""
    rng = np.random.default_rng(seed)
    n = 1500
    if kind == "few_points":
        x = rng.integers(-2, 3, (7, d)).astype(float)[rng.integers(0, 7, n)]
    else:
        x = rng.uniform(-3, 3, (n, d))
    y = {
        "kink": np.abs(x @ rng.normal(size=d)) * 5,
        "smooth": np.sin(x).sum(axis=1) * 10,
        "steps": np.floor(x @ rng.normal(size=d)),
        "noise": rng.standard_t(2, size=n),
        "few_points": rng.normal(size=n) + x[:, 0],
    }[kind]
    tree = ObliqueLinearTree(
        learning_rate=0.5,
        buffer_size=80,
        check_every=40,
        min_samples_split=40,
        max_leaves=max_leaves,
        max_depth=max_depth,
        random_state=seed % 1000,
    ).fit(x, y)
    assert 1 <= tree.n_leaves_ <= min(max_leaves, 2**max_depth)
    assert tree.depth_ <= max_depth
    assert len(tree.splits_) == tree.n_leaves_ - 1
    for normal, _ in tree.splits_:
        assert np.isclose(np.linalg.norm(normal), 1.0)
    assert np.all(np.isfinite(tree.predict(rng.uniform(-3, 3, (200, d)))))


def test_a_feature_that_barely_varied_gets_no_slope_after_a_split():
    # |x0| needs a split; x1 is constant up to round-off in every buffer, so nothing says how
    # the target moves with it: a query that differs in x1 must not be extrapolated along a
    # slope fitted to noise (this diverged a gamma-0 learner in the obstruction experiment)
    rng = np.random.default_rng(0)
    tree = ObliqueLinearTree()
    for _ in range(4000):
        x = np.array([rng.uniform(-1, 1), 1e-9 * rng.normal()])
        tree.learn_one(x, abs(x[0]) + 0.01 * rng.normal())
    assert tree.n_leaves_ >= 2
    for x0 in (-0.5, 0.5):
        assert abs(tree.predict_one(np.array([x0, 1.0])) - 0.5) < 0.5


# ---------------------------------------------------------------------- the split test's shortcut


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 8), st.integers(2, 200), st.integers(0, 2**32 - 1),
       st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 3.0, 0.1, -0.3, 1e-300, 7.25e12]))
def test_a_constant_target_is_skipped_only_where_the_full_test_would_refuse(d, n, seed, v):
    """`_constant_target` lets a split check return before its two least-squares fits; it
    may say so only where those fits give the squared error 0.0 that the `fit_tolerance` test
    refuses to split (equal to the targets' spread, 0.0), on any buffer of features: constant
    columns, repeated and duplicated ones."""
    from hierarl.approximators import tree

    rng = np.random.default_rng(seed)
    x = rng.integers(-5, 6, (n, d)).astype(float) * rng.choice([1.0, 0.1, 1e20])
    x[:, rng.random(d) < 0.4] = rng.choice([0.0, 2.0, 0.7])
    if d > 2:
        x[:, -1] = x[:, 0] - x[:, 1]
    y = np.full(n, v)
    if not tree._constant_target(x, y):
        # only a mean that rounds away from v may make it refuse a constant target
        keep = np.full(tree._n_inliers(n), v)
        assert keep.mean() != v or not np.isfinite(v)
        return
    xk, yk = tree._inliers(x, y)
    assert tree._lstsq(xk, yk)[2] == 0.0
    assert float(np.sum((yk - yk.mean()) ** 2)) == 0.0


def test_no_constant_target_shortcut_for_varied_or_non_finite_targets():
    from hierarl.approximators import tree

    x = np.random.default_rng(0).standard_normal((50, 3))
    y = np.ones(50)
    assert tree._constant_target(x, y)
    y[7] = 1.0 + 2.0**-52  # one target off by an ulp
    assert not tree._constant_target(x, y)
    assert not tree._constant_target(x, np.full(50, np.inf))
    assert not tree._constant_target(x, np.full(50, np.nan))
    x[3, 1] = np.nan
    assert not tree._constant_target(x, np.ones(50))


def _tied_samples(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A discrete world's buffer: few distinct states and targets, so errors tie."""
    rng = np.random.default_rng(seed)
    x = rng.integers(0, 3, size=(n, 3)).astype(float)
    return x, x @ np.array([1.0, -2.0, 0.5]) + rng.integers(0, 2, size=n)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(20, 400))
def test_the_split_tests_inliers_are_the_best_fitted_with_ties_kept_by_index(seed, n):
    from hierarl.approximators import exact
    from hierarl.approximators.tree import _inliers, _lstsq, _n_inliers

    x, y = _tied_samples(seed, n)
    kept_x, kept_y = _inliers(x, y)
    coef, intercept, _ = _lstsq(x, y)
    e2 = (y - exact.matmul(x, coef) - intercept) ** 2
    # the n_keep best fitted, ties broken by index, in their buffer order
    best = np.sort(np.lexsort((np.arange(n), e2))[:_n_inliers(n)])
    assert np.array_equal(kept_x, x[best]) and np.array_equal(kept_y, y[best])


def test_the_split_tests_inliers_do_not_depend_on_the_cpus_simd_level():
    """numpy's argpartition orders ties by the algorithm it dispatches to for the CPU; the
    inliers must not (`NPY_DISABLE_CPU_FEATURES` runs the code path of a CPU without AVX-512,
    or, with X86_V3, without AVX2). On a CPU without these features every run is the same."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = (f"import sys, hashlib; sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
            "from test_tree import _tied_samples\n"
            "from hierarl.approximators.tree import _inliers\n"
            "h = hashlib.sha256()\n"
            "for s in range(40):\n"
            "    kx, ky = _inliers(*_tied_samples(s, 37 + 9 * s))\n"
            "    h.update(kx.tobytes() + ky.tobytes())\n"
            "print(h.hexdigest())")
    digests = {subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              check=True, env={**os.environ, "NPY_DISABLE_CPU_FEATURES": off}
                              ).stdout for off in ("", "X86_V4 AVX512_ICL",
                                                   "X86_V3 X86_V4 AVX512_ICL")}
    assert len(digests) == 1
