"""SACStudent: the paper's Soft Actor-Critic student, assembled from torchrl parts.

A ``ProbabilisticActor`` with a tanh-normal head (an MLP writing ``loc`` and ``scale`` through
``NormalParamExtractor``), two Q networks (``ValueOperator`` over ``[observation, action]``),
``SACLoss`` with a fixed entropy coefficient, a uniform ``ReplayBuffer`` on a
``LazyTensorStorage``, ``SoftUpdate`` target networks and one Adam optimiser. The schedule and
the bookkeeping come from :class:`~teacher_student_env.students.torchrl_student.TorchRLStudent`.

Defaults are the paper's (Portelas et al., 2019, appendix; the original ran its gradient
steps at each episode's end, here one runs every ``update_every`` environment steps).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ..student_configs import SACConfig
from .torchrl_student import TorchRLStudent, derive_seeds, flat_box_spaces, make_env, torch_runtime

try:
    import torch
    from tensordict.nn import NormalParamExtractor, TensorDictModule
    from torch import nn
    from torchrl.data import Bounded, LazyTensorStorage, ReplayBuffer
    from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
    from torchrl.objectives import SACLoss, SoftUpdate
except ImportError as exc:  # pragma: no cover
    raise ImportError(
        "SACStudent needs torch and torchrl: pip install 'teacher-student-env[torchrl]'"
    ) from exc

__all__ = ["SACStudent"]




class _Float32Linear(nn.Linear):
    """A linear output layer that stays float32 under ``torch.autocast``.

    With ``precision="bfloat16"`` the hidden layers run in bfloat16, but the heads must not:
    bfloat16 keeps 8 significant bits, so a Q value near 30 is rounded to 0.125, more than a
    step's reward (the TD error drowns), and a bfloat16 policy mean saturates tanh with a
    clamped gradient (``1 - (1 - 2^-7)^2``) that lets the pre-tanh mean drift without bound.
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not torch.is_autocast_enabled(x.device.type):
            return super().forward(x)
        with torch.autocast(x.device.type, enabled=False):
            return super().forward(x.float())


def _mlp(in_features: int, out_features: int, hidden: tuple[int, ...]) -> nn.Module:
    """ReLU MLP with the given hidden widths and a float32 linear head."""
    return nn.Sequential(
        MLP(
            in_features=in_features,
            out_features=hidden[-1],
            num_cells=list(hidden[:-1]),
            activation_class=nn.ReLU,
            activate_last_layer=True,
        ),
        _Float32Linear(hidden[-1], out_features),
    )


