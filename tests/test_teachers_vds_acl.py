"""ACL / Exp3.S and VDS: the shared teacher contract and their mechanisms on constructed cases
(the cross-checks against psclklnk/currot's code are in tests/test_reference_currot.py)."""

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
from baselines import ACL, RandomTeacher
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
    with pytest.raises(ValueError, match="arms"):
        ACL(make_task_space([0.0] * 5, [1.0] * 5))  # 50 ** 5 arms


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
