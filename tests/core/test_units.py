"""Units of the numbers the value-using teachers compare (issue 26, defect 3): on every testbed
(toy, point mass with PPO, walkers with SAC and PPO) the run builder connects the student's
units, and each teacher's compared quantities are in one unit. Tiny students, a few episodes."""

from __future__ import annotations

import numpy as np
import pytest

from teacher_student_env.units import (
    UNDISCOUNTED,
    check_same_unit,
    check_unit,
    discounted,
    gamma_of,
    return_unit,
    value_unit,
)

VALUE_TEACHERS = ("spdl", "currot", "robust-plr", "accel", "plr")


def _episodes(run, n):
    """``n`` sequential episodes of the run's loop, evaluation-only ones without learning."""
    t, s = run.teacher, run.student
    for _ in range(n):
        task = t.sample_task()
        if t.last_task_eval_only:
            r = s.run_episode(task, learn=False) if hasattr(s, "last_episode_values") else s.run_episode(task)
        else:
            r = s.run_episode(task)
        t.update(task, r)


def test_unit_strings_are_checked_and_mixing_names_both():
    assert discounted(0.99) == "discounted(gamma=0.99)" == check_unit("u", "discounted(gamma = 0.99)")
    assert gamma_of("discounted(gamma=0.95)") == 0.95 and gamma_of(UNDISCOUNTED) is None
    with pytest.raises(TypeError, match="u must be a unit string"):
        check_unit("u", 0.99)
    with pytest.raises(ValueError, match="gamma in"):
        check_unit("u", "discounted(gamma=1.5)")
    with pytest.raises(ValueError, match=r"T compares a \(undiscounted\) with b \(discounted\(gamma=0.9\)\)"):
        check_same_unit("T", {"a": UNDISCOUNTED, "b": discounted(0.9)})
    assert check_same_unit("T", {}) is None

    class Plain:
        pass

    assert return_unit(Plain()) == UNDISCOUNTED and value_unit(Plain()) is None


def test_toy_teachers_compare_undiscounted_returns():
    from teacher_student_env.run import RunSpec, build_run

    for name in VALUE_TEACHERS:
        run = build_run(RunSpec(env="toy", teacher=name, total_steps=10))
        assert run.teacher.check_units() == UNDISCOUNTED, name
        _episodes(run, 30)
        if name in ("robust-plr", "accel", "plr"):
            assert run.teacher.score == "learning_progress" and run.teacher.score_source == "returns"


def test_point_mass_with_ppo_compares_discounted_returns_values_and_delta():
    pytest.importorskip("torch")
    from teacher_student_env.run import RunSpec, build_run

    small = {"return_gamma": 0.95, "n_steps": 64, "batch_size": 32, "hidden_sizes": [8]}
    for name in VALUE_TEACHERS:
        run = build_run(RunSpec(env="point-mass-gate", teacher=name, student="ppo", total_steps=10, test_set=None,
                                student_params=small))
        assert run.student.return_unit == run.student.value_unit == discounted(0.95)
        assert run.teacher.check_units() == discounted(0.95), name
        _episodes(run, 3)
        if name in ("robust-plr", "accel", "plr"):
            assert run.teacher.score_source == "episode_values"
    # a PPO student handing undiscounted returns to a teacher with the discounted delta: refused
    with pytest.raises(ValueError, match=r"undiscounted.*discounted\(gamma=0.95\)"):
        build_run(RunSpec(env="point-mass-gate", teacher="currot", student="ppo", total_steps=10, test_set=None,
                          student_params={k: v for k, v in small.items() if k != "return_gamma"}))


@pytest.mark.parametrize("student", ["sac", "ppo"])
def test_walkers_teachers_compare_one_unit(student):
    pytest.importorskip("torch")
    pytest.importorskip("Box2D")
    from teacher_student_env.run import RunSpec, build_run

    params = ({"hidden_sizes": [8], "buffer_size": 200, "random_steps": 10, "update_after": 10,
               "batch_size": 8} if student == "sac" else {"n_steps": 64, "batch_size": 32,
                                                           "hidden_sizes": [8]})
    gamma = 0.99 if student == "sac" else 0.95
    for name in ("spdl", "currot", "robust-plr", "accel"):
        run = build_run(RunSpec(env="stump-tracks", teacher=name, student=student, total_steps=10,
                                student_params=params))
        assert run.student.return_unit == UNDISCOUNTED
        assert run.student.value_unit == discounted(gamma)
        if name in ("spdl", "currot"):  # the observed returns against delta = 230
            assert run.teacher.check_units() == UNDISCOUNTED, name
        else:  # GAE over the student's own rewards and values
            assert run.teacher.check_units() == discounted(gamma), name
    # one PLR episode is scored from the per-step values of that episode
    run = build_run(RunSpec(env="stump-tracks", teacher="robust-plr", student=student, total_steps=10,
                            student_params=params))
    task = run.teacher.sample_task()
    r = run.student.run_episode(task, learn=False)
    ep = run.student.last_episode_values()
    assert ep.gamma == gamma and ep.rewards.shape == ep.values.shape
    assert ep.rewards.sum() == pytest.approx(r)
    np.testing.assert_allclose(ep.task, task)
    run.teacher.update(task, r)
    assert run.teacher.score_source == "episode_values"
    # SPDL told to use the critic's discounted values against the undiscounted 230: refused
    with pytest.raises(ValueError, match=r"discounted\(gamma=0\.\d+\).*undiscounted"):
        build_run(RunSpec(env="stump-tracks", teacher="spdl", student=student, total_steps=10,
                          student_params=params, teacher_params={"use_value_fn": True}))
