"""Plug another torchrl agent into the teacher-student loop: a TD3 student.

``TorchRLStudent`` takes any torchrl policy, loss module, optimiser and replay buffer; this
example builds TD3 (Fujimoto et al., 2018) from torchrl's ``TD3Loss`` and trains it on a
curriculum of PointMassReach tasks chosen by ALP-GMM::

    python docs/examples/td3_student.py

Conventions the student relies on (see ``docs/students.md``): the policy reads
``"observation"`` and writes ``"action"`` in ``[-1, 1]^m`` (the student rescales to the env's
bounds); it explores under ``ExplorationType.RANDOM`` and acts deterministically under
``ExplorationType.DETERMINISTIC``; the loss module's ``"loss_*"`` outputs are summed and
minimised once per gradient step (this example therefore updates the actor at every step,
without TD3's delayed policy updates).
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded, LazyTensorStorage, ReplayBuffer
from torchrl.modules import MLP, AdditiveGaussianModule, ValueOperator
from torchrl.objectives import SoftUpdate, TD3Loss

from teacher_student_env.students import TorchRLStudent, make_env


class QNet(nn.Module):
    """Q(s, a) on the concatenated observation and action."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.mlp = MLP(in_features=obs_dim + act_dim, out_features=1, num_cells=list(hidden))

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.mlp(torch.cat([observation, action], dim=-1))


def make_td3_student(
    env,
    *,
    seed: int = 0,
    hidden_sizes: tuple[int, ...] = (256, 256),
    lr: float = 1e-3,
    gamma: float = 0.99,
    tau: float = 0.005,
    exploration_sigma: float = 0.1,
    buffer_size: int = 1_000_000,
    **schedule,
) -> TorchRLStudent:
    """A TD3 ``TorchRLStudent`` on ``env`` (id, callable or env); ``schedule`` goes to
    ``TorchRLStudent`` (batch_size, random_steps, update_after, update_every, ...)."""
    env = make_env(env)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    spec = Bounded(-1.0, 1.0, (act_dim,))
    with torch.random.fork_rng():  # seed the initialisation without touching global state
        torch.manual_seed(seed)
        actor_net = nn.Sequential(
            MLP(in_features=obs_dim, out_features=act_dim, num_cells=list(hidden_sizes)),
            nn.Tanh(),
        )
        q_net = QNet(obs_dim, act_dim, hidden_sizes)
    actor = TensorDictModule(actor_net, in_keys=["observation"], out_keys=["action"])
    # Exploration: Gaussian noise under ExplorationType.RANDOM, none when deterministic.
    policy = TensorDictSequential(
        actor, AdditiveGaussianModule(spec=spec, sigma_init=exploration_sigma,
                                      sigma_end=exploration_sigma, annealing_num_steps=1)
    )
    qvalue = ValueOperator(q_net, in_keys=["observation", "action"])
    with torch.random.fork_rng():  # TD3Loss initialises its second Q network afresh
        torch.manual_seed(seed + 1)
        loss = TD3Loss(actor, qvalue, action_spec=spec, num_qvalue_nets=2, loss_function="l2")
    loss.make_value_estimator(gamma=gamma)
    return TorchRLStudent(
        env,
        policy=policy,
        loss_module=loss,
        optimizer=torch.optim.Adam([p for p in loss.parameters() if p.requires_grad], lr=lr),
        replay_buffer=ReplayBuffer(storage=LazyTensorStorage(buffer_size)),
        target_updater=SoftUpdate(loss, tau=tau),
        seed=seed,
        **schedule,
    )


if __name__ == "__main__":
    import baselines
    from teacher_student_env.evaluation import TestSet, evaluate

    student = make_td3_student(
        "teacher_student_env/PointMassReach-v0", seed=0, hidden_sizes=(64, 64),
        batch_size=128, random_steps=500, update_after=256, update_every=1,
    )
    teacher = baselines.make("alp-gmm", student.task_space, seed=0)
    test_set = TestSet.uniform(student.task_space, n=20, seed=0)
    print("before:", evaluate(student, test_set, threshold=50.0).mean_return)
    while student.total_steps < 3000:
        task = teacher.sample_task()
        teacher.update(task, student.run_episode(task))
    ev = evaluate(student, test_set, threshold=50.0)
    print(f"after: mean return {ev.mean_return:.1f}, {ev.percent_mastered:.0f}% mastered")
