"""`hierarl.approximators.exact`: numpy's results to round-off, with bits that depend only on
the inputs -- not on the order of summation, the BLAS kernel or the process."""

from __future__ import annotations

import hashlib
import math
import os
import subprocess
import sys
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hierarl.approximators import exact


def test_dot_is_correctly_rounded_so_any_order_gives_the_same_bits():
    rng = np.random.default_rng(0)
    for d in (1, 3, 7, 12, 40):
        a, b = rng.standard_normal(d) * 10.0 ** rng.integers(-8, 8, d), rng.standard_normal(d)
        value = exact.dot(a, b)
        assert value == math.fsum((a * b).tolist())
        perm = rng.permutation(d)
        assert exact.dot(a[perm], b[perm]) == value
        assert value == pytest.approx(float(a @ b), rel=1e-12, abs=1e-300)


def test_route_decides_each_row_as_the_hot_path_does():
    rng = np.random.default_rng(1)
    x, normal = rng.standard_normal((300, 5)), rng.standard_normal(5)
    offset = exact.dot(x[7], normal)  # one sample exactly on the hyperplane: goes left
    right = exact.route(x, normal, offset)
    assert right.tolist() == [exact.dot(row, normal) > offset for row in x]
    assert not right[7]


def test_matmul_matches_numpy():
    rng = np.random.default_rng(2)
    a, b, v = rng.standard_normal((40, 9)), rng.standard_normal((9, 6)), rng.standard_normal(9)
    np.testing.assert_allclose(exact.matmul(a, b), a @ b, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(exact.matmul(a, v), a @ v, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(exact.matmul(a.T, a), a.T @ a, rtol=1e-12, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 9), st.integers(0, 3), st.integers(0, 2**32 - 1))
def test_solve_spd_solves_single_and_batched_systems(p, batch, seed):
    rng = np.random.default_rng(seed)
    shape = (batch,) if batch else ()
    m = rng.standard_normal(shape + (p + 3, p))
    g = np.swapaxes(m, -1, -2) @ m + 1e-3 * np.eye(p)
    b = rng.standard_normal(shape + (p,))
    z = exact.solve_spd(g, b)
    np.testing.assert_allclose(np.einsum("...ij,...j->...i", g, z), b, rtol=1e-8, atol=1e-8)


def test_eigh_matches_lapack():
    rng = np.random.default_rng(3)
    m = rng.standard_normal((8, 8))
    a = m + m.T
    vals, vecs = exact.eigh(a)
    ref = np.linalg.eigvalsh(a)
    np.testing.assert_allclose(vals, ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(vecs.T @ vecs, np.eye(8), atol=1e-12)
    np.testing.assert_allclose(a @ vecs, vecs * vals, atol=1e-10)


def test_lstsq_is_numpys_minimum_norm_solution_full_rank_or_not():
    rng = np.random.default_rng(4)
    x, y = rng.standard_normal((200, 6)), rng.standard_normal(200)
    np.testing.assert_allclose(exact.lstsq(x, y, 1e-6), np.linalg.lstsq(x, y, rcond=1e-6)[0],
                               rtol=1e-9, atol=1e-12)
    # a column that is the sum of two others: the minimum-norm solution, not any solution
    xd = np.column_stack([x, x[:, 0] + x[:, 1]])
    np.testing.assert_allclose(exact.lstsq(xd, y, 1e-6), np.linalg.lstsq(xd, y, rcond=1e-6)[0],
                               rtol=1e-7, atol=1e-9)
    # a direction below rcond gets no slope (numpy's would be about 1e9 times the signal)
    xs = np.column_stack([x, 1e-9 * rng.standard_normal(200)])
    assert abs(exact.lstsq(xs, y, 1e-6)[-1]) < 1e-6
    assert not exact.lstsq(np.zeros((10, 3)), rng.standard_normal(10)).any()


_PROBE = """
import hashlib, numpy as np
from hierarl.approximators import exact
rng = np.random.default_rng(5)
x, y = rng.standard_normal((200, 7)), rng.standard_normal(200)
g = exact.matmul(x.T, x) + np.eye(7)  # not `x.T @ x`: BLAS, which differs by kernel
parts = [np.array([exact.dot(r, y[:7]) for r in x]), exact.matmul(x.T, x), exact.lstsq(x, y),
         exact.solve_spd(g, y[:7]), exact.solve_spd(np.stack([g, 2 * g]), np.stack([y[:7]] * 2)),
         exact.eigh(g)[1]]
print(hashlib.sha256(b"".join(np.ascontiguousarray(p).tobytes() for p in parts)).hexdigest())
"""


@pytest.mark.parametrize("coretype", ["Prescott", "Haswell"])
def test_results_do_not_depend_on_the_blas_kernel(coretype):
    """OpenBLAS picks its kernels by CPU; `OPENBLAS_CORETYPE` forces another CPU's. Under
    Prescott's and Haswell's kernels numpy's own `dot` and `lstsq` change in the last bits on
    a SkylakeX machine; `exact`'s results must not."""
    def probe(extra: dict) -> str:
        env = {**os.environ, **extra}
        return subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                              text=True, check=True).stdout.strip()

    assert probe({"OPENBLAS_CORETYPE": coretype}) == probe({})


# ------------------------------------------------------- compiled paths against the references


def _numba_missing() -> str | None:
    from hierarl._numba import numba_missing

    return numba_missing()


needs_numba = pytest.mark.skipif(_numba_missing() is not None, reason="numba is not installed")


def reference(call):
    """`call()` with `exact`'s compiled paths off (the Python loops and numpy sums they
    reproduce), for comparing bits."""
    assert exact._compiled() is not None and exact._compiled_sums() is not None
    with mock.patch.object(exact, "_compiled", lambda: None), \
            mock.patch.object(exact, "_compiled_sums", lambda: None):
        return call()


def _bits(value) -> bytes:
    if isinstance(value, tuple):
        return b"".join(_bits(v) for v in value)
    return np.ascontiguousarray(value).tobytes() + str(np.shape(value)).encode()


def _spd(rng, p: int, batch: tuple = (), kind: int = 0) -> np.ndarray:
    """A symmetric positive (semi)definite matrix: random, rank deficient, or of quarters."""
    m = rng.standard_normal(batch + (p + 3, p))
    if kind == 1:
        m[..., 0] = m[..., -1]
    if kind == 2:
        m = np.round(m * 4) / 4
    return np.swapaxes(m, -1, -2) @ m + (1e-3 * np.eye(p) if kind != 1 else 0.0)


@needs_numba
@settings(max_examples=60, deadline=None)
@given(st.integers(1, 9), st.integers(0, 2), st.integers(0, 2**32 - 1))
def test_compiled_solves_and_decompositions_give_the_reference_bits(p, kind, seed):
    rng = np.random.default_rng(seed)
    g, b = _spd(rng, p, kind=kind), rng.standard_normal(p)
    a, y = rng.standard_normal((p + 20, p)), rng.standard_normal(p + 20)
    if kind == 1:
        a[:, 0] = a[:, -1]
    batch, rhs = _spd(rng, p, (5, 2), kind), rng.standard_normal((5, 2, p))
    for call in (lambda: exact.solve_spd(g, b), lambda: exact.eigh(g),
                 lambda: exact.lstsq(a, y), lambda: exact.lstsq(a, y, rcond=1e-6),
                 lambda: exact.solve_spd(batch, rhs)):
        assert _bits(call()) == _bits(reference(call))


@needs_numba
@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(1, 420), st.integers(1, 9), st.integers(0, 2**32 - 1))
def test_compiled_products_sums_and_routes_give_the_reference_bits(m, n, k, seed):
    """Row lengths across numpy's pairwise blocks (8, 128, halves), transposed views, signed
    zeros and wide magnitudes."""
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((m, n)) * 10.0 ** rng.integers(-6, 7, (m, n))
    a[0, : n // 4] = -0.0
    b = rng.standard_normal((n, k))
    views = [(a, b), (a, b[:, 0]), (np.asfortranarray(a), b), (a, b.T.copy().T)]
    stats = rng.standard_normal((n, k))
    orders = np.array([rng.permutation(n) for _ in range(3)])
    counts = np.sort(rng.integers(1, n + 1, (3, 24)), axis=1)
    normal, offset = rng.standard_normal(n), float(rng.standard_normal())
    calls = [lambda u=u, v=v: exact.matmul(u, v) for u, v in views] + [
        lambda: exact.prefix_sums(stats, orders, counts),
        lambda: exact.route(a, normal, offset)]
    for call in calls:
        assert _bits(call()) == _bits(reference(call))