class _QNet(nn.Module):
    """Q(s, a): an MLP on the concatenated observation and (normalised) action."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.mlp = _mlp(obs_dim + act_dim, 1, hidden)

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.mlp(torch.cat([observation, action], dim=-1))


class SACStudent(TorchRLStudent):
    """The paper's SAC student (a :class:`TorchRLStudent` built from torchrl's SAC parts).

    Parameters
    ----------
    env:
        A gymnasium id, a zero-argument callable returning an env, or an env (flat Box
        observations, bounded Box actions; parametric envs take tasks).
    seed:
        Seed of every generator of the student, network initialisation included (None: fresh
        entropy, recorded as :attr:`seed`).
    device:
        ``"cpu"`` or ``"cuda"`` (networks, replay storage and batches live there).
    eval_env:
        The env of :meth:`evaluate` (see :class:`TorchRLStudent`); default: a new instance
        from an id or callable ``env``, the instance itself otherwise.
    config, **hyperparameters:
        The hyperparameters: a :class:`~teacher_student_env.student_configs.SACConfig` and/or
        its fields as keyword arguments over it (``hidden_sizes``, ``alpha``, ``lr``,
        ``gamma``, ``polyak``, ``batch_size``, ``buffer_size``, ``random_steps``,
        ``update_after``, ``update_every``, ``gradient_steps``, ``loss_function``,
        ``max_grad_norm``, ``precision``, ``eval_seed``; each field's docstring gives its
        meaning, bounds and the paper's value). Unknown names: ValueError listing the allowed
        ones. They are also attributes of the student and ``student.config``.
    num_threads:
        ``torch.set_num_threads`` at construction (process-wide; default 1, right for 2-core
        machines shared by several processes); None leaves it.

    Value estimates (:meth:`value`, used by SPDL): ``min(Q1, Q2)(s_0, a*)`` at each task's
    initial observation ``s_0`` (the evaluation env reset with the task) and the policy's
    deterministic action ``a* = tanh(loc)``; the entropy term ``-alpha log pi`` is left out
    (it is not defined for the deterministic action, and ``alpha = 0.005`` makes it small).
    """

    #: the hyperparameters' typed config (the run builder checks ``student_params`` against it)
    config_class = SACConfig

    def __init__(
        self,
        env: Any,
        *,
        seed: int | None = None,
        device: Any = "cpu",
        eval_env: Any = None,
        config: SACConfig | None = None,
        num_threads: int | None = 1,
        **hyperparameters: Any,
    ) -> None:
        self.config = cfg = SACConfig.build(config, hyperparameters, "SACStudent")
        hidden = self.hidden_sizes = cfg.hidden_sizes
        self.alpha, self.lr, self.gamma, self.polyak = cfg.alpha, cfg.lr, cfg.gamma, cfg.polyak
        self.buffer_size, self.loss_function = cfg.buffer_size, cfg.loss_function
        loss_function = cfg.loss_function
        if seed is None:  # resolve fresh entropy now, so that the seed can be recorded
            seed = int(np.random.SeedSequence().entropy % (2**63))
        seed, num_threads, dev = torch_runtime(seed, num_threads, device)

        built = make_env(env)
        obs_dim, act_dim, *_ = flat_box_spaces(built)
        spec = Bounded(-1.0, 1.0, (act_dim,), device=dev)

        _, _, init_seed = derive_seeds(seed)
        with torch.random.fork_rng(devices=[dev] if dev.type == "cuda" else []):
            torch.manual_seed(init_seed)
            actor_net = nn.Sequential(_mlp(obs_dim, 2 * act_dim, hidden), NormalParamExtractor()).to(dev)
            actor = ProbabilisticActor(
                TensorDictModule(actor_net, in_keys=["observation"], out_keys=["loc", "scale"]),
                in_keys=["loc", "scale"],
                spec=spec,
                distribution_class=TanhNormal,
                distribution_kwargs={"low": -1.0, "high": 1.0},
                return_log_prob=False,
            )
            qvalue = ValueOperator(_QNet(obs_dim, act_dim, hidden).to(dev), in_keys=["observation", "action"])
            loss = SACLoss(
                actor,
                qvalue,
                num_qvalue_nets=2,
                loss_function=loss_function,
                alpha_init=self.alpha,
                fixed_alpha=True,
                action_spec=spec,
                # two Q networks as a loop of plain matrix products: faster than vmap's
                # batched products on the CPU (same results)
                deactivate_vmap=True,
            )
            loss.make_value_estimator(gamma=self.gamma)
        loss = loss.to(dev)
        updater = SoftUpdate(loss, eps=self.polyak)
        params = [p for p in loss.parameters() if p.requires_grad]
        # the fused kernel (one call for all parameters) is faster and computes the same update
        optimizer = torch.optim.Adam(params, lr=self.lr, fused=dev.type in ("cpu", "cuda"))
        rb = ReplayBuffer(storage=LazyTensorStorage(self.buffer_size, device=dev))
        self._actor_net = actor_net

        super().__init__(
            built,
            policy=actor,
            loss_module=loss,
            optimizer=optimizer,
            replay_buffer=rb,
            target_updater=updater,
            fast_act=self._fast_act,
            eval_env=eval_env if eval_env is not None or isinstance(env, gym.Env) else env,
            batch_size=cfg.batch_size,
            random_steps=cfg.random_steps,
            update_after=cfg.update_after,
            update_every=cfg.update_every,
            gradient_steps=cfg.gradient_steps,
            max_grad_norm=cfg.max_grad_norm,
            precision=cfg.precision,
            eval_seed=cfg.eval_seed,
            seed=seed,
            device=dev,
            num_threads=num_threads,
            gamma=self.gamma,  # the unit of the critic's values (value_unit)
        )

    # The loss module holds the actor's parameters functionally; in torchrl they are the very
    # tensors of ``actor_net`` (``TensorDictParams`` wraps them), so ``actor_net`` always acts
    # with the current weights.
    def _fast_act(
        self, observation: torch.Tensor, deterministic: bool, generator: torch.Generator
    ) -> torch.Tensor:
        loc, scale = self._actor_net(observation)
        if deterministic:
            return torch.tanh(loc)
        noise = torch.randn(loc.shape, generator=generator)
        if noise.device != loc.device:
            noise = noise.to(loc.device)
        return torch.tanh(loc + scale * noise)

    @classmethod
    def default_hyperparameters(cls) -> dict[str, Any]:
        """The paper's defaults of every hyperparameter (plain data): :class:`SACConfig`'s."""
        return SACConfig().to_dict()

    def hyperparameters(self) -> dict[str, Any]:
        out = super().hyperparameters()
        out.update(
            hidden_sizes=list(self.hidden_sizes),
            alpha=self.alpha,
            lr=self.lr,
            gamma=self.gamma,
            polyak=self.polyak,
            buffer_size=self.buffer_size,
            loss_function=self.loss_function,
        )
        return out
