"""scikit-learn's own estimator checks over the approximators, which claim to be regressors.

`parametrize_with_checks` generates one test per (estimator, check): `fit`/`predict` contracts,
`get_params`/`set_params`/`clone` round-trips, `n_features_in_`, refusal of NaN/inf, wrong
shapes and mismatched lengths, pickling, read-only memmaps, idempotent `fit`, and so on. They
run in strict xfail mode, so a check listed below as expected to fail turns the suite red the
day it starts to pass, and the list cannot go stale.

What each estimator declares through `__sklearn_tags__` (so the checks adapt instead of being
skipped):

- `Table`: `input_tags.categorical` -- it is a lookup keyed by the exact input, a model of
  discrete inputs, so the checks feed it integer-valued features.
- `TileCoder`: `regressor_tags.poor_score` -- one pass at the default learning rate scores
  R^2 = 0.19 on the checks' 10-input training data (each sample's tiles are nearly its own, and
  a sample seen once moves a tenth of the way to its target); the rest of those checks runs.

Expected failures (`EXPECTED_FAILED_CHECKS`), with why each estimator legitimately differs:

- `check_do_not_raise_errors_in_init_or_set_params`, for all four: `n_features=d` in `__init__` allocates (and so validates) the state at
  construction. That is how `QSpec` factories build the Q-learner's approximators: the learner
  predicts before its first update, and the validation-free `predict_one` hot path cannot afford
  an is-allocated test. A bad parameter given together with `n_features` is therefore refused
  at once (pinned by `tests/test_tile.py::test_bad_parameters_are_clear_errors` and
  `tests/test_tree.py::test_n_features_allocates_state_like_linear_lms`). Without `n_features`
  nothing is set or checked in `__init__` (`check_no_attributes_set_in_init` passes).

Checks scikit-learn itself skips here: the pandas ones (pandas is not a dependency) and the
array-API ones (`SCIPY_ARRAY_API` unset).

Besides the defaults, each family is checked in a second configuration that takes the other
code path on the checks' small data sets: a hashed `TileCoder` whose box covers the checks'
standardised inputs, and an `ObliqueLinearTree` with small buffers and a permissive split test,
which splits within the checks' 200-sample data sets, so pickling, idempotent `fit`, subset
invariance and read-only inputs are checked on a tree of several leaves.
"""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.utils.estimator_checks import parametrize_with_checks

from hierarl.approximators import LinearLMS, ObliqueLinearTree, Table, TileCoder

_EAGER_STATE = (
    "n_features=d in __init__ allocates and validates the state at construction, as the "
    "Q-learner's factories need (predict_one before the first update, no is-allocated test on "
    "the hot path); a bad parameter given with n_features is refused there by design"
)

EXPECTED_FAILED_CHECKS: dict[type, dict[str, str]] = {
    LinearLMS: {"check_do_not_raise_errors_in_init_or_set_params": _EAGER_STATE},
    TileCoder: {"check_do_not_raise_errors_in_init_or_set_params": _EAGER_STATE},
    ObliqueLinearTree: {"check_do_not_raise_errors_in_init_or_set_params": _EAGER_STATE},
    Table: {"check_do_not_raise_errors_in_init_or_set_params": _EAGER_STATE},
}

_SPLITTING_TREE = dict(buffer_size=100, check_every=20, min_samples_split=60, split_alpha=0.5,
                      min_error_reduction=0.0)

ESTIMATORS = [
    LinearLMS(),
    Table(),
    TileCoder(),
    TileCoder(low=-3.0, high=3.0, memory_size=1 << 12),
    ObliqueLinearTree(),
    # a tree that splits within the checks' 200-sample data sets (6 leaves on their regression
    # data; `test_the_splitting_tree_configuration_splits_on_the_checks_data`
    # keeps that true)
    ObliqueLinearTree(**_SPLITTING_TREE),
]


def _expected_failed_checks(estimator) -> dict[str, str]:
    return EXPECTED_FAILED_CHECKS[type(estimator)]


@parametrize_with_checks(ESTIMATORS, expected_failed_checks=_expected_failed_checks,
                         xfail_strict=True)
def test_scikit_learn_estimator_checks(estimator, check):
    check(estimator)


# ---------------------------------------------------------------- what the checks do not pin


