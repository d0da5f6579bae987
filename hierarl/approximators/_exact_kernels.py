"""`exact`'s scalar loops compiled by numba: the same roundings in the same order, faster.

`exact` solves, factors and diagonalises the ATI's small matrices in loops over Python
floats, so that every bit is fixed (no BLAS, no LAPACK). Those loops are most of the split
search's time once the decision loop is compiled (issue 15): a Jacobi sweep of a 7 x 7 matrix
is half a millisecond of interpreted arithmetic. Here they are line for line the same
operations on float64 arrays -- numba compiles without `fastmath`, so each `+ - * /` and
`sqrt` is one IEEE rounding and none is fused or reordered, and `math.fsum` is
`_kernels.fsum_products` -- so `exact` gives the same bits with or without them
(`tests/test_exact.py` compares both on random and degenerate inputs). `exact` uses them where
numba is installed.

`matvec` / `matmat` are `exact.matmul`, and `solve_spd_batch` `exact.solve_spd` of a batch, whose
sums are numpy's `add.reduce` along a contiguous
axis: the reduction's identity 0.0 plus numpy's pairwise sum of the row (`_pairwise`: eight
accumulators in blocks of up to 128, halves above), ported from numpy's `pairwise_sum`. That
order is numpy's and could change with it, so `exact` checks these against numpy on probes of
every length up to 300 before it uses them (`exact._compiled_sums`).
"""

from __future__ import annotations

import math

import numpy as np

from hierarl._numba import kernel
from hierarl.approximators._kernels import fsum_products

__all__ = ["cholesky", "cho_solve", "inverse_trace", "jacobi", "route", "matvec", "matmat",
           "solve_spd_batch", "prefix_sums"]

_jit = kernel(counted=True)  # these allocate their scratch
_kernel = kernel  # these do not: no reference counting (`hierarl._numba.kernel`)


@_kernel
def cholesky(g, floored, low):
    """`exact._cholesky(g, floored)` into `low` (zeros, the shape of `g`); False where that
    returns None (a pivot not positive and not `floored`)."""
    p = g.shape[0]
    largest = abs(g[0, 0]) if p else 0.0
    for i in range(1, p):  # max(abs(g[i][i]) for i in range(p)): the first of the largest
        v = abs(g[i, i])
        if v > largest:
            largest = v
    floor = 1e-300 * largest + 1e-300
    for j in range(p):
        s = g[j, j]
        for k in range(j):
            s -= low[j, k] * low[j, k]
        if not s > 0.0:
            if not floored:
                return False
        pivot = math.sqrt(floor if floor > s else s)  # max(s, floor)
        low[j, j] = pivot
        for i in range(j + 1, p):
            s = g[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            low[i, j] = s / pivot
    return True


@_kernel
def cho_solve(low, b, z):
    """`exact._cho_solve(low, b)` into `z`."""
    p = b.shape[0]
    for i in range(p):
        z[i] = b[i]
    for i in range(p):
        s = z[i]
        for k in range(i):
            s -= low[i, k] * z[k]
        z[i] = s / low[i, i]
    for i in range(p - 1, -1, -1):
        s = z[i]
        for k in range(i + 1, p):
            s -= low[k, i] * z[k]
        z[i] = s / low[i, i]


@_jit
def inverse_trace(low):
    """`exact._inverse_trace(low)`."""
    p = low.shape[0]
    total = 0.0
    col = np.zeros(p)
    for j in range(p):
        col[:] = 0.0
        col[j] = 1.0 / low[j, j]
        total += col[j] * col[j]
        for i in range(j + 1, p):
            s = 0.0
            for k in range(j, i):
                s -= low[i, k] * col[k]
            col[i] = s / low[i, i]
            total += col[i] * col[i]
    return total


@_jit
def jacobi(m, v, sweeps):
    """`exact.eigh`'s cyclic Jacobi sweeps on the symmetric `m` (its diagonal becomes the
    eigenvalues) and `v` (the identity; its columns become the eigenvectors)."""
    n = m.shape[0]
    scratch = np.zeros(max(n * n, 1))
    partials = np.zeros(max(n * n, 1) + 1)
    row_p = np.zeros(n)
    row_q = np.zeros(n)
    for _ in range(sweeps):
        count = 0
        for i in range(n):
            for j in range(i + 1, n):
                scratch[count] = m[i, j]
                count += 1
        off = fsum_products(scratch, 0, scratch, count, partials)
        for i in range(n):
            scratch[i] = m[i, i]
        scale = fsum_products(scratch, 0, scratch, n, partials)
        if off <= 1e-32 * scale or off == 0.0:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = m[p, q]
                if apq == 0.0:
                    continue
                theta = (m[q, q] - m[p, p]) / (2.0 * apq)
                t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):  # columns p, q of m, then rows p, q
                    mkp, mkq = m[k, p], m[k, q]
                    m[k, p] = c * mkp - s * mkq
                    m[k, q] = s * mkp + c * mkq
                for k in range(n):
                    row_p[k] = c * m[p, k] - s * m[q, k]
                    row_q[k] = s * m[p, k] + c * m[q, k]
                for k in range(n):
                    m[p, k] = row_p[k]
                    m[q, k] = row_q[k]
                m[p, q] = 0.0
                m[q, p] = 0.0
                for k in range(n):
                    vp, vq = v[k, p], v[k, q]
                    v[k, p] = c * vp - s * vq
                    v[k, q] = s * vp + c * vq


