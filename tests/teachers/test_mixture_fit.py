"""The vectorised EM of baselines.gmm against scikit-learn and scipy on the same data."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import logsumexp
from scipy.stats import multivariate_normal

from baselines.gmm import MixtureFit, fit_best_mixture, fit_mixtures, n_parameters, select_mixture


def blobs(seed: int, n_clusters: int, dim: int, spread: float = 0.03) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = rng.random((n_clusters, dim))
    return centres[rng.integers(n_clusters, size=250)] + spread * rng.standard_normal((250, dim))


def alp_like(seed: int) -> np.ndarray:
    """ALP-GMM's data: uniform tasks, ALP high in one corner, near 0 elsewhere."""
    rng = np.random.default_rng(seed)
    t = rng.random((250, 2))
    alp = np.where(t[:, 0] < 0.3, np.abs(rng.normal(0.3, 0.1, 250)), 0.01 * rng.random(250))
    return np.c_[t, alp]


def covar_like(seed: int) -> np.ndarray:
    """Covar-GMM's data: uniform tasks, relative time, return growing with time on one side."""
    rng = np.random.default_rng(seed)
    t = rng.random((250, 2))
    time = np.arange(250) / 250
    r = np.where(t[:, 1] < 0.5, time, 0.2) + 0.02 * rng.standard_normal(250)
    return np.c_[t, time, r]


def mixture_loglik(X: np.ndarray, fit: MixtureFit) -> float:
    logs = [
        np.log(w) + multivariate_normal(m, c).logpdf(X)
        for w, m, c in zip(fit.weights, fit.means, fit.covariances)
    ]
    return float(np.mean(logsumexp(np.array(logs), axis=0)))


@pytest.mark.parametrize(
    "X, true_k", [(blobs(0, 4, 3), 4), (blobs(1, 6, 5, 0.02), 6)], ids=["3d-4blobs", "5d-6blobs"]
)
def test_separated_clusters_same_choice_and_likelihood_as_sklearn(X, true_k):
    ks = range(2, 9)
    best, fits = fit_best_mixture(X, ks, np.random.default_rng(0))
    ref, _ = fit_best_mixture(X, ks, np.random.default_rng(0), backend="sklearn")
    assert best.n_components == ref.n_components == true_k
    assert abs(best.log_likelihood - ref.log_likelihood) < 1e-3
    assert fits[true_k - 2] is best


@pytest.mark.parametrize(
    "make, seed", [(alp_like, 0), (alp_like, 1), (covar_like, 0), (covar_like, 1)],
    ids=["alp-like-0", "alp-like-1", "covar-like-0", "covar-like-1"],
)
def test_teacher_data_aic_choice_within_tolerance_of_sklearn(make, seed):
    """EM has local optima (both implementations reach different ones with different seeds;
    on these flat likelihoods a 2-component fit may land 1.8 nats per sample apart), so each
    side gets three seeds and the best of them is compared."""
    X = make(seed)
    n = X.shape[0]
    ks = list(range(2, 8))
    ours = [fit_best_mixture(X, ks, np.random.default_rng(100 * seed + s)) for s in range(3)]
    refs = [
        fit_best_mixture(X, ks, np.random.default_rng(100 * seed + s), backend="sklearn")
        for s in range(3)
    ]
    best = min((b for b, _ in ours), key=lambda f: f.aic)
    ref = min((b for b, _ in refs), key=lambda f: f.aic)
    ref_aic_by_k = {k: min(fs[i].aic for _, fs in refs) for i, k in enumerate(ks)}
    ref_ll_by_k = {k: max(fs[i].log_likelihood for _, fs in refs) for i, k in enumerate(ks)}
    our_ll_by_k = {k: max(fs[i].log_likelihood for _, fs in ours) for i, k in enumerate(ks)}
    # the k we pick is (nearly) as good for scikit-learn as its own choice, and our best mixture
    # is about as good as its best: AIC within 0.1 per sample
    assert ref_aic_by_k[best.n_components] - ref.aic < 0.1 * n
    assert abs(best.aic - ref.aic) < 0.1 * n
    # best likelihood per component count within 0.1 nats per sample of scikit-learn's
    for k in ks:
        assert abs(our_ll_by_k[k] - ref_ll_by_k[k]) < 0.1, k


def test_likelihood_and_criteria_match_the_formulas():
    X = covar_like(3)
    fits = fit_mixtures(X, [2, 5, 9], np.random.default_rng(1))
    n, d = X.shape
    for f, k in zip(fits, [2, 5, 9]):
        assert f.n_components == k and f.converged
        assert f.weights.sum() == pytest.approx(1.0) and np.all(f.weights > 0)
        np.testing.assert_allclose(f.covariances, np.swapaxes(f.covariances, 1, 2))
        assert np.all(np.linalg.eigvalsh(f.covariances) > 0)
        assert f.log_likelihood == pytest.approx(mixture_loglik(X, f), abs=1e-8)
        p = n_parameters(k, d)
        assert p == k * (d * (d + 1) // 2) + k * d + k - 1
        assert f.aic == pytest.approx(-2 * n * f.log_likelihood + 2 * p)
        assert f.bic == pytest.approx(-2 * n * f.log_likelihood + p * np.log(n))
    assert select_mixture(fits) is min(fits, key=lambda f: f.aic)
    assert select_mixture(fits, "bic") is min(fits, key=lambda f: f.bic)


def test_deterministic_given_the_generator_and_round_trips():
    X = alp_like(4)
    a = fit_mixtures(X, range(2, 11), np.random.default_rng(7))
    b = fit_mixtures(X, range(2, 11), np.random.default_rng(7))
    for f, g in zip(a, b):
        np.testing.assert_array_equal(f.means, g.means)
        np.testing.assert_array_equal(f.covariances, g.covariances)
        h = MixtureFit.from_dict(f.to_dict())
        np.testing.assert_array_equal(h.weights, f.weights)
        assert h.aic == f.aic and h.n_components == f.n_components


def test_degenerate_data_does_not_crash():
    # a constant ALP column and duplicated points: reg_covar keeps covariances positive definite
    rng = np.random.default_rng(0)
    X = np.c_[np.repeat(rng.random((25, 2)), 10, axis=0), np.zeros(250)]
    best, fits = fit_best_mixture(X, range(2, 11), np.random.default_rng(0))
    assert best is not None and np.all(np.isfinite([f.aic for f in fits]))
    assert np.all(np.linalg.eigvalsh(best.covariances) > 0)


def test_bad_arguments():
    X = alp_like(0)
    with pytest.raises(ValueError, match="component counts"):
        fit_mixtures(X[:5], [2, 10], np.random.default_rng(0))
    with pytest.raises(ValueError, match="finite"):
        fit_mixtures(np.r_[X, [[np.nan, 0, 0]]], [2], np.random.default_rng(0))
    with pytest.raises(ValueError, match="backend"):
        fit_mixtures(X, [2], np.random.default_rng(0), backend="torch")
    with pytest.raises(ValueError, match="criterion"):
        select_mixture([], "aicc")
    with pytest.raises(ValueError, match="inconsistent"):
        MixtureFit.from_dict({**fit_mixtures(X, [2], np.random.default_rng(0))[0].to_dict(),
                              "weights": np.ones(3) / 3})
