"""Float64 linear algebra whose every bit depends only on its inputs, never on the install.

Why: BLAS and LAPACK pick their kernels by CPU and by library version. OpenBLAS's `ddot` on a
3-vector sums in another order on a Haswell kernel than on a SkylakeX one, and `lstsq`, `solve`
and `eigh` change in the last bits between the OpenBLAS builds of numpy 1.24 and 2.x. An ATI's
Q-learner amplifies one such bit into another greedy choice some trials later, so the same seed
gave other learning runs on other installs (issue #14). Everything the approximators compute
goes through this module instead, where the order of every rounding is fixed:

* `dot` (the hot path) is `math.fsum` of the elementwise products: correctly rounded, hence
  order-free, at about 1.4 times `ndarray.dot`'s time on the few features a Q input has
  (`benchmarks/bench_exact.py`; a learner's run costs about 1.1 times the CPU time).
* Products of matrices multiply elementwise (each product is one IEEE rounding, the same on
  every machine) and sum along a contiguous last axis with numpy's own `add.reduce`, whose
  pairwise order depends only on the axis length (no BLAS, no CPU dispatch).
* Solving is an own Cholesky factorisation, eigenvectors an own cyclic Jacobi method, and least
  squares the minimum-norm solution through that eigendecomposition (or, when the inputs are
  certifiably of full rank, through Cholesky): loops over the (tiny) dimension, on Python
  floats for one system and around elementwise numpy operations for a batch.

`numpy`'s transcendental ufuncs (`np.log`, `np.exp`) differ between releases too (their SIMD
implementations changed), so scalar logs use `math.log`; the logistic `scipy.special.expit`
was measured identical from scipy 1.10 to 1.17 and is kept.

Where numba is installed, the loops over Python floats (Cholesky, substitution, Jacobi, the
routing of a buffer) run compiled (`_exact_kernels`): the same operations in the same order,
so the same bits, some 50 times faster. The Python loops here stay the reference.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ["dot", "route", "matmul", "prefix_sums", "solve_spd", "eigh", "lstsq"]

_JACOBI_SWEEPS = 30  # cyclic Jacobi converges quadratically; 6-10 sweeps are typical


@lru_cache(maxsize=None)
def _compiled():
    """`_exact_kernels` where numba is installed, else None (the Python loops below)."""
    from hierarl._numba import numba_missing

    if numba_missing():
        return None
    from hierarl.approximators import _exact_kernels

    return _exact_kernels


def _sum(x: np.ndarray) -> np.ndarray:
    """Sums along the last axis, made contiguous first: numpy then sums each run pairwise in an
    order that depends only on its length."""
    return np.add.reduce(np.ascontiguousarray(x), axis=-1)


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """`a . b` of two 1-D arrays, correctly rounded (`math.fsum`)."""
    return math.fsum((a * b).tolist())


def route(x: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """Which rows of `x` lie right of the hyperplane, `dot(row, normal) > offset`, decided by
    the very arithmetic the hot path routes one sample with, so a buffer is split as its
    samples were (and will be) routed."""
    kernels = _compiled()
    if kernels is not None and x.ndim == 2 and x.shape[0]:
        out = np.empty(x.shape[0], dtype=bool)
        kernels.route(np.ascontiguousarray(x, dtype=np.float64),
                      np.ascontiguousarray(normal, dtype=np.float64), float(offset), out)
        return out
    return np.array([math.fsum(r) > offset for r in (x * normal).tolist()], dtype=bool)


def matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`a @ b` for a 2-D `a` and a 1-D or 2-D `b`, in a fixed summation order."""
    kernels = _compiled_sums()
    if kernels is not None and a.dtype == np.float64 and b.dtype == np.float64:
        out = np.empty(a.shape[:1] + b.shape[1:])
        (kernels.matvec if b.ndim == 1 else kernels.matmat)(a, b, out, np.empty(b.shape[0]))
        return out
    return _numpy_matmul(a, b)


def _numpy_matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`matmul` by numpy's elementwise products and `_sum` (the reference)."""
    if b.ndim == 1:
        return _sum(a * b)
    return _sum(a[:, None, :] * b.T[None, :, :])


