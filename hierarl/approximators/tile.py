"""`TileCoder`: a CMAC (Albus 1975), the approximator of Peterson, Owens & Carroll (2001).

A CMAC lays `n_tilings` grids ("layers") over the input box, each with `bins` tiles per input,
each grid shifted by a different fraction of a tile; an input activates one tile per layer and
its value is the sum of their weights. Nearby inputs share most of their tiles, so one update
generalises locally, and the table never forgets what far-away inputs learned -- the property
that makes old Q values worth keeping apart for memory-guided exploration.

Offsets follow Sutton's tiles3: layer t is displaced by t * (1, 3, 5, ...) / n_tilings of a tile
along the inputs, an asymmetric pattern that avoids the diagonal artefacts of uniform offsets.
Because of the displacement every input needs `bins + 1` tile positions per layer. The table is
dense, `n_tilings * (bins + 1) ** n_features` weights, unless that is more than `max_dense`; then
give `memory_size` and tiles are hashed into a table of that many weights (collisions are
the usual CMAC trade of memory for interference).

Every coder of one layout shares one tiling (`_TileGrid`, which keeps the last input's tiles),
so the per-operator coders of a Q function compute a state's tiles once per step, not once per
operator; a copied or unpickled coder rejoins the tiling of its layout.

`learning_rate` keeps the base-class meaning: one `learn_one(x, y)` moves the prediction at `x`
that fraction of the way to `y` (each of the `n_tilings` active weights moves `lr / n_tilings` of
the error; exactly so when no two active tiles share a hashed weight).

The paper's layout, 10 layers of 3 bins per input, is `TileCoder.layout("peterson-2001")`, a
factory for `QSpec(approximator=...)`.
"""

from __future__ import annotations

import math
import weakref
from functools import partial

import numpy as np

from hierarl.approximators.base import IncrementalRegressor
from hierarl.errors import SpecError

__all__ = ["TileCoder", "TILE_LAYOUTS"]

TILE_LAYOUTS: dict[str, dict[str, int]] = {
    "peterson-2001": {"n_tilings": 10, "bins": 3},
}
"""Named CMAC layouts: the paper's "10 layers, each layer containing 3 bins per input"."""

_MAX_DENSE = 1 << 24  # 128 MB of float64 weights


class _TileGrid:
    """The tiling of one layout: which weights an input activates, with the last input's answer
    kept (see `TileCoder.tiles`). A pure function of the layout, so any number of coders with
    that layout may share one; `_GRIDS` hands them the same instance."""

    def __init__(self, n_tilings: int, bins: int, low: np.ndarray, high: np.ndarray,
                 size: int, hash_seed: int | None) -> None:
        self._args = (n_tilings, bins, low, high, size, hash_seed)
        n_features = low.shape[0]
        if hash_seed is None:
            # coordinates in base `bins + 1`, then the layer number as the top digit
            self._multipliers = (bins + 1) ** np.arange(n_features + 1, dtype=np.int64)
        else:
            rng = np.random.default_rng(hash_seed)
            # a fixed random linear hash of the tile coordinates, then modulo the table size
            self._multipliers = rng.integers(1, 1 << 31, size=n_features + 1) | 1
        self._size, self._hashed = size, hash_seed is not None
        # u = x * scale + shift maps the box onto [0, bins]; the clip bound keeps u + offset < bins + 1
        self._scale = bins / (high - low)
        self._shift = -low * self._scale
        self._top = float(bins)
        # tiles3 offsets: layer t shifted by t * (2j + 1) / n_tilings of a tile along input j
        # an extra column holds the layer number t (its input is always 0), so one dot product
        # gives a tile index that is distinct across layers
        odd = 2 * np.arange(n_features) + 1
        layers = np.arange(n_tilings)[:, None]
        self._offsets = np.hstack([(layers * odd[None, :] / n_tilings) % 1.0, layers])
        self._u = np.zeros(n_features + 1)
        self._u_inputs = self._u[:-1]  # a view, made once: the scaled inputs
        self._grid = np.empty((n_tilings, n_features + 1))
        self._cached_key: bytes | None = None
        self._cached_tiles = np.zeros(n_tilings, dtype=np.int64)

    def __reduce__(self) -> tuple:
        # a copy or an unpickled coder (transfer copies Q functions, workers unpickle them)
        # rejoins the shared tiling of its layout; copying the arrays instead would also have
        # split the `_u_inputs` view from `_u`, leaving every input tiled like the last one
        return _tile_grid, self._args

    def tiles(self, x: np.ndarray) -> np.ndarray:
        key = x.tobytes()
        if key == self._cached_key:
            return self._cached_tiles
        u = self._u_inputs
        np.multiply(x, self._scale, out=u)
        u += self._shift
        np.minimum(u, self._top, out=u)  # np.clip costs twice these two
        np.maximum(u, 0.0, out=u)
        grid = np.add(self._u, self._offsets, out=self._grid)
        tiles = grid.astype(np.int64).dot(self._multipliers)  # floor: every value is >= 0
        if self._hashed:
            tiles %= self._size
        self._cached_key, self._cached_tiles = key, tiles
        return tiles


