"""torchrl over the library: the three views under torchrl's wrappers (specs check out and
rollouts run), and through the AEC env StudentEpisodeEnds gives value estimators the student's
episode boundaries (a PPO student trained a few iterations; GAE checked per episode)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="torchrl extra not installed")
pytest.importorskip("torchrl", reason="torchrl extra not installed")

from _views_helpers import UniformTeacher, short_point_mass
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import GymWrapper, PettingZooWrapper, TransformedEnv
from torchrl.envs.utils import check_env_specs
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from teacher_student_env import (
    CurriculumWrapper,
    TeacherEnv,
    TeacherStudentEnv,
    VectorToyTeacherEnv,
)
from teacher_student_env.envs.point_mass import PointMassReachEnv
from teacher_student_env.integrations.torchrl import StudentEpisodeEnds
from teacher_student_env.toy import ToyStudent

warnings.filterwarnings("ignore", message=".*Box observation space.*")
torch.set_num_threads(1)
S = "student"


class _NearGoalsTerminate(PointMassReachEnv):
    """PointMassReach whose near goals (distance < 2.5) terminate after 3 steps; the others
    are truncated at 8 steps: both kinds of student episode end."""

    def __init__(self, render_mode=None):
        super().__init__(render_mode, max_episode_steps=8)

    def step(self, action):
        obs, r, term, trunc, info = super().step(action)
        if self._t >= 3 and self._d0 < 2.5:
            term, trunc = True, False
        return obs, r, term, trunc, info


def _env(seed=0):
    return PettingZooWrapper(TeacherStudentEnv(_NearGoalsTerminate, max_episodes=10_000,
                                               seed=seed),
                             use_mask=True, categorical_actions=False)


def _modules(env):
    torch.manual_seed(0)
    teacher = TensorDictModule(  # a uniform random teacher
        lambda obs: torch.rand(*obs.shape[:-1], 2) * 2 - 1,
        in_keys=[("teacher", "observation")], out_keys=[("teacher", "action")])
    net = nn.Sequential(MLP(in_features=6, out_features=4, num_cells=[32]), NormalParamExtractor())
    actor = ProbabilisticActor(
        TensorDictModule(net, in_keys=[(S, "observation")], out_keys=[(S, "loc"), (S, "scale")]),
        in_keys=[(S, "loc"), (S, "scale")], out_keys=[(S, "action")],
        spec=env.full_action_spec[S, "action"], distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0}, return_log_prob=True,
        log_prob_key=(S, "action_log_prob"))
    critic = ValueOperator(MLP(in_features=6, out_features=1, num_cells=[32]),
                           in_keys=[(S, "observation")], out_keys=[(S, "state_value")])
    return TensorDictSequential(teacher, actor), actor, critic


def _ppo(actor, critic):
    loss = ClipPPOLoss(actor, critic, entropy_coeff=0.0)
    loss.set_keys(reward=(S, "reward"), action=(S, "action"), done=(S, "done"),
                  terminated=(S, "terminated"), advantage=(S, "advantage"),
                  value_target=(S, "value_target"), value=(S, "state_value"),
                  sample_log_prob=(S, "action_log_prob"))
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.9, lmbda=0.8)
    return loss


def _episodes(batch):
    """Student steps of the batch split into episodes: lists of time indices."""
    acted = batch[S, "mask"].reshape(-1).tolist()
    ended = (batch[S, "mask"] & ~batch["next", S, "mask"]).reshape(-1).tolist()
    episodes, current = [], []
    for t, (a, e) in enumerate(zip(acted, ended)):
        if a:
            current.append(t)
        if e:
            episodes.append(current)
            current = []
    return episodes + ([current] if current else [])


def test_ppo_student_through_the_aec_env_gae_stays_inside_student_episodes():
    env = _env()
    policy, actor, critic = _modules(env)
    loss = _ppo(actor, critic)
    gae = loss.value_estimator
    optim = torch.optim.Adam(loss.parameters(), lr=1e-3)
    collector = Collector(env, policy, frames_per_batch=96, total_frames=96 * 3,
                          postproc=StudentEpisodeEnds())
    n_iterations = 0
    for batch in collector:  # a few PPO iterations on the student's own steps
        with torch.no_grad():
            gae(batch)
        steps = batch[batch[S, "mask"].reshape(-1)]
        for _ in range(2):
            losses = loss(steps)
            total = losses["loss_objective"] + losses["loss_critic"]
            optim.zero_grad()
            total.backward()
            optim.step()
        n_iterations += 1
    collector.shutdown()
    assert n_iterations == 3
    assert all(torch.isfinite(p).all() for p in actor.parameters())

    # The last batch again, with the trained networks: the advantages GAE computes over the
    # whole batch equal those it computes on each student episode alone.
    raw = batch.exclude((S, "advantage"), (S, "value_target"))  # the env's own flags back:
    env_done = raw["next", "done"].reshape(raw["next", S, "done"].shape)  # the budget only
    assert not env_done.any()
    for key in ("done", "terminated", "truncated"):
        raw.set(("next", S, key), env_done.clone())
    marked = StudentEpisodeEnds()(raw.clone())
    with torch.no_grad():
        gae(marked)
        gae(raw)
    episodes = _episodes(marked)
    assert len(episodes) >= 8
    kinds = set()
    for ep in episodes:
        last = ep[-1]
        term = bool(marked["next", S, "terminated"][last].item())
        trunc = bool(marked["next", S, "truncated"][last].item())
        complete = bool(marked["next", S, "done"][last].item())
        if complete:  # exactly one of terminated / truncated, from the env's own flags
            assert term != trunc
            assert term == bool(marked["next", S, "info", "episode_terminated"][last].item())
            kinds.add("terminated" if term else "truncated")
        alone = marked[ep].exclude((S, "advantage"), (S, "value_target"))
        with torch.no_grad():
            gae(alone)
        torch.testing.assert_close(marked[S, "advantage"][ep], alone[S, "advantage"])
    assert kinds == {"terminated", "truncated"}
    # without the marks GAE runs across episodes: different advantages
    student = marked[S, "mask"].reshape(-1)
    assert not torch.allclose(raw[S, "advantage"][student], marked[S, "advantage"][student])


def test_marks_on_a_rollout_match_the_env_episode_ends():
    env = _env(seed=1)
    td = env.rollout(60, break_when_any_done=False)
    out = StudentEpisodeEnds()(td.clone())
    ends = out["next", S, "done"].reshape(-1)
    # a student episode lasts 3 (terminated) or 8 (truncated) steps, then the teacher's turn
    end_steps = torch.nonzero(ends).reshape(-1).tolist()
    assert len(end_steps) >= 6
    for t in end_steps:
        assert bool(td[S, "mask"][t]) and not bool(td["next", S, "mask"][t])
        assert bool(td["next", "teacher", "mask"][t])
        length = 3 if bool(out["next", S, "terminated"][t]) else 8
        assert td[S, "mask"][t - length + 1: t + 1].all()
    assert not out["next", "done"].any()  # the env itself never ended: no resets happened
    # the wrapped env still passes torchrl's spec checks, and the transform refuses the env
    check_env_specs(env, seed=0)
    with pytest.raises(TypeError, match="postproc"):
        TransformedEnv(env, StudentEpisodeEnds())
    with pytest.raises(KeyError, match="StudentEpisodeEnds needs"):
        StudentEpisodeEnds()(TensorDict({}, batch_size=[3]))


# ---------------------------------------------------------------- the views under torchrl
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
