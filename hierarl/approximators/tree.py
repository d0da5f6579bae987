"""`ObliqueLinearTree`: the paper's ATI, a tree of linear units split by oblique hyperplanes.

Utgoff & Cohen's ATI "starts with a single linear fit, and then breaks any single linear fit that
has too much error into two separate linear fits", splitting "obliquely". In their run every tree
"remained a single leaf", so the split test here has a deliberately high bar: a leaf splits only
when two linear fits on its recent samples beat one by an F-test at `split_alpha` *and* remove at
least `min_error_reduction` of the one-fit error. A linear target, noisy or not, stays one leaf and
the tree is then exactly a `LinearLMS` unit, at nearly its speed. The test ignores the worst-fitted
5% of the buffer, so a few outliers cannot buy a split, and a leaf that already fits to within
`fit_tolerance` is left alone.

The hot path (`learn_one` / `predict_one`) routes `x` down `w.x <= b` tests to a leaf and does one
NLMS step there, writing `(x, y)` into the leaf's preallocated ring buffer. All the expensive work
-- least squares, the hyperplane search, EM -- happens on that buffer, only every `check_every`
samples a leaf receives, so its cost is amortised.

A split's hyperplane is chosen among candidate directions that each see a different kind of
misfit: residual-weighted principal directions (principal Hessian directions, which find a kink
such as `|a.x|`), the discriminant of the residual sign (which finds a jump), the coordinate axes,
and two random directions. Each direction's best threshold is found by a scan over cumulative
sufficient statistics; the winner is refined by a few EM rounds of a two-expert mixture with a
logistic gate, which turns the orientation toward the true boundary rather than the nearest
candidate. The children start from least-squares fits on their halves of the buffer, so the
prediction improves at the split instead of jumping. While both children of a split are leaves,
the split is re-fitted on their pooled buffers, because the first placement was made from one
buffer's worth of data.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import expit, fdtrc
from sklearn.utils.validation import check_is_fitted

from hierarl.approximators import exact
from hierarl.approximators.base import IncrementalRegressor

__all__ = ["ObliqueLinearTree"]

_fsum = math.fsum  # the hot path's `exact.dot`, inlined: a call less per product

_N_RANDOM_DIRECTIONS = 2  # cheap insurance against a boundary no structured candidate sees
_N_PHD_DIRECTIONS = 2  # the residual-weighted principal directions with the largest |eigenvalue|
_MAX_THRESHOLDS = 24  # thresholds scanned per direction; the EM refinement fixes the rest
_MIN_SIDE_FRACTION = 0.1  # neither side of a split may hold less of the buffer than this
_RIDGE = 1e-9  # relative ridge keeping normal equations solvable on duplicated inputs
# Least-squares fits ignore input directions whose spread in the buffer is below this fraction
# of the largest: a feature (or a combination) that barely varied carries no information about
# its slope, and a fitted slope there (1e9 on a spread of 1e-9) turns into an unbounded
# prediction as soon as a query varies along it.
_RCOND = 1e-6
_OUTLIER_FRACTION = 0.05  # worst-fitted share of a buffer the split test leaves out
_CONSTANT_TARGET_X_BOUND = 1e60  # `_constant_target`'s features: every product stays finite
_VAR_FLOOR = 1e-12  # EM experts' noise variance floor, relative to the targets' (exact fits)
_REFIT_MIN_GAIN = 0.05  # re-fitting a split (and resetting its children) must earn this much
_GATE_NEWTON_STEPS = 2  # Newton steps for the logistic gate per EM round
_GATE_RIDGE = 1e-6  # keeps Newton's steps finite when the experts' regions separate cleanly


class _Node:
    """A leaf (NLMS unit plus ring buffer) or, once split, an internal node `normal.x <= offset`.

    A split turns the leaf into an internal node in place, so parent links stay valid.
    """

    __slots__ = (
        "normal", "offset", "left", "right", "parent", "depth",
        "coef", "intercept", "buf_x", "buf_y", "buf_t", "size", "pos", "countdown",
    )  # fmt: skip

    def __init__(self, n_features: int, buffer_size: int, depth: int, parent: _Node | None):
        self.normal: np.ndarray | None = None
        self.offset = 0.0
        self.left: _Node | None = None
        self.right: _Node | None = None
        self.parent = parent
        self.depth = depth
        self.coef = np.zeros(n_features)
        self.intercept = 0.0
        self.buf_x: np.ndarray | None = np.empty((buffer_size, n_features))
        self.buf_y: np.ndarray | None = np.empty(buffer_size)
        self.buf_t: np.ndarray | None = np.empty(buffer_size, dtype=np.int64)
        self.size = 0
        self.pos = 0
        self.countdown = 0

    def samples(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The buffered inputs, targets and arrival times (valid entries fill `[:size]`)."""
        return self.buf_x[: self.size], self.buf_y[: self.size], self.buf_t[: self.size]

    def load(self, x: np.ndarray, y: np.ndarray, t: np.ndarray) -> None:
        """Replace the buffer by the newest `buffer_size` of these samples, oldest first, and
        start the NLMS unit from their least-squares fit.

        Storing them in time order at `[:m]` with the write position at `m` keeps the ring's
        invariant: the next write overwrites an empty slot, then the oldest sample.
        """
        keep = np.argsort(t, kind="stable")[-self.buf_y.shape[0] :]
        m = keep.shape[0]
        self.buf_x[:m] = x[keep]
        self.buf_y[:m] = y[keep]
        self.buf_t[:m] = t[keep]
        self.size = m
        self.pos = m % self.buf_y.shape[0]
        self.coef, self.intercept, _ = _lstsq(x[keep], y[keep])


