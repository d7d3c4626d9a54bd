"""ACL / Exp3.S and VDS: the shared teacher contract and their mechanisms on constructed cases
(the cross-checks against psclklnk/currot's code are in tests/teachers/test_against_currot.py)."""

from __future__ import annotations

import numpy as np
import pytest
from _teacher_contract import (
    check_bad_inputs,
    check_batched,
    check_bounds,
    check_reproducible,
    check_round_trip,
)

import baselines
from baselines import ACL, VDS, RandomTeacher
from teacher_student_env import make_task_space


def acl(space, seed=None, **kw):
    kw.setdefault("n_bins", 5)
    return ACL(space, seed=seed, **kw)


def test_acl_contract():
    check_bounds(acl, 300)
    check_reproducible(acl, 200)
    check_round_trip(acl, 137, 120)
    check_batched(acl, 300, [1, 9, 10, 55, 3, 122, 100])
    check_bad_inputs(acl, 55, other=RandomTeacher, truncate=("log_weights", "seen", "last_returns"))


def test_acl_registered_and_checks_its_arguments():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = baselines.make("acl", space)
    assert isinstance(t, ACL) and (t.n_bins, t.eta, t.eps) == (50, 0.025, 0.2) and t.n_arms == 2500
    for kw, word in [({"n_bins": 0}, "n_bins"), ({"eta": 0.0}, "eta"), ({"eps": 1.5}, "eps")]:
        with pytest.raises(ValueError, match=word):
            ACL(space, **kw)
    with pytest.raises(TypeError, match="n_bins"):
        ACL(space, n_bins=2.5)


def test_acl_auto_bins_keep_the_reference_up_to_3d_and_fit_the_arm_limit_above():
    from baselines.acl import AUTO_MAX_ARMS, auto_bins

    assert [auto_bins(d) for d in (1, 2, 3, 4, 6, 12)] == [50, 50, 50, 17, 6, 2]
    for d in (4, 6, 12):
        assert auto_bins(d) ** d <= AUTO_MAX_ARMS < (auto_bins(d) + 1) ** d
    big = make_task_space(np.zeros(6), np.ones(6))
    assert ACL(big, seed=0).n_arms == 6 ** 6
    with pytest.raises(ValueError, match="n_bins=50 gives"):
        ACL(big, n_bins=50)  # an explicit count is never shrunk silently
    assert ACL(make_task_space([0.0] * 5, [1.0] * 5)).n_bins == 10  # 50 ** 5 arms would not fit


def test_acl_bins_tasks_and_draws_inside_the_chosen_bin():
    space = make_task_space([0.0, -1.0], [1.0, 3.0])
    t = ACL(space, seed=0, n_bins=4)
    # C order over the dimensions: arm = 4 * bin(dim 0) + bin(dim 1); edges go up, the top edge
    # to the last bin
    tasks = np.array([[0.0, -1.0], [0.26, -1.0], [0.0, 0.0], [1.0, 3.0], [0.5, 1.0]])
    np.testing.assert_array_equal(t.arm_of(tasks), [0, 4, 1, 15, 10])
    drawn = t.sample_tasks(2000)
    np.testing.assert_array_equal(t.bin_low(t.arm_of(drawn)),
                                  np.floor((drawn - space.low) / [0.25, 1.0]) * [0.25, 1.0] + space.low)
    # a fresh bandit is uniform over the arms
    np.testing.assert_allclose(t.probabilities(), np.full(16, 1 / 16))


def test_acl_prefers_the_arm_with_learning_progress_and_keeps_eps_exploration():
    space = make_task_space([0.0], [1.0])
    t = ACL(space, seed=1, n_bins=4, eta=0.1, eps=0.2)
    flip = 0.0
    for _ in range(600):
        task = t.sample_task()
        if t.arm_of(task[None, :])[0] == 2:  # the only arm whose return changes
            flip = 1.0 - flip
            r = flip
        else:
            r = 0.5
        t.update(task, r)
    p = t.probabilities()
    assert int(np.argmax(p)) == 2 and p[2] > 0.5, p
    assert np.all(p >= 0.2 / 4 - 1e-12)  # eps / K floor
    # the first return of an arm is no progress: one update on a fresh bandit leaves it uniform
    u = ACL(space, seed=0, n_bins=4)
    u.update(np.array([0.1]), 123.0)
    np.testing.assert_allclose(u.probabilities(), np.full(4, 0.25))
    assert u.seen.tolist() == [True, False, False, False] and u.last_returns[0] == 123.0


