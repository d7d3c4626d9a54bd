"""Aggregate statistics (teacher_student_env.experiments.aggregate) against worked examples.

The small score matrices are the rliable paper's own test examples (Agarwal et al. 2021,
google-research/rliable tests: IQM 1.5 and 2, P(X > Y) = 1/3); the rest are checked against
scipy or by hand, and the bootstrap and the two-seed CVaR by their statistical properties.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from teacher_student_env.experiments.aggregate import (
    aggregate_mean,
    aggregate_median,
    cvar,
    iqm,
    performance_profile,
    probability_of_improvement,
    ratio_to_reference,
    stratified_bootstrap_ci,
)

X = np.array([[1, 2], [2, 2], [1, 1], [2, 1]])
Y = np.array([[1, 1], [2, 2], [3, 3]])


def test_rliable_worked_examples():
    assert iqm(X) == 1.5 and aggregate_mean(X) == 1.5 and aggregate_median(X) == 1.5
    assert iqm(Y) == 2 and aggregate_mean(Y) == 2 and aggregate_median(Y) == 2
    assert probability_of_improvement(X, Y) == pytest.approx(1 / 3)
    assert probability_of_improvement(Y, X) == pytest.approx(2 / 3)
    assert probability_of_improvement(X, X) == 0.5


def test_iqm_is_scipy_trim_mean_and_ignores_outliers():
    rng = np.random.default_rng(3)
    for shape in [(5, 12), (3, 50), (10, 1), (7, 3)]:
        s = rng.normal(size=shape)
        assert iqm(s) == pytest.approx(stats.trim_mean(s, 0.25, axis=None), abs=1e-12)
    s = np.arange(1.0, 9.0).reshape(4, 2)  # 1..8: the middle half is 3, 4, 5, 6
    assert iqm(s) == 4.5
    s[0, 0] = -1e6
    assert iqm(s) == 4.5  # an outlier run moves the mean, not the IQM
    assert aggregate_mean(s) < 0


def test_probability_of_improvement_is_mann_whitney_over_pairs():
    rng = np.random.default_rng(4)
    x, y = rng.integers(0, 4, size=(6, 5)), rng.integers(0, 4, size=(4, 5))
    expected = np.mean(
        [stats.mannwhitneyu(x[:, j], y[:, j], alternative="greater").statistic / 24 for j in range(5)]
    )
    assert probability_of_improvement(x, y) == pytest.approx(expected)


def test_performance_profile_by_hand():
    s = np.array([[0.0, 10.0], [5.0, 20.0]])
    # tau = 1: task 0 has 1 of 2 runs above, task 1 has 2 of 2 -> 0.75
    np.testing.assert_allclose(performance_profile(s, [-1, 1, 5, 15, 30]), [1.0, 0.75, 0.5, 0.25, 0.0])


def test_bootstrap_is_seeded_and_brackets_the_estimate():
    s = np.random.default_rng(5).normal(size=(5, 12))
    a = stratified_bootstrap_ci(iqm, s, reps=3000, seed=1)
    assert a == stratified_bootstrap_ci(iqm, s, reps=3000, seed=1)
    assert a != stratified_bootstrap_ci(iqm, s, reps=3000, seed=2)
    est, lo, hi = a
    assert est == iqm(s) and lo < est < hi
    # more runs per task, narrower interval
    big = np.random.default_rng(5).normal(size=(40, 12))
    _, lo2, hi2 = stratified_bootstrap_ci(iqm, big, reps=3000, seed=1)
    assert hi2 - lo2 < 0.6 * (hi - lo)
    est, lo, hi = stratified_bootstrap_ci(performance_profile, s, taus=[-1.0, 0.0, 1.0], reps=2000)
    assert est.shape == lo.shape == hi.shape == (3,) and np.all(lo <= est) and np.all(est <= hi)
    est, lo, hi = stratified_bootstrap_ci(probability_of_improvement, s + 1.0, s, reps=2000)
    assert 0.5 < lo < est < hi <= 1.0


def test_bootstrap_resamples_within_each_task():
    """Stratified: a replicate never moves a score to another task, so a task whose runs all agree
    keeps its value in every replicate (here the mean of two constant tasks is constant)."""
    s = np.array([[1.0, 7.0]] * 4)
    assert stratified_bootstrap_ci(aggregate_mean, s, reps=500) == (4.0, 4.0, 4.0)


def test_bootstrap_mean_interval_covers_the_true_mean():
    """The percentile interval of the mean of 20 normal draws covers the true mean in about 95% of
    repetitions (a fixed set of 200 seeded repetitions; the percentile bootstrap runs slightly
    under nominal at n = 20)."""
    covered = 0
    for rep in range(200):
        draws = np.random.default_rng(1000 + rep).normal(3.0, 2.0, size=(20, 1))
        _, lo, hi = stratified_bootstrap_ci(aggregate_mean, draws, reps=1000, seed=rep)
        covered += lo <= 3.0 <= hi
    assert 0.88 <= covered / 200 <= 0.99


def test_cvar_by_hand_and_two_seed_protocol_is_unbiased():
    # the worst 40% of 5 tasks by the selection seed are tasks 3 and 1; scored by the other seed
    assert cvar([3, 1, 2, 0, 5], [30, 10, 20, 0, 50], alpha=0.4) == 5.0
    assert cvar([3, 1, 2, 0, 5], [3, 1, 2, 0, 5], alpha=1.0) == pytest.approx(2.2)
    # every task has the same true score 10; evaluation noise only
    rng = np.random.default_rng(6)
    one, two = rng.normal(10.0, 1.0, size=(2, 1000))
    single = cvar(one, one, alpha=0.1)
    protocol = cvar(one, two, alpha=0.1)
    assert single < 8.5  # selection and scoring by the same seed pick the unlucky draws
    assert abs(protocol - 10.0) < 0.35


def test_ratio_to_reference():
    s = np.array([[2.0, 0.0, 3.0], [4.0, 0.0, 5.0]])
    ref = np.array([[1.0, 0.0, 0.0]])
    r = ratio_to_reference(s, ref)
    assert r[0] == 3.0 and np.isnan(r[1]) and np.isinf(r[2])


@pytest.mark.parametrize(
    "call, err, words",
    [
        (lambda: iqm([[1.0, np.nan]]), ValueError, "finite"),
        (lambda: iqm("abc"), TypeError, "scores"),
        (lambda: iqm(np.array([[True, False]])), TypeError, "real numbers"),
        (lambda: iqm(np.zeros((2, 2, 2))), ValueError, "(n_runs, n_tasks)"),
        (lambda: probability_of_improvement(np.zeros((2, 3)), np.zeros((2, 2))), ValueError, "tasks"),
        (lambda: stratified_bootstrap_ci(iqm, X, reps=0), ValueError, "reps"),
        (lambda: stratified_bootstrap_ci(iqm, X, confidence=1.0), ValueError, "confidence"),
        (lambda: stratified_bootstrap_ci(iqm, X, X), ValueError, "takes 1"),
        (lambda: stratified_bootstrap_ci(np.mean, X), ValueError, "statistic"),
        (lambda: stratified_bootstrap_ci(performance_profile, X), ValueError, "taus"),
        (lambda: cvar([1, 2], [1, 2, 3]), ValueError, "same tasks"),
        (lambda: cvar([1, 2], [1, 2], alpha=0), ValueError, "alpha"),
    ],
)
def test_bad_inputs_are_refused_by_name(call, err, words):
    with pytest.raises(err, match=words.replace("(", r"\(").replace(")", r"\)")):
        call()
