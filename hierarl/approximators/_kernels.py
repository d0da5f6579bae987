"""The approximators' hot path as numba-compiled code, bit for bit the Python one.

What the compiled decision loop (`hierarl.activities.compiled`) calls for every Q value and
every update: `fsum_products` is `math.fsum` of the elementwise products -- the hot path's
`exact.dot`, correctly rounded and so independent of summation order and of BLAS -- ported
from CPython's `math_fsum` (Shewchuk's partials, then the half-even correction across
partials), and `trees_predict` / `tree_learn` are `ObliqueLinearTree.predict_one` (of several
trees at once: every Q value of a decision in one call) and `learn_one` on the arrays of
`tree_arrays.TreeArrays`, operation for operation in the same order. numba compiles without
`fastmath`, so every `+`, `*` and `/` is one IEEE rounding, as in Python, and none is fused or
reordered.

The functions take the few arrays they use, never the `Trees` tuple: a compiled function
increments and decrements the reference count of every array it is passed, and on a tuple of
two dozen arrays that cost more than the arithmetic (half a microsecond a call). The columns
of the fused arrays are named in `tree_arrays`, which fills them.

Two cases differ, both past divergence: where Python's `fsum` raises (an intermediate overflow
of finite terms, or `inf + -inf`) this returns nan, which the Q-learner's bound check then
reports as a `DivergenceError`.

Imported only where numba is installed (`hierarl._numba`).
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from hierarl._numba import kernel

from hierarl.approximators.tree_arrays import (BUF_AT, BUFFER, CLOCK, COEF_AT, COUNTDOWN,
                                               DIRTY, EVERY, FEATURES, LEAF, LEFT, POS, RIGHT,
                                               ROOT, SIZE, Y_AT)

__all__ = ["fsum_products", "tree_leaf", "trees_predict", "tree_learn"]

_jit = kernel  # cached, no GIL, no reference counting


@intrinsic
def _float_bits(typingctx, x):
    """The IEEE bits of a float64, as an int64 (its exponent is `bits >> 52` for x >= 0)."""
    if x != types.float64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(x), codegen


@intrinsic
def _bits_float(typingctx, bits):
    """The float64 of IEEE bits (`_float_bits`' inverse)."""
    if not isinstance(bits, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(bits), codegen


@_jit
def _round_partials(partials, m):
    """The correctly rounded sum of the `m` non-overlapping `partials` (CPython's ending)."""
    hi = 0.0
    if m > 0:
        m -= 1
        hi = partials[m]
        lo = 0.0
        while m > 0:
            x = hi
            m -= 1
            y = partials[m]
            hi = x + y
            yr = hi - x
            lo = y - yr
            if lo != 0.0:
                break
        if m > 0 and ((lo < 0.0 and partials[m - 1] < 0.0)
                      or (lo > 0.0 and partials[m - 1] > 0.0)):
            y = lo * 2.0
            x = hi + y
            yr = x - hi
            if y == yr:
                hi = x
    return hi


@_jit
def fsum_products(a, start, b, n, partials):
    """`math.fsum(a[start + k] * b[k] for k in range(n))` (an offset, not a slice: the stores
    hold many vectors); `partials` is scratch of length >= n.

    First a certified fast path: the products summed in double-double -- each addition's
    rounding error, exact by TwoSum, added into `lo`, and whether those additions into `lo`
    were exact too -- so that the exact sum is `hi + lo`, and `r = hi + lo` rounded (to
    nearest, ties to even) is the correctly rounded sum, which is what `math.fsum` returns.
    Where an addition into `lo` rounded (rare: they add small multiples of powers of two), the
    exact sum is `r + e - d` with `e` the error of `r` (TwoSum) and `|d| <= 2 n^2 u^2 sum|x|`
    (u = 2^-53), and `r` is still the answer where that interval lies strictly between the
    midpoints around `r`. Elsewhere (a zero or non-finite sum, a tie the bound cannot settle)
    Shewchuk's algorithm decides, as in CPython (`_fsum_exact`). Both agree with `math.fsum`
    bit for bit; the fast path is about 2.5 times as quick on the Q-learners' 6-9 terms."""
    hi = 0.0
    lo = 0.0
    total = 0.0
    exact = True
    for k in range(n):
        x = a[start + k] * b[k]
        s = hi + x  # TwoSum(hi, x)
        bb = s - hi
        err = (hi - (s - bb)) + (x - bb)
        hi = s
        t = lo + err  # TwoSum(lo, err), its error only tested for zero
        bb = t - lo
        if (lo - (t - bb)) + (err - bb) != 0.0:
            exact = False
        lo = t
        total += abs(x)
    r = hi + lo
    if r != 0.0 and math.isfinite(total) and math.isfinite(r):
        if exact:
            return r
        if abs(r) > 1e-290:
            bb = r - hi  # TwoSum(hi, lo): r + e == hi + lo exactly
            e = (hi - (r - bb)) + (lo - bb)
            bound = 2.0 * n * n * total * _U2 + n * _TINY  # (and underflow's absolute errors)
            bits = _float_bits(abs(r))
            half = _bits_float((bits >> 52) - 53 << 52)  # half the spacing of doubles at |r|
            if r < 0.0:
                e = -e
            below = half * 0.5 if bits & _MANTISSA == 0 else half  # spacing halves below 2^k
            if e + bound < half and e - bound > -below:
                return r
    return _fsum_exact(a, start, b, n, partials)


_U2 = 2.0 ** -106  # the unit roundoff, squared
_MANTISSA = (1 << 52) - 1  # a double's fraction bits
_TINY = 2.0 ** -1074  # the smallest subnormal: the largest error of an addition that underflows


@_jit
def _fsum_exact(a, start, b, n, partials):
    """`fsum_products` by CPython's `math_fsum`: Shewchuk's non-overlapping partials, then
    their correctly rounded sum (`_round_partials`)."""
    m = 0
    special = 0.0
    inf_sum = 0.0
    for k in range(n):
        x = a[start + k] * b[k]
        xsave = x
        i = 0
        for j in range(m):
            y = partials[j]
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            yr = hi - x
            lo = y - yr
            if lo != 0.0:
                partials[i] = lo
                i += 1
            x = hi
        m = i
        if x != 0.0:
            if not math.isfinite(x):
                if math.isfinite(xsave):
                    return math.nan  # Python: OverflowError("intermediate overflow in fsum")
                if math.isinf(xsave):
                    inf_sum += xsave
                special += xsave
                m = 0
            else:
                partials[m] = x
                m += 1
    if special != 0.0:
        if math.isnan(inf_sum):
            return math.nan  # Python: ValueError("-inf + inf in fsum")
        return special
    return _round_partials(partials, m)


@_jit
def tree_leaf(tree, node, split, j, x, partials):
    """The leaf of tree `j` that `x` routes to: left where `normal . x <= offset` (a split
    row is its offset, then its normal)."""
    n = tree[j, ROOT]
    while node[n, LEAF] < 0:
        if fsum_products(split[n], 1, x, tree[j, FEATURES], partials) <= split[n, 0]:
            n = node[n, LEFT]
        else:
            n = node[n, RIGHT]
    return node[n, LEAF]


@_jit
def trees_predict(tree, node, split, leaf, intercept, coef, js, n, x, q, partials):
    """`q[k] = predict_one(x)` of tree `js[k]`, k < n: an activity's Q values, one row of the
    coefficient store each (a matrix-vector product whose every row is summed exactly)."""
    for k in range(n):
        j = js[k]
        at = tree_leaf(tree, node, split, j, x, partials)
        q[k] = (fsum_products(coef, leaf[at, COEF_AT], x, tree[j, FEATURES], partials)
                + intercept[at])


@_jit
def tree_learn(tree, learning_rate, node, split, leaf, intercept, coef, buf_x, buf_y, buf_t,
               j, x, y, partials):
    """`ObliqueLinearTree.learn_one(x, y)` of tree `j` up to its split check: the NLMS step
    and the ring-buffer write; returns the leaf whose check is due now (its countdown reset,
    as Python resets it before `_check`), else -1."""
    at = tree_leaf(tree, node, split, j, x, partials)
    d = tree[j, FEATURES]
    c = leaf[at, COEF_AT]
    err = y - (fsum_products(coef, c, x, d, partials) + intercept[at])
    step = learning_rate[j] * err / (1.0 + fsum_products(x, 0, x, d, partials))
    for k in range(d):
        coef[c + k] += step * x[k]
    intercept[at] += step
    pos = leaf[at, POS]
    row = leaf[at, BUF_AT] + pos * d
    for k in range(d):
        buf_x[row + k] = x[k]
    buf_y[leaf[at, Y_AT] + pos] = y
    buf_t[leaf[at, Y_AT] + pos] = tree[j, CLOCK]
    tree[j, CLOCK] += 1
    pos += 1
    size = tree[j, BUFFER]
    leaf[at, POS] = pos if pos < size else 0
    if leaf[at, SIZE] < size:
        leaf[at, SIZE] += 1
    leaf[at, DIRTY] = 1
    leaf[at, COUNTDOWN] -= 1
    if leaf[at, COUNTDOWN] == 0:
        leaf[at, COUNTDOWN] = tree[j, EVERY]
        return at
    return -1
