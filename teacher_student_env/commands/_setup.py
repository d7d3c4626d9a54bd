"""What ``tse train`` and ``tse evaluate`` share: turning a run *spec* into objects.

A spec is plain data, stored in a run's ``config.json`` under ``extra.spec``::

    {"env": "stump-tracks", "env_kwargs": {"walker": "default", "backend": "box2d",
     "task_bounds": null}, "teacher": "alp-gmm", "teacher_params": {...},
     "student": "sac", "student_params": {...}, "seed": 0, "device": "cpu",
     "num_threads": 1, "test_set": "uniform:50", "test_seed": 0, "threshold": 230.0}

Seeds: the teacher gets ``seed``, the student ``seed + 1`` (recorded in the config).
"""

from __future__ import annotations

import functools
import json
from typing import Any

import numpy as np

#: ``--env`` names -> gymnasium ids (``toy`` is the toy space of Appendix A, no gymnasium env).
ENVS: dict[str, str | None] = {
    "stump-tracks": "teacher_student_env/StumpTracks-v0",
    "hexagon-tracks": "teacher_student_env/HexagonTracks-v0",
    "point-mass": "teacher_student_env/PointMassReach-v0",
    "toy": None,
}
WALKER_ENVS = ("stump-tracks", "hexagon-tracks")
#: The original implementation's return scaling for teachers on the walkers.
WALKER_REWARD_BOUNDS = (-150.0, 350.0)
STUDENTS = ("sac", "toy")


def parse_value(text: str) -> Any:
    """A command-line value: JSON when it parses (``256``, ``1e-3``, ``[64, 64]``, ``null``,
    ``true``), else the string itself."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_params(items: list[str] | None, flag: str) -> dict[str, Any]:
    """``["fit_rate=100", "n_components=[2,10]"]`` -> ``{"fit_rate": 100, ...}``."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"{flag} takes NAME=VALUE; got {item!r}")
        out[key.strip().replace("-", "_")] = parse_value(value)
    return out


def parse_count(text: str, flag: str) -> int:
    """``"2e6"`` or ``"2000000"`` -> 2000000 (a positive whole number)."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{flag} must be a number such as 2e6; got {text!r}") from None
    if not value.is_integer() or value < 1:
        raise ValueError(f"{flag} must be a whole number >= 1; got {text!r}")
    return int(value)


def parse_bounds(text: str | None) -> list[list[float]] | None:
    """``--task-bounds``: JSON ``[[0, 4], [0, 6]]`` or ``0:4,0:6``; None stays None."""
    if text is None:
        return None
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        try:
            value = [[float(x) for x in pair.split(":")] for pair in text.split(",")]
        except ValueError:
            raise ValueError(
                f"--task-bounds must look like '[[0, 4], [0, 6]]' or '0:4,0:6'; got {text!r}"
            ) from None
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"--task-bounds must be [low, high] pairs; got {text!r}")
    return arr.tolist()


def env_factory(spec: dict[str, Any]):
    """A zero-argument callable making the spec's gymnasium env (None for ``toy``)."""
    name = spec["env"]
    if name not in ENVS:
        raise ValueError(f"--env must be one of {sorted(ENVS)}; got {name!r}")
    env_id = ENVS[name]
    if env_id is None:
        return None
    import gymnasium as gym

    import teacher_student_env  # noqa: F401  (registers the ids)

    kwargs = {k: v for k, v in (spec.get("env_kwargs") or {}).items() if v is not None}
    return functools.partial(gym.make, env_id, **kwargs)


def build_student(spec: dict[str, Any]) -> Any:
    """The spec's student (``sac`` on the env, or ``toy`` for the toy space)."""
    params = dict(spec.get("student_params") or {})
    seed = int(spec["seed"]) + 1
    if spec["env"] == "toy":
        if spec["student"] != "toy":
            raise ValueError("--env toy goes with --student toy")
        from teacher_student_env.toy import ToyStudent

        return ToyStudent(seed=seed, **params)
    if spec["student"] != "sac":
        raise ValueError(f"--student {spec['student']!r} does not fit --env {spec['env']}; use sac")
    from teacher_student_env.students import SACStudent

    return SACStudent(
        env_factory(spec), seed=seed, device=spec.get("device", "cpu"),
        num_threads=spec.get("num_threads", 1), **params,
    )


def build_teacher(spec: dict[str, Any], task_space: Any) -> Any:
    """The spec's teacher from ``baselines.make`` (walkers: ``reward_bounds=(-150, 350)``
    unless the spec overrides it)."""
    import baselines

    params = dict(spec.get("teacher_params") or {})
    if "reward_bounds" not in params and spec["env"] in WALKER_ENVS:
        params["reward_bounds"] = list(WALKER_REWARD_BOUNDS)
    if params.get("reward_bounds") is not None:
        params["reward_bounds"] = tuple(params["reward_bounds"])
    return baselines.make(spec["teacher"], task_space, seed=int(spec["seed"]), **params)


def default_threshold(spec: dict[str, Any], student: Any) -> float:
    """Walkers: 230 (the paper); toy: a cube holding more than 75 tasks (reward > 0.765);
    others: the env's ``mastered_threshold`` (strictly above it counts as mastered)."""
    if spec["env"] == "toy":
        return 0.765
    env = getattr(student, "env", None)
    thr = getattr(getattr(env, "unwrapped", None), "mastered_threshold", None)
    return float(thr) if thr is not None else 230.0


def build_test_set(spec: dict[str, Any], student: Any):
    """``uniform:N`` (seeded by ``test_seed``), ``grid:K``, or for the toy space ``cubes``
    (one task at the centre of each cube)."""
    from teacher_student_env.evaluation import TestSet

    text = spec.get("test_set") or ("cubes" if spec["env"] == "toy" else "uniform:50")
    kind, _, arg = text.partition(":")
    space = student.task_space
    if kind == "uniform":
        return TestSet.uniform(space, n=int(arg or 50), seed=int(spec.get("test_seed", 0)))
    if kind == "grid":
        return TestSet.grid(space, per_dim=int(arg or 10))
    if kind == "cubes" and spec["env"] == "toy":
        k, n = student.cubes_per_dim, student.n_dims
        centres = (np.arange(k) + 0.5) / k
        grids = np.meshgrid(*([centres] * n), indexing="ij")
        tasks = np.stack([g.ravel() for g in grids], axis=1)
        extra = np.full((tasks.shape[0], space.shape[0] - n), 0.5)
        return TestSet(space, np.hstack([tasks, extra]), "cubes", {"cubes_per_dim": k})
    raise ValueError(f"--test-set must be uniform:N or grid:K (or cubes for --env toy); got {text!r}")
