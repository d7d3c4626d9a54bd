"""Task distributions: bounded sampling, restricted densities, plain data, validation."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from teacher_student_env import make_task_space
from teacher_student_env.distributions import (
    GaussianMixture,
    SampleSet,
    as_distribution,
    distribution_from_dict,
)
from teacher_student_env.evaluation import TestSet


def space():
    return make_task_space([0.0, -1.0], [1.0, 3.0])


def test_mixture_samples_inside_bounds_and_follow_the_mixture():
    s = space()
    g = GaussianMixture(s, [[0.2, 0.0], [0.8, 2.0]], stds=[[0.05, 0.1], [0.05, 0.1]], weights=[1, 3])
    x = g.sample(20000, np.random.default_rng(0))
    assert x.shape == (20000, 2) and np.all(x >= s.low) and np.all(x <= s.high)
    share_right = np.mean(x[:, 0] > 0.5)
    assert abs(share_right - 0.75) < 0.02
    np.testing.assert_allclose(g.weights, [0.25, 0.75])
    # the same generator state gives the same tasks; another seed others
    np.testing.assert_array_equal(x, g.sample(20000, np.random.default_rng(0)))
    assert not np.array_equal(x[:5], g.sample(20000, np.random.default_rng(1))[:5])


def test_rejection_then_clip_fallback():
    s = space()
    # a narrow Gaussian at the corner: half of each dimension's mass is outside
    g = GaussianMixture.gaussian(s, [1.0, 3.0], std=[0.01, 0.01])
    x = g.sample(2000, np.random.default_rng(0))
    assert np.all(x <= s.high) and np.all(x >= s.low)
    assert np.all(x[:, 0] < 1.0)  # rejection, not clipping: no draw sits on the bound
    assert g.inside_mass == pytest.approx(0.25, rel=1e-6)
    # with no rounds allowed, the outside draws are clipped onto the bounds
    y = g.sample(2000, np.random.default_rng(0), max_rounds=0)
    assert np.mean(np.any(y == s.high, axis=1)) > 0.5


def test_restricted_density_integrates_to_one():
    s = make_task_space([0.0, 0.0], [1.0, 1.0])
    full = GaussianMixture(s, [[0.9, 0.5]], covariances=[[[0.04, 0.01], [0.01, 0.02]]])
    diag = GaussianMixture(s, [[0.9, 0.5], [0.1, 0.1]], stds=[[0.2, 0.1], [0.3, 0.3]])
    grid = (np.stack(np.meshgrid(np.linspace(0, 1, 401), np.linspace(0, 1, 401)), -1)
            .reshape(-1, 2))
    for g in (full, diag):
        integral = g.density(grid).reshape(401, 401)
        integral = np.trapezoid(np.trapezoid(integral, dx=1 / 400), dx=1 / 400)
        assert integral == pytest.approx(1.0, abs=0.01)
    ref = multivariate_normal([0.9, 0.5], [[0.04, 0.01], [0.01, 0.02]]).logpdf(grid[:3])
    np.testing.assert_allclose(full.log_density_unrestricted(grid[:3]), ref, rtol=1e-10)
    assert np.isneginf(full.log_density(np.array([[1.5, 0.5]])))[0]


def test_sample_set_uniform_and_weighted():
    s = space()
    ss = SampleSet(s, [[0.1, 0.0], [0.9, 2.0]])
    x = ss.sample(4000, np.random.default_rng(0))
    assert set(map(tuple, x)) == {(0.1, 0.0), (0.9, 2.0)}
    assert abs(np.mean(x[:, 0] == 0.1) - 0.5) < 0.03
    w = SampleSet(s, [[0.1, 0.0], [0.9, 2.0]], weights=[0, 1])
    assert np.all(w.sample(100, np.random.default_rng(0))[:, 0] == 0.9)
    np.testing.assert_allclose(ss.mean(), [0.5, 1.0])
    with pytest.raises(ValueError, match="no density"):
        ss.log_density(x)


@pytest.mark.parametrize("make", [
    lambda s: GaussianMixture(s, [[0.2, 0.0], [0.8, 2.0]], stds=0.1, weights=[1, 2]),
    lambda s: GaussianMixture(s, [0.5, 1.0], [[0.1, 0.02], [0.02, 0.3]]),
    lambda s: SampleSet(s, [[0.1, 0.0], [0.9, 2.0]], weights=[1, 3]),
    lambda s: SampleSet(s, [[0.1, 0.0]]),
])
def test_plain_data_round_trip(make):
    s = space()
    d = make(s)
    data = json.loads(json.dumps(d.to_dict()))
    assert data["kind"] == d.kind
    back = distribution_from_dict(data)
    assert back.to_dict() == d.to_dict()
    np.testing.assert_array_equal(back.sample(50, np.random.default_rng(3)),
                                  d.sample(50, np.random.default_rng(3)))
    assert as_distribution(d, s) is d
    assert as_distribution(data, s).to_dict() == d.to_dict()
    # a hand-written dict without task space takes the receiver's
    data.pop("task_space")
    assert as_distribution(data, s).to_dict() == d.to_dict()


def test_validation():
    s = space()
    bad = [
        (lambda: GaussianMixture(s, [[2.0, 0.0]], stds=0.1), "outside"),
        (lambda: GaussianMixture(s, [[0.5, 0.0]], [[[1.0, 2.0], [2.0, 1.0]]]), "positive definite"),
        (lambda: GaussianMixture(s, [[0.5, 0.0]], [[[1.0, 0.5], [0.1, 1.0]]]), "symmetric"),
        (lambda: GaussianMixture(s, [[0.5, 0.0, 1.0]], stds=0.1), "shape"),
        (lambda: GaussianMixture(s, [[0.5, 0.0]], stds=0.0), "stds"),
        (lambda: GaussianMixture(s, [[0.5, 0.0]]), "exactly one"),
        (lambda: GaussianMixture(s, [[0.5, 0.0]], stds=0.1, weights=[-1]), "weights"),
        (lambda: SampleSet(s, [[0.5, 5.0]]), "outside"),
        (lambda: SampleSet(s, [[0.5, 0.0]], weights=[1, 2]), "weights"),
        (lambda: as_distribution({"kind": "nope"}, s), "kind"),
        (lambda: as_distribution({"kind": "sample_set"}, s, "target_distribution"),
         "target_distribution"),
        (lambda: as_distribution([0.5, 1.0], s, "initial_distribution"), "initial_distribution"),
        (lambda: as_distribution(SampleSet(make_task_space([0, 0], [1, 1]), [[0.5, 0.5]]), s),
         "task space"),
        (lambda: as_distribution({"kind": "sample_set", "tasks": [[0, 0]], "extra": 1}, s),
         "unexpected"),
    ]
    for call, word in bad:
        with pytest.raises(ValueError, match=word):
            call()
    with pytest.raises(TypeError, match="Generator"):
        SampleSet(s, [[0.5, 0.0]]).sample(3, 0)


def test_test_set_from_distribution():
    s = space()
    g = GaussianMixture.gaussian(s, [0.5, 1.0], std=[0.1, 0.2])
    ts = TestSet.from_distribution(s, g, 40, seed=4)
    assert len(ts) == 40 and ts.kind == "distribution"
    assert ts == TestSet.from_distribution(s, g.to_dict(), 40, seed=4)
    assert ts != TestSet.from_distribution(s, g, 40, seed=5)
    assert TestSet.from_dict(json.loads(json.dumps(ts.to_dict()))) == ts
    assert ts.params["distribution"]["kind"] == "gaussian_mixture"
    with pytest.raises(ValueError, match="n must"):
        TestSet.from_distribution(s, g, 0)
