"""`hierarl.approximators.exact`: numpy's results to round-off, with bits that depend only on
the inputs -- not on the order of summation, the BLAS kernel or the process."""

from __future__ import annotations

import hashlib
import math
import os
import subprocess
import sys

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