@lru_cache(maxsize=None)
def _compiled_sums():
    """`_exact_kernels` where numba is installed and its `matvec` / `matmat` give numpy's
    bits on probes of every row length up to 300 (numpy's pairwise order, which they port,
    is numpy's to change), else None."""
    kernels = _compiled()
    if kernels is None:
        return None
    rng = np.random.default_rng(20261225)
    for n in range(1, 301):
        a = rng.standard_normal((3, n)) * 10.0 ** rng.integers(-6, 7, (3, n))
        a[0, : n // 3] = -0.0
        b = rng.standard_normal((n, 2))
        for rhs in (b, b[:, 0].copy()):
            out = np.empty(a.shape[:1] + rhs.shape[1:])
            (kernels.matvec if rhs.ndim == 1 else kernels.matmat)(a, rhs, out,
                                                                 np.empty(n))
            if out.tobytes() != _numpy_matmul(a, rhs).tobytes():
                return None
    return kernels


def prefix_sums(stats: np.ndarray, orders: np.ndarray, counts: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """For each ordering `orders[r]` of the rows of `stats`, the sums of its first
    `counts[r, t]` rows (one row of the result per (r, t), in order) and of all its rows:
    running sums in the order given (`np.cumsum`'s, one rounding per row added)."""
    kernels = _compiled()
    if kernels is not None and stats.dtype == np.float64:
        r, s = orders.shape[0], stats.shape[1]
        left, total = np.empty((counts.size, s)), np.empty((r, s))
        kernels.prefix_sums(np.ascontiguousarray(stats), np.ascontiguousarray(orders),
                            np.ascontiguousarray(counts), left, total)
        return left, total
    prefix = np.cumsum(stats[orders], axis=1)  # (r, n, s)
    left = prefix[np.arange(orders.shape[0])[:, None], counts - 1].reshape(-1, stats.shape[1])
    return left, prefix[:, -1]


def solve_spd(g: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve `g z = b` for symmetric positive definite `g` of shape `(..., p, p)`, `b` of
    `(..., p)`, by Cholesky factorisation (batched over the leading axes).

    A pivot that round-off drives to or below zero (a numerically singular `g`) is floored at
    `1e-300` times the largest diagonal entry, so the solve stays finite as LU's would.
    """
    if g.ndim == 2:  # one system: Python floats, a tenth of the numpy calls' overhead
        low = _factor(g, floored=True)
        return _factored_solve(low, b)
    kernels = _compiled_sums()
    if kernels is not None and g.dtype == np.float64 and b.dtype == np.float64 and g.size:
        p = g.shape[-1]
        flat_g = np.ascontiguousarray(g).reshape(-1, p, p)
        flat_b = np.ascontiguousarray(b).reshape(-1, p)
        z = np.empty(flat_b.shape)
        kernels.solve_spd_batch(flat_g, flat_b, np.zeros(flat_g.shape), z, np.empty(p))
        return z.reshape(b.shape)
    return _numpy_solve_spd(g, b)


def _numpy_solve_spd(g: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`solve_spd` of a batch by numpy's elementwise operations and `_sum` (the reference)."""
    p = g.shape[-1]
    low = np.zeros_like(g)
    floor = 1e-300 * np.max(np.abs(np.diagonal(g, axis1=-2, axis2=-1)), axis=-1) + 1e-300
    for j in range(p):
        rj = low[..., j, :j]
        pivot = np.sqrt(np.maximum(g[..., j, j] - _sum(rj * rj), floor))
        low[..., j, j] = pivot
        low[..., j + 1:, j] = (g[..., j + 1:, j]
                               - _sum(low[..., j + 1:, :j] * rj[..., None, :])) / pivot[..., None]
    z = np.empty_like(b)
    for i in range(p):  # forward: low w = b
        z[..., i] = (b[..., i] - _sum(low[..., i, :i] * z[..., :i])) \
            / low[..., i, i]
    for i in reversed(range(p)):  # back: low^T z = w
        z[..., i] = (z[..., i] - _sum(low[..., i + 1:, i] * z[..., i + 1:])) \
            / low[..., i, i]
    return z


def _factor(g: np.ndarray, floored: bool) -> "np.ndarray | list | None":
    """`_cholesky(g, floored)`, compiled where numba is (an array, else lists)."""
    kernels = _compiled()
    if kernels is None:
        return _cholesky(g.tolist(), floored)
    low = np.zeros(g.shape)
    return low if kernels.cholesky(np.ascontiguousarray(g, dtype=np.float64), floored, low) \
        else None


def _factored_solve(low: "np.ndarray | list", b: np.ndarray) -> np.ndarray:
    """`_cho_solve(low, b)` for a factor from `_factor`."""
    if isinstance(low, list):
        return np.array(_cho_solve(low, b.tolist()))
    z = np.empty(b.shape[0])
    _compiled().cho_solve(low, np.ascontiguousarray(b, dtype=np.float64), z)
    return z


def _factored_inverse_trace(low: "np.ndarray | list") -> float:
    """`_inverse_trace(low)` for a factor from `_factor`."""
    return _inverse_trace(low) if isinstance(low, list) else _compiled().inverse_trace(low)


def _cholesky(g: list[list[float]], floored: bool) -> list[list[float]] | None:
    """The lower Cholesky factor of `g` (lists of Python floats, row sums left to right);
    None if a pivot is not positive, unless `floored` (then `solve_spd`'s floor)."""
    p = len(g)
    floor = 1e-300 * max((abs(g[i][i]) for i in range(p)), default=0.0) + 1e-300
    low = [[0.0] * p for _ in range(p)]
    for j in range(p):
        rj = low[j]
        s = g[j][j]
        for k in range(j):
            s -= rj[k] * rj[k]
        if not s > 0.0:
            if not floored:
                return None
        pivot = math.sqrt(max(s, floor))
        rj[j] = pivot
        for i in range(j + 1, p):
            ri = low[i]
            s = g[i][j]
            for k in range(j):
                s -= ri[k] * rj[k]
            ri[j] = s / pivot
    return low


def _cho_solve(low: list[list[float]], b: list[float]) -> list[float]:
    """Solve `low low^T z = b` by forward and back substitution."""
    p = len(b)
    z = list(b)
    for i in range(p):
        s = z[i]
        row = low[i]
        for k in range(i):
            s -= row[k] * z[k]
        z[i] = s / row[i]
    for i in reversed(range(p)):
        s = z[i]
        for k in range(i + 1, p):
            s -= low[k][i] * z[k]
        z[i] = s / low[i][i]
    return z


def _inverse_trace(low: list[list[float]]) -> float:
    """`trace(g^-1)` from `g`'s Cholesky factor: the squared Frobenius norm of `low^-1`."""
    p = len(low)
    total = 0.0
    for j in range(p):  # column j of low^-1 by forward substitution of e_j
        col = [0.0] * p
        col[j] = 1.0 / low[j][j]
        total += col[j] * col[j]
        for i in range(j + 1, p):
            row = low[i]
            s = 0.0
            for k in range(j, i):
                s -= row[k] * col[k]
            col[i] = s / row[i]
            total += col[i] * col[i]
    return total


def eigh(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and unit eigenvectors (columns) of a symmetric `a`, by the
    cyclic Jacobi method on Python floats (quicker than numpy calls on arrays this tiny), as
    accurate as LAPACK but some 50 times slower: used once per hyperplane search and by
    `lstsq` only for inputs that are not certifiably of full rank."""
    n = a.shape[0]
    kernels = _compiled()
    if kernels is not None:
        m = np.ascontiguousarray((a + a.T) * 0.5, dtype=np.float64)
        vectors = np.eye(n)
        kernels.jacobi(m, vectors, _JACOBI_SWEEPS)
        vals = np.diagonal(m).copy()
        order = np.argsort(vals, kind="stable")
        return vals[order], vectors[:, order]
    m = [[float(v) for v in row] for row in (a + a.T) * 0.5]
    v = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    for _ in range(_JACOBI_SWEEPS):
        off = math.fsum(m[i][j] * m[i][j] for i in range(n) for j in range(i + 1, n))
        scale = math.fsum(m[i][i] * m[i][i] for i in range(n))
        if off <= 1e-32 * scale or off == 0.0:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = m[p][q]
                if apq == 0.0:
                    continue
                theta = (m[q][q] - m[p][p]) / (2.0 * apq)
                t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):  # columns p, q of m, then rows p, q
                    mkp, mkq = m[k][p], m[k][q]
                    m[k][p], m[k][q] = c * mkp - s * mkq, s * mkp + c * mkq
                mp, mq = m[p], m[q]
                m[p] = [c * x - s * y for x, y in zip(mp, mq)]
                m[q] = [s * x + c * y for x, y in zip(mp, mq)]
                m[p][q] = m[q][p] = 0.0
                for row in v:
                    vp, vq = row[p], row[q]
                    row[p], row[q] = c * vp - s * vq, s * vp + c * vq
    vals = np.array([m[i][i] for i in range(n)])
    order = np.argsort(vals, kind="stable")
    return vals[order], np.array(v)[:, order]


def lstsq(a: np.ndarray, y: np.ndarray, rcond: float | None = None) -> np.ndarray:
    """The minimum-norm least-squares `z` of `a z ~ y`, ignoring the directions of `a`'s
    column space whose singular value is at most `rcond` times the largest (numpy's meaning;
    None: machine epsilon times `max(a.shape)`, numpy's default).

    Through the eigendecomposition of `a^T a`, whose eigenvalues are the squared singular
    values. Those carry an absolute error of about `eps * p` times the largest, so directions
    below `sqrt(eps * p)` (about 4e-8 for p = 8) are always ignored: their computed
    eigenvalue is round-off, and dividing by it would put noise into the coefficients.
    """
    p = a.shape[1]
    eps = np.finfo(np.float64).eps
    if rcond is None:
        rcond = eps * max(a.shape)
    gram = matmul(a.T, a)
    aty = matmul(a.T, y)
    # Fast path, by far the common one: when 1 / trace(G^-1) <= lambda_min and
    # lambda_max <= trace(G) certify that no direction falls below the threshold, the
    # minimum-norm solution is the unique one, and Cholesky finds it.
    low = _factor(gram, floored=False) if p else None
    if low is not None:
        threshold = max(rcond * rcond, eps * p)
        if 1.0 / _factored_inverse_trace(low) > threshold * math.fsum(np.diagonal(gram).tolist()):
            return _factored_solve(low, aty)
    vals, vecs = eigh(gram)
    top = float(vals[-1]) if p else 0.0
    keep = vals > max(rcond * rcond, eps * p) * top
    if not keep.any():
        return np.zeros(p)
    proj = matmul(vecs[:, keep].T, aty) / vals[keep]
    return matmul(vecs[:, keep], proj)
