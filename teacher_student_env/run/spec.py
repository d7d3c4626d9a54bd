"""The typed run specification: what a training run is, as plain data.

A :class:`RunSpec` names the environment, the teacher and the student with their parameters,
the seed, the budget and the schedules. It is validated on construction (``TypeError`` for a
wrong type, ``ValueError`` for a wrong value, each naming the field) and round-trips through
plain JSON (:meth:`RunSpec.to_dict` / :meth:`RunSpec.from_dict`). Turning it into objects is
the job of :func:`teacher_student_env.run.build_run`, and of nothing else.

Seeding rule (one for ``tse train``, ``tse bench`` and the Python API): the run's ``seed``
gives independent child seeds through ``numpy.random.SeedSequence(seed).spawn``, one per
component, in the order of :data:`SEED_COMPONENTS` (teacher, student); see
:func:`component_seeds`. The test set has its own seed (``test_set["seed"]``, default 0), so
that runs with different seeds are evaluated on the same tasks, as in the paper.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ..checks import check_float, check_int, check_real_array, check_seed

__all__ = [
    "ENVS",
    "SEED_COMPONENTS",
    "WALKER_ENVS",
    "RunSpec",
    "component_seeds",
    "parse_test_set",
]

#: Short env names -> gymnasium ids (``toy``: the toy space of Appendix A, no gymnasium env).
ENVS: dict[str, str | None] = {
    "stump-tracks": "teacher_student_env/StumpTracks-v0",
    "hexagon-tracks": "teacher_student_env/HexagonTracks-v0",
    "point-mass": "teacher_student_env/PointMassReach-v0",
    "point-mass-gate": "teacher_student_env/PointMassGate-v0",
    "toy": None,
}
WALKER_ENVS = ("stump-tracks", "hexagon-tracks")
#: The components seeded from the run's seed, in spawn order.
SEED_COMPONENTS = ("teacher", "student")
TEST_SET_KINDS = ("uniform", "grid", "cubes", "target")
#: Fields that may differ when a run is resumed (the budget may grow; where it runs).
RESUMABLE_FIELDS = ("total_steps", "checkpoint_every", "device", "num_threads")


def component_seeds(seed: int) -> dict[str, int]:
    """The seeds of the run's components: ``{"teacher": int, "student": int}``.

    Child ``i`` of ``numpy.random.SeedSequence(seed)`` (``spawn_key=(i,)``) gives the
    component's seed as its first 32-bit word, so the streams are independent and a run's
    seed never reappears as another component's seed in another run.
    """
    seed = check_seed(seed, allow_none=False)
    return {
        name: int(np.random.SeedSequence(seed, spawn_key=(i,)).generate_state(1, np.uint32)[0])
        for i, name in enumerate(SEED_COMPONENTS)
    }


def _env_name(env: Any) -> str | None:
    if env is None:
        return None
    if not isinstance(env, str) or not env.strip():
        raise TypeError(f"env must be a name in {sorted(ENVS)} or a gymnasium id; got {env!r}")
    env = env.strip()
    for short, env_id in ENVS.items():
        if env == env_id:
            return short
    if env in ENVS or "/" in env or "-v" in env:
        return env
    raise ValueError(f"env must be one of {sorted(ENVS)} or a gymnasium id (name-vN); got {env!r}")


def _name(value: Any, what: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise TypeError(f"{what} must be a non-empty string; got {value!r}")
    return value.strip().lower().replace("_", "-") if what == "teacher" else value.strip()


def _plain_params(value: Any, what: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise TypeError(f"{what} must be a mapping of parameter names to values; got {value!r}")
    out = {}
    for k, v in value.items():
        if not isinstance(k, str) or not k.isidentifier():
            raise ValueError(f"{what}: parameter names must be identifiers; got {k!r}")
        out[k] = _json_value(v, f"{what}[{k!r}]")
    return out


def _json_value(v: Any, what: str) -> Any:
    """``v`` as JSON data (tuples become lists); ValueError naming ``what`` otherwise."""
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, (list, tuple)):
        return [_json_value(x, what) for x in v]
    if isinstance(v, Mapping):
        return {str(k): _json_value(x, what) for k, x in v.items()}
    if isinstance(v, float) and not math.isfinite(v):
        raise ValueError(f"{what} must be finite; got {v}")
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    raise TypeError(f"{what} must be plain data (numbers, strings, lists, dicts); got {type(v).__name__}")


def _bounds(value: Any) -> list[list[float]] | None:
    if value is None:
        return None
    # TypeError for [["0", "4"]] or [[False, True]]: never parsed
    arr = check_real_array("task_bounds ((d, 2) numbers [[low, high], ...])", value)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 1:
        raise ValueError(f"task_bounds must have shape (d, 2) ([[low, high], ...]); got {value!r}")
    if not np.all(np.isfinite(arr)) or np.any(arr[:, 0] > arr[:, 1]):
        raise ValueError(f"task_bounds must be finite with low <= high; got {arr.tolist()}")
    return arr.tolist()


def parse_test_set(value: Any, env: str | None = None) -> dict[str, Any] | None:
    """A test-set spec as a dict: ``{"kind": "uniform", "n": 50, "seed": 0}``,
    ``{"kind": "grid", "per_dim": 10}``, ``{"kind": "cubes"}`` (toy space), each with an
    optional ``"bounds"`` (``(d, 2)``; default: the student's task space), or
    ``{"kind": "target", "n": 100, "seed": 0, "gamma": 0.95}``: ``n`` tasks drawn from the
    env's declared target distribution, scored by discounted return (``gamma``) and success
    rate. Strings ``"uniform:50"``, ``"grid:10"``, ``"cubes"``, ``"target:100"`` are accepted;
    ``None`` or ``"none"``: no test set (no evaluations)."""
    if value is None or value == "none":
        return None
    if isinstance(value, str):
        kind, _, arg = value.partition(":")
        if kind not in TEST_SET_KINDS:
            raise ValueError(
                f"test_set must be uniform:N, grid:K, cubes, target:N or none; got {value!r}")
        value = {"kind": kind}
        if arg:
            try:
                count = int(arg)
            except ValueError:
                raise ValueError(f"test_set {kind}:N needs a whole number N; got {arg!r}") from None
            value["n" if kind in ("uniform", "target") else "per_dim"] = count
    if not isinstance(value, Mapping):
        raise TypeError(f"test_set must be a dict, a string such as 'uniform:50', or None; got {value!r}")
    value = dict(value)
    kind = value.get("kind", "uniform")
    if kind not in TEST_SET_KINDS:
        raise ValueError(f"test_set kind must be one of {list(TEST_SET_KINDS)}; got {kind!r}")
    allowed = {"uniform": {"kind", "n", "seed", "bounds"}, "grid": {"kind", "per_dim", "bounds"},
               "cubes": {"kind"}, "target": {"kind", "n", "seed", "gamma"}}[kind]
    extra = sorted(set(value) - allowed)
    if extra:
        raise ValueError(f"test_set {kind!r} takes {sorted(allowed)}; got unknown {extra}")
    out: dict[str, Any] = {"kind": kind}
    if kind == "uniform":
        out["n"] = check_int("test_set n", value.get("n", 50), 1)
        out["seed"] = check_int("test_set seed", value.get("seed", 0), 0)
    elif kind == "grid":
        out["per_dim"] = check_int("test_set per_dim", value.get("per_dim", 10), 1)
    elif kind == "target":
        out["n"] = check_int("test_set n", value.get("n", 100), 1)
        out["seed"] = check_int("test_set seed", value.get("seed", 0), 0)
        out["gamma"] = check_float("test_set gamma", value.get("gamma", 0.95), 0.0, 1.0)
    elif env != "toy":
        raise ValueError("test_set 'cubes' is for env 'toy' only")
    if value.get("bounds") is not None:
        out["bounds"] = _bounds(value["bounds"])
    return out


_UNSET: Any = object()


@dataclass(frozen=True, kw_only=True)
class RunSpec:
    """One training run, as plain data (see the module docstring).

    Fields
    ------
    env: ``"stump-tracks"``, ``"hexagon-tracks"``, ``"point-mass"``, ``"toy"`` or the
        gymnasium id of a parametric env (ids of the library's envs are stored by their short
        names). ``None``: no env described (a :class:`~teacher_student_env.run.Run` built from
        your own objects).
    total_steps: budget in student steps (>= 1); the episode that crosses it is finished.
    walker, backend: walker envs only (defaults ``"default"``, ``"box2d"``).
    task_bounds: ``(d, 2)`` ``[[low, high], ...]`` (walker envs and point-mass); None: the
        env's.
    env_kwargs: other keyword arguments of the env (plain data).
    teacher, teacher_params: a name of the ``baselines`` registry and its hyperparameters
        (merged over the env's presets, see :func:`~teacher_student_env.run.build_run`).
    student, student_params: ``"sac"`` (default), ``"ppo"``
        (:class:`~teacher_student_env.students.PPOStudent`; ``student_params["vector_envs"]``
        sets the envs of its vector evaluation, default 100 where the env id has a vector
        entry point, 0 for none) or ``"toy"`` (default for ``env="toy"``), and its parameters.
    seed: the run's seed (>= 0); components are seeded by :func:`component_seeds`.
    eval_every: steps between evaluations on the test set (at step 0, each time the counter
        passes a multiple, and at the end); None: at step 0 and at the end only.
    checkpoint_every: steps between checkpoints (and one at the end); None: ``eval_every``,
        or ``total_steps // 10`` without it (a resume keeps the run's value).
    test_set: see :func:`parse_test_set` (default uniform, 50 tasks, seed 0; ``cubes`` for
        the toy space); None: no evaluations.
    threshold: mastery threshold, raw return strictly above it (None: the env's, 230 for the
        walkers).
    device, num_threads: where the student computes (``"cpu"``/``"cuda"``, torch threads).
    """

    env: str | None = "stump-tracks"
    total_steps: int
    walker: str | None = None
    backend: str | None = None
    task_bounds: Any = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    teacher: str = "alp-gmm"
    teacher_params: dict[str, Any] = field(default_factory=dict)
    student: str | None = None
    student_params: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    eval_every: int | None = None
    checkpoint_every: int | None = None
    test_set: Any = _UNSET
    threshold: float | None = None
    device: str = "cpu"
    num_threads: int = 1

    def __post_init__(self) -> None:
        put = object.__setattr__
        env = _env_name(self.env)
        put(self, "env", env)
        put(self, "total_steps", check_int("total_steps", self.total_steps, 1))
        walker_opts = {"walker": self.walker, "backend": self.backend}
        if env in WALKER_ENVS:
            put(self, "walker", _name(self.walker or "default", "walker"))
            put(self, "backend", _name(self.backend or "box2d", "backend"))
        elif any(v is not None for v in walker_opts.values()):
            raise ValueError(f"walker and backend apply to the walker envs {list(WALKER_ENVS)} only; "
                             f"env is {env!r}")
        if env == "toy" and self.task_bounds is not None:
            raise ValueError("task_bounds does not apply to env 'toy' (the toy space is [0, 1]^d)")
        put(self, "task_bounds", _bounds(self.task_bounds))
        put(self, "env_kwargs", _plain_params(self.env_kwargs, "env_kwargs"))
        for key in ("walker", "backend", "task_bounds", "render_mode"):
            if key in self.env_kwargs:
                raise ValueError(f"env_kwargs must not hold {key!r}: use the field of that name"
                                 if key != "render_mode" else "env_kwargs must not set render_mode")
        put(self, "teacher", _name(self.teacher, "teacher"))
        put(self, "teacher_params", _plain_params(self.teacher_params, "teacher_params"))
        student = self.student if self.student is not None else ("toy" if env == "toy" else "sac")
        put(self, "student", _name(student, "student"))
        if env == "toy" and self.student != "toy":
            raise ValueError(f"env 'toy' goes with student 'toy'; got student {self.student!r}")
        if self.student == "toy" and env not in ("toy", None):
            raise ValueError(f"student 'toy' goes with env 'toy'; got env {env!r}")
        put(self, "student_params", _plain_params(self.student_params, "student_params"))
        seed = check_seed(self.seed, allow_none=False)
        put(self, "seed", seed)
        if self.eval_every is not None:
            put(self, "eval_every", check_int("eval_every", self.eval_every, 1))
        if self.checkpoint_every is not None:
            put(self, "checkpoint_every", check_int("checkpoint_every", self.checkpoint_every, 1))
        ts = self.test_set
        if ts is _UNSET:
            ts = {"kind": "cubes"} if env == "toy" else {"kind": "uniform", "n": 50, "seed": 0}
        put(self, "test_set", parse_test_set(ts, env))
        if self.threshold is not None:
            put(self, "threshold", check_float("threshold", self.threshold))
        if not isinstance(self.device, str) or not self.device:
            raise TypeError(f"device must be a string such as 'cpu' or 'cuda'; got {self.device!r}")
        put(self, "num_threads", check_int("num_threads", self.num_threads, 1))

    # ------------------------------------------------------------------ derived
    @property
    def env_id(self) -> str | None:
        """The gymnasium id (None for ``toy`` and for no env)."""
        if self.env is None:
            return None
        return ENVS.get(self.env, self.env) if self.env in ENVS else self.env

    @property
    def resolved_checkpoint_every(self) -> int:
        """``checkpoint_every``, or its default (``eval_every``, else ``total_steps // 10``)."""
        if self.checkpoint_every is not None:
            return self.checkpoint_every
        if self.eval_every is not None:
            return self.eval_every
        return max(1, self.total_steps // 10)

    def seeds(self) -> dict[str, int]:
        """:func:`component_seeds` of this run's seed."""
        return component_seeds(self.seed)

    # ------------------------------------------------------------------ plain data
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data (every field)."""
        return {f.name: copy.deepcopy(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunSpec:
        """Inverse of :meth:`to_dict`; unknown fields are a ValueError naming them."""
        if not isinstance(data, Mapping):
            raise TypeError(f"a run spec must be a mapping; got {type(data).__name__}")
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown run spec field(s) {unknown}; known: {sorted(names)}")
        if "total_steps" not in data:
            raise ValueError("a run spec needs total_steps (the budget in student steps)")
        return cls(**dict(data))

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    def replace(self, **changes: Any) -> RunSpec:
        """A copy with ``changes`` applied (validated again)."""
        return type(self).from_dict({**self.to_dict(), **changes})

    def differences(self, other: RunSpec, *, ignore: tuple[str, ...] = ()) -> list[str]:
        """Names of the fields whose values differ from ``other``'s (``ignore`` left out)."""
        a, b = self.to_dict(), other.to_dict()
        return [k for k in a if k not in ignore and a[k] != b[k]]