def _data(n: int = 60, d: int = 3, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = rng.integers(0, 4, (n, d)).astype(float) / 4.0  # discrete, inside [0, 1]: fits all four
    return x, x @ np.arange(1.0, d + 1.0)


@pytest.mark.parametrize("make", [LinearLMS, Table, TileCoder, ObliqueLinearTree])
def test_a_refused_fit_leaves_the_estimator_as_it_was(make):
    """A batch of the wrong width, or bad parameters, must not leave a half-fitted estimator:
    the Q-learner keeps using one built with `n_features` after a failed `fit`."""
    x, y = _data()
    model = make(learning_rate=0.5, n_features=3)
    for xi, yi in zip(x, y):
        model.learn_one(xi, yi)
    before = model.predict(x)
    with pytest.raises(ValueError, match="n_features=3"):
        model.fit(np.hstack([x, x]), y)
    assert model.n_features_in_ == 3
    np.testing.assert_array_equal(model.predict(x), before)
    fresh = make(learning_rate=0.5)
    fresh.set_params(learning_rate=-1.0)
    with pytest.raises(ValueError, match="learning_rate"):
        fresh.fit(x, y)
    for _ in range(2):  # the hot path's lazy allocation refuses them the same way, every time
        with pytest.raises(ValueError, match="learning_rate"):
            fresh.learn_one(x[0], y[0])
    with pytest.raises(NotFittedError):
        fresh.predict(x)


@pytest.mark.parametrize("make", [LinearLMS, Table, TileCoder, ObliqueLinearTree])
def test_fit_starts_afresh_and_partial_fit_continues(make):
    """`fit` forgets earlier data (twice the same `fit` = once), `partial_fit` does not."""
    x, y = _data()
    once = make(learning_rate=0.5).fit(x, y)
    twice = make(learning_rate=0.5).fit(x, -y).fit(x, y)
    np.testing.assert_array_equal(once.predict(x), twice.predict(x))
    continued = make(learning_rate=0.5).partial_fit(x, y).partial_fit(x, y)
    assert np.mean((continued.predict(x) - y) ** 2) < np.mean((once.predict(x) - y) ** 2)
    with pytest.raises(ValueError, match="X has 2 features, but .* expecting 3 features"):
        continued.partial_fit(x[:, :2], y)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
@pytest.mark.parametrize("make", [LinearLMS, Table, TileCoder, ObliqueLinearTree])
def test_non_finite_targets_are_refused_at_the_boundary(make, bad):
    """The checks refuse NaN/inf in `X`; a non-finite target must be refused too, since the hot
    path would store it and every later prediction would be NaN."""
    x, y = _data()
    y[5] = bad
    with pytest.raises(ValueError, match="NaN|infinity"):
        make().fit(x, y)
    model = make(learning_rate=0.5).fit(x, np.zeros(len(y)))
    with pytest.raises(ValueError, match="NaN|infinity"):
        model.partial_fit(x, y)
    assert np.all(np.isfinite(model.predict(x)))


def test_a_fresh_table_allocates_on_its_first_update_and_is_unfitted_before():
    """`Table` no longer sets `cells_` in `__init__` (so `check_is_fitted` tells fitted from
    not); its hot path allocates on first use like the other approximators'."""
    table = Table(learning_rate=1.0)
    with pytest.raises(NotFittedError):
        _ = table.n_cells
    table.learn_one(np.array([1.0, 0.0]), 2.0)
    assert table.n_features_in_ == 2 and table.n_cells == 1
    assert table.predict_one(np.array([1.0, 0.0])) == 2.0
    eager = Table(initial=1.5, n_features=2)
    assert eager.predict_one(np.zeros(2)) == 1.5 and clone(eager).n_cells == 0


def test_the_splitting_tree_configuration_splits_on_the_checks_data():
    """The second tree in `ESTIMATORS` is there to put a split tree through the checks; if a
    change to the split test stopped it splitting, the checks would silently cover one leaf."""
    from sklearn.utils.estimator_checks import _regression_dataset

    x, y = _regression_dataset()
    tree = ObliqueLinearTree(**_SPLITTING_TREE).fit(x, (y - y.mean()) / y.std())
    assert tree.n_leaves_ >= 3