# ------------------------------------------------------------------------------------ VDS



def vds(space, seed=None, **kw):
    kw.setdefault("hidden_sizes", (8, 8))
    kw.setdefault("n_samples", 50)
    kw.setdefault("update_interval", 25)
    kw.setdefault("replay_size", 60)
    return VDS(space, seed=seed, **kw)


def test_vds_contract():
    check_bounds(vds, 300)
    check_reproducible(vds, 200)
    check_round_trip(vds, 137, 120)
    check_batched(vds, 300, [1, 9, 10, 55, 3, 122, 100])
    check_bad_inputs(vds, 55, other=RandomTeacher,
                     truncate=("tasks", "returns", "likelihoods", "candidates"))


def test_vds_registered_with_currots_settings_and_checks_its_arguments():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = baselines.make("vds", space)
    assert isinstance(t, VDS)
    assert (t.n_q, t.n_samples, t.hidden_sizes, t.lr, t.n_epochs, t.batches_per_epoch) == (
        5, 1000, (128, 128, 128), 1e-3, 3, 20)
    for kw, word in [({"n_q": 1}, "n_q"), ({"lr": 0.0}, "lr"), ({"hidden_sizes": (4, 0)}, "hidden_sizes"),
                     ({"update_interval": 0}, "update_interval"), ({"replay_size": 0}, "replay_size")]:
        with pytest.raises(ValueError, match=word):
            VDS(space, **kw)
    with pytest.raises(TypeError, match="hidden_sizes"):
        VDS(space, hidden_sizes=8)


def test_vds_gradient_matches_finite_differences():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = VDS(space, seed=0, n_q=3, hidden_sizes=(5, 4), lr=1.0)
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, (3, 7, 2))
    y = rng.normal(size=(3, 7))

    def loss():
        return float(np.mean((t._forward(x)[0] - y) ** 2))

    before = [p.copy() for p in t.params]
    # one Adam step from zero moments moves every weight by -lr * sign(grad) (|grad| >> eps)
    t._adam_step(x, y)
    steps = [b - p for b, p in zip(before, t.params)]
    t.params = [b.copy() for b in before]
    for p, s in zip(t.params, steps):
        for idx in list(np.ndindex(p.shape))[:6]:
            old = p[idx]
            p[idx] = old + 1e-6
            up = loss()
            p[idx] = old - 1e-6
            down = loss()
            p[idx] = old
            g = (up - down) / 2e-6
            if abs(g) > 1e-5:
                assert np.sign(s[idx]) == np.sign(g), (idx, g, s[idx])
                np.testing.assert_allclose(abs(s[idx]), 1.0, rtol=1e-3)


def test_vds_samples_where_the_members_disagree():
    """The student has played only tasks in [0, 0.4] (return 1 - x there): the members agree on
    what they were trained on and disagree beyond it, so the unexplored end gets the weight."""
    space = make_task_space([0.0], [1.0])
    t = VDS(space, seed=0, hidden_sizes=(32, 32), n_samples=400, update_interval=100, replay_size=1000,
            lr=1e-2)
    rng = np.random.default_rng(0)
    tasks = rng.random((1000, 1)) * 0.4
    t.update_many(tasks, 1.0 - tasks[:, 0])
    assert t.n_fits == 10 and t.sampling_horizon() == 100
    np.testing.assert_allclose(t.predict(np.array([[0.1]])), 0.9, atol=0.02)  # fitted
    c, w = t.candidates[:, 0], t.likelihoods
    seen, unseen = c < 0.3, c > 0.7
    density_seen, density_unseen = w[seen].sum() / seen.mean(), w[unseen].sum() / unseen.mean()
    assert density_unseen > 1.5 and density_seen < 0.3, (density_seen, density_unseen)
    drawn = t.sample_tasks(2000)[:, 0]
    assert np.mean(drawn > 0.7) > 3 * np.mean(drawn < 0.3)
    assert np.all(np.isin(drawn, c))  # draws are the candidates themselves
