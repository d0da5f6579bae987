"""`hierarl.experiments.stats`: IQM, bootstrap CIs per block, stratified bootstrap,
probability of improvement."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import stats

from hierarl.errors import SpecError
from hierarl.experiments.stats import (BlockStats, Interval, block_statistics, iqm, p_below,
                                       probability_of_improvement, stratified_bootstrap_ci)
from hierarl.experiments.trials import block_means


def _spread(seeds: int, loc: float = 1.0) -> np.ndarray:
    """`seeds` evenly spaced quantiles of a skewed distribution: the same spread at every
    size, so that only the seed count changes the width of an interval (random draws of 5
    seeds can happen to lie close together)."""
    return loc + stats.gamma.ppf((np.arange(seeds) + 0.5) / seeds, 2.0, scale=0.5)


def _curves(seeds: int, blocks: int = 3, seed: int = 0) -> np.ndarray:
    """Efficiency curves that fall toward 1.0 with seed-to-seed noise."""
    rng = np.random.default_rng(seed)
    return 1.0 + 5.0 / np.arange(1, blocks + 1) + rng.gamma(2.0, 0.5, size=(seeds, blocks))


# ------------------------------------------------------------------------------------- iqm


def test_iqm_of_known_arrays():
    assert iqm([1, 2, 3, 4]) == 2.5                      # middle two of four
    assert iqm([1, 2, 3, 4, 5, 6, 7, 8]) == 4.5          # 3, 4, 5, 6
    assert iqm([1, 2, 3, 4, 5, 6, 7, 1000]) == 4.5       # the outlier is trimmed
    assert iqm([3.0]) == 3.0 and iqm([1, 5]) == 3.0      # fewer than 4 values: the mean
    np.testing.assert_allclose(iqm([[1, 10], [2, 20], [3, 30], [4, 1000]], axis=0), [2.5, 25.0])


def test_iqm_of_empty_is_a_spec_error():
    with pytest.raises(SpecError):
        iqm([])


# ------------------------------------------------------------------------- block statistics


def test_block_statistics_fields_and_point_estimates():
    curves = _curves(10, blocks=3)
    out = block_statistics(curves, rng=1, block=50, trials=120)
    assert [s.block for s in out] == [0, 1, 2] and all(isinstance(s, BlockStats) for s in out)
    assert [s.trials for s in out] == [range(0, 50), range(50, 100), range(100, 120)]
    for s, column in zip(out, curves.T):
        assert s.n_seeds == 10
        assert s.mean == pytest.approx(column.mean())
        assert s.iqm == pytest.approx(iqm(column))
        assert s.mean_low <= s.mean <= s.mean_high
        assert s.iqm_low <= s.iqm <= s.iqm_high
        assert s.mean_low < s.mean_high


@pytest.mark.parametrize("method", ["percentile", "BCa"])
def test_block_intervals_narrow_as_seeds_grow(method):
    widths = []
    for seeds in (5, 50, 500):
        curves = _spread(seeds)[:, None]
        (s,) = block_statistics(curves, rng=3, method=method)
        widths.append((s.mean_high - s.mean_low, s.iqm_high - s.iqm_low))
    for (m0, i0), (m1, i1) in zip(widths, widths[1:]):
        assert m1 < m0 and i1 < i0


def test_block_statistics_is_deterministic_for_a_seed():
    curves = _curves(8)
    assert block_statistics(curves, rng=5) == block_statistics(curves, rng=5)
    assert block_statistics(curves, rng=np.random.default_rng(5)) == \
        block_statistics(curves, rng=np.random.default_rng(5))
    assert block_statistics(curves, rng=5) != block_statistics(curves, rng=6)


def test_one_seed_or_constant_block_collapses_to_the_point():
    (s,) = block_statistics([[2.5]], rng=0)
    assert s.n_seeds == 1 and s.mean == s.mean_low == s.mean_high == 2.5
    assert s.iqm == s.iqm_low == s.iqm_high == 2.5
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # BCa on a constant block would warn and give NaN
        flat, varying = block_statistics([[1.0, 2.0], [1.0, 3.0], [1.0, 5.0]], rng=0, method="BCa")
    assert flat.mean_low == flat.mean_high == flat.iqm_low == flat.iqm_high == 1.0
    assert varying.mean_low < varying.mean_high


def test_block_statistics_of_block_means():
    rng = np.random.default_rng(0)
    runs = [list(1.0 + rng.exponential(1.0, size=130)) for _ in range(6)]
    out = block_statistics([block_means(r, 50) for r in runs], rng=0, block=50, trials=130)
    assert len(out) == 3 and out[-1].trials == range(100, 130)


@pytest.mark.parametrize("curves", [[], [[]], [1.0, 2.0], [[[1.0]]], [[1.0, 2.0], [3.0]],
                                    [[1.0, np.nan]]])
def test_bad_curves_are_spec_errors(curves):
    with pytest.raises(SpecError):
        block_statistics(curves, rng=0)


@pytest.mark.parametrize("kwargs", [{"confidence": 0.0}, {"confidence": 1.0}, {"confidence": 1.5},
                                    {"confidence": -0.1}, {"n_resamples": 0},
                                    {"method": "basic"}, {"block": 0}, {"trials": 500},
                                    {"rng": "seed"}])
def test_bad_block_options_are_spec_errors(kwargs):
    with pytest.raises(SpecError):
        block_statistics(_curves(4), **{"rng": 0, **kwargs})


# ------------------------------------------------------------------------ stratified bootstrap


def _pooled_iqm(samples):
    return iqm(np.concatenate(list(samples.values())))


def test_stratified_interval_contains_the_estimate_and_is_deterministic():
    rng = np.random.default_rng(1)
    scores = {"a": rng.normal(2, 0.3, 12), "b": rng.normal(3, 0.3, 5), "c": rng.normal(1.5, 0.3, 9)}
    out = stratified_bootstrap_ci(scores, _pooled_iqm, rng=4)
    assert isinstance(out, Interval) and out.confidence == 0.95
    assert out.estimate == pytest.approx(_pooled_iqm(scores))
    assert out.low <= out.estimate <= out.high and out.low < out.high
    assert out == stratified_bootstrap_ci(scores, _pooled_iqm, rng=4)
    assert out != stratified_bootstrap_ci(scores, _pooled_iqm, rng=5)


def test_stratified_resamples_never_mix_tasks():
    """Task "a" scores lie in [0, 1), task "b" in [10, 11), with 3 and 7 seeds: a resample
    that moved a seed between tasks, or changed a task's seed count, would show here."""
    scores = {"a": np.array([0.1, 0.5, 0.9]), "b": 10.0 + np.linspace(0.0, 0.9, 7)}
    seen = []

    def mean_of_task_means(samples):
        seen.append({k: v.copy() for k, v in samples.items()})
        return float(np.mean([v.mean() for v in samples.values()]))

    out = stratified_bootstrap_ci(scores, mean_of_task_means, n_resamples=500, rng=0)
    assert len(seen) == 501                                  # the estimate, then each resample
    for s in seen:
        assert s.keys() == scores.keys()
        assert s["a"].size == 3 and s["b"].size == 7
        assert np.isin(s["a"], scores["a"]).all() and np.isin(s["b"], scores["b"]).all()
    # The mean of the task means stays between the two strata's possible averages.
    assert 0.1 / 2 + 10.0 / 2 <= out.low <= out.high <= 0.9 / 2 + 10.9 / 2
    # Resampling varies within a stratum: some resamples repeat a seed.
    assert any(len(set(s["b"])) < 7 for s in seen[1:])


