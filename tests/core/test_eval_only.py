"""Evaluation-only tasks (``Teacher.last_task_eval_only``, Robust PLR): every view and the
training driver honour the flag; the student never learns on such a task."""

from __future__ import annotations

import json

import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from baselines import RobustPLR
from teacher_student_env import make_task_space
from teacher_student_env.envs.curriculum import CurriculumVectorEnv, CurriculumWrapper
from teacher_student_env.envs.point_mass import PointMassReachEnv
from teacher_student_env.envs.teacher_agent import TeacherPolicy
from teacher_student_env.envs.teacher_env import TeacherEnv
from teacher_student_env.envs.teacher_student import TeacherStudentEnv
from teacher_student_env.run import Run, train
from teacher_student_env.toy import ToyStudent


class LoggingPLR(RobustPLR):
    """Robust PLR that logs every proposed task with its flag; a replayed task is shifted by a
    tiny unique offset so that each proposal is a distinct task (the views are under test
    here, not the scores)."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.log: list[tuple[tuple[float, ...], bool]] = []

    def _sample(self):
        task = super()._sample()
        if not self._last_eval_only:
            task = task + 1e-9 * (len(self.log) + 1)
        task = np.clip(task, self.task_space.low, self.task_space.high)
        self.log.append((tuple(task), self._last_eval_only))
        return task


def plr(space, seed=0):
    t = LoggingPLR(space, seed=seed, buffer_size=6)
    t.set_value_fn(lambda tasks: np.zeros(len(tasks)), unit="undiscounted")
    return t


def flag_of(teacher, task):
    """The flag of the logged proposal nearest to ``task`` (the AEC env's task went through
    the normalised action and back: equal up to rounding, far below the offsets)."""
    tasks = np.array([t for t, _ in teacher.log])
    i = int(np.argmin(np.abs(tasks - np.asarray(task, dtype=np.float64)).max(axis=1)))
    assert np.abs(tasks[i] - task).max() < 1e-11
    return teacher.log[i][1]


def test_curriculum_wrapper_reports_eval_only_in_every_info():
    env = PointMassReachEnv(max_episode_steps=5)
    teacher = plr(env.task_space)
    w = CurriculumWrapper(env, teacher)
    n_eval = 0
    for ep in range(30):
        _, info = w.reset(seed=ep)
        flag = info["eval_only"]
        assert flag == flag_of(teacher, w.task)
        n_eval += flag
        done = False
        while not done:
            _, _, term, trunc, info = w.step(w.action_space.sample())
            assert info["eval_only"] == flag
            done = term or trunc
    assert 0 < n_eval < 30 and teacher.n_updates == 30
    _, info = w.reset(options={"task": w.task, "eval_only": True})
    assert info["eval_only"]


def test_vector_adapter_hands_the_flag_over():
    for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        teacher = plr(PointMassReachEnv().task_space)
        fns = [lambda k=k: CurriculumWrapper(PointMassReachEnv(max_episode_steps=k)) for k in (3, 4)]
        vec = CurriculumVectorEnv(SyncVectorEnv(fns, autoreset_mode=mode), teacher)
        vec.reset(seed=0)
        ends = 0
        for _ in range(60):
            _, _, term, trunc, infos = vec.step(vec.action_space.sample())
            src = infos.get("final_info", {}) if mode == AutoresetMode.SAME_STEP else infos
            for i in np.flatnonzero(np.logical_or(term, trunc)):
                assert src["eval_only"][i] == flag_of(teacher, src["curriculum_task"][i])
                ends += 1
        assert ends > 20 and any(f for _, f in teacher.log) and not all(f for _, f in teacher.log)


def test_teacher_env_and_aec_env_play_eval_only_tasks_without_learning():
    student = ToyStudent(2, 10, seed=0)
    env = TeacherEnv(student, max_episodes=200)
    teacher = plr(student.task_space)
    policy = TeacherPolicy(teacher, env=env)
    obs, info = env.reset(seed=0)
    n_eval = 0
    for _ in range(200):
        before = student.n_episodes
        obs, _, _, trunc, info = env.step(policy(obs, info))
        assert info["eval_only"] == policy.last_task_eval_only
        assert student.n_episodes == before + (0 if info["eval_only"] else 1)
        n_eval += info["eval_only"]
        if trunc:
            break
    assert 0 < n_eval < 200

    aec = TeacherStudentEnv(lambda: PointMassReachEnv(max_episode_steps=3), max_episodes=20)
    teacher = plr(aec.task_space)
    policy = TeacherPolicy(teacher, env=aec)
    aec.reset(seed=0)
    seen = []
    for agent in aec.agent_iter():
        obs, _, term, trunc, info = aec.last()
        if term or trunc:
            aec.step(None)
        elif agent == "teacher":
            aec.step(policy(obs, info))
        else:
            if info["new_episode"]:
                seen.append(info["eval_only"] == flag_of(teacher, info["task"]))
            aec.step(aec.action_space(agent).sample())
    assert len(seen) == 20 and all(seen)


def test_driver_trains_the_student_only_on_replayed_tasks(tmp_path):
    student = ToyStudent(2, 10, seed=0)
    teacher = plr(student.task_space)
    train(Run.from_objects(teacher, student, total_steps=300), tmp_path / "run", progress=False)
    lines = [json.loads(x) for x in (tmp_path / "run" / "episodes.jsonl").read_text().splitlines()]
    flags = [rec["eval_only"] for rec in lines]
    assert len(flags) == 300 and 0 < sum(flags) < 300
    assert student.n_episodes == 300 - sum(flags)  # the toy learnt only on replayed tasks
    assert all(flag_of(teacher, rec["task"]) == rec["eval_only"] for rec in lines)


def test_ordinary_teachers_never_mark_tasks():
    import baselines

    t = baselines.make("alp-gmm", make_task_space([0, 0], [1, 1]), seed=0)
    t.sample_task()
    assert t.last_task_eval_only is False
    assert t.sample_task_with_info()[1] == {"eval_only": False}
    t.sample_tasks(3)
    assert t.last_tasks_eval_only.tolist() == [False] * 3



def test_sac_student_plays_an_eval_only_episode_without_learning():
    import pytest

    pytest.importorskip("torchrl")
    from teacher_student_env.students import SACStudent

    s = SACStudent("teacher_student_env/PointMassReach-v0", seed=0, hidden_sizes=(16, 16),
                   batch_size=16, random_steps=20, update_after=16, update_every=5)
    task = (s.task_space.low + s.task_space.high) / 2
    s.run_episode(task)  # some learning first
    stored, steps, updates, eps = s.n_stored(), s.total_steps, s.n_updates, s.n_episodes
    s.run_episode(task, learn=False)
    assert s.last_episode_length >= 1
    assert (s.n_stored(), s.total_steps, s.n_updates, s.n_episodes) == (stored, steps, updates, eps)


def test_a_run_whose_student_never_trains_says_so(tmp_path):
    # SFL with its JaxNav defaults probes 50,000 evaluation-only episodes before training: on
    # a budget smaller than that the student never learns, and the driver must say so.
    import warnings

    import pytest

    from baselines import SFL

    student = ToyStudent(2, 10, seed=0)
    teacher = SFL(student.task_space, seed=0, success_threshold=0.5)
    with pytest.warns(RuntimeWarning, match="never trained"):
        train(Run.from_objects(teacher, student, total_steps=200), tmp_path / "sfl",
              progress=False)
    assert student.n_episodes == 0
    # a teacher that trains says nothing
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        train(Run.from_objects(plr(student.task_space), ToyStudent(2, 10, seed=0),
                               total_steps=200), tmp_path / "plr", progress=False)


def test_the_point_mass_declares_an_sfl_probing_that_fits_its_budget():
    from teacher_student_env.envs.point_mass_gate import PointMassGateEnv

    env = PointMassGateEnv()
    sfl = PointMassGateEnv.teacher_defaults(env.task_space)["sfl"]
    round_episodes = sfl["n_candidates"] * sfl["n_rollouts"] + sfl["update_interval"]
    # about 9,000 episodes in a run of 819,200 steps (at most 100 steps each): several rounds
    assert 5 * round_episodes < 819_200 // 100
    assert sfl["update_interval"] >= sfl["n_candidates"] * sfl["n_rollouts"]


def test_sfl_built_for_the_toy_trains_within_a_toy_budget(tmp_path):
    # the toy declares SFL's probing scaled to its budgets: a 2,000-episode run trains
    from teacher_student_env.run import RunSpec, build_run

    run = build_run(RunSpec(env="toy", teacher="sfl", student="toy", seed=0, total_steps=2000,
                            eval_every=1000))
    assert run.teacher.n_candidates * run.teacher.n_rollouts < 2000
    train(run, tmp_path / "run", progress=False)
    assert 0 < run.student.n_episodes < 2000
