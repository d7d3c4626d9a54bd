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

from ..checks import check_int
from .torchrl_student import TorchRLStudent, derive_seeds, make_env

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

_LOSS_FUNCTIONS = ("l2", "l1", "smooth_l1")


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
    hidden_sizes:
        Hidden layer widths of the policy and of both Q networks (ReLU). Paper: (400, 300).
    alpha:
        Fixed entropy coefficient, > 0. Paper: 0.005.
    lr:
        Adam learning rate of policy and Q networks, > 0. Paper: 1e-3.
    gamma:
        Discount in [0, 1]. Paper: 0.99.
    polyak:
        Target smoothing: ``target <- polyak * target + (1 - polyak) * online``, in [0, 1).
        Paper: 0.995.
    batch_size:
        Transitions per gradient step, >= 1. Paper: 1000.
    buffer_size:
        Replay capacity in transitions, >= 1. Paper: 2,000,000 (storage is allocated on the
        first write: about 200 bytes per transition for the walkers).
    random_steps:
        Learning steps with uniform random actions first, >= 0. Paper: 10,000.
    update_after:
        Stored transitions before the first gradient step, >= 0. Default 1000 (one batch).
    update_every:
        Environment steps per update round, >= 1. Default 10 (one gradient step per 10 steps,
        the paper's ratio).
    gradient_steps:
        Gradient steps per round, >= 0 (0: never learn). Default 1.
    loss_function:
        Q regression loss, one of ``"l2"``, ``"l1"``, ``"smooth_l1"``. Default ``"l2"`` (the
        original's mean squared error).
    max_grad_norm:
        Optional global gradient-norm clip (None: none, as the paper).
    precision:
        ``"float32"`` (default, as the paper) or ``"bfloat16"`` (updates under autocast, about
        2x faster on CPUs with AMX/AVX-512 bf16 and on GPUs; see :class:`TorchRLStudent`).
    eval_seed:
        ``evaluate`` resets task ``i`` with seed ``eval_seed + i``.
    num_threads:
        ``torch.set_num_threads`` at construction (process-wide; default 1, right for 2-core
        machines shared by several processes); None leaves it.

    Value estimates (:meth:`value`, used by SPDL): ``min(Q1, Q2)(s_0, a*)`` at each task's
    initial observation ``s_0`` (the evaluation env reset with the task) and the policy's
    deterministic action ``a* = tanh(loc)``; the entropy term ``-alpha log pi`` is left out
    (it is not defined for the deterministic action, and ``alpha = 0.005`` makes it small).
    """

    def __init__(
        self,
        env: Any,
        *,
        seed: int | None = None,
        device: Any = "cpu",
        eval_env: Any = None,
        hidden_sizes: tuple[int, ...] = (400, 300),
        alpha: float = 0.005,
        lr: float = 1e-3,
        gamma: float = 0.99,
        polyak: float = 0.995,
        batch_size: int = 1000,
        buffer_size: int = 2_000_000,
        random_steps: int = 10_000,
        update_after: int = 1000,
        update_every: int = 10,
        gradient_steps: int = 1,
        loss_function: str = "l2",
        max_grad_norm: float | None = None,
        precision: str = "float32",
        eval_seed: int = 0,
        num_threads: int | None = 1,
        **unknown: Any,
    ) -> None:
        if unknown:
            raise ValueError(
                f"unknown hyperparameter(s) {sorted(unknown)} for SACStudent; allowed: "
                f"{sorted(self.default_hyperparameters())}"
            )
        try:
            hidden = tuple(int(h) for h in hidden_sizes)
        except (TypeError, ValueError):
            raise ValueError(f"hidden_sizes must be a sequence of ints; got {hidden_sizes!r}") from None
        if not hidden or any(h < 1 for h in hidden):
            raise ValueError(f"hidden_sizes must be non-empty with every width >= 1; got {hidden_sizes!r}")
        self.hidden_sizes = hidden
        self.alpha = _positive(alpha, "alpha")
        self.lr = _positive(lr, "lr")
        self.gamma = _in_range(gamma, "gamma", 0.0, 1.0, hi_open=False)
        self.polyak = _in_range(polyak, "polyak", 0.0, 1.0, hi_open=True)
        self.buffer_size = check_int("buffer_size", buffer_size, 1)
        if loss_function not in _LOSS_FUNCTIONS:
            raise ValueError(f"loss_function must be one of {_LOSS_FUNCTIONS}; got {loss_function!r}")
        self.loss_function = loss_function
        if seed is None:  # resolve fresh entropy now, so that the seed can be recorded
            seed = int(np.random.SeedSequence().entropy % (2**63))
        seed = check_int("seed", seed, 0)
        if num_threads is not None:
            num_threads = check_int("num_threads", num_threads, 1)
            if torch.get_num_threads() != num_threads:
                torch.set_num_threads(num_threads)
        from .torchrl_student import _resolve_device

        dev = _resolve_device(device)

        built = make_env(env)
        obs_space, act_space = built.observation_space, built.action_space
        if getattr(obs_space, "shape", None) is None or len(obs_space.shape) != 1:
            raise ValueError(f"the env's observation_space must be a flat Box; got {obs_space!r}")
        if getattr(act_space, "shape", None) is None or len(act_space.shape) != 1:
            raise ValueError(f"the env's action_space must be a flat Box; got {act_space!r}")
        obs_dim, act_dim = int(obs_space.shape[0]), int(act_space.shape[0])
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
            batch_size=batch_size,
            random_steps=random_steps,
            update_after=update_after,
            update_every=update_every,
            gradient_steps=gradient_steps,
            max_grad_norm=max_grad_norm,
            precision=precision,
            eval_seed=eval_seed,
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
        """The paper's defaults of every hyperparameter (plain data)."""
        import inspect

        sig = inspect.signature(cls.__init__)
        return {
            n: (list(p.default) if isinstance(p.default, tuple) else p.default)
            for n, p in sig.parameters.items()
            if p.kind == p.KEYWORD_ONLY and n not in ("seed", "device", "num_threads", "eval_env")
        }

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


def _positive(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number; got {value!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a positive finite number; got {value!r}")
    return v


def _in_range(value: Any, name: str, lo: float, hi: float, *, hi_open: bool) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number; got {value!r}") from None
    ok = lo <= v < hi if hi_open else lo <= v <= hi
    if not ok:
        bracket = ")" if hi_open else "]"
        raise ValueError(f"{name} must be in [{lo}, {hi}{bracket}; got {value!r}")
    return v
