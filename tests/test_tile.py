"""`TileCoder`: the CMAC's step size, locality, fit, layouts, hashing, validation and QSpec use."""

from __future__ import annotations

import copy
import gc
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.base import clone

import hierarl as hr
from hierarl.activities.learner import ActivityLearner
from hierarl.approximators import TILE_LAYOUTS, TileCoder
from hierarl.approximators.tile import _TileGrid
from hierarl.errors import SpecError


@settings(max_examples=50, deadline=None)
@given(x=st.lists(st.floats(-0.5, 1.5), min_size=3, max_size=3), y=st.floats(-100, 100),
       lr=st.floats(0.01, 1.0))
def test_one_update_moves_the_prediction_learning_rate_of_the_way(x, y, lr):
    coder = TileCoder(learning_rate=lr, n_features=3, initial=2.0)
    x = np.array(x)
    assert coder.predict_one(x) == pytest.approx(2.0)
    coder.learn_one(x, y)
    assert coder.predict_one(x) == pytest.approx(2.0 + lr * (y - 2.0))


def test_an_update_generalises_to_neighbours_and_not_to_far_inputs():
    coder = TileCoder(learning_rate=1.0, n_tilings=10, bins=3, n_features=2)
    coder.learn_one(np.array([0.5, 0.5]), 1.0)
    near, far = coder.predict_one(np.array([0.55, 0.5])), coder.predict_one(np.array([0.0, 1.0]))
    assert 0.5 < near < 1.0 and far == 0.0
    # every layer activates one tile, and the layers' tiles are distinct weights
    assert len(set(coder.tiles(np.array([0.5, 0.5])).tolist())) == 10


def test_inputs_outside_the_box_are_clipped_onto_it():
    coder = TileCoder(n_features=2, low=[0.0, -1.0], high=[1.0, 1.0])
    assert np.array_equal(coder.tiles(np.array([5.0, -9.0])), coder.tiles(np.array([1.0, -1.0])))


@pytest.mark.parametrize("memory_size", [None, 4096])
def test_fits_a_smooth_surface(memory_size):
    rng = np.random.default_rng(0)
    X = rng.random((20_000, 2))
    target = np.sin(3 * X[:, 0]) + X[:, 1] ** 2
    coder = TileCoder(learning_rate=0.2, n_tilings=8, bins=8, memory_size=memory_size).fit(X, target)
    Xt = rng.random((500, 2))
    mse = np.mean((coder.predict(Xt) - (np.sin(3 * Xt[:, 0]) + Xt[:, 1] ** 2)) ** 2)
    assert mse < 0.01 * np.var(target)


def test_hashing_is_fixed_by_its_seed():
    x = np.array([0.3, 0.7, 0.1])
    a, b, c = (TileCoder(n_features=3, memory_size=1000, hash_seed=s) for s in (1, 1, 2))
    assert np.array_equal(a.tiles(x), b.tiles(x)) and not np.array_equal(a.tiles(x), c.tiles(x))
    assert a.tiles(x).max() < 1000


def test_the_papers_layout_by_name():
    coder = TileCoder.layout("peterson-2001")(learning_rate=0.5, n_features=8)
    assert (coder.n_tilings, coder.bins) == (10, 3) == tuple(TILE_LAYOUTS["peterson-2001"].values())
    assert coder.weights_.size == 10 * 4 ** 8
    with pytest.raises(SpecError, match="peterson-2001"):
        TileCoder.layout("albus")


@pytest.mark.parametrize("kwargs, field", [
    ({"learning_rate": 0.0}, "learning_rate"), ({"n_tilings": 0}, "n_tilings"),
    ({"bins": 2.5}, "bins"), ({"low": 1.0, "high": 0.0}, "low/high"),
    ({"memory_size": -3}, "memory_size"), ({"initial": float("inf")}, "initial"),
])
def test_bad_parameters_are_clear_errors(kwargs, field):
    with pytest.raises(SpecError, match=field):
        TileCoder(n_features=2, **kwargs)


def test_a_dense_table_too_large_asks_for_memory_size():
    with pytest.raises(SpecError, match="memory_size"):
        TileCoder(n_features=14)
    assert TileCoder(n_features=14, memory_size=1 << 16).weights_.size == 1 << 16


