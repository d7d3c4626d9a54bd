"""A TD3 student (Fujimoto et al., 2018) from torchrl's ``TD3Loss``, as an importable factory.

``make_td3_student(env, *, seed, ...)`` returns a :class:`~teacher_student_env.students.
TorchRLStudent`; it is the factory form every entry point takes::

    tse train --env point-mass --student teacher_student_env.students.td3:make_td3_student \
        --student-param hidden_sizes=[64,64] --student-param batch_size=128 \
        --steps 3000 --out runs/td3          # about 2 CPU minutes
    # experiment files: "student": {"factory": "teacher_student_env.students.td3:make_td3_student",
    #                               "kwargs": {"hidden_sizes": [64, 64]}}

Conventions the student relies on (see ``docs/students.md``): the policy reads
``"observation"`` and writes ``"action"`` in ``[-1, 1]^m`` (the student rescales to the env's
bounds); it explores under ``ExplorationType.RANDOM`` and acts deterministically under
``ExplorationType.DETERMINISTIC``; the loss module's ``"loss_*"`` outputs are summed and
minimised once per gradient step (so the actor is updated at every step, without TD3's
delayed policy updates). Needs the ``torchrl`` extra.
"""

from __future__ import annotations

__all__ = ["make_td3_student"]

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded, LazyTensorStorage, ReplayBuffer
from torchrl.modules import MLP, AdditiveGaussianModule, ValueOperator
from torchrl.objectives import SoftUpdate, TD3Loss

from .torchrl_student import TorchRLStudent, make_env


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
