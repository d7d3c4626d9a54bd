"""Shared bits of the three-views tests: a small seeded teacher and a fixed student policy."""

from __future__ import annotations

import numpy as np

from teacher_student_env.envs.point_mass import PointMassReachEnv
from teacher_student_env.teacher import Teacher

PM_ID = "teacher_student_env/PointMassReach-v0"


class UniformTeacher(Teacher):
    """Uniform tasks; remembers every update it gets (to check what the loop fed it)."""

    name = "uniform-test"

    def __init__(self, task_space, *, seed=None):
        super().__init__(task_space, seed=seed)
        self.seen: list[tuple[list[float], float]] = []

    def _sample(self):
        return self.rng.uniform(self.task_space.low, self.task_space.high)

    def _update(self, task, episodic_return):
        self.seen.append((task.tolist(), float(episodic_return)))


def controller(obs):
    """A fixed, non-learning policy that masters the easy point-mass tasks."""
    obs = np.asarray(obs, dtype=np.float64)
    return np.clip(3.0 * obs[:2] - 1.5 * obs[2:4] * (1 - 0.2 * obs[4]), -1, 1).astype(np.float32)


def short_point_mass(render_mode=None, steps=8):
    """A point-mass env with short episodes, to keep the tests fast."""
    return PointMassReachEnv(render_mode=render_mode, max_episode_steps=steps)


def play_aec(env, teacher_act, student_act, seed=None):
    """Drive an AEC env to the end; returns the list of (agent, obs, reward, term, trunc, info)."""
    env.reset(seed=seed)
    trace = []
    for agent in env.agent_iter():
        obs, reward, term, trunc, info = env.last()
        trace.append((agent, obs, reward, term, trunc, info))
        if term or trunc:
            action = None
        elif agent == "teacher":
            action = teacher_act(obs, info)
        else:
            action = student_act(obs)
        env.step(action)
    return trace