def test_stratified_intervals_narrow_as_seeds_grow():
    widths = []
    for seeds in (5, 50, 500):
        scores = {"a": _spread(seeds, 2.0), "b": _spread(seeds, 4.0)}
        out = stratified_bootstrap_ci(scores, _pooled_iqm, rng=0)
        widths.append(out.high - out.low)
    assert widths[0] > widths[1] > widths[2]


@pytest.mark.parametrize("scores", [{}, {"a": []}, {"a": [[1.0, 2.0]]}, {"a": [1.0, np.inf]},
                                    [1.0, 2.0]])
def test_bad_stratified_scores_are_spec_errors(scores):
    with pytest.raises(SpecError):
        stratified_bootstrap_ci(scores, _pooled_iqm, rng=0)


@pytest.mark.parametrize("confidence", [0.0, 1.0, 2.0])
def test_stratified_confidence_outside_unit_interval_is_a_spec_error(confidence):
    with pytest.raises(SpecError):
        stratified_bootstrap_ci({"a": [1.0, 2.0]}, _pooled_iqm, confidence, rng=0)


# --------------------------------------------------------------------- probability of improvement


def test_probability_of_improvement_extremes():
    better, worse = np.array([1.0, 1.1, 1.2, 1.3]), np.array([2.0, 2.5, 3.0])
    win = probability_of_improvement(better, worse, rng=0)       # lower efficiency wins
    assert win.estimate == win.low == win.high == 1.0
    loss = probability_of_improvement(worse, better, rng=0)
    assert loss.estimate == loss.low == loss.high == 0.0
    same = probability_of_improvement(worse, worse, rng=0)
    assert same.estimate == 0.5 and same.low < 0.5 < same.high
    tied = probability_of_improvement([2.0, 2.0], [2.0, 2.0, 2.0], rng=0)
    assert tied.estimate == tied.low == tied.high == 0.5        # ties count 1/2


