"""The RL teacher's training configuration: typed, validated, plain data (JSON/TOML).

:class:`RLTeacherTrainingConfig` holds every hyperparameter of
:func:`baselines.rl_teacher_training.train_rl_teacher` with its default, and the student
families the teacher is trained on (:class:`StudentFamily`, trained in turn, one rollout each).
``tse train-teacher CONFIG`` reads one from a ``.json`` or ``.toml`` file
(:meth:`RLTeacherTrainingConfig.from_file`); see ``docs/rl_teacher.md``.

A family is one of

``"toy"``
    the paper's toy space (:class:`~teacher_student_env.toy.VectorToyStudent`), ``cubes``
    per dimension drawn at each reset;
``"profiles"``
    the toy with every student's skill profile drawn from the config's random profile
    mixture (:func:`~baselines.rl_teacher_training.profile_mixture`);
``"calibrated"``
    calibrated student models (:mod:`teacher_student_env.calibrated`) of ``n_dims``
    dimensions: each block of ``block_size`` students gets parameters drawn around
    ``params`` (a :class:`~teacher_student_env.calibrated.CalibratedParams` dict; empty: the
    point-mass fit :data:`~teacher_student_env.calibrated.POINT_MASS_GATE_FIT`) with
    ``spread`` (see :func:`baselines.rl_teacher_students.draw_calibrated_params`);
``"module:callable"`` or ``"file.py:callable"``
    a user's vectorised student, built as ``callable(num_students=..., seed=..., **params)``
    (the protocol is :class:`baselines.rl_teacher_students.VectorStudent`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from teacher_student_env.checks import check_float, check_int

__all__ = ["BUILTIN_FAMILIES", "DEFAULT_TOY_FAMILIES", "RETURN_MAPS", "TEACHER_REWARDS", "RLTeacherTrainingConfig", "StudentFamily"]

#: The families built in (anything else must be a ``module:callable`` factory reference).
BUILTIN_FAMILIES = ("toy", "profiles", "calibrated")
#: The teacher rewards (see :mod:`baselines.rl_teacher_training`).
TEACHER_REWARDS = ("zpd", "competence", "return")
#: How the policy is shown the returns (``return_map``; :mod:`baselines.rl_teacher` shows a
#: checkpoint's policy its returns by the same names): ``"bounds"`` or ``"mastery"``.
RETURN_MAPS = ("bounds", "mastery")

#: (relevant dims, irrelevant dims, cubes-per-dim choices) of the shipped teacher's toy groups.
DEFAULT_TOY_FAMILIES: tuple[tuple[int, int, tuple[int, ...]], ...] = (
    (1, 0, (5, 8, 12, 16, 25, 30)),
    (2, 0, (4, 5, 6, 7, 8, 9, 12, 14)),
    (2, 2, (4, 6, 8, 12)),
    (3, 0, (3, 4, 5, 7)),
    (1, 3, (6, 12, 20)),
)


@dataclass(frozen=True)
class StudentFamily:
    """One training group: ``num_students`` students of one family and task dimension."""

    family: str = "profiles"
    """``"toy"``, ``"profiles"``, ``"calibrated"`` or a ``"module:callable"`` factory."""
    n_dims: int = 2
    """Relevant task dimensions (the task space has ``n_dims + irrelevant_dims``), 1-12."""
    irrelevant_dims: int = 0
    """Toy families only: dimensions that do not affect the return."""
    cubes: tuple[int, ...] = (4, 5, 6, 7, 8, 9, 12, 14)
    """Toy families only: cubes per dimension, one drawn per reset."""
    params: dict[str, Any] = field(default_factory=dict)
    """``"calibrated"``: the base :class:`~teacher_student_env.calibrated.CalibratedParams`
    (a dict; empty: the point-mass fit); a factory: its keyword arguments (JSON values)."""
    spread: float = 1.0
    """``"calibrated"``: how far each block's parameters are drawn from ``params`` (0: all
    equal; 1: learning rate and transfer width within a factor 3, see
    :func:`~baselines.rl_teacher_students.draw_calibrated_params`)."""
    block_size: int = 16
    """Non-toy families: students built together (one parameter draw, one budget), a
    divisor of ``num_students``; a block is rebuilt when its budget is used up."""
    reward: str | None = None
    """This family's teacher reward (None: the config's ``reward``; ``"zpd"`` is
    toy-only, so other families default to ``"competence"``)."""
    return_bounds: tuple[float, float] | None = None
    """Non-toy families: ``(lo, hi)`` raw returns mapped onto [0, 1] for the policy (None:
    the student's ``return_bounds`` attribute)."""
    success_threshold: float | None = None
    """Non-toy families: the raw return above which an episode counts as a success (inside
    ``return_bounds``). Needed by the config's ``return_map = "mastery"`` (the policy then sees
    returns mapped by :func:`baselines.rl_teacher.mastery_returns`, as
    :class:`~baselines.rl_teacher.MasteryRLTeacher` shows them); for ``"calibrated"`` it also
    makes the ``"competence"`` reward the share of the task space whose expected return
    reaches it (percentage points), instead of the mean competence. The toy families' own
    threshold is their mastery (0.765), so they take none."""

    def __post_init__(self) -> None:
        fam = self.family
        if not isinstance(fam, str) or not (fam in BUILTIN_FAMILIES or ":" in fam):
            raise ValueError(f"family must be one of {BUILTIN_FAMILIES} or a 'module:callable' "
                             f"factory; got {fam!r}")
        check_int("n_dims", self.n_dims, 1, 12)
        check_int("irrelevant_dims", self.irrelevant_dims, 0, 50)
        if self.irrelevant_dims and not self.is_toy:
            raise ValueError(f"irrelevant_dims applies to the toy families only (family {fam!r})")
        cubes = self.cubes
        if isinstance(cubes, (str, bytes)) or not isinstance(cubes, (list, tuple)) or not cubes:
            raise TypeError(f"cubes must be a non-empty list of ints; got {cubes!r}")
        object.__setattr__(self, "cubes", tuple(check_int(f"cubes[{i}]", c, 1, 1000)
                                                for i, c in enumerate(cubes)))
        if not isinstance(self.params, dict):
            raise TypeError(f"params must be a table/dict; got {self.params!r}")
        if self.params and self.is_toy:
            raise ValueError(f"params applies to the calibrated and factory families (family {fam!r})")
        check_float("spread", self.spread, 0.0, 10.0)
        check_int("block_size", self.block_size, 1, 1 << 16)
        if self.reward is not None and self.reward not in TEACHER_REWARDS:
            raise ValueError(f"reward must be one of {TEACHER_REWARDS} or None; got {self.reward!r}")
        if self.reward == "zpd" and not self.is_toy:
            raise ValueError(f'reward "zpd" reads the toy student\'s cubes; family {fam!r} '
                             'takes "competence" or "return"')
        if self.return_bounds is not None:
            rb = self.return_bounds
            if not isinstance(rb, (list, tuple)) or len(rb) != 2:
                raise ValueError(f"return_bounds must be (lo, hi); got {rb!r}")
            lo = check_float("return_bounds[0]", rb[0], -1e12, 1e12)
            hi = check_float("return_bounds[1]", rb[1], -1e12, 1e12)
            if not hi > lo:
                raise ValueError(f"return_bounds must have hi > lo; got {rb!r}")
            object.__setattr__(self, "return_bounds", (lo, hi))
        if self.success_threshold is not None:
            if self.is_toy:
                raise ValueError(f"success_threshold applies to the non-toy families (family {fam!r}): "
                                 "a toy space's threshold is its mastery, 0.765")
            thr = check_float("success_threshold", self.success_threshold, -1e12, 1e12)
            rb = self.return_bounds
            if rb is not None and not rb[0] < thr < rb[1]:
                raise ValueError(f"success_threshold={thr:g} must lie strictly inside return_bounds={rb}")
            object.__setattr__(self, "success_threshold", thr)

    @property
    def is_toy(self) -> bool:
        """Whether this family is the toy space (with or without profiles)."""
        return self.family in ("toy", "profiles")

    @property
    def dims(self) -> int:
        """The task-space dimension ``n_dims + irrelevant_dims``."""
        return self.n_dims + self.irrelevant_dims

    def reward_for(self, default: str) -> str:
        """The teacher reward of this family given the config's ``default``."""
        if self.reward is not None:
            return self.reward
        return default if (self.is_toy or default != "zpd") else "competence"

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["cubes"] = list(self.cubes)
        out["return_bounds"] = None if self.return_bounds is None else list(self.return_bounds)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StudentFamily:
        if not isinstance(data, dict):
            raise TypeError(f"a student family must be a table/dict; got {data!r}")
        unknown = sorted(set(data) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"student family: unknown keys {unknown}; known: "
                             f"{[f.name for f in dataclasses.fields(cls)]}")
        return cls(**data)


def default_families() -> tuple[StudentFamily, ...]:
    """The shipped teacher's groups: five toy dimensions under the profile mixture."""
    return tuple(StudentFamily("profiles", n, i, c) for n, i, c in DEFAULT_TOY_FAMILIES)


@dataclass(frozen=True)
class RLTeacherTrainingConfig:
    """Every setting of an RL-teacher training run (PPO with torchrl over student families).

    Units: steps are teacher steps, i.e. student episodes, counted over all families.
    """

    seed: int = 0
    """Seed of every generator of the run (numpy and torch)."""
    total_steps: int = 20_000_000
    """Teacher steps of the whole run (sets the learning-rate schedule, linear to 0)."""
    students: tuple[StudentFamily, ...] = field(default_factory=default_families)
    """The training groups, played in turn (one rollout each)."""
    num_students: int = 256
    """Students (sub-envs) per group."""
    budget_range: tuple[int, int] = (1000, 20000)
    """Teacher-episode budgets in student episodes, drawn log-uniformly per reset."""
    window: int = 16
    """Pairs of (task, return) the policy sees."""
    hidden: int = 64
    """Width of the policy's and value's layers."""
    max_scale: float | None = None
    """Bound of the policy's Gaussian scale (None: unbounded softplus)."""
    reward: str = "zpd"
    """Default teacher reward: ``"zpd"``, ``"competence"`` or ``"return"``."""
    return_map: str = "bounds"
    """How the policy is shown the returns: ``"bounds"`` (scaled onto [0, 1] by each family's
    return bounds: the shipped ``rl-teacher`` checkpoints) or ``"mastery"`` (then mapped so that
    each family's success threshold reads as the toy's mastery, 0.765: what
    :class:`~baselines.rl_teacher.MasteryRLTeacher` shows its checkpoint; every non-toy family
    needs a ``success_threshold``). Written into the checkpoint's config."""
    mirror: bool = False
    """Toy families: show each sub-env its space mirrored along random axes."""
    profile_pool: int = 512
    """``"profiles"`` families: random profile combinations in the mixture."""
    profile_seed: int = 19
    """Seed of the profile mixture (19: the training pool; 1019: held out)."""
    profile_upweight: dict[str, float] = field(default_factory=dict)
    """Challenges weighted up in the mixture, e.g. ``{"rugged": 3}``."""
    init_checkpoint: str | None = None
    """Start the policy from this checkpoint (.pt) or shipped name (``"default"``, ``"v1"``,
    ``"v2"``); its window and hidden size replace those above."""
    critic_warmup: int = 0
    """Teacher steps at the start that train the value network only."""
    random_task_ratio: float = 0.0
    """Share of uniform tasks played instead of the policy's."""
    return_features: int | None = None
    """1 or 2 return channels (None: the initial checkpoint's, else 1)."""
    search_head: bool | None = None
    """The policy's own switch to a uniform task (None: the initial checkpoint's, else off)."""
    rollout_len: int = 32
    """Steps per sub-env per rollout."""
    epochs: int = 2
    """PPO passes over each rollout."""
    minibatch_size: int = 4096
    """Transitions per PPO minibatch."""
    lr: float = 3e-4
    """Adam's initial learning rate."""
    gamma: float = 0.98
    """Discount of the teacher's reward (per teacher step)."""
    lmbda: float = 0.95
    """GAE's lambda."""
    clip_epsilon: float = 0.2
    """PPO's clipping."""
    entropy_coeff: float = 1e-2
    """Entropy bonus."""
    max_grad_norm: float = 1.0
    """Gradient clipping."""
    num_threads: int = 1
    """torch threads."""

    def __post_init__(self) -> None:
        check_int("seed", self.seed, 0, 2**63 - 1)
        check_int("total_steps", self.total_steps, 1)
        fams = self.students
        if isinstance(fams, (str, bytes, dict)) or not isinstance(fams, (list, tuple)) or not fams:
            raise TypeError(f"students must be a non-empty list of student families; got {fams!r}")
        fams = tuple(f if isinstance(f, StudentFamily) else StudentFamily.from_dict(f) for f in fams)
        object.__setattr__(self, "students", fams)
        b = check_int("num_students", self.num_students, 1, 1 << 16)
        for i, f in enumerate(fams):
            if not f.is_toy and b % f.block_size:
                raise ValueError(f"students[{i}].block_size={f.block_size} must divide "
                                 f"num_students={b}")
        br = self.budget_range
        if not isinstance(br, (list, tuple)) or len(br) != 2:
            raise ValueError(f"budget_range must be (lo, hi); got {br!r}")
        lo = check_int("budget_range[0]", br[0], 1, 10_000_000)
        hi = check_int("budget_range[1]", br[1], lo, 10_000_000)
        object.__setattr__(self, "budget_range", (lo, hi))
        check_int("window", self.window, 1, 1024)
        check_int("hidden", self.hidden, 1, 4096)
        if self.max_scale is not None:
            check_float("max_scale", self.max_scale, 0.0, 100.0, lo_open=True)
        if self.reward not in TEACHER_REWARDS:
            raise ValueError(f"reward must be one of {TEACHER_REWARDS}; got {self.reward!r}")
        if self.return_map not in RETURN_MAPS:
            raise ValueError(f"return_map must be one of {RETURN_MAPS}; got {self.return_map!r}")
        if self.return_map == "mastery":
            lacking = [i for i, f in enumerate(fams) if not f.is_toy and f.success_threshold is None]
            if lacking:
                raise ValueError(f'return_map "mastery" needs a success_threshold in every non-toy '
                                 f"family; students{lacking} have none")
        if not isinstance(self.mirror, bool):
            raise TypeError(f"mirror must be a bool; got {self.mirror!r}")
        check_int("profile_pool", self.profile_pool, 1, 1 << 20)
        check_int("profile_seed", self.profile_seed, 0, 2**63 - 1)
        if not isinstance(self.profile_upweight, dict):
            raise TypeError(f"profile_upweight must be a table/dict; got {self.profile_upweight!r}")
        if self.init_checkpoint is not None and not isinstance(self.init_checkpoint, str):
            raise TypeError(f"init_checkpoint must be a path or None; got {self.init_checkpoint!r}")
        check_int("critic_warmup", self.critic_warmup, 0)
        check_float("random_task_ratio", self.random_task_ratio, 0.0, 1.0, hi_open=True)
        if self.return_features not in (None, 1, 2):
            raise ValueError(f"return_features must be 1, 2 or None; got {self.return_features!r}")
        if self.search_head not in (None, True, False):
            raise TypeError(f"search_head must be a bool or None; got {self.search_head!r}")
        check_int("rollout_len", self.rollout_len, 1, 1 << 16)
        check_int("epochs", self.epochs, 1, 1000)
        check_int("minibatch_size", self.minibatch_size, 1)
        check_float("lr", self.lr, 0.0, 1.0, lo_open=True)
        check_float("gamma", self.gamma, 0.0, 1.0)
        check_float("lmbda", self.lmbda, 0.0, 1.0)
        check_float("clip_epsilon", self.clip_epsilon, 0.0, 10.0, lo_open=True)
        check_float("entropy_coeff", self.entropy_coeff, 0.0, 100.0)
        check_float("max_grad_norm", self.max_grad_norm, 0.0, 1e6, lo_open=True)
        check_int("num_threads", self.num_threads, 1, 1024)

    @property
    def uses_profiles(self) -> bool:
        return any(f.family == "profiles" for f in self.students)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON-ready) that :meth:`from_dict` reads back to an equal config."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["students"] = [f.to_dict() for f in self.students]
        out["budget_range"] = list(self.budget_range)
        out["profile_upweight"] = dict(self.profile_upweight)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RLTeacherTrainingConfig:
        """A config from plain data; ValueError naming unknown keys."""
        if not isinstance(data, dict):
            raise TypeError(f"an RL-teacher training config must be a table/dict; got {type(data).__name__}")
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise ValueError(f"RL-teacher training config: unknown keys {unknown}; known: {known}")
        return cls(**data)

    @classmethod
    def from_file(cls, path: str | Path) -> RLTeacherTrainingConfig:
        """Read a ``.toml`` (``[[students]]`` tables for the families) or ``.json`` file."""
        from teacher_student_env.serialization import read_config_file

        data = read_config_file(path, "config")
        try:
            return cls.from_dict(data)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"config {path}: {exc}") from None

    def differences(self, other: RLTeacherTrainingConfig) -> list[str]:
        """The names of the fields whose values differ from ``other``'s, sorted."""
        mine, theirs = self.to_dict(), other.to_dict()
        return sorted(k for k in mine if mine[k] != theirs[k])

    def replace(self, **changes: Any) -> RLTeacherTrainingConfig:
        """A copy with ``changes`` (validated)."""
        return dataclasses.replace(self, **changes)
