"""`LinearLMS`: one linear unit trained by normalised least mean squares (NLMS).

This is the leaf model of the paper's ATI and, since in the paper's run every tree "remained a
single leaf", the approximator its results actually rest on. NLMS divides the step by
`1 + |x|^2`, so a learning rate of 1 puts the prediction (almost) on the target whatever the
scale of the inputs, and the step size means the same for raw and scaled mapped states.
"""

from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np
from sklearn.utils._param_validation import Interval

from hierarl.approximators.base import IncrementalRegressor

__all__ = ["LinearLMS"]


class LinearLMS(IncrementalRegressor):
    """Linear regression by NLMS: `w += lr * (y - w.x - b) * x / (1 + x.x)`, and `b` likewise.

    Parameters
    ----------
    learning_rate : float
        Step size in (0, 2); 1 moves the prediction at `x` to (nearly) the target.
    n_features : int or None
        Allocate the weights now (the Q-learner does) instead of at the first `partial_fit`.
    n_epochs : int
        Passes over the data in `fit`.
    """

    _parameter_constraints: dict = {
        "learning_rate": [Interval(Real, 0, 2, closed="neither")],
        "n_features": [Interval(Integral, 0, None, closed="left"), None],
        "n_epochs": [Interval(Integral, 1, None, closed="left")],
    }

    def __init__(self, learning_rate: float = 0.1, n_features: int | None = None, n_epochs: int = 1):
        self.learning_rate = learning_rate
        self.n_features = n_features
        self.n_epochs = n_epochs
        if n_features is not None:
            self._ensure_state(n_features)

    def _init_state(self, n_features: int) -> None:
        self._validate_params()  # once per allocation, never on the hot path
        self.coef_ = np.zeros(n_features)
        self.intercept_ = 0.0

    def predict_one(self, x: np.ndarray) -> float:
        # `exact.dot`, inlined: correctly rounded, so the same on every install (no BLAS)
        return math.fsum((self.coef_ * x).tolist()) + self.intercept_

    def learn_one(self, x: np.ndarray, y: float) -> None:
        if getattr(self, "n_features_in_", None) is None:
            self._ensure_state(x.shape[0])
        err = y - (math.fsum((self.coef_ * x).tolist()) + self.intercept_)
        step = self.learning_rate * err / (1.0 + math.fsum((x * x).tolist()))
        self.coef_ += step * x
        self.intercept_ += step
