"""The torch students' hyperparameters as typed, validated, plain-data configs (no torch here).

:class:`PPOConfig` holds every hyperparameter of :class:`~teacher_student_env.students.PPOStudent`
with its default and its meaning (one docstring per field, as cleanrl's ``Args``). The student
takes one as ``config=`` and/or its fields as keyword arguments (the keywords over the config);
a run spec's ``student_params`` are the same fields (plain data: :meth:`PPOConfig.to_dict` /
:meth:`PPOConfig.from_dict`, so JSON and TOML run specs hold them), and the run builder checks
them against the config before building anything. Bad values raise TypeError (a wrong type) or
ValueError (a wrong value) naming the field.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .checks import check_float, check_int

__all__ = ["PPOConfig"]

_ACTIVATIONS = ("relu", "tanh")


def _check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a bool; got {value!r}")
    return bool(value)


def _check_positive(name: str, value: Any) -> float:
    v = check_float(name, value, 0.0)
    if v <= 0:
        raise ValueError(f"{name} must be > 0; got {v}")
    return v


@dataclass(frozen=True)
class PPOConfig:
    """PPOStudent's hyperparameters (stable-baselines3's algorithm; the defaults are currot's
    point-mass reference where it has one, SB3's otherwise)."""

    n_steps: int = 4096
    """Environment steps per rollout (>= 1). Reference (currot's point mass): 4096."""
    batch_size: int = 128
    """Minibatch size (>= 1). Reference: 128."""
    n_epochs: int = 10
    """Passes over each rollout (>= 1). SB3 default: 10."""
    gamma: float = 0.95
    """Discount in [0, 1]. Reference: 0.95."""
    gae_lambda: float = 0.99
    """GAE lambda in [0, 1]. Reference: 0.99."""
    lr: float = 3e-4
    """Adam learning rate (> 0, constant). SB3 default: 3e-4."""
    clip_range: float = 0.2
    """PPO ratio clip (> 0). SB3 default: 0.2."""
    ent_coef: float = 0.0
    """Entropy coefficient (>= 0). SB3 default: 0."""
    vf_coef: float = 0.5
    """Value-loss coefficient (>= 0). SB3 default: 0.5."""
    max_grad_norm: float = 0.5
    """Global gradient-norm clip (> 0). SB3 default: 0.5."""
    hidden_sizes: tuple[int, ...] = (128, 128, 128)
    """Hidden widths of the mean and value MLPs (non-empty, each >= 1). Reference: 3 x 128."""
    activation: str = "tanh"
    """Activation of the MLPs: ``"tanh"`` or ``"relu"``. Reference: tanh."""
    log_std_init: float = 0.0
    """Initial log standard deviation of the (state-independent) policy, in [-20, 20]."""
    normalize_advantage: bool = True
    """Normalise advantages per minibatch (SB3 default: True)."""
    adam_eps: float = 1e-5
    """Adam's epsilon (>= 0; SB3 sets 1e-5)."""
    return_gamma: float | None = None
    """None: ``run_episode`` returns the undiscounted return; a number in [0, 1]: the return
    discounted with it (the teacher's signal; 0.95 for the point mass)."""
    eval_deterministic: bool = True
    """``evaluate`` plays the policy's mean (True) or samples from the evaluation stream,
    reseeded from ``eval_seed`` each call (False, currot's evaluation)."""
    eval_seed: int = 0
    """Evaluation episode ``i`` resets with ``seed=eval_seed + i`` (in [0, 2**31 - 1])."""
    normalize_obs: bool = False
    """Running observation normalisation, as stable-baselines3's ``VecNormalize``."""
    normalize_reward: bool = False
    """Reward scaling by the running std of each env's discounted return (``gamma``)."""
    clip_obs: float = 10.0
    """Clip of the normalised observations (> 0; SB3: 10)."""
    clip_reward: float = 10.0
    """Clip of the scaled rewards (> 0; SB3: 10)."""
    num_envs: int = 1
    """Envs of ``run_next_episode``'s stream (>= 1): that many envs in lockstep in this process,
    each on its own task from the one teacher."""
    fused_update: bool = True
    """The hand-written fused minibatch step (True) or autograd (False): the same gradients to
    float32 rounding. Not a hyperparameter of the algorithm: not compared on restore."""

    #: fields that are how, not what: a state restored under another value is the same run
    NOT_COMPARED: ClassVar[tuple[str, ...]] = ("fused_update",)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "n_steps", check_int("n_steps", self.n_steps, 1))
        set_(self, "batch_size", check_int("batch_size", self.batch_size, 1))
        set_(self, "n_epochs", check_int("n_epochs", self.n_epochs, 1))
        set_(self, "gamma", check_float("gamma", self.gamma, 0.0, 1.0))
        set_(self, "gae_lambda", check_float("gae_lambda", self.gae_lambda, 0.0, 1.0))
        set_(self, "lr", _check_positive("lr", self.lr))
        set_(self, "clip_range", _check_positive("clip_range", self.clip_range))
        set_(self, "ent_coef", check_float("ent_coef", self.ent_coef, 0.0))
        set_(self, "vf_coef", check_float("vf_coef", self.vf_coef, 0.0))
        set_(self, "max_grad_norm", _check_positive("max_grad_norm", self.max_grad_norm))
        try:
            hidden = tuple(int(h) for h in self.hidden_sizes)
        except (TypeError, ValueError):
            raise ValueError(f"hidden_sizes must be a sequence of ints; got {self.hidden_sizes!r}") from None
        if not hidden or any(h < 1 for h in hidden):
            raise ValueError(f"hidden_sizes must be non-empty, every width >= 1; got {self.hidden_sizes!r}")
        set_(self, "hidden_sizes", hidden)
        if self.activation not in _ACTIVATIONS:
            raise ValueError(f"activation must be one of {sorted(_ACTIVATIONS)}; got {self.activation!r}")
        set_(self, "log_std_init", check_float("log_std_init", self.log_std_init, -20.0, 20.0))
        set_(self, "normalize_advantage", _check_bool("normalize_advantage", self.normalize_advantage))
        set_(self, "adam_eps", check_float("adam_eps", self.adam_eps, 0.0))
        if self.return_gamma is not None:
            set_(self, "return_gamma", check_float("return_gamma", self.return_gamma, 0.0, 1.0))
        set_(self, "eval_deterministic", _check_bool("eval_deterministic", self.eval_deterministic))
        set_(self, "eval_seed", check_int("eval_seed", self.eval_seed, 0, 2**31 - 1))
        set_(self, "normalize_obs", _check_bool("normalize_obs", self.normalize_obs))
        set_(self, "normalize_reward", _check_bool("normalize_reward", self.normalize_reward))
        set_(self, "clip_obs", _check_positive("clip_obs", self.clip_obs))
        set_(self, "clip_reward", _check_positive("clip_reward", self.clip_reward))
        set_(self, "num_envs", check_int("num_envs", self.num_envs, 1))
        set_(self, "fused_update", _check_bool("fused_update", self.fused_update))

    @classmethod
    def fields(cls) -> tuple[str, ...]:
        """The field names: the hyperparameters the student accepts."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def build(cls, config: Any, options: dict[str, Any], where: str) -> Any:
        """``config`` (default: the defaults) with the keyword ``options`` over it; ValueError
        naming unknown options and the allowed ones (``where``: the student's name)."""
        unknown = sorted(set(options) - set(cls.fields()))
        if unknown:
            raise ValueError(f"unknown hyperparameter(s) {unknown} for {where}; allowed: "
                             f"{sorted(cls.fields())}")
        if config is not None and not isinstance(config, cls):
            raise TypeError(f"config must be a {cls.__name__} or None; got {type(config).__name__}")
        base = config if config is not None else cls()
        return dataclasses.replace(base, **options) if options else base

    def to_dict(self) -> dict[str, Any]:
        """Plain data (tuples as lists)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Any:
        """Inverse of :meth:`to_dict` (unknown keys: ValueError naming them)."""
        return cls.build(None, dict(data), cls.__name__)
