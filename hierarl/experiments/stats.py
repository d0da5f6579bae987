"""Confidence intervals over seeds for efficiency curves, and comparisons between agents.

A few seeds per configuration is all a learning experiment can afford, so a bare mean hides how
much of a difference between two curves is luck. Following Agarwal et al. (2021), "Deep
reinforcement learning at the edge of the statistical precipice" (NeurIPS), we report:

- the **interquartile mean** (IQM, the mean of the middle 50 % of runs) beside the mean: it is
  robust to the one seed that never learned, yet uses more of the data than the median;
- **bootstrap confidence intervals** over seeds, percentile by default, which assume nothing
  about the shape of the distribution of efficiencies (skewed, bounded below by 1.0);
- **stratified bootstrap** for aggregates over several tasks or configurations: seeds are
  resampled within each task, so every resample keeps each task's seed count and no task's
  runs stand in for another's;
- the **probability of improvement** P(X < Y): how likely a run of agent X is to be more
  efficient than a run of agent Y, which says more than whether two means differ.

Efficiency (steps / optimal steps, see `hierarl.experiments.trials`) is better when LOWER;
every function here keeps that direction. All randomness comes from the generator (or seed)
passed in, so the same call gives the same interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Literal, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats as _sps

from hierarl.errors import SpecError

__all__ = ["iqm", "BlockStats", "Interval", "block_statistics", "stratified_bootstrap_ci",
           "probability_of_improvement", "p_below", "mean_interval", "median_text"]


def iqm(x: ArrayLike, axis: int | None = None) -> float | np.ndarray:
    """Interquartile mean: the mean of the middle 50 % of `x` (along `axis`, or of all of it).

    It discards the best and worst quarter, so one seed that stalls at the step cap does not
    swamp the estimate as it does the mean (Agarwal et al. 2021). `scipy.stats.trim_mean`
    cuts `int(0.25 * n)` values from each end, so with fewer than 4 values the IQM is the mean.
    """
    a = np.asarray(x, dtype=float)
    if a.size == 0:
        raise SpecError("iqm of an empty array is undefined; pass at least one value")
    if a.ndim == 1 and axis in (None, 0, -1) and not np.isnan(a).any():
        # trim_mean's own computation, without the wrapper scipy puts around it (its NaN
        # policy and axis handling inspect the call each time: ~20x the arithmetic on a few
        # seeds, and a bootstrap asks 2,000 times per interval)
        cut = int(0.25 * a.size)
        return float(np.mean(np.partition(a, (cut, a.size - cut - 1))[cut:a.size - cut]))
    result = _sps.trim_mean(a, 0.25, axis=axis)
    return float(result) if np.ndim(result) == 0 else result


@dataclass(frozen=True)
class Interval:
    """A point estimate with its bootstrap confidence interval [low, high]."""

    estimate: float
    low: float
    high: float
    confidence: float


@dataclass(frozen=True)
class BlockStats:
    """Statistics over seeds of one block of an efficiency curve.

    `trials` is the range of trial indices the block averages; `n_seeds` the runs behind it.
    """

    block: int
    trials: range
    mean: float
    mean_low: float
    mean_high: float
    iqm: float
    iqm_low: float
    iqm_high: float
    n_seeds: int


def _check_confidence(confidence: float) -> None:
    if not (isinstance(confidence, (int, float)) and 0.0 < confidence < 1.0):
        raise SpecError(f"confidence must be a number strictly between 0 and 1, got {confidence!r}")


def _check_resamples(n_resamples: int) -> None:
    if isinstance(n_resamples, bool) or not isinstance(n_resamples, (int, np.integer)) \
            or n_resamples < 1:
        raise SpecError(f"n_resamples must be an integer >= 1, got {n_resamples!r}")


def _rng(rng: "np.random.Generator | int") -> np.random.Generator:
    """A generator from a generator or a seed; nothing else, so no call draws from global state."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    raise SpecError(f"rng must be a numpy.random.Generator or an integer seed, got {rng!r}")


