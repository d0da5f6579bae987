"""The contract every function approximator follows.

Approximators are scikit-learn regressors (`fit`, `partial_fit`, `predict`, parameters in
`__init__`, validation at the boundary) with one addition: a validation-free hot path,
`learn_one(x, y)` and `predict_one(x)`, on a 1-D float64 array. The Q-learner calls only the hot
path, once per decision, so it must not allocate more than it has to or check its input.

`learning_rate` is the fraction of the way the prediction at `x` moves toward `y` in one
`learn_one` (exactly so for `Table`, approximately for the linear ones, which normalise the step
by the input's squared norm). The Q-learner passes its step size alpha here, so alpha keeps the
paper's meaning, "the rate at which old Q values are phased out", whatever the approximator.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_array, check_is_fitted, check_X_y

__all__ = ["Approximator", "ApproximatorFactory", "IncrementalRegressor"]


@runtime_checkable
class Approximator(Protocol):
    """What the Q-learner needs from a function approximator."""

    learning_rate: float

    def learn_one(self, x: np.ndarray, y: float) -> None: ...

    def predict_one(self, x: np.ndarray) -> float: ...


class ApproximatorFactory(Protocol):
    """Builds one fresh approximator for inputs of `n_features`; `QSpec.approximator` holds
    one (an approximator class or a `functools.partial` of one)."""

    def __call__(self, *, learning_rate: float, n_features: int) -> Approximator: ...


class IncrementalRegressor(RegressorMixin, BaseEstimator):
    """scikit-learn's batch API written once over `learn_one` / `predict_one`.

    Subclasses implement `_init_state(n_features)`, `learn_one` and `predict_one`; this class
    supplies validated `fit` (fresh state, `n_epochs` passes in order), `partial_fit` (one pass,
    keeps state) and `predict`.
    """

    learning_rate: float
    n_epochs: int = 1

    def _init_state(self, n_features: int) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _ensure_state(self, n_features: int) -> None:
        if getattr(self, "n_features_in_", None) is None:
            self.n_features_in_ = n_features
            self._init_state(n_features)
        elif self.n_features_in_ != n_features:
            raise ValueError(
                f"{type(self).__name__} was fitted on {self.n_features_in_} features, "
                f"got {n_features}"
            )

    def partial_fit(self, X, y) -> "IncrementalRegressor":
        X, y = check_X_y(X, y, dtype=np.float64, y_numeric=True)
        self._ensure_state(X.shape[1])
        for xi, yi in zip(X, y):
            self.learn_one(xi, float(yi))
        return self

    def fit(self, X, y) -> "IncrementalRegressor":
        X, y = check_X_y(X, y, dtype=np.float64, y_numeric=True)
        self.n_features_in_ = None
        self._ensure_state(X.shape[1])
        for _ in range(self.n_epochs):
            for xi, yi in zip(X, y):
                self.learn_one(xi, float(yi))
        return self

    def predict(self, X) -> np.ndarray:
        check_is_fitted(self, "n_features_in_")
        X = check_array(X, dtype=np.float64)
        if X.shape[1] != self.n_features_in_:
            raise ValueError(
                f"{type(self).__name__} expects {self.n_features_in_} features, got {X.shape[1]}"
            )
        return np.array([self.predict_one(x) for x in X])
