"""Function approximators for Q: scikit-learn regressors with a `learn_one`/`predict_one` hot path."""

from hierarl.approximators.base import (Approximator, ApproximatorFactory, Configured,
                                        IncrementalRegressor)
from hierarl.approximators.linear import LinearLMS
from hierarl.approximators.table import Table
from hierarl.approximators.tile import TILE_LAYOUTS, TileCoder
from hierarl.approximators.tree import ObliqueLinearTree

__all__ = ["Approximator", "ApproximatorFactory", "Configured", "IncrementalRegressor", "LinearLMS", "ObliqueLinearTree", "Table",
           "TileCoder", "TILE_LAYOUTS"]
