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
from sklearn.utils.validation import check_is_fitted, validate_data

__all__ = ["Approximator", "ApproximatorFactory", "Configured", "IncrementalRegressor"]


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


class Configured:
    """An approximator class with some constructor parameters fixed: an `ApproximatorFactory`.

    `Configured(ObliqueLinearTree, max_leaves=1)` builds `ObliqueLinearTree(learning_rate=...,
    n_features=..., max_leaves=1)` for each operator. It does what `functools.partial` does,
    but as a hierarl class a run directory's checkpoint can hold (a checkpoint loads only
    hierarl's own classes, never `functools.partial`), and it checks its parameters at once:
    a bad value fails here, not at the first trial.

    Parameters
    ----------
    cls : type
        The approximator class, called as `cls(learning_rate=..., n_features=..., **params)`.
    **params
        Its fixed constructor parameters (not `learning_rate` or `n_features`, which the
        Q-learner passes).
    """

    def __init__(self, cls: type, **params: object) -> None:
        if not callable(cls):
            raise TypeError(f"Configured needs an approximator class, got {cls!r}")
        clash = sorted({"learning_rate", "n_features"} & set(params))
        if clash:
            raise TypeError(f"Configured({cls.__name__}): {clash} are passed by the Q-learner, "
                            f"not fixed here")
        self.cls = cls
        self.params = dict(params)
        cls(learning_rate=0.1, n_features=1, **self.params)  # the class validates its values

    def __call__(self, *, learning_rate: float, n_features: int) -> Approximator:
        return self.cls(learning_rate=learning_rate, n_features=n_features, **self.params)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"{self.cls.__name__}({args})"

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, Configured) and other.cls is self.cls
                and other.params == self.params)

    def __hash__(self) -> int:
        return hash((self.cls, tuple(sorted(self.params.items()))))


class IncrementalRegressor(RegressorMixin, BaseEstimator):
    """scikit-learn's batch API written once over `learn_one` / `predict_one`.

    Subclasses implement `_init_state(n_features)`, `learn_one` and `predict_one`; this class
    supplies validated `fit` (fresh state, `n_epochs` passes in order), `partial_fit` (one pass,
    keeps state) and `predict`. Validation happens here, at the batch boundary, through
    `sklearn.utils.validation.validate_data` (finite float64 2-D `X`, numeric 1-D `y` of the same
    length, `n_features_in_` and `feature_names_in_` recorded by `fit` and the first
    `partial_fit`, checked by later calls), so the hot path can trust its input.

    `n_features` given to `__init__` allocates the state there (the Q-learner predicts before
    its first update, and `predict_one` cannot afford an is-allocated test); `fit` and the
    first `partial_fit` then refuse data of another width rather than silently re-sizing.
    """

    learning_rate: float
    n_features: int | None = None
    n_epochs: int = 1

    def _init_state(self, n_features: int) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _ensure_state(self, n_features: int) -> None:
        """Allocate the state for `n_features` inputs unless already allocated (the
        constructor's and `learn_one`'s lazy path; it trusts its caller's width)."""
        if getattr(self, "n_features_in_", None) is None:
            self._init_state(n_features)  # first: bad parameters must leave it unallocated
            self.n_features_in_ = n_features
        elif self.n_features_in_ != n_features:
            raise ValueError(
                f"X has {n_features} features, but {type(self).__name__} is expecting "
                f"{self.n_features_in_} features as input"
            )

    def _reset(self, X, y) -> tuple[np.ndarray, np.ndarray]:
        """Validate a first batch and allocate fresh state for its width.

        A refused batch leaves the estimator as it was: `_init_state` checks the parameters
        before it replaces anything, and `n_features_in_` (which `validate_data` sets first)
        is put back.
        """
        before = getattr(self, "n_features_in_", None)
        X, y = validate_data(self, X, y, dtype=np.float64, y_numeric=True, reset=True)
        width = X.shape[1]
        try:
            if self.n_features is not None and width != self.n_features:
                raise ValueError(
                    f"X has {width} features, but {type(self).__name__} was built with "
                    f"n_features={self.n_features}"
                )
            self._init_state(width)
        except Exception:
            if before is None:
                del self.n_features_in_
            else:
                self.n_features_in_ = before
            raise
        return X, y

    def partial_fit(self, X, y) -> "IncrementalRegressor":
        if getattr(self, "n_features_in_", None) is None:
            X, y = self._reset(X, y)
        else:
            X, y = validate_data(self, X, y, dtype=np.float64, y_numeric=True, reset=False)
        for xi, yi in zip(X, y):
            self.learn_one(xi, float(yi))
        return self

    def fit(self, X, y) -> "IncrementalRegressor":
        X, y = self._reset(X, y)
        for _ in range(self.n_epochs):
            for xi, yi in zip(X, y):
                self.learn_one(xi, float(yi))
        return self

    def predict(self, X) -> np.ndarray:
        check_is_fitted(self, "n_features_in_")
        X = validate_data(self, X, dtype=np.float64, reset=False)
        return np.array([self.predict_one(x) for x in X], dtype=np.float64)