def test_probability_of_improvement_matches_pair_counting_and_is_deterministic():
    rng = np.random.default_rng(3)
    x = rng.normal(1.8, 0.4, 9)
    y = np.append(rng.normal(2.0, 0.4, 10), x[0])  # one tie
    pairs = np.mean([[1.0 if a < b else 0.5 if a == b else 0.0 for b in y] for a in x])
    out = probability_of_improvement(x, y, rng=np.random.default_rng(8))
    assert out.estimate == pytest.approx(pairs)
    assert out.low <= out.estimate <= out.high
    assert out == probability_of_improvement(x, y, rng=np.random.default_rng(8))
    assert probability_of_improvement(y, x, rng=8).estimate == pytest.approx(1.0 - pairs)


def test_probability_of_improvement_interval_narrows_as_seeds_grow():
    widths = []
    for seeds in (5, 50, 500):
        out = probability_of_improvement(_spread(seeds, 1.0), _spread(seeds, 1.5), rng=0)
        widths.append(out.high - out.low)
    assert widths[0] > widths[1] > widths[2]


@pytest.mark.parametrize("x, y, kwargs", [([], [1.0], {}), ([1.0], [], {}),
                                          ([[1.0]], [1.0], {}), ([np.nan], [1.0], {}),
                                          ([1.0], [2.0], {"confidence": 1.0}),
                                          ([1.0], [2.0], {"confidence": 0.0}),
                                          ([1.0], [2.0], {"n_resamples": 0})])
def test_bad_probability_inputs_are_spec_errors(x, y, kwargs):
    with pytest.raises(SpecError):
        probability_of_improvement(x, y, rng=0, **kwargs)


def test_p_below_is_one_sided():
    """Small when X is reliably lower, near 1 when it is higher, about 1/2 for the same
    distribution; a capped outlier weighs as one rank, not by its size."""
    rng = np.random.default_rng(0)
    low, high = rng.normal(0, 1, 20), rng.normal(3, 1, 20)
    assert p_below(low, high) < 0.001
    assert p_below(high, low) > 0.999
    same = [p_below(rng.normal(0, 1, 20), rng.normal(0, 1, 20)) for _ in range(200)]
    assert 0.4 < np.mean(same) < 0.6
    assert np.mean(np.array(same) < 0.05) < 0.1                     # about its size, 5 %
    assert p_below([*low[:-1], 1e9], high) < 0.001
    with pytest.raises(SpecError):
        p_below([], high)
