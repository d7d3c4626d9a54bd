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

__all__ = ["PRECISIONS", "PPOConfig", "SACConfig", "UpdateSchedule", "check_update_schedule",
           "field_docs", "hyperparameter_help"]

_ACTIVATIONS = ("relu", "tanh")
#: Precisions of a torchrl student's updates.
PRECISIONS = ("float32", "bfloat16")
#: The SAC student's Q regression losses.
LOSS_FUNCTIONS = ("l2", "l1", "smooth_l1")


def _check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a bool; got {value!r}")
    return bool(value)


def _check_positive(name: str, value: Any) -> float:
    v = check_float(name, value, 0.0)
    if v <= 0:
        raise ValueError(f"{name} must be > 0; got {v}")
    return v


def check_update_schedule(*, batch_size: Any, random_steps: Any, update_after: Any,
                          update_every: Any, gradient_steps: Any, max_grad_norm: Any,
                          precision: Any, eval_seed: Any) -> dict[str, Any]:
    """The checked update schedule of an off-policy torchrl student (TorchRLStudent,
    SACConfig): batch size (>= 1), random steps and steps before learning (>= 0), environment
    steps per round (>= 1), gradient steps per round (>= 0), an optional gradient-norm clip
    (> 0), the precision and the evaluation seed."""
    if max_grad_norm is not None and not (
        isinstance(max_grad_norm, (int, float, np.integer, np.floating)) and not isinstance(max_grad_norm, bool)
        and np.isfinite(max_grad_norm) and max_grad_norm > 0
    ):
        raise ValueError(f"max_grad_norm must be a positive number or None; got {max_grad_norm!r}")
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}; got {precision!r}")
    return {
        "batch_size": check_int("batch_size", batch_size, 1),
        "random_steps": check_int("random_steps", random_steps, 0),
        "update_after": check_int("update_after", update_after, 0),
        "update_every": check_int("update_every", update_every, 1),
        "gradient_steps": check_int("gradient_steps", gradient_steps, 0),
        "max_grad_norm": None if max_grad_norm is None else float(max_grad_norm),
        "precision": precision,
        "eval_seed": check_int("eval_seed", eval_seed, 0, 2**31 - 1),
    }


