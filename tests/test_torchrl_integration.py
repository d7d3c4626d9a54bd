"""The three views under torchrl's wrappers: specs check out and rollouts run."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="torchrl extra not installed")
pytest.importorskip("torchrl", reason="torchrl extra not installed")

from _views_helpers import UniformTeacher, short_point_mass
from torchrl.envs import GymWrapper, PettingZooWrapper
from torchrl.envs.utils import check_env_specs

from teacher_student_env import (
    CurriculumWrapper,
    TeacherEnv,
    TeacherStudentEnv,
    VectorToyTeacherEnv,
)
from teacher_student_env.toy import ToyStudent

warnings.filterwarnings("ignore", message=".*Box observation space.*")
torch.set_num_threads(1)


def test_pettingzoo_wrapper_over_teacher_student_env():
    env = PettingZooWrapper(
        TeacherStudentEnv(short_point_mass, max_episodes=3, seed=0), use_mask=True,
        categorical_actions=False,
    )
    assert set(env.group_map) == {"teacher", "student"}
    check_env_specs(env, seed=0)
    td = env.rollout(40, break_when_any_done=False)
    assert td.batch_size[0] == 40
    # the teacher acts once per student episode (8 steps): its mask is set on those turns
    teacher_turns = td["teacher", "mask"].reshape(40).sum().item()
    assert 3 <= teacher_turns <= 6


def test_gym_wrapper_over_teacher_env():
    env = GymWrapper(TeacherEnv(ToyStudent(seed=0), max_episodes=20))
    check_env_specs(env, seed=0)
    td = env.rollout(50, break_when_any_done=False)
    assert td.batch_size[0] == 50
    assert td["next", "truncated"].sum().item() == 2  # budget of 20 episodes: steps 20 and 40


def test_gym_wrapper_over_curriculum_wrapper():
    base = short_point_mass()
    teacher = UniformTeacher(base.task_space, seed=0)
    env = GymWrapper(CurriculumWrapper(base, teacher))
    check_env_specs(env, seed=0)
    n_before = teacher.n_updates
    env.rollout(24, break_when_any_done=False)
    assert teacher.n_updates - n_before == 3


def test_gym_wrapper_over_vector_toy_teacher_env():
    env = GymWrapper(VectorToyTeacherEnv(4, max_episodes=(3, 5), seed=0))
    assert env.batch_size == torch.Size([4])
    check_env_specs(env, seed=0)
    td = env.rollout(12, break_when_any_done=False)
    assert td.batch_size == torch.Size([4, 12])
    assert td["next", "truncated"].any()
    assert np.isfinite(td["next", "reward"].numpy()).all()