class _Split:
    """A candidate split of a sample set: hyperplane, which samples go right, and its error."""

    __slots__ = ("normal", "offset", "right", "rss")

    def __init__(self, normal: np.ndarray, offset: float, right: np.ndarray, rss: float):
        self.normal = normal
        self.offset = offset
        self.right = right
        self.rss = rss


class ObliqueLinearTree(IncrementalRegressor):
    """Piecewise-linear regression: NLMS leaves under oblique splits grown from a recent buffer.

    Parameters
    ----------
    learning_rate : float
        NLMS step size of the leaf units, in (0, 2); the meaning is `LinearLMS`'s.
    n_features : int or None
        Allocate the root now (the Q-learner does) instead of at the first `partial_fit`.
    buffer_size : int
        Recent samples each leaf keeps; the split test and the children's initial fits use them.
    check_every : int
        A leaf runs its split test (and re-fits its parent's split) every this many samples it
        receives; larger is cheaper per sample and slower to react.
    min_samples_split : int
        Buffered samples a leaf needs before it tests a split.
    split_alpha : float
        Significance of the F-test of two linear fits against one. Tiny by default: the split
        search looks at many hyperplanes, so only an overwhelming improvement counts.
    min_error_reduction : float
        Fraction of the one-fit squared error the two fits must also remove; the F-test alone
        would split any large buffer with a barely curved target.
    fit_tolerance : float
        A leaf whose linear fit leaves less than this fraction of its targets' variance
        unexplained (its worst-fitted 5% of samples aside) is good enough and never splits, and a
        split fitting its children that well is never moved: on a noise-free target the F-test
        alone would keep splitting, and re-placing a split, to chase round-off.
    max_depth : int
        Splits below the root a leaf may have (0 keeps a single linear unit).
    max_leaves : int >= 1
        Leaves the whole tree may have. 1 never splits: the tree stays one NLMS unit (exactly
        `LinearLMS`) however misfit, which is how every tree of the paper's run ended ("always
        remained a leaf"); `Configured(ObliqueLinearTree, max_leaves=1)` is the approximator of
        the `paper-as-run` preset.
    em_rounds : int
        EM rounds of the two-expert gated mixture that refine a candidate hyperplane.
    n_epochs : int
        Passes over the data in `fit`.
    random_state : int or None
        Seed of the random candidate directions; the same seed and data give the same tree
        (None: a fresh seed at every `fit`).

    Attributes
    ----------
    n_leaves_ : int
        Current number of leaves.
    depth_ : int
        Depth of the deepest leaf (0 while the tree is one leaf).
    splits_ : list of (ndarray, float)
        The internal nodes' hyperplanes `(normal, offset)`, unit normal, in preorder.
    """

    def __init__(
        self,
        learning_rate: float = 0.1,
        n_features: int | None = None,
        buffer_size: int = 200,
        check_every: int = 200,
        min_samples_split: int = 100,
        split_alpha: float = 1e-6,
        min_error_reduction: float = 0.3,
        fit_tolerance: float = 1e-3,
        max_depth: int = 4,
        max_leaves: int = 8,
        em_rounds: int = 5,
        n_epochs: int = 1,
        random_state: int | None = 0,
    ):
        self.learning_rate = learning_rate
        self.n_features = n_features
        self.buffer_size = buffer_size
        self.check_every = check_every
        self.min_samples_split = min_samples_split
        self.split_alpha = split_alpha
        self.min_error_reduction = min_error_reduction
        self.fit_tolerance = fit_tolerance
        self.max_depth = max_depth
        self.max_leaves = max_leaves
        self.em_rounds = em_rounds
        self.n_epochs = n_epochs
        self.random_state = random_state
        if n_features is not None:
            self._ensure_state(n_features)

    # ------------------------------------------------------------------ state and hot path

    def _init_state(self, n_features: int) -> None:
        self._check_params()
        self._root = self._new_leaf(n_features, depth=0, parent=None)
        self._n_leaves = 1
        self._depth = 0
        self._clock = 0
        self._rng = np.random.default_rng(self.random_state)

    def _check_params(self) -> None:
        if not self.learning_rate > 0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate}")
        if not 2 <= self.min_samples_split <= self.buffer_size:
            raise ValueError(
                f"need 2 <= min_samples_split <= buffer_size, got {self.min_samples_split} "
                f"and {self.buffer_size}"
            )
        if self.check_every < 1 or self.max_leaves < 1 or self.max_depth < 0 or self.em_rounds < 0:
            raise ValueError(
                "check_every and max_leaves must be >= 1, max_depth and em_rounds >= 0"
            )
        if not 0 < self.split_alpha < 1 or not 0 <= self.min_error_reduction < 1:
            raise ValueError("split_alpha must be in (0, 1) and min_error_reduction in [0, 1)")
        if not 0 <= self.fit_tolerance < 1:
            raise ValueError(f"fit_tolerance must be in [0, 1), got {self.fit_tolerance}")

    def _new_leaf(self, n_features: int, depth: int, parent: _Node | None) -> _Node:
        leaf = _Node(n_features, self.buffer_size, depth, parent)
        leaf.countdown = self.check_every
        return leaf

    def predict_one(self, x: np.ndarray) -> float:
        node = self._root
        while node.normal is not None:
            node = node.left if _fsum((node.normal * x).tolist()) <= node.offset else node.right
        return _fsum((node.coef * x).tolist()) + node.intercept  # `exact.dot`, inlined

    def learn_one(self, x: np.ndarray, y: float) -> None:
        try:
            node = self._root
        except AttributeError:
            self._ensure_state(x.shape[0])
            node = self._root
        while node.normal is not None:
            node = node.left if _fsum((node.normal * x).tolist()) <= node.offset else node.right
        coef = node.coef
        err = y - (_fsum((coef * x).tolist()) + node.intercept)  # as `LinearLMS`, to the bit
        step = self.learning_rate * err / (1.0 + _fsum((x * x).tolist()))
        coef += step * x
        node.intercept += step
        pos = node.pos
        node.buf_x[pos] = x
        node.buf_y[pos] = y
        node.buf_t[pos] = self._clock
        self._clock += 1
        pos += 1
        node.pos = pos if pos < self.buffer_size else 0
        if node.size < self.buffer_size:
            node.size += 1
        node.countdown -= 1
        if node.countdown == 0:
            node.countdown = self.check_every
            self._check(node)

    # ------------------------------------------------------------------ read-only views

    @property
    def n_leaves_(self) -> int:
        """Current number of leaves (1 until the first split)."""
        check_is_fitted(self, "_root")
        return self._n_leaves

    @property
    def depth_(self) -> int:
        """Depth of the deepest leaf (0 while the tree is one leaf)."""
        check_is_fitted(self, "_root")
        return self._depth

    @property
    def splits_(self) -> list[tuple[np.ndarray, float]]:
        """Each internal node's `(unit normal, offset)`, in preorder; `normal.x <= offset` left."""
        check_is_fitted(self, "_root")
        out: list[tuple[np.ndarray, float]] = []
        stack = [self._root]
        while stack:
            node = stack.pop()
            if node.normal is not None:
                out.append((node.normal.copy(), node.offset))
                stack += [node.right, node.left]
        return out

    # ------------------------------------------------------------------ growth

    def _check(self, leaf: _Node) -> None:
        """The amortised step: re-fit the parent's split if still possible, then test a split."""
        parent = leaf.parent
        if parent is not None and parent.left.normal is None and parent.right.normal is None:
            self._refit(parent)
        if (
            leaf.depth < self.max_depth
            and self._n_leaves < self.max_leaves
            and leaf.size >= self.min_samples_split
        ):
            self._try_split(leaf)

    def _try_split(self, leaf: _Node) -> None:
        """Split the leaf if two linear fits on its buffer's inliers overwhelmingly beat one."""
        x, y, t = leaf.samples()
        if _constant_target(x, y):  # the test's answer, without its two least-squares fits
            return
        d = x.shape[1]
        xk, yk = _inliers(x, y)
        n = xk.shape[0]
        # Two linear fits have 2(d+1) coefficients and the hyperplane d more, all chosen by fit.
        df1, df2 = 2 * d + 1, n - 3 * d - 2
        if df2 < 1:
            return
        rss1 = _lstsq(xk, yk)[2]
        if rss1 <= self.fit_tolerance * float(np.sum((yk - yk.mean()) ** 2)):
            return
        # EM only polishes a split: run it only if the scan got halfway to the reduction needed.
        halfway = rss1 * (1 - self.min_error_reduction / 2)
        split = self._search(xk, yk, start=None, refine_below=halfway)
        if split is None or (rss1 - split.rss) < self.min_error_reduction * rss1:
            return
        f = np.inf if split.rss <= 0 else ((rss1 - split.rss) / df1) / (split.rss / df2)
        if fdtrc(df1, df2, f) >= self.split_alpha:
            return
        leaf.normal, leaf.offset = split.normal, split.offset
        right = exact.route(x, split.normal, split.offset)
        leaf.left = self._new_leaf(d, leaf.depth + 1, leaf)
        leaf.right = self._new_leaf(d, leaf.depth + 1, leaf)
        leaf.left.load(x[~right], y[~right], t[~right])
        leaf.right.load(x[right], y[right], t[right])
        leaf.coef = leaf.buf_x = leaf.buf_y = leaf.buf_t = None
        self._n_leaves += 1
        self._depth = max(self._depth, leaf.depth + 1)

    def _refit(self, node: _Node) -> None:
        """Move a split whose children are both leaves, if the pooled buffers clearly want it.

        Unlike the split test this looks at every sample: the ones the split routes to the wrong
        side are exactly what tells where it should be. A split that already fits to within
        `fit_tolerance` stays put, so round-off cannot make it wander.
        """
        xl, yl, tl = node.left.samples()
        xr, yr, tr = node.right.samples()
        x, y, t = np.concatenate([xl, xr]), np.concatenate([yl, yr]), np.concatenate([tl, tr])
        right = exact.route(x, node.normal, node.offset)
        current = _Split(node.normal, node.offset, right, _split_rss(x, y, right))
        if current.rss <= self.fit_tolerance * float(np.sum((y - y.mean()) ** 2)):
            return
        split = self._search(x, y, start=current, refine_below=np.inf)
        if split is None or split.rss >= (1 - _REFIT_MIN_GAIN) * current.rss:
            return
        node.normal, node.offset = split.normal, split.offset
        right = exact.route(x, split.normal, split.offset)
        node.left.load(x[~right], y[~right], t[~right])
        node.right.load(x[right], y[right], t[right])

    # ------------------------------------------------------------------ hyperplane search

    def _search(
        self, x: np.ndarray, y: np.ndarray, start: _Split | None, refine_below: float
    ) -> _Split | None:
        """The best split of `(x, y)` found by the candidate scan, then EM if worth refining.

        `start` (an existing split) competes with the scan and seeds EM if it is better.
        Returns None if no candidate leaves both sides a usable number of samples.
        """
        n, d = x.shape
        min_side = max(2 * (d + 1), int(_MIN_SIDE_FRACTION * n))
        if n < 2 * min_side:
            return None
        mean = x.mean(axis=0)
        xc = x - mean
        yc = y - y.mean()
        a = np.empty((n, d + 1))
        a[:, :d] = xc
        a[:, d] = 1.0
        ridge = _RIDGE * (float(np.sum(exact.matmul(a * a, np.ones(d + 1)))) / n + 1.0)
        beta = exact.lstsq(a, yc)
        resid = yc - exact.matmul(a, beta)
        best = self._scan(x, xc, a, yc, self._directions(xc, resid, ridge), min_side, ridge, mean)
        if start is not None and (best is None or start.rss < best.rss):
            best = start
        if best is None or best.rss > refine_below or self.em_rounds == 0:
            return best
        refined = self._em(x, a, yc, best, min_side, ridge, mean)
        return refined if refined is not None and refined.rss < best.rss else best

    def _directions(self, xc: np.ndarray, resid: np.ndarray, ridge: float) -> np.ndarray:
        """Candidate normals, one per row: principal Hessian, residual-sign discriminant, axes,
        random."""
        n, d = xc.shape
        cov = exact.matmul(xc.T, xc) / n + ridge * np.eye(d)
        hess = exact.matmul((xc * resid[:, None]).T, xc) / n
        vals, vecs = _generalized_eigh(hess, cov)
        # stable: equal magnitudes (a rank-deficient Hessian's zeros) in one order on every CPU
        phd = vecs[:, np.argsort(-np.abs(vals), kind="stable")[:_N_PHD_DIRECTIONS]].T
        pos = resid > 0
        dirs = [phd, np.eye(d), self._rng.standard_normal((_N_RANDOM_DIRECTIONS, d))]
        if 0 < pos.sum() < n:
            shift = xc[pos].mean(axis=0) - xc[~pos].mean(axis=0)
            dirs.append(exact.solve_spd(cov, shift)[None, :])
        return np.concatenate(dirs)

    def _scan(self, x, xc, a, yc, directions, min_side, ridge, mean) -> _Split | None:
        """Best threshold over all directions at once, by normal equations of each side.

        Each direction gets up to `_MAX_THRESHOLDS` thresholds spread over the gaps between
        distinct projections (a hyperplane cannot separate equal ones); a direction with fewer
        repeats its last one. The left side's sufficient statistics (the Gram matrix's upper
        triangle, `a.y`, `y.y`) at every threshold are prefix sums in the direction's sorted
        order, and every (direction, threshold) pair's two fits are one batched solve.
        """
        n, p = a.shape
        norms = np.sqrt(exact.matmul(directions * directions, np.ones(directions.shape[1])))
        directions = directions[norms > 0] / norms[norms > 0, None]
        z = exact.matmul(directions, xc.T)  # (k, n)
        order = np.argsort(z, axis=1, kind="stable")
        zs = np.take_along_axis(z, order, axis=1)
        gaps = zs[:, min_side - 1 : n - min_side] < zs[:, min_side : n - min_side + 1]
        rows, ks = [], []
        for i, gap in enumerate(gaps):
            valid = np.flatnonzero(gap)
            if valid.size:
                pick = np.arange(_MAX_THRESHOLDS) * (valid.size - 1) // (_MAX_THRESHOLDS - 1)
                rows.append(i)
                ks.append(valid[pick] + min_side)  # samples on the left of the threshold
        if not rows:
            return None
        rows_a, ks_a = np.array(rows), np.array(ks)  # (r,), (r, T)
        iu, ju = np.triu_indices(p)
        n_tri = iu.size
        stats = np.empty((n, n_tri + p + 1))
        stats[:, :n_tri] = a[:, iu] * a[:, ju]
        stats[:, n_tri:-1] = a * yc[:, None]
        stats[:, -1] = yc * yc
        left, total = exact.prefix_sums(stats, order[rows_a], ks_a)  # (r T, s), (r, s)
        right = total.repeat(_MAX_THRESHOLDS, axis=0) - left
        gram = np.empty((left.shape[0], p, p))
        rss = np.zeros(left.shape[0])
        for side in (left, right):
            gram[:, iu, ju] = side[:, :n_tri]
            gram[:, ju, iu] = side[:, :n_tri]
            gram[:, np.arange(p), np.arange(p)] += ridge
            ay = side[:, n_tri:-1]
            beta = exact.solve_spd(gram, ay)
            rss += side[:, -1] - exact.matmul(beta * ay, np.ones(p))
        best = int(np.argmin(rss))
        row, k = rows_a[best // _MAX_THRESHOLDS], ks_a.flat[best]
        v = directions[row]
        threshold = 0.5 * float(zs[row, k - 1] + zs[row, k])
        return self._make_split(x, yc, v, threshold + exact.dot(v, mean), min_side)

    def _em(self, x, a, yc, split, min_side, ridge, mean) -> _Split | None:
        """Refine a hard split by EM on a two-expert mixture with a logistic gate.

        Starting soft (gate width about the data's spread) lets the experts' likelihoods, not
        the starting hyperplane, decide which samples each explains; the gate then learns the
        hyperplane separating those regions.
        """
        n, p = a.shape
        z = exact.matmul(x, split.normal) - split.offset
        scale = 2.0 / (float(z.std()) + 1e-300)
        gate = np.append(split.normal * scale,
                         -(split.offset - exact.dot(split.normal, mean)) * scale)
        h = split.right.astype(float)
        eye = ridge * np.eye(p)
        gate_eye = _GATE_RIDGE * np.eye(p)
        gate_eye[-1, -1] = 0.0
        var_floor = _VAR_FLOOR * exact.dot(yc, yc) / n + 1e-300
        for _ in range(self.em_rounds):
            experts = []
            for w in (1.0 - h, h):
                aw = a * w[:, None]
                beta = exact.solve_spd(exact.matmul(aw.T, a) + eye, exact.matmul(aw.T, yc))
                err = yc - exact.matmul(a, beta)
                var = max(exact.dot(w, err * err) / max(math.fsum(w.tolist()), 1e-300), var_floor)
                experts.append(-0.5 * math.log(var) - 0.5 * err * err / var)
            h = expit(exact.matmul(a, gate) + experts[1] - experts[0])
            for _ in range(_GATE_NEWTON_STEPS):
                g = expit(exact.matmul(a, gate))
                hess = exact.matmul((a * (g * (1.0 - g))[:, None]).T, a) + gate_eye * n
                gate -= exact.solve_spd(hess + eye, exact.matmul(a.T, g - h)
                                        + exact.matmul(gate_eye, gate) * n)
        norm = math.sqrt(exact.dot(gate[:-1], gate[:-1]))
        if not np.isfinite(norm) or norm == 0.0:
            return None
        normal = gate[:-1] / norm
        return self._make_split(x, yc, normal, exact.dot(normal, mean) - gate[-1] / norm, min_side)

    @staticmethod
    def _make_split(
        x: np.ndarray, y: np.ndarray, normal: np.ndarray, offset: float, min_side: int
    ) -> _Split | None:
        """The split as the tree will route it, scored by exact least squares on each side."""
        right = exact.route(x, normal, offset)
        n_right = int(right.sum())
        if min(n_right, right.shape[0] - n_right) < min_side:
            return None
        return _Split(normal, float(offset), right, _split_rss(x, y, right))


def _lstsq(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Least squares `(coef, intercept, rss)`, centred for conditioning; minimum-norm over the
    directions the inputs span (`_RCOND`), so no slope is fitted along one they barely do."""
    mx, my = x.mean(axis=0), float(y.mean())
    coef = exact.lstsq(x - mx, y - my, rcond=_RCOND)
    err = y - my - exact.matmul(x - mx, coef)
    return coef, my - exact.dot(coef, mx), exact.dot(err, err)


def _generalized_eigh(hess: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`scipy.linalg.eigh(hess, cov)` in `exact` arithmetic, for a positive definite `cov`:
    with `cov = V diag(l) V^T` and `half = V diag(l)^-1/2`, the eigenvectors `w` of
    `half^T hess half` give the generalized ones `half w` (same eigenvalues)."""
    vals, vecs = exact.eigh(cov)
    half = vecs / np.sqrt(vals)  # half^T cov half = I, so half w is cov-normalised like scipy's
    w_vals, w_vecs = exact.eigh(exact.matmul(exact.matmul(half.T, hess), half))
    return w_vals, exact.matmul(half, w_vecs)


def _inliers(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The samples left after dropping the `_OUTLIER_FRACTION` worst fitted by one linear fit.

    Split decisions are made on these. A few large errors -- heavy-tailed targets, or samples a
    slightly misplaced parent hyperplane routes to the wrong side, which carry the other piece's
    targets -- would otherwise be reason enough to split off a piece around them, and the
    F-test, which assumes Gaussian errors, would call that significant.

    Ties at the cut are common (a discrete world's samples repeat: 3 of 4 calls on the
    gripper) and are broken by index, not by `np.argpartition`, whose order among equal
    values depends on the algorithm numpy dispatches to for the CPU (AVX-512 or not: measured,
    `tests/test_tree.py`), so that the same seed keeps the same samples on every machine.
    """
    coef, intercept, _ = _lstsq(x, y)
    err = y - exact.matmul(x, coef) - intercept
    e2 = err * err
    n_keep = _n_inliers(y.shape[0])
    cut = np.partition(e2, n_keep - 1)[n_keep - 1]  # a value: the same on every machine
    below = np.flatnonzero(e2 < cut)
    keep = np.union1d(below, np.flatnonzero(e2 == cut)[:n_keep - below.size])
    return x[keep], y[keep]


def _n_inliers(n: int) -> int:
    """How many of `n` buffered samples `_inliers` keeps."""
    return n - int(_OUTLIER_FRACTION * n)


def _constant_target(x: np.ndarray, y: np.ndarray) -> bool:
    """Whether the split test on `(x, y)` is sure to find one linear fit exact, and so to
    return at `fit_tolerance` without splitting: 70 % of the faithful hierarchy's checks, whose
    leaves saw one reward only.

    Sure when every target is the same `v` and the mean of the inliers' `v`s is exactly `v`
    (it is for the small integers and halves of such rewards; it need not be for 0.1): the
    inliers' centred targets are then all zeros, so their least-squares coefficients are
    zeros (Cholesky's solve or the eigenvector projection of a zero right-hand side), the
    residuals `0 - x.0` zeros, and the fit's squared error is 0.0, which is not above
    `fit_tolerance` times the targets' squared spread, also 0.0. That argument needs every
    product finite: features of magnitude at most `_CONSTANT_TARGET_X_BOUND` keep the Gram
    matrix's entries below 1e150, far from overflow."""
    v = y[0]
    return bool(
        np.isfinite(v)
        and (y == v).all()
        and np.full(_n_inliers(y.shape[0]), v).mean() == v
        and np.abs(x).max() <= _CONSTANT_TARGET_X_BOUND
    )


def _split_rss(x: np.ndarray, y: np.ndarray, right: np.ndarray) -> float:
    return _lstsq(x[right], y[right])[2] + _lstsq(x[~right], y[~right])[2]