_GRIDS: "weakref.WeakValueDictionary[tuple, _TileGrid]" = weakref.WeakValueDictionary()
"""The tiling of every layout in use, shared by the coders of that layout."""


def _tile_grid(n_tilings: int, bins: int, low: np.ndarray, high: np.ndarray, size: int,
               hash_seed: int | None) -> _TileGrid:
    """The shared tiling of a layout, made when no coder in this process holds it."""
    key = (n_tilings, bins, tuple(low.tolist()), tuple(high.tolist()), size, hash_seed)
    grid = _GRIDS.get(key)
    if grid is None:
        grid = _GRIDS[key] = _TileGrid(n_tilings, bins, low, high, size, hash_seed)
    return grid


def _check_int(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise SpecError(f"TileCoder.{name}: got {value!r}; valid values are integers >= {low}")
    return int(value)


class TileCoder(IncrementalRegressor):
    """CMAC over a box of inputs (see the module docstring).

    Parameters
    ----------
    learning_rate : float in (0, 1]
        Fraction of the error at `x` removed by one `learn_one`.
    n_tilings : int >= 1
        Layers (tilings).
    bins : int >= 1
        Tiles per input per layer across `[low, high]`.
    low, high : float or sequence of floats
        The input box (per input, or one value for all); inputs outside it are clipped onto it.
        The default [0, 1] fits range-normalised sonar readings.
    initial : float
        The prediction before any update (spread evenly over the layers' weights).
    memory_size : int or None
        Hash tiles into this many weights; None keeps a dense table (refused when larger than
        `2**24` weights: give a `memory_size` then).
    hash_seed : int
        Seed of the fixed hash that maps tiles into `memory_size` weights.
    n_features : int or None
        Allocate the table now (the Q-learner does) instead of at the first `partial_fit`.
    n_epochs : int
        Passes over the data in `fit`.
    """

    def __init__(self, learning_rate: float = 0.1, n_tilings: int = 10, bins: int = 3,
                 low: "float | list[float]" = 0.0, high: "float | list[float]" = 1.0,
                 initial: float = 0.0, memory_size: int | None = None, hash_seed: int = 0,
                 n_features: int | None = None, n_epochs: int = 1):
        self.learning_rate = learning_rate
        self.n_tilings = n_tilings
        self.bins = bins
        self.low = low
        self.high = high
        self.initial = initial
        self.memory_size = memory_size
        self.hash_seed = hash_seed
        self.n_features = n_features
        self.n_epochs = n_epochs
        if n_features is not None:
            self._ensure_state(n_features)

    def __sklearn_tags__(self):
        # A CMAC generalises only locally: a sample whose tiles no other sample shares moves
        # `learning_rate` of the way to its target per pass. On scikit-learn's 10-input check
        # data almost every sample has tiles of its own, so one pass at the default 0.1 scores
        # R^2 = 0.19 on its training set (0.98 after 20 passes) -- below the 0.5 that
        # `poor_score` exists to excuse; the other assertions of those checks still run.
        tags = super().__sklearn_tags__()
        tags.regressor_tags.poor_score = True
        return tags

    @classmethod
    def layout(cls, name: str, **overrides: object) -> "partial[TileCoder]":
        """A factory for a named layout (`TILE_LAYOUTS`), e.g. `TileCoder.layout("peterson-2001")`
        as `QSpec.approximator`; `overrides` set any other parameter (`low`, `high`, ...)."""
        if name not in TILE_LAYOUTS:
            raise SpecError(f"TileCoder layout {name!r}; valid layouts are {sorted(TILE_LAYOUTS)}")
        return partial(cls, **{**TILE_LAYOUTS[name], **overrides})

    def _init_state(self, n_features: int) -> None:
        lr = self.learning_rate
        if isinstance(lr, bool) or not isinstance(lr, (int, float)) or not (0.0 < lr <= 1.0):
            raise SpecError(f"TileCoder.learning_rate: got {lr!r}; valid values are numbers in (0, 1]")
        n_tilings = _check_int("n_tilings", self.n_tilings, 1)
        bins = _check_int("bins", self.bins, 1)
        low = np.broadcast_to(np.asarray(self.low, dtype=np.float64), (n_features,)).copy()
        high = np.broadcast_to(np.asarray(self.high, dtype=np.float64), (n_features,)).copy()
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low < high)):
            raise SpecError(f"TileCoder.low/high: got low={self.low!r}, high={self.high!r}; "
                            f"valid are finite bounds with low < high for each input")
        if isinstance(self.initial, bool) or not isinstance(self.initial, (int, float)) \
                or not math.isfinite(self.initial):
            raise SpecError(f"TileCoder.initial: got {self.initial!r}; valid is a finite number")
        size = self._table_size(n_features, n_tilings, bins)
        self._size = size
        self._hashed = self.memory_size is not None
        self._tile_grid = _tile_grid(n_tilings, bins, low, high, size,
                                     self.hash_seed if self._hashed else None)
        self.weights_ = np.full(size, self.initial / n_tilings)
        self._step = lr / n_tilings

    def _table_size(self, n_features: int, n_tilings: int, bins: int) -> int:
        dense = n_tilings * (bins + 1) ** n_features
        if self.memory_size is not None:
            return _check_int("memory_size", self.memory_size, 1)
        if dense > _MAX_DENSE:
            raise SpecError(
                f"TileCoder: a dense table for {n_features} inputs x {bins} bins x "
                f"{n_tilings} tilings needs {dense:,} weights (more than {_MAX_DENSE:,}); "
                f"give memory_size (e.g. {1 << 20}) to hash the tiles")
        return dense

    def tiles(self, x: np.ndarray) -> np.ndarray:
        """Indices of the `n_tilings` weights active at `x` (one per layer).

        The last input's tiles are kept by the tiling, which every coder of the same layout
        shares (`_TileGrid`), so the operators' coders of one Q function -- and the old
        values beside them in memory-guided exploration -- compute a state's tiles once per
        step, not once per operator. The returned array is shared: do not modify it.
        """
        return self._tile_grid.tiles(x)

    def predict_one(self, x: np.ndarray) -> float:
        return float(self.weights_.take(self.tiles(x)).sum())

    def learn_one(self, x: np.ndarray, y: float) -> None:
        if getattr(self, "n_features_in_", None) is None:
            self._ensure_state(x.shape[0])
        tiles = self.tiles(x)
        w = self.weights_
        values = w.take(tiles)
        step = self._step * (y - values.sum())
        if not self._hashed:  # one tile per layer, all distinct
            values += step
            w.put(tiles, values)
        else:  # hashed tiles may share a weight: each occurrence counts
            np.add.at(w, tiles, step)
