"""`Table`: exact lookup, one cell per distinct input.

The paper rejected a table as infeasible beyond the simplest domains; the gripper world's mapped
states are few enough that a table is the natural control against which to judge what the linear
fits cost. Cells are keyed by the input's bytes, so equal float vectors share a cell.
"""

from __future__ import annotations

from numbers import Integral, Real

import numpy as np
from sklearn.utils._param_validation import Interval
from sklearn.utils.validation import check_is_fitted

from hierarl.approximators.base import IncrementalRegressor

__all__ = ["Table"]


class Table(IncrementalRegressor):
    """Tabular values: `Q[x] += lr * (y - Q[x])`; unseen inputs predict `initial`."""

    _parameter_constraints: dict = {
        "learning_rate": [Interval(Real, 0, 1, closed="right")],
        "initial": [Interval(Real, None, None, closed="neither")],
        "n_features": [Interval(Integral, 0, None, closed="left"), None],
        "n_epochs": [Interval(Integral, 1, None, closed="left")],
    }

    def __init__(self, learning_rate: float = 0.3, initial: float = 0.0,
                 n_features: int | None = None, n_epochs: int = 1):
        self.learning_rate = learning_rate
        self.initial = initial
        self.n_features = n_features
        self.n_epochs = n_epochs
        if n_features is not None:
            self._ensure_state(n_features)

    def __sklearn_tags__(self):
        # Cells are keyed by the exact input, so the table is a model of discrete inputs: the
        # estimator checks then feed it integer-valued features, as they do any categorical model.
        tags = super().__sklearn_tags__()
        tags.input_tags.categorical = True
        return tags

    def _init_state(self, n_features: int) -> None:
        self._validate_params()  # once per allocation, never on the hot path
        self.cells_: dict[bytes, float] = {}

    def predict_one(self, x: np.ndarray) -> float:
        return self.cells_.get(x.tobytes(), self.initial)

    def learn_one(self, x: np.ndarray, y: float) -> None:
        try:
            cells = self.cells_
        except AttributeError:  # a fresh table: allocate for this input's width
            self._ensure_state(x.shape[0])
            cells = self.cells_
        key = x.tobytes()
        old = cells.get(key, self.initial)
        cells[key] = old + self.learning_rate * (y - old)

    @property
    def n_cells(self) -> int:
        """How many distinct inputs have been learned."""
        check_is_fitted(self, "cells_")
        return len(self.cells_)
