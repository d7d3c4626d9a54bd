"""ADR and SPDL: the shared teacher contract, their knowledge arguments and their mechanisms."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from _teacher_contract import (
    check_bad_inputs,
    check_batched,
    check_bounds,
    check_reproducible,
    check_round_trip,
    space2d,
)

import baselines
from baselines import ADR, SPDL, RandomTeacher
from teacher_student_env import make_task_space
from teacher_student_env.distributions import GaussianMixture, SampleSet
from teacher_student_env.serialization import from_json, to_json


def adr(space, seed=None, **kw):
    kw.setdefault("success_threshold", 0.5)
    kw.setdefault("failure_threshold", 0.1)
    kw.setdefault("start", (0.2, 0.5))
    kw.setdefault("queue_len", 5)
    return ADR(space, seed=seed, **kw)


def spdl(space, seed=None, **kw):
    kw.setdefault("initial_distribution", GaussianMixture.gaussian(space, [0.25, 0.0], std=[0.1, 0.4]))
    kw.setdefault("target_distribution", "wide")
    kw.setdefault("success_threshold", 0.5)
    kw.setdefault("update_interval", 20)
    return SPDL(space, seed=seed, **kw)


TEACHERS = {"adr": (adr, ("low", "high")), "spdl": (spdl, ("params",))}


@pytest.mark.parametrize("name", TEACHERS)
def test_contract(name):
    make, truncate = TEACHERS[name]
    check_bounds(make, 300)
    check_reproducible(make, 200)
    check_round_trip(make, 137, 120)
    check_batched(make, 300, [1, 9, 10, 55, 3, 122, 100])
    check_bad_inputs(make, 55, other=RandomTeacher, truncate=truncate)


def test_registered_and_knowledge_is_required():
    space = space2d()
    assert {"adr", "spdl"} <= set(baselines.names())
    for name, word in [("adr", "success_threshold"), ("spdl", "initial_distribution")]:
        with pytest.raises(ValueError, match=word):
            baselines.make(name, space)
    with pytest.raises(ValueError, match="failure_threshold"):
        baselines.make("adr", space, success_threshold=1.0)
    with pytest.raises(ValueError, match="starting point"):
        baselines.make("adr", space, success_threshold=1.0, failure_threshold=0.0)
    with pytest.raises(ValueError, match="target_distribution"):
        baselines.make("spdl", space, initial_distribution="random", success_threshold=1.0)
    with pytest.raises(ValueError, match="success_threshold"):
        baselines.make("spdl", space, initial_distribution="random", target_distribution="wide")
    for kw, word in [({"boundary_sampling_p": 1.5}, "boundary_sampling_p"),
                     ({"step_size": 0.0}, "step_size"), ({"queue_len": 0}, "queue_len"),
                     ({"failure_threshold": 0.9}, "failure_threshold"),
                     ({"start": (2.0, 0.0)}, "start"),
                     ({"start": "middle"}, "start")]:
        with pytest.raises(ValueError, match=word):
            adr(space, **kw)
    for kw, word in [({"max_kl": 0.0}, "max_kl"), ({"update_interval": 1}, "update_interval"),
                     ({"std_lower_bound": 0.1}, "kl_threshold"),
                     ({"initial_distribution": "anywhere"}, "initial_distribution"),
                     ({"target_distribution": {"kind": "sample_set", "tasks": [[5, 5]]}},
                      "target_distribution")]:
        with pytest.raises(ValueError, match=word):
            spdl(space, **kw)


# ---------------------------------------------------------------------------------- ADR
def test_adr_widens_above_and_narrows_below_the_thresholds():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = ADR(space, seed=0, success_threshold=0.8, failure_threshold=0.2, start=(0.5, 0.5),
            queue_len=10, step_size=0.1)
    lo, hi = t.bounds()
    np.testing.assert_array_equal(lo, hi)  # bounds start at the point
    # at the start every task sits on both bounds of every dimension: 10 good returns widen all
    for _ in range(9):
        t.update(t.sample_task(), 1.0)
    np.testing.assert_array_equal(t.bounds()[0], [0.5, 0.5])
    assert t.sampling_horizon() == 1
    t.update(t.sample_task(), 1.0)
    lo, hi = t.bounds()
    np.testing.assert_allclose(lo, [0.4, 0.4])
    np.testing.assert_allclose(hi, [0.6, 0.6])
    # returns at the low bound of dimension 0 below the failure threshold narrow it
    for _ in range(10):
        t.update(np.array([0.4, 0.55]), 0.1)
    lo, hi = t.bounds()
    np.testing.assert_allclose(lo, [0.5, 0.4])
    np.testing.assert_allclose(hi, [0.6, 0.6])
    # returns between the thresholds move nothing (and empty the queue)
    for _ in range(10):
        t.update(np.array([0.55, 0.6]), 0.5)
    np.testing.assert_allclose(t.bounds()[1], [0.6, 0.6])
    assert t.snapshot()["queue_lengths_high"] == [0, 0]
    # a mean exactly at the success threshold widens (>=), tasks inside the bounds count nowhere
    t.update_many(np.tile([0.55, 0.6], (10, 1)), np.full(10, 0.8))
    np.testing.assert_allclose(t.bounds()[1], [0.6, 0.7])
    t.update_many(np.tile([0.55, 0.5], (50, 1)), np.zeros(50))
    np.testing.assert_allclose(t.bounds()[1], [0.6, 0.7])
    # widening stops at the task space
    for _ in range(20):
        t.update_many(np.tile([0.55, t.bounds()[1][1]], (10, 1)), np.ones(10))
    assert t.bounds()[1][1] == 1.0
    assert t.snapshot()["n_changes"] == 7


def test_adr_boundary_sampling_and_knowledge():
    space = make_task_space([0.0, 0.0], [2.0, 1.0])
    t = ADR(space, seed=1, success_threshold=180.0, failure_threshold=0.0, return_bounds=(-150, 350),
            initial_distribution={"kind": "gaussian_mixture", "means": [[1.0, 0.25]], "stds": 0.1},
            boundary_sampling_p=1.0)
    np.testing.assert_allclose(t.bounds()[0], [1.0, 0.25])
    # raw thresholds are scaled like the returns: 200 (raw) widens, 100 does not
    t.update_many(t.sample_tasks(10), np.full(10, 200.0))
    np.testing.assert_allclose(t.bounds()[0], [0.9, 0.15])
    t.update_many(np.tile([0.9, 0.2], (10, 1)), np.full(10, 100.0))
    np.testing.assert_allclose(t.bounds()[0], [0.9, 0.15])
    x = t.sample_tasks(2000)
    lo, hi = t.bounds()
    on_bound = np.isclose(x, lo) | np.isclose(x, hi)
    assert np.all(on_bound.sum(axis=1) >= 1)  # p = 1: one dimension pinned in every task
    r = ADR(space, seed=1, success_threshold=1.0, failure_threshold=0.0, start="random")
    r2 = ADR(space, seed=2, success_threshold=1.0, failure_threshold=0.0, start="random")
    assert not np.array_equal(r.bounds()[0], r2.bounds()[0])
    assert np.all(r.bounds()[0] >= space.low) and np.all(r.bounds()[0] <= space.high)


# ---------------------------------------------------------------------------------- SPDL
def _perf(tasks: np.ndarray) -> np.ndarray:
    """Performance rising with the first coordinate, above 0.5 right of 0.6."""
    return 1.0 / (1.0 + np.exp(-20.0 * (tasks[:, 0] - 0.6)))


def test_spdl_moves_to_the_performing_region_then_to_the_target():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    target = GaussianMixture.gaussian(space, [0.3, 0.8], std=[0.05, 0.05])
    t = SPDL(space, seed=0, initial_distribution=GaussianMixture.gaussian(space, [0.2, 0.2], std=0.05),
             target_distribution=target, success_threshold=0.6, update_interval=40)
    kl0 = t.target_kl()
    for _ in range(60):
        x = t.sample_tasks(t.sampling_horizon())
        t.update_many(x, _perf(x))
        if t.snapshot()["performance_reached"]:
            break
    snap = t.snapshot()
    assert snap["performance_reached"] and snap["value_source"] == "monte_carlo"
    assert t.mean()[0] > 0.6  # it went where the student performs
    # the student now performs everywhere: the distribution goes to the target
    kls = []
    for _ in range(40):
        x = t.sample_tasks(t.sampling_horizon())
        t.update_many(x, np.ones(len(x)))
        kls.append(t.target_kl())
    assert kls[-1] < 0.05 * kl0 and kls[-1] < 0.5
    np.testing.assert_allclose(t.mean(), [0.3, 0.8], atol=0.05)
    assert all(b <= a + 1e-6 for a, b in itertools.pairwise(kls))


def test_spdl_trust_region_and_value_fn():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = SPDL(space, seed=3, initial_distribution=GaussianMixture.gaussian(space, [0.2, 0.2], std=0.05),
             target_distribution="wide", success_threshold=0.6, update_interval=40, max_kl=0.1)
    calls = []

    def value_fn(tasks):
        calls.append(tasks.shape)
        return _perf(tasks)

    t.set_value_fn(value_fn, unit="undiscounted")
    old_mu, old_cov = t.mean(), t.covariance()
    x = t.sample_tasks(40)
    t.update_many(x, np.zeros(40))  # the returns are ignored: the value function decides
    assert calls == [(40, 2)] and t.value_source == "value_fn"
    assert t.mean()[0] > old_mu[0]
    # KL(old || new) respects the trust region
    new_mu, new_cov = t.mean(), t.covariance()
    P = np.linalg.inv(new_cov)
    diff = new_mu - old_mu
    kl = 0.5 * (np.trace(P @ old_cov) + diff @ P @ diff - 2
                + np.log(np.linalg.det(new_cov) / np.linalg.det(old_cov)))
    assert 0.05 < kl <= 0.1 * 1.001
    state = from_json(to_json(t.state_dict()))
    assert state["algorithm"]["n_value_fn_updates"] == 1
    t.set_value_fn(lambda tasks: np.full(3, 1.0), unit="undiscounted")
    with pytest.raises(ValueError, match="value_fn"):
        t.update_many(t.sample_tasks(40), np.zeros(40))


def test_spdl_mixture_and_sample_set_targets():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    mix = GaussianMixture(space, [[0.2, 0.8], [0.8, 0.8]], stds=0.05)
    for target in (mix, SampleSet(space, [[0.5, 0.8], [0.6, 0.9], [0.4, 0.85]])):
        t = SPDL(space, seed=0, initial_distribution=GaussianMixture.gaussian(space, [0.5, 0.2], std=0.05),
                 target_distribution=target, success_threshold=0.0, update_interval=20)
        kl0 = t.target_kl()
        for _ in range(10):
            x = t.sample_tasks(t.sampling_horizon())
            t.update_many(x, np.ones(len(x)))
        assert t.target_kl() < 0.5 * kl0
        assert t.mean()[1] > 0.5


def test_spdl_gradients_match_finite_differences():
    from scipy.optimize import check_grad
    from scipy.stats import multivariate_normal

    from baselines.spdl import _Gauss

    rng = np.random.default_rng(0)
    d = 3
    x = rng.normal(size=2 * d + d * (d - 1) // 2) * 0.3
    c = rng.normal(size=(20, d))
    a = rng.normal(size=20)
    g = _Gauss(x, d)
    np.testing.assert_allclose(g.logpdf(c), multivariate_normal(g.mu, g.cov()).logpdf(c), rtol=1e-10)
    def grad(x):
        h = _Gauss(x, d)
        return h.grad_weighted(h.z(c), a)

    assert check_grad(lambda x: float(a @ _Gauss(x, d).logpdf(c)), grad, x) < 1e-5
    mu_o = rng.normal(size=d)
    A = rng.normal(size=(d, d))
    cov_o = A @ A.T + np.eye(d)
    ld = float(np.linalg.slogdet(cov_o)[1])
    P = np.linalg.inv(cov_o)
    for f in (lambda x: _Gauss(x, d).kl_from(mu_o, cov_o, ld), lambda x: _Gauss(x, d).kl_to(mu_o, P, ld)):
        assert check_grad(lambda x, f=f: f(x)[0], lambda x, f=f: f(x)[1], x) < 1e-5
    # closed forms against Monte Carlo
    s = g.mu + rng.standard_normal((100000, d)) @ g.L.T
    mc = np.mean(g.logpdf(s) - multivariate_normal(mu_o, cov_o).logpdf(s))
    assert g.kl_to(mu_o, P, ld)[0] == pytest.approx(mc, rel=0.02)


# ----------------------------------------------- SPDL against the reference (issue 17)
def _point_mass_spdl(seed=0, **kw):
    from teacher_student_env.envs.point_mass_gate import PointMassGateEnv, gate_task_space

    space = gate_task_space(None)
    defaults = PointMassGateEnv.teacher_defaults(space)
    params = {**defaults["*"], **defaults["spdl"], **kw}
    t = SPDL(space, seed=seed, **params)
    t.declare_units(returns="discounted(gamma=0.95)")  # what the PPO student's returns are
    return t


def test_spdl_moves_towards_a_narrow_mixture_target_at_every_update():
    """currot's point mass: a KL to the 1e-4-variance target of order 1e5. With returns above
    delta everywhere every update is a feasible step towards the target; the unscaled SLSQP
    failed on most of them (the stall of issue 17)."""
    t = _point_mass_spdl()
    kls = [t.target_kl()]
    for _ in range(6):
        x = t.sample_tasks(t.sampling_horizon())
        t.update_many(x, np.full(len(x), 10.0))  # discounted returns above delta = 4
        kls.append(t.target_kl())
    snap = t.snapshot()
    assert snap["performance_reached"] and snap["n_accepted"] == 6, snap.get("rejections")
    assert kls[-1] < 0.3 * kls[0]  # (the sample estimates of the mixture KL are noisy)


def test_spdl_mixture_target_kl_is_the_references_two_sided_estimate():
    from scipy.stats import multivariate_normal

    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    target = GaussianMixture(space, [[0.2, 0.8], [0.8, 0.8]], stds=0.05)
    t = SPDL(space, seed=0, initial_distribution=GaussianMixture.gaussian(space, [0.5, 0.3], std=0.1),
             target_distribution=target, success_threshold=0.0)
    p = multivariate_normal(t.mean(), t.covariance())
    rng = np.random.default_rng(123)

    def log_t(c):
        return np.logaddexp(multivariate_normal([0.2, 0.8], 0.05**2).logpdf(c),
                            multivariate_normal([0.8, 0.8], 0.05**2).logpdf(c)) + np.log(0.5)

    c1 = p.rvs(200000, random_state=rng)
    kl1 = np.mean(p.logpdf(c1) - log_t(c1))
    comp = rng.integers(0, 2, 200000)
    c2 = np.array([[0.2, 0.8], [0.8, 0.8]])[comp] + 0.05 * rng.standard_normal((200000, 2))
    r2 = p.logpdf(c2) - log_t(c2)
    kl2 = np.mean(np.exp(r2) * r2)
    # 0.5 (KL_1 + KL_2), as currot's target_context_kl (and what kl_threshold is compared with)
    assert t.target_kl() == pytest.approx(0.5 * (kl1 + kl2), rel=0.05)
    assert t.target_kl() == t.target_kl()  # a deterministic function of p


def test_spdl_phase_is_decided_on_the_std_clipped_start_point():
    """The reference checks J >= delta at x0, the start point with the std lower bound applied
    (not at the old parameters)."""
    space = make_task_space([0.0], [1.0])
    t = SPDL(space, seed=0, initial_distribution=GaussianMixture.gaussian(space, [0.5], std=0.01),
             target_distribution=GaussianMixture.gaussian(space, [0.9], std=0.01),
             success_threshold=0.9, update_interval=20, std_lower_bound=0.1, kl_threshold=0.0)
    # ten tasks at the mean score 0, ten five old stds away score 1: J(p_old) = 0.5 < 0.9, but
    # under the clipped start (std 0.1) the far tasks weigh ~1e4 times more: J(x0) >> 0.9
    tasks = np.array([[0.5]] * 10 + [[0.55]] * 10)
    t.update_many(tasks, np.array([0.0] * 10 + [1.0] * 10))
    assert t.snapshot()["performance_reached"]


def test_spdl_sampling_falls_back_to_uniform_when_the_mean_is_inside():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    wide = {"initial_distribution": GaussianMixture.gaussian(space, [0.5, 0.5], std=1e-3),
            "target_distribution": "wide", "success_threshold": 0.5}
    t = SPDL(space, seed=0, **wide)
    state = t.state_dict()
    d = 2
    x = np.zeros(2 * d + 1)
    x[:d] = 0.5
    x[d : 2 * d] = np.log(1e9)  # P(inside) ~ 1e-18: every draw fails 100 times
    state["algorithm"]["params"] = x.tolist()
    t.load_state_dict(state)
    s = t.sample_tasks(50)
    assert np.all((s > 0.0) & (s < 1.0))  # uniform in the space, not clipped to its faces
    assert len(np.unique(s[:, 0])) == 50
    x[:d] = [5.0, 0.5]  # mean outside: the last draw clipped to the bounds
    state["algorithm"]["params"] = x.tolist()
    t.load_state_dict(state)
    s = t.sample_tasks(50)
    assert np.all((s == 0.0) | (s == 1.0))


def test_spdl_use_value_fn_false_keeps_the_returns_and_rejections_are_counted():
    t = _point_mass_spdl(seed=1)
    assert not t.use_value_fn  # the point mass declares currot's Monte-Carlo returns
    assert SPDL(make_task_space([0.0], [1.0]), initial_distribution="random", target_distribution="wide",
                success_threshold=0.5).update_interval == 20  # currot's EP_PER_UPDATE
    t.set_value_fn(lambda tasks: np.zeros(len(tasks)), unit="discounted(gamma=0.95)")  # "fail"
    x = t.sample_tasks(20)
    t.update_many(x, np.full(20, 10.0))
    assert t.value_source == "monte_carlo" and t.snapshot()["performance_reached"]
    t2 = _point_mass_spdl(seed=1, use_value_fn=True)
    t2.set_value_fn(lambda tasks: np.zeros(len(tasks)), unit="discounted(gamma=0.95)")
    t2.update_many(t2.sample_tasks(20), np.full(20, 10.0))
    assert t2.value_source == "value_fn" and not t2.snapshot()["performance_reached"]
    with pytest.raises(TypeError, match="use_value_fn"):
        _point_mass_spdl(use_value_fn="no")
    # in the KL phase, returns far below delta keep the old distribution: counted, with why
    mu = t.mean()
    t.update_many(t.sample_tasks(20), np.zeros(20))
    snap = t.snapshot()
    assert snap["last_outcome"] == "performance_loss" and snap["rejections"]["performance_loss"] == 1
    np.testing.assert_array_equal(t.mean(), mu)
    state = from_json(to_json(t.state_dict()))
    t3 = _point_mass_spdl(seed=5)
    t3.load_state_dict(state)
    assert t3.rejections == t.rejections and t3.snapshot()["last_outcome"] == "performance_loss"


def test_spdl_keeps_moving_when_already_close_to_the_narrow_target():
    """Near currot's target (std 0.04 against 0.01) the update is a small, feasible step;
    SLSQP in the raw parameters (mean in task units) stepped out of the trust region and
    failed on every update there."""
    t = _point_mass_spdl(seed=2)
    state = t.state_dict()
    state["algorithm"]["params"] = [3.0, 0.51, float(np.log(0.038)), float(np.log(0.04)), 0.0]
    state["algorithm"]["performance_reached"] = True
    t.load_state_dict(state)
    kls = [t.target_kl()]
    for _ in range(3):
        x = t.sample_tasks(20)
        t.update_many(x, np.full(20, 10.0))
        kls.append(t.target_kl())
    assert t.snapshot()["n_accepted"] == 3, t.rejections
    assert kls[-1] < 0.5 * kls[0]
    assert np.all(np.sqrt(np.diag(t.covariance())) < 0.038)


def test_spdl_refuses_to_compare_discounted_values_with_an_undiscounted_delta():
    """Defect 1 of issue 26: with a critic's values (discounted, about r / (1 - gamma)) and the
    walkers' delta of 230 (undiscounted) SPDL compared numbers of different units and could
    stay in its first phase for ever; now the mix raises, naming both, and the knowledge the
    walkers and the point mass declare keeps SPDL on the observed returns."""
    space = make_task_space([0.0, 0.0], [3.0, 6.0])
    kw = {"initial_distribution": "random", "target_distribution": "wide", "success_threshold": 230.0}
    t = SPDL(space, seed=0, **kw)
    assert t.compared_units() == {"J (the observed returns)": "undiscounted",
                                  "success_threshold (delta)": "undiscounted"}
    with pytest.raises(ValueError, match=r"discounted\(gamma=0.99\).*undiscounted"):
        t.set_value_fn(lambda tasks: np.zeros(len(tasks)), unit="discounted(gamma=0.99)")
    assert t.value_fn is None  # refused, nothing connected
    # a delta declared in the critic's unit is compared with the critic's values
    d = SPDL(space, seed=0, success_threshold_unit="discounted(gamma=0.99)", **kw)
    d.set_value_fn(lambda tasks: np.zeros(len(tasks)), unit="discounted(gamma=0.99)")
    d.update_many(d.sample_tasks(20), np.zeros(20))
    assert d.value_source == "value_fn"
    # observed returns (undiscounted) against a discounted delta: refused at the update
    m = SPDL(space, seed=0, success_threshold_unit="discounted(gamma=0.95)", use_value_fn=False, **kw)
    with pytest.raises(ValueError, match=r"undiscounted.*discounted\(gamma=0.95\)"):
        m.update_many(m.sample_tasks(20), np.zeros(20))
    from teacher_student_env.envs.walkers.stump_tracks import StumpTracksEnv

    assert StumpTracksEnv.teacher_defaults(space)["spdl"]["use_value_fn"] is False
    with pytest.raises(ValueError, match="success_threshold_unit"):
        SPDL(space, success_threshold_unit="discounted", **kw)


def test_adr_starts_at_the_heaviest_component_of_a_mixture():
    """Defect 8 of issue 26: with a mixture initial_distribution ADR started at the mixture's
    mean, which can lie between the components (a start-anywhere student: on no easy task)."""
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    mix = GaussianMixture(space, [[0.1, 0.1], [0.9, 0.9], [0.5, 0.1]],
                          np.stack([np.eye(2) * 1e-3] * 3), weights=[0.3, 0.5, 0.2])
    t = ADR(space, seed=0, initial_distribution=mix, success_threshold=1.0, failure_threshold=0.0)
    np.testing.assert_allclose(t.snapshot()["start"], [0.9, 0.9])
    np.testing.assert_allclose(t.snapshot()["low"], [0.9, 0.9])
    np.testing.assert_allclose(t.snapshot()["high"], [0.9, 0.9])
    one = ADR(space, seed=0, initial_distribution=GaussianMixture.gaussian(space, [0.2, 0.3], std=0.1),
              success_threshold=1.0, failure_threshold=0.0)
    np.testing.assert_allclose(one.snapshot()["start"], [0.2, 0.3])
