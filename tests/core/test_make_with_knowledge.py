"""``baselines.make(name, knowledge=env_or_student)``: one call builds a teacher with an env's
declared knowledge, exactly as the run builder does."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import baselines
import teacher_student_env  # noqa: F401 (registers the env ids)
from teacher_student_env import make_task_space
from teacher_student_env.envs.point_mass_gate import PointMassGateEnv
from teacher_student_env.run import RunSpec, build_run
from teacher_student_env.serialization import to_json
from teacher_student_env.toy import ToyStudent


def test_make_with_a_toy_student_matches_the_run_builder():
    spec = RunSpec(env="toy", teacher="spdl", total_steps=10, seed=3)
    run = build_run(spec)
    student = ToyStudent(seed=0)
    teacher = baselines.make("spdl", knowledge=student, seed=run.teacher.seed)
    assert to_json(teacher.get_params()) == to_json(run.teacher.get_params())
    assert teacher.success_threshold == 0.765
    np.testing.assert_array_equal(teacher.sample_tasks(5), run.teacher.sample_tasks(5))


@pytest.mark.parametrize("knowledge", ["instance", "wrapped", "class"])
def test_make_reads_an_envs_declaration_through_wrappers(knowledge):
    env = gym.make("teacher_student_env/PointMassGate-v0")
    space = env.unwrapped.task_space
    source = {"instance": env.unwrapped, "wrapped": env, "class": PointMassGateEnv}[knowledge]
    declared = PointMassGateEnv.teacher_defaults(space)
    task_space = space if knowledge == "class" else None  # a class has no task space of its own
    t = baselines.make("adr", task_space, knowledge=source)
    assert t.success_threshold == declared["*"]["success_threshold"]
    # the user's hyperparameters win over the declaration
    t = baselines.make("adr", task_space, knowledge=source, success_threshold=1.5)
    assert t.success_threshold == 1.5
    env.close()


def test_make_without_knowledge_is_unchanged_and_errors_say_what_is_missing():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    assert baselines.make("random", space, seed=4).sample_task().shape == (2,)
    with pytest.raises(ValueError, match="success_threshold"):
        baselines.make("spdl", space)  # no knowledge: the teacher names what it needs
    with pytest.raises(TypeError, match="task_space"):
        baselines.make("random")
    with pytest.raises(TypeError, match="task_space"):
        baselines.make("random", knowledge=PointMassGateEnv)
    with pytest.raises(TypeError, match="knowledge must be"):
        baselines.make("random", space, knowledge={"*": 3})


def test_a_dict_of_declared_knowledge_is_accepted():
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    t = baselines.make("oracle", space, knowledge={"oracle": {"success_threshold": 0.25}, "*": {"return_bounds": [0, 2]}})
    assert t.success_threshold == 0.25 and t.return_bounds == (0.0, 2.0)
