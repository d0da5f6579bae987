"""`Table`: exact lookup, one cell per distinct input.

The paper rejected a table as infeasible beyond the simplest domains; the gripper world's mapped
states are few enough that a table is the natural control against which to judge what the linear
fits cost. Cells are keyed by the input's bytes, so equal float vectors share a cell.
"""

from __future__ import annotations

import numpy as np

from hierarl.approximators.base import IncrementalRegressor

__all__ = ["Table"]


class Table(IncrementalRegressor):
    """Tabular values: `Q[x] += lr * (y - Q[x])`; unseen inputs predict `initial`."""

    def __init__(self, learning_rate: float = 0.3, initial: float = 0.0,
                 n_features: int | None = None, n_epochs: int = 1):
        self.learning_rate = learning_rate
        self.initial = initial
        self.n_features = n_features
        self.n_epochs = n_epochs
        self.cells_: dict[bytes, float] = {}

    def _init_state(self, n_features: int) -> None:
        self.cells_ = {}

    def predict_one(self, x: np.ndarray) -> float:
        return self.cells_.get(x.tobytes(), self.initial)

    def learn_one(self, x: np.ndarray, y: float) -> None:
        key = x.tobytes()
        old = self.cells_.get(key, self.initial)
        self.cells_[key] = old + self.learning_rate * (y - old)

    @property
    def n_cells(self) -> int:
        """How many distinct inputs have been learned."""
        return len(self.cells_)