def _sample(x: ArrayLike, name: str) -> np.ndarray:
    """A non-empty, finite, one-dimensional sample of scores."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as e:
        raise SpecError(f"{name} must be a one-dimensional array of numbers: {e}") from None
    if a.ndim != 1 or a.size == 0:
        raise SpecError(f"{name} must be a non-empty one-dimensional array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise SpecError(f"{name} contains non-finite values (a world without an oracle gives "
                        f"efficiency None); drop them before computing statistics")
    return a


def _percentile_interval(resampled: np.ndarray, confidence: float) -> tuple[float, float]:
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(resampled, [alpha, 1.0 - alpha])
    return float(low), float(high)


def block_statistics(curves: ArrayLike, confidence: float = 0.95,
                     n_resamples: int = 2000, *, rng: "np.random.Generator | int",
                     block: int = 50, trials: int | None = None,
                     method: Literal["percentile", "BCa"] = "percentile") -> list[BlockStats]:
    """Mean and IQM over seeds of each block of efficiency curves, with bootstrap CIs.

    Parameters
    ----------
    curves : array (seeds x blocks)
        One row per seed, e.g. `block_means(result.efficiencies, block)` of each run.
    confidence : float in (0, 1)
        Coverage of the two-sided intervals.
    n_resamples : int
        Bootstrap resamples (`scipy.stats.bootstrap`).
    rng : Generator or int
        The only source of randomness.
    block, trials : int
        Block size, and the total trial count (so that a short last block gets its true
        range); only used to label `BlockStats.trials`.
    method : "percentile" or "BCa"
        Percentile (the default, as in Agarwal et al. 2021) needs no jackknife and behaves
        with few seeds; BCa corrects bias and skew when there are many.

    Seeds, not blocks, are the independent units, so a resample draws whole seeds (whole
    rows) and all blocks share it. There is one stratum here, so plain and stratified
    bootstrap coincide; see `stratified_bootstrap_ci` for aggregates over tasks. With one
    seed, or a block where every seed has the same value, nothing can vary between resamples,
    so the interval collapses to the point estimate: it says "no spread observed", not
    "no uncertainty".
    """
    _check_confidence(confidence)
    _check_resamples(n_resamples)
    if method not in ("percentile", "BCa"):
        raise SpecError(f"method must be 'percentile' or 'BCa', got {method!r}")
    if isinstance(block, bool) or not isinstance(block, int) or block < 1:
        raise SpecError(f"block size must be an integer >= 1, got {block!r}")
    try:
        data = np.asarray(curves, dtype=float)
    except (TypeError, ValueError) as e:
        raise SpecError(f"curves must be a seeds x blocks array of equal-length curves: "
                        f"{e}") from None
    if data.ndim != 2 or data.size == 0:
        raise SpecError(f"curves must be a non-empty seeds x blocks array, got shape {data.shape}")
    if not np.all(np.isfinite(data)):
        raise SpecError("curves contain non-finite values; drop runs without an oracle")
    n_seeds, n_blocks = data.shape
    total = n_blocks * block if trials is None else trials
    if total <= (n_blocks - 1) * block or total > n_blocks * block:
        raise SpecError(f"trials={trials} does not fit {n_blocks} blocks of {block}")
    generator = _rng(rng)
    means = data.mean(axis=0)
    iqms = np.atleast_1d(iqm(data, axis=0))
    mean_ci = _column_intervals(data, np.mean, means, confidence, n_resamples, generator, method)
    iqm_ci = _column_intervals(data, lambda x, axis: _sps.trim_mean(x, 0.25, axis=axis), iqms,
                               confidence, n_resamples, generator, method)
    return [BlockStats(block=b, trials=range(b * block, min((b + 1) * block, total)),
                       mean=float(means[b]), mean_low=float(mean_ci[0][b]),
                       mean_high=float(mean_ci[1][b]), iqm=float(iqms[b]),
                       iqm_low=float(iqm_ci[0][b]), iqm_high=float(iqm_ci[1][b]),
                       n_seeds=n_seeds)
            for b in range(n_blocks)]


def _column_intervals(data: np.ndarray, statistic: Callable, point: np.ndarray,
                      confidence: float, n_resamples: int, rng: np.random.Generator,
                      method: str) -> tuple[np.ndarray, np.ndarray]:
    """Bootstrap CI of `statistic` over rows for every column; the point where none can vary.

    Constant columns are left out of scipy's bootstrap because BCa is undefined there (scipy
    warns and returns NaN) and the percentile interval is the point anyway.
    """
    low, high = point.astype(float).copy(), point.astype(float).copy()
    varying = np.ptp(data, axis=0) > 0
    if data.shape[0] > 1 and varying.any():
        ci = _sps.bootstrap((data[:, varying],), statistic, n_resamples=n_resamples,
                            vectorized=True, axis=0, confidence_level=confidence,
                            method=method, rng=rng).confidence_interval
        low[varying], high[varying] = ci.low, ci.high
    return low, high


def stratified_bootstrap_ci(scores: Mapping[str, ArrayLike],
                            statistic: Callable[[Mapping[str, np.ndarray]], float],
                            confidence: float = 0.95, n_resamples: int = 2000, *,
                            rng: "np.random.Generator | int") -> Interval:
    """Percentile CI of an aggregate over tasks, resampling seeds within each task.

    `scores` maps each task (or configuration) to its scores over seeds; tasks may have
    different seed counts. `statistic` receives a mapping of the same keys to same-length
    arrays and returns one number, e.g. the IQM of all scores pooled, or the mean of the
    per-task means. Each resample draws, for every task independently, as many seeds as that
    task has, with replacement from that task only (Agarwal et al. 2021, stratified
    bootstrap): the design fixes which tasks are in the aggregate and how many runs each
    has, so only the seeds are random. `scipy.stats.bootstrap` resamples each sample
    independently too, but passes them to the statistic positionally and only as a
    vectorized batch of equal shape, so this is done directly with numpy.
    """
    _check_confidence(confidence)
    _check_resamples(n_resamples)
    if not isinstance(scores, Mapping) or not scores:
        raise SpecError("scores must be a non-empty mapping of task -> scores over seeds")
    samples = {task: _sample(x, f"scores[{task!r}]") for task, x in scores.items()}
    generator = _rng(rng)
    estimate = float(statistic(samples))
    draws = {task: generator.integers(0, a.size, size=(n_resamples, a.size))
             for task, a in samples.items()}
    resampled = np.array([statistic({task: a[draws[task][r]] for task, a in samples.items()})
                          for r in range(n_resamples)], dtype=float)
    return Interval(estimate, *_percentile_interval(resampled, confidence), confidence)


def probability_of_improvement(x: ArrayLike, y: ArrayLike,
                               rng: "np.random.Generator | int", n_resamples: int = 2000,
                               confidence: float = 0.95) -> Interval:
    """P(X < Y): the probability that a run of agent X is MORE efficient than one of agent Y.

    `x` and `y` are efficiencies (one per seed, e.g. the final block mean of each run), where
    lower is better, so 1 means X beats Y on every pair of runs, 0.5 no difference, 0 Y
    always wins. Estimated as the Mann-Whitney U statistic of (y, x) over n*m, i.e. the
    fraction of pairs with x < y, ties counted 1/2 (Agarwal et al. 2021). The CI is a
    stratified percentile bootstrap: x and y are resampled separately, each keeping its size.
    """
    a, b = _sample(x, "x"), _sample(y, "y")
    _check_confidence(confidence)
    _check_resamples(n_resamples)
    generator = _rng(rng)
    n, m = a.size, b.size
    estimate = float(_sps.mannwhitneyu(b, a).statistic) / (n * m)
    # wins[i, j] is 1 when x_i < y_j, 1/2 on a tie; a resample weights it by how often it
    # drew x_i and y_j, which gives every resample's U / (n m) without sorting.
    wins = (a[:, None] < b[None, :]) + 0.5 * (a[:, None] == b[None, :])
    counts_x = generator.multinomial(n, np.full(n, 1.0 / n), size=n_resamples)
    counts_y = generator.multinomial(m, np.full(m, 1.0 / m), size=n_resamples)
    resampled = np.einsum("ri,ij,rj->r", counts_x, wins, counts_y) / (n * m)
    return Interval(estimate, *_percentile_interval(resampled, confidence), confidence)


def p_below(x: ArrayLike, y: ArrayLike) -> float:
    """The p-value of the one-sided Mann-Whitney U test that runs of X tend to score lower than
    runs of Y (alternative: P(X < Y) > P(X > Y)); small when X is reliably the lower, near 1
    when it is the higher. A rank test, so one run capped far out weighs no more than any run
    above the other sample (scipy's method: exact for small samples without ties, else the
    normal approximation with the tie correction)."""
    a, b = _sample(x, "x"), _sample(y, "y")
    return float(_sps.mannwhitneyu(a, b, alternative="less").pvalue)


def mean_interval(values: ArrayLike, rng: "np.random.Generator | int",
                  confidence: float = 0.95) -> dict:
    """The mean over runs with its percentile bootstrap interval, plus the median and the
    count, as a plain dict for summaries written to JSON."""
    x = _sample(values, "values")
    ci = stratified_bootstrap_ci({"runs": x}, lambda s: float(np.mean(s["runs"])), confidence,
                                 rng=rng)
    return {"mean": ci.estimate, "low": ci.low, "high": ci.high,
            "median": float(np.median(x)), "n": int(x.size)}


def median_text(values: "Sequence[float | None]", never: str) -> str:
    """The median over seeds as text, a seed that never got there (None) counting as
    infinitely bad, and how many seeds did not ("never (4 of 5 seeds never)")."""
    finite = [math.inf if v is None else v for v in values]
    med = float(np.median(finite)) if finite else math.nan
    text = never if math.isinf(med) else f"{med:,.0f}"
    nones = sum(v is None for v in values)
    return text + (f" ({nones} of {len(values)} seeds {never})" if nones else "")