class _Config:
    """What the student configs share: field names, building from keywords, plain data."""

    @classmethod
    def fields(cls) -> tuple[str, ...]:
        """The field names: the hyperparameters the student accepts."""
        return tuple(f.name for f in dataclasses.fields(cls))  # type: ignore[arg-type]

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
        return dataclasses.replace(base, **options) if options else base  # type: ignore[type-var]

    def to_dict(self) -> dict[str, Any]:
        """Plain data (tuples as lists)."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(self).items()}  # type: ignore[call-overload]

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Any:
        """Inverse of :meth:`to_dict` (unknown keys: ValueError naming them)."""
        return cls.build(None, dict(data), cls.__name__)


@dataclass(frozen=True)
class UpdateSchedule(_Config):
    """When and how an off-policy :class:`~teacher_student_env.students.TorchRLStudent` learns
    (its defaults; :class:`SACConfig` carries the paper's values of the same fields)."""

    batch_size: int = 256
    """Transitions per gradient step, >= 1."""
    random_steps: int = 0
    """Learning steps with uniform random actions first, >= 0."""
    update_after: int = 0
    """Stored transitions before the first gradient step, >= 0."""
    update_every: int = 1
    """Environment steps per update round, >= 1."""
    gradient_steps: int = 1
    """Gradient steps per round, >= 0 (0: never learn)."""
    max_grad_norm: float | None = None
    """Clip of the global gradient norm, > 0 (None: no clipping)."""
    precision: str = "float32"
    """``"float32"`` or ``"bfloat16"`` (the loss's forward under ``torch.autocast``)."""
    eval_seed: int = 0
    """``evaluate`` plays task ``i`` with ``reset(seed=eval_seed + i)``."""

    def __post_init__(self) -> None:
        for k, v in check_update_schedule(**dataclasses.asdict(self)).items():
            object.__setattr__(self, k, v)


def _check_hidden(value: Any) -> tuple[int, ...]:
    try:
        hidden = tuple(int(h) for h in value)
    except (TypeError, ValueError):
        raise ValueError(f"hidden_sizes must be a sequence of ints; got {value!r}") from None
    if not hidden or any(h < 1 for h in hidden):
        raise ValueError(f"hidden_sizes must be non-empty, every width >= 1; got {value!r}")
    return hidden


@dataclass(frozen=True)
class PPOConfig(_Config):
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
        set_(self, "hidden_sizes", _check_hidden(self.hidden_sizes))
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


@dataclass(frozen=True)
class SACConfig(_Config):
    """SACStudent's hyperparameters (the paper's SAC: Portelas et al. 2019, Appendix C)."""

    hidden_sizes: tuple[int, ...] = (400, 300)
    """Hidden layer widths of the policy and of both Q networks (ReLU). Paper: (400, 300)."""
    alpha: float = 0.005
    """Fixed entropy coefficient, > 0. Paper: 0.005."""
    lr: float = 1e-3
    """Adam learning rate of policy and Q networks, > 0. Paper: 1e-3."""
    gamma: float = 0.99
    """Discount in [0, 1]. Paper: 0.99."""
    polyak: float = 0.995
    """Target smoothing ``target <- polyak * target + (1 - polyak) * online``, in [0, 1).
    Paper: 0.995."""
    batch_size: int = 1000
    """Transitions per gradient step, >= 1. Paper: 1000."""
    buffer_size: int = 2_000_000
    """Replay capacity in transitions, >= 1. Paper: 2,000,000 (allocated on the first write)."""
    random_steps: int = 10_000
    """Learning steps with uniform random actions first, >= 0. Paper: 10,000."""
    update_after: int = 1000
    """Stored transitions before the first gradient step, >= 0 (one batch)."""
    update_every: int = 10
    """Environment steps per update round, >= 1 (one gradient step per 10 steps: the paper's
    ratio)."""
    gradient_steps: int = 1
    """Gradient steps per round, >= 0 (0: never learn)."""
    loss_function: str = "l2"
    """Q regression loss: ``"l2"`` (the original's mean squared error), ``"l1"``, ``"smooth_l1"``."""
    max_grad_norm: float | None = None
    """Optional global gradient-norm clip, > 0 (None: none, as the paper)."""
    precision: str = "float32"
    """``"float32"`` (the paper) or ``"bfloat16"`` (updates under autocast; output heads stay
    float32)."""
    eval_seed: int = 0
    """``evaluate`` resets task ``i`` with seed ``eval_seed + i``."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "hidden_sizes", _check_hidden(self.hidden_sizes))
        set_(self, "alpha", _check_positive("alpha", self.alpha))
        set_(self, "lr", _check_positive("lr", self.lr))
        set_(self, "gamma", check_float("gamma", self.gamma, 0.0, 1.0))
        set_(self, "polyak", check_float("polyak", self.polyak, 0.0, 1.0, hi_open=True))
        set_(self, "buffer_size", check_int("buffer_size", self.buffer_size, 1))
        if self.loss_function not in LOSS_FUNCTIONS:
            raise ValueError(f"loss_function must be one of {LOSS_FUNCTIONS}; got {self.loss_function!r}")
        checked = check_update_schedule(
            batch_size=self.batch_size, random_steps=self.random_steps, update_after=self.update_after,
            update_every=self.update_every, gradient_steps=self.gradient_steps,
            max_grad_norm=self.max_grad_norm, precision=self.precision, eval_seed=self.eval_seed)
        for k, v in checked.items():
            set_(self, k, v)


def field_docs(cls: type) -> dict[str, str]:
    """``{field: its docstring}`` of a config dataclass (the string literal under each field,
    read from the class's source, as cleanrl's ``Args`` and tyro read them)."""
    import ast
    import inspect
    import itertools
    import textwrap

    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    out: dict[str, str] = {}
    for node, nxt in itertools.pairwise(body):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                and isinstance(nxt.value.value, str)):
            out[node.target.id] = " ".join(nxt.value.value.split())
    return out


def hyperparameter_help(cls: type, width: int = 100) -> str:
    """A help text of a config's fields: ``name=default: doc`` per field (``tse train
    --help`` prints PPO's and SAC's, generated from these classes)."""
    import textwrap

    docs = field_docs(cls)
    lines = []
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else None
        text = f"{f.name}={default!r}: {docs.get(f.name, '')}"
        lines += textwrap.wrap(text, width, initial_indent="  ", subsequent_indent="      ")
    return "\n".join(lines)
