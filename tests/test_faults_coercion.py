"""Issue 28 (items 6, 7, 8): nothing that user code hands the library is coerced.

* item 6: a student's return or an env's reward of ``"1.5"``, ``True`` or ``np.bool_`` is a
  TypeError naming its source, in ``run.train``, ``TeacherEnv``, ``evaluate()``,
  ``CurriculumWrapper`` and the AEC env; task bounds as strings are refused by ``RunSpec`` and
  ``tse train --task-bounds``;
* item 7: a teacher's ``_sample``/``_sample_many`` result that is NaN, of the wrong shape or
  out of bounds raises, naming the teacher class (no clip, broadcast or reshape);
* item 8: ``TeacherStudentEnv.reset(options=...)`` (and ``TeacherEnv.reset``) refuse keys
  instead of ignoring them.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from _run_helpers import SPACE, MeanTeacher, ScriptedStudent
from _views_helpers import UniformTeacher, short_point_mass

from teacher_student_env import CurriculumWrapper, TeacherEnv, TeacherStudentEnv
from teacher_student_env.evaluation import TestSet, evaluate
from teacher_student_env.spaces import normalise_task
from teacher_student_env.teacher import Teacher

BAD_NUMBERS = [("1.5", TypeError), (True, TypeError), (np.bool_(True), TypeError),
               (None, TypeError), (np.array([1.5]), TypeError)]


# ---------------------------------------------------------------------- the checks helpers
def test_check_real_refuses_what_float_would_coerce():
    from teacher_student_env.checks import check_real, check_reals

    assert check_real("r", 1) == 1.0 and check_real("r", np.float32(0.5)) == 0.5
    assert check_real("r", np.array(2.5)) == 2.5 and check_real("r", np.int64(3)) == 3.0
    for bad, err in BAD_NUMBERS + [(float("nan"), ValueError), (-np.inf, ValueError)]:
        with pytest.raises(err, match="^the source"):
            check_real("the source", bad)
    assert check_real("r", float("inf"), finite=False) == float("inf")

    class Scalar:  # another library's 0-d array (a torch scalar tensor, say)
        def __init__(self, v):
            self.v = v

        def __array__(self, dtype=None, copy=None):
            return np.asarray(self.v, dtype=dtype)

    assert check_real("r", Scalar(1.5)) == 1.5
    for bad in (Scalar(True), Scalar([1.5]), Scalar("1.5")):
        with pytest.raises(TypeError, match="^r must be a number"):
            check_real("r", bad)
    np.testing.assert_array_equal(check_reals("rs", [1, 2.5], 2), [1.0, 2.5])
    for bad, err in ((["1.5", "2"], TypeError), ([True, False], TypeError),
                     (np.array([True, False]), TypeError), ([1.0, [2.0]], TypeError),
                     ([1.0], ValueError), ([[1.0, 2.0]], ValueError), ([1.0, np.nan], ValueError)):
        with pytest.raises(err, match="^rs"):
            check_reals("rs", bad, 2)


# ---------------------------------------------------------------------- item 6: students
class BadStudent(ScriptedStudent):
    """A scripted student whose run_episode and evaluate return ``self.bad``."""

    def __init__(self, bad, **kw):
        super().__init__(**kw)
        self.bad = bad

    def run_episode(self, task):
        super().run_episode(task)
        return self.bad

    def evaluate(self, tasks):
        return [self.bad] * len(tasks)


@pytest.mark.parametrize("bad,err", BAD_NUMBERS)
def test_train_refuses_a_student_return_that_is_not_a_number(tmp_path, bad, err):
    from teacher_student_env.run import Run, train

    teacher = MeanTeacher(SPACE, seed=0)
    run = Run.from_objects(teacher, BadStudent(bad), total_steps=50)
    with pytest.raises(err, match=r"BadStudent\.run_episode's return"):
        train(run, tmp_path / "run", progress=False)
    assert teacher.n_updates == 0  # the teacher never saw it


@pytest.mark.parametrize("bad,err", BAD_NUMBERS)
def test_teacher_env_refuses_a_student_return_that_is_not_a_number(bad, err):
    env = TeacherEnv(BadStudent(bad), max_episodes=5, seed=0)
    env.reset()
    with pytest.raises(err, match=r"BadStudent\.run_episode's return"):
        env.step(np.zeros(2, dtype=np.float32))
    env.mark_eval_only()
    with pytest.raises((err, ValueError), match=r"BadStudent\.evaluate's returns"):  # [[1.5]]: shape
        env.step(np.zeros(2, dtype=np.float32))


def test_teacher_env_competence_probe_refuses_strings():
    env = TeacherEnv(BadStudent("1.5"), max_episodes=5, seed=0, teacher_reward="competence",
                     probe_tasks=3, probe_every=1)
    with pytest.raises(TypeError, match=r"BadStudent\.evaluate's returns"):
        env.reset()
        env.step(np.zeros(2, dtype=np.float32))


@pytest.mark.parametrize("bad", ["1.5", True, np.bool_(False)])
def test_evaluate_refuses_returns_that_are_not_numbers(bad):
    test_set = TestSet.uniform(SPACE, 4, seed=0)
    with pytest.raises(TypeError, match=r"BadStudent\.evaluate's returns"):
        evaluate(BadStudent(bad), test_set)
    with pytest.raises(TypeError, match="threshold"):
        evaluate(ScriptedStudent(), test_set, threshold="1.5")
    with pytest.raises(TypeError, match="threshold"):
        evaluate(ScriptedStudent(), test_set, threshold=True)


def test_evaluate_refuses_success_flags_that_are_not_bools():
    class Episodes(ScriptedStudent):
        def evaluate_episodes(self, tasks, gamma):
            n = len(tasks)
            return {"returns": np.ones(n), "discounted_returns": np.ones(n),
                    "success": ["False"] * n}  # np.asarray(..., bool) made these True

    with pytest.raises(TypeError, match="success"):
        evaluate(Episodes(), TestSet.uniform(SPACE, 3, seed=0), gamma=0.9)


# ---------------------------------------------------------------------- item 6: env rewards
class BadReward(gym.Wrapper):
    def __init__(self, env, bad):
        super().__init__(env)
        self.bad = bad
        self.task_space = env.unwrapped.task_space

    def step(self, action):
        obs, _, term, trunc, info = self.env.step(action)
        return obs, self.bad, term, trunc, info


@pytest.mark.parametrize("bad,err", BAD_NUMBERS + [(float("nan"), ValueError)])
def test_curriculum_wrapper_refuses_an_env_reward_that_is_not_a_number(bad, err):
    env = short_point_mass()
    teacher = UniformTeacher(env.task_space, seed=0)
    wrapped = CurriculumWrapper(BadReward(env, bad), teacher)
    wrapped.reset(seed=0)
    with pytest.raises(err, match=r"reward of BadReward\(PointMassReachEnv\)\.step"):
        wrapped.step(np.zeros(2, dtype=np.float32))
    assert teacher.seen == []


@pytest.mark.parametrize("bad,err", BAD_NUMBERS)
def test_aec_env_refuses_an_env_reward_that_is_not_a_number(bad, err):
    env = TeacherStudentEnv(lambda: BadReward(short_point_mass(), bad), max_episodes=3)
    env.reset(seed=0)
    env.step(np.zeros(2))  # the teacher's turn
    with pytest.raises(err, match=r"reward of BadReward\(PointMassReachEnv\)\.step"):
        env.step(np.zeros(2, dtype=np.float32))


# ---------------------------------------------------------------------- item 6: task bounds
def test_run_spec_refuses_task_bounds_as_strings():
    from teacher_student_env.run.spec import RunSpec

    for bad in ([["0", "4"], ["0", "6"]], [[False, True]], "0:4"):
        with pytest.raises(TypeError, match="task_bounds"):
            RunSpec(env="point-mass", teacher="random", total_steps=100, task_bounds=bad)
    spec = RunSpec(env="point-mass", teacher="random", total_steps=100, task_bounds=[[0, 4], [0, 6]])
    assert spec.task_bounds == [[0.0, 4.0], [0.0, 6.0]]


def test_cli_task_bounds_as_json_strings_refused(tmp_path, capsys):
    from teacher_student_env.cli import main

    out = tmp_path / "run"
    assert main(["train", "--env", "point-mass", "--teacher", "random", "--steps", "100",
                 "--out", str(out), "--no-progress",
                 "--task-bounds", '[["0", "4"], ["0", "6"]]']) == 2
    assert "--task-bounds" in capsys.readouterr().err
    assert not out.exists()


# ---------------------------------------------------------------------- item 7: teachers
class Scripted(Teacher):
    """A user teacher whose ``_sample``/``_sample_many`` return ``self.out``."""

    name = "scripted"

    def __init__(self, task_space, out=None, *, seed=None):
        super().__init__(task_space, seed=seed)
        self.out = out

    def _sample(self):
        return self.out

    def _sample_many(self, n):
        return self.out


@pytest.mark.parametrize("out,err,words", [
    ([np.nan, 0.5], ValueError, "finite"),
    ([5.0, -3.0], ValueError, "outside"),       # was clipped to [1, 0]
    ([0.3], ValueError, "shape"),               # was broadcast to [0.3, 0.3]
    ([[0.3, 0.4]], ValueError, "shape"),
    (0.3, ValueError, "shape"),
    (["0.3", "0.4"], TypeError, "numbers"),
    ([True, False], TypeError, "bools"),
    (None, TypeError, "numbers"),
])
def test_sample_task_refuses_a_bad_task_naming_the_teacher(out, err, words):
    t = Scripted(SPACE, out, seed=0)
    with pytest.raises(err, match=rf"Scripted\._sample\(\)'s task.*{words}"):
        t.sample_task()


@pytest.mark.parametrize("out,err,words", [
    (np.full((2, 3), 0.5), ValueError, "shape"),  # (d, n) was reshaped into (n, d)
    (np.full((3, 1), 0.5), ValueError, "shape"),
    (np.full((4, 2), 0.5), ValueError, "shape"),  # n = 3 asked for
    (np.full((3, 2), 2.0), ValueError, "outside"),
    (np.full((3, 2), np.nan), ValueError, "finite"),
    (np.full((3, 2), "0.5"), TypeError, "strings"),
])
def test_sample_tasks_refuses_bad_tasks_naming_the_teacher(out, err, words):
    t = Scripted(SPACE, out, seed=0)
    with pytest.raises(err, match=rf"Scripted\._sample_many\(3\)'s tasks.*{words}"):
        t.sample_tasks(3)


def test_good_tasks_pass_unchanged():
    t = Scripted(SPACE, [0.25, 1.0], seed=0)
    np.testing.assert_array_equal(t.sample_task(), [0.25, 1.0])
    t.out = np.array([[0.25, 1.0], [0.0, 0.5], [1.0, 0.0]], dtype=np.float32)
    np.testing.assert_array_equal(t.sample_tasks(3), t.out.astype(np.float64))
    t.out = [1.0 + 1e-14, 0.0]  # inside the tolerance of check_task: clipped onto the bound
    assert t.sample_task().tolist() == [1.0, 0.0]


# ---------------------------------------------------------------------- item 8: reset options
def test_aec_reset_refuses_options_it_would_ignore():
    env = TeacherStudentEnv(short_point_mass, max_episodes=2, seed=0)
    env.reset(seed=0)
    env.step(normalise_task(np.array([0.5, 0.5]), env.task_space))  # into the student's turn
    before = (env.agent_selection, env.task.copy(), env.num_student_episodes)
    with pytest.raises(ValueError, match=r"takes no options.*\['task'\].*teacher agent's action"):
        env.reset(options={"task": [1.0, 1.0]})
    with pytest.raises(ValueError, match=r"\['task'\]"):
        env.reset(seed=1, options={"task": [1.0, 1.0], "foo": 1})
    with pytest.raises(TypeError, match="options must be a dict"):
        env.reset(options=[("task", 1.0)])
    after = (env.agent_selection, env.task.copy(), env.num_student_episodes)
    assert before[0] == after[0] and np.array_equal(before[1], after[1]) and before[2] == after[2]
    env.reset(seed=0, options={})  # no key: fine
    assert env.agent_selection == "teacher"
    # another key is not silently ignored: a warning names it (PettingZoo's api_test passes
    # {"options": 1} to check that reset takes options, so it is not an error)
    with pytest.warns(UserWarning, match=r"ignored: \['foo'\]"):
        env.reset(seed=0, options={"foo": 1})


def test_teacher_env_reset_refuses_options():
    env = TeacherEnv(ScriptedStudent(), max_episodes=3, seed=0)
    with pytest.raises(ValueError, match=r"TeacherEnv\.reset takes no options"):
        env.reset(options={"task": [0.5, 0.5]})
    env.reset(options={})


# ---------------------------------------------------------------------- item 6: other entry points
@pytest.mark.parametrize("call", [
    lambda: __import__("teacher_student_env").make_task_space(["0", "0"], [1, 1]),
    lambda: __import__("teacher_student_env").make_task_space([0, 0], [True, True]),
])
def test_make_task_space_refuses_strings_and_bools(call):
    with pytest.raises(TypeError, match="task space bounds"):
        call()


def test_gaussian_mixture_refuses_strings_and_bools():
    from teacher_student_env.distributions import GaussianMixture

    for kw, word in (({"means": [["0.5", "0.5"]], "stds": 0.1}, "means"),
                     ({"means": [[0.5, 0.5]], "stds": "0.1"}, "stds"),
                     ({"means": [[0.5, 0.5]], "covariances": [[[True, 0], [0, True]]]}, "covariances"),
                     ({"means": [[0.5, 0.5]], "stds": 0.1, "weights": ["1"]}, "weights")):
        with pytest.raises(TypeError, match=word):
            GaussianMixture(SPACE, **kw)


def test_point_mass_numbers_are_not_parsed():
    from teacher_student_env.envs.point_mass import PointMassReachEnv

    for kw, word in (({"max_force": "2"}, "max_force"), ({"goal_radius": True}, "goal_radius"),
                     ({"goal_angle": "0.5"}, "goal_angle")):
        with pytest.raises(TypeError, match=word):
            PointMassReachEnv(**kw)


def test_test_set_file_with_string_tasks_is_corrupt():
    data = TestSet.uniform(SPACE, 3, seed=0).to_dict()
    data["tasks"] = [["0.5", "0.5"]] * 3  # np.asarray(..., float64) parsed these
    with pytest.raises(ValueError, match="corrupt TestSet.*numbers"):
        TestSet.from_dict(data)


def test_a_bool_inside_a_list_of_numbers_is_refused():
    """``np.asarray([True, 0.5])`` is a float array: the bool would silently become 1.0."""
    from teacher_student_env.spaces import check_task

    with pytest.raises(TypeError, match="bool"):
        check_task([True, 0.5], SPACE)
    with pytest.raises(TypeError, match="bool"):
        MeanTeacher(SPACE, seed=0).update([0.5, np.bool_(False)], 1.0)