def test_scikit_learn_api_and_clone():
    X = np.random.default_rng(1).random((200, 3))
    coder = TileCoder(learning_rate=0.5).fit(X, X.sum(axis=1))
    twin = clone(coder).fit(X, X.sum(axis=1))
    np.testing.assert_array_equal(coder.predict(X), twin.predict(X))
    with pytest.raises(ValueError, match="3 features"):
        coder.predict(X[:, :2])
    with pytest.raises(ValueError):
        coder.partial_fit(X, np.full(200, np.nan))


def test_is_a_qspec_approximator():
    spec = hr.QSpec(approximator=TileCoder.layout("peterson-2001"), alpha=0.5)
    learner = ActivityLearner("avoid", ["a", "b"], n_features=8, spec=spec)
    assert all(isinstance(a, TileCoder) and a.learning_rate == 0.5 for a in learner.approximators)
    x = np.full(8, 0.5)
    learner.update(x, 1, old=0.0, reward=1.0, x_next=None, steps=1, done=False, trial=0)
    assert learner.values(x) == [0.0, pytest.approx(0.5)]


def test_coders_of_one_layout_share_their_tiling_and_coders_of_another_do_not():
    paper = TileCoder.layout("peterson-2001")
    a, b = paper(n_features=8), paper(n_features=8)
    assert a._tile_grid is b._tile_grid
    assert paper(n_features=8, memory_size=4096)._tile_grid is not a._tile_grid
    assert paper(n_features=8, low=-1.0)._tile_grid is not a._tile_grid


@settings(max_examples=30, deadline=None)
@given(xs=st.lists(st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4), min_size=2,
                   max_size=12), memory_size=st.sampled_from([None, 512]))
def test_a_shared_tiling_gives_every_coder_the_tiles_of_its_own_input(xs, memory_size):
    """Interleaved calls on coders that share a tiling learn what each would learn alone."""
    shared = [TileCoder(learning_rate=0.5, n_features=4, memory_size=memory_size)
              for _ in range(3)]
    alone = [TileCoder(learning_rate=0.5, n_features=4, memory_size=memory_size)
             for _ in range(3)]
    for c in alone:  # a tiling of its own each: the tiles computed once per coder
        c._tile_grid = _TileGrid(*c._tile_grid._args)
    for k, x in enumerate(map(np.array, xs)):
        for coders in (shared, alone):
            values = [c.predict_one(x) for c in coders]
            coders[k % 3].learn_one(x, float(k) - values[k % 3])
    probe = np.full(4, 0.5)
    assert [c.predict_one(probe) for c in shared] == [c.predict_one(probe) for c in alone]
    assert all(np.array_equal(s.weights_, a.weights_) for s, a in zip(shared, alone))


@pytest.mark.parametrize("duplicate", [copy.deepcopy, lambda c: pickle.loads(pickle.dumps(c))])
def test_a_copied_or_unpickled_coder_tiles_every_input_as_the_original(duplicate):
    """The transfer methods deep-copy Q functions and runs cross processes pickled: a copy
    whose scratch view had come apart from its buffer tiled every input like the last one."""
    rng = np.random.default_rng(0)
    coder = TileCoder.layout("peterson-2001")(learning_rate=0.5, n_features=8)
    for x in rng.random((200, 8)):
        coder.learn_one(x, float(x.sum()))
    twin = duplicate(coder)
    assert twin._tile_grid is coder._tile_grid  # the copy rejoins its layout's tiling
    probes = rng.random((50, 8))
    assert [twin.predict_one(x) for x in probes] == [coder.predict_one(x) for x in probes]


def test_a_coder_unpickled_where_its_tiling_is_not_held_builds_a_working_one():
    rng = np.random.default_rng(1)
    coder = TileCoder(learning_rate=0.5, n_tilings=7, bins=4, n_features=8)  # a layout of its own
    for x in rng.random((200, 8)):
        coder.learn_one(x, float(x.sum()))
    probes = rng.random((50, 8))
    expected = [coder.predict_one(x) for x in probes]
    blob = pickle.dumps(coder)
    del coder
    gc.collect()
    twin = pickle.loads(blob)
    assert [twin.predict_one(x) for x in probes] == expected
    assert len({tuple(twin.tiles(x)) for x in probes}) == 50