@_jit
def route(x, normal, offset, out):
    """`exact.route(x, normal, offset)` into `out`: row `i` right where its exact dot with
    `normal` exceeds `offset`."""
    d = normal.shape[0]
    partials = np.zeros(d + 1)
    for i in range(x.shape[0]):
        out[i] = fsum_products(x[i], 0, normal, d, partials) > offset


@_kernel
def _pairwise(a, n):
    """numpy's `pairwise_sum` of `a[:n]`: in order below 8 (from -0.0), eight accumulators
    up to 128, else the sums of two halves (the first a multiple of 8)."""
    if n < 8:
        res = -0.0
        for i in range(n):
            res += a[i]
        return res
    if n <= 128:
        r0, r1, r2, r3 = a[0], a[1], a[2], a[3]
        r4, r5, r6, r7 = a[4], a[5], a[6], a[7]
        i = 8
        while i < n - n % 8:
            r0 += a[i]
            r1 += a[i + 1]
            r2 += a[i + 2]
            r3 += a[i + 3]
            r4 += a[i + 4]
            r5 += a[i + 5]
            r6 += a[i + 6]
            r7 += a[i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[i]
            i += 1
        return res
    half = n // 2
    half -= half % 8
    return _pairwise(a, half) + _pairwise(a[half:], n - half)


@_kernel
def matvec(a, b, out, products):
    """`exact.matmul(a, b)` for a 2-D `a` and 1-D `b`, into `out` (`products`: scratch of
    `b`'s length)."""
    n = b.shape[0]
    for i in range(a.shape[0]):
        for k in range(n):
            products[k] = a[i, k] * b[k]
        out[i] = 0.0 + _pairwise(products, n)


@_kernel
def matmat(a, b, out, products):
    """`exact.matmul(a, b)` for 2-D `a` and `b`, into `out` (`products`: scratch of `b`'s
    row count)."""
    n = b.shape[0]
    for i in range(a.shape[0]):
        for j in range(b.shape[1]):
            for k in range(n):
                products[k] = a[i, k] * b[k, j]
            out[i, j] = 0.0 + _pairwise(products, n)


@_kernel
def _row_sum(products, n):
    """`exact._sum` of one row of `n` products: numpy's `add.reduce`, 0.0 plus the pairwise
    sum."""
    return 0.0 + _pairwise(products, n)


@_kernel
def solve_spd_batch(g, b, low, z, products):
    """`exact.solve_spd` of the systems `g[t] z[t] = b[t]` (`g` of shape (B, p, p), `low` zeros
    like it, `z` like `b`; `products`: scratch of length p), with the batched path's floored
    Cholesky factorisation and substitutions, every sum `_row_sum`, every maximum numpy's
    (nan wins)."""
    p = g.shape[1]
    for t in range(g.shape[0]):
        largest = abs(g[t, 0, 0])
        for i in range(1, p):  # np.max(np.abs(diagonal)): nan wins
            v = abs(g[t, i, i])
            if not math.isnan(largest) and (math.isnan(v) or v > largest):
                largest = v
        floor = 1e-300 * largest + 1e-300
        for j in range(p):
            for k in range(j):
                products[k] = low[t, j, k] * low[t, j, k]
            s = g[t, j, j] - _row_sum(products, j)
            if math.isnan(s) or math.isnan(floor):  # np.maximum(s, floor)
                s = math.nan
            elif floor > s:
                s = floor
            pivot = math.sqrt(s)
            low[t, j, j] = pivot
            for i in range(j + 1, p):
                for k in range(j):
                    products[k] = low[t, i, k] * low[t, j, k]
                low[t, i, j] = (g[t, i, j] - _row_sum(products, j)) / pivot
        for i in range(p):  # forward: low w = b
            for k in range(i):
                products[k] = low[t, i, k] * z[t, k]
            z[t, i] = (b[t, i] - _row_sum(products, i)) / low[t, i, i]
        for i in range(p - 1, -1, -1):  # back: low^T z = w
            for k in range(i + 1, p):
                products[k - i - 1] = low[t, k, i] * z[t, k]
            z[t, i] = (z[t, i] - _row_sum(products, p - i - 1)) / low[t, i, i]


@_kernel
def prefix_sums(stats, orders, counts, left, total):
    """`exact.prefix_sums`: for each ordering `orders[r]`, running sums of `stats`' rows in
    that order, the first row as it is and each next one added (`np.cumsum`), kept after
    `counts[r, t]` rows (into `left`'s row `r * T + t`; the counts ascend) and after all
    (into `total[r]`)."""
    n, s = stats.shape
    per = counts.shape[1]
    for r in range(orders.shape[0]):
        for c in range(s):
            total[r, c] = stats[orders[r, 0], c]
        t = 0
        while t < per and counts[r, t] == 1:
            for c in range(s):
                left[r * per + t, c] = total[r, c]
            t += 1
        for i in range(1, n):
            row = orders[r, i]
            for c in range(s):
                total[r, c] += stats[row, c]
            while t < per and counts[r, t] == i + 1:
                for c in range(s):
                    left[r * per + t, c] = total[r, c]
                t += 1
