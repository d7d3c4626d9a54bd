"""The run builder: the one place that turns a :class:`RunSpec` into objects.

``build_run(spec)`` makes the student (and through it the env), the teacher and the test set,
seeded by :func:`~teacher_student_env.run.spec.component_seeds`, and resolves the mastery
threshold. ``tse train``, ``tse bench`` and the Python API all call it, so they build and
seed runs the same way.

Teacher presets come from the environment. A parametric env class (and the toy student
class) may declare ``teacher_defaults(cls, task_space) -> {key: {param: value}}`` where a key
is a teacher's registry name (e.g. ``"oracle"``) or ``"*"`` (knowledge for every teacher:
``return_bounds``, ``success_threshold``, ``initial_distribution``, ``target_distribution``).
The teacher's parameters are, from lowest to highest precedence:

1. the ``"*"`` entry, keeping only the names the teacher's constructor accepts;
2. the entry of the teacher's name;
3. the spec's ``teacher_params`` (yours).

The walkers declare the original implementation's return scaling ``return_bounds=(-150,
350)`` for every teacher and, for the Oracle, raw returns (``return_bounds=None``), the
paper's threshold 230 and its expert direction (Stump Tracks: ``(+1, -1)``, from low stumps
far apart towards high stumps close together).

A teacher with ``set_value_fn`` (SPDL, Robust PLR, ACCEL, PLR) gets the student's value estimate
(:func:`teacher_student_env.student.value_function`) when the student has one, the PLR family
also its per-step values (``last_episode_values``), and every teacher with ``declare_units``
the units of the student's returns and values; numbers of different units are never
compared (:mod:`teacher_student_env.units`).

A teacher with ``set_antagonist`` (PAIRED) gets a second student built from the same spec
(same kind, env and ``student_params``), seeded with :func:`antagonist_seed`.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..evaluation import TestSet
from ..knowledge import declared_knowledge, teacher_params_for
from .spec import WALKER_ENVS, RunSpec
from .user_modules import is_factory_ref

__all__ = ["Run", "antagonist_seed", "build_run", "teacher_params_for"]

#: The toy student's mastery threshold: a cube holding more than 75 tasks (reward > 0.765).
TOY_THRESHOLD = 0.765


@dataclass
class Run:
    """A run's objects: what :func:`build_run` returns and :func:`~teacher_student_env.run.train`
    drives.

    ``spec`` describes the run (its schedule and budget are the driver's); ``teacher`` and
    ``student`` are the objects the loop uses, ``test_set`` the evaluation tasks (None: no
    evaluations), ``threshold`` the mastery threshold (raw return, strictly above),
    ``teacher_params`` the teacher's parameters after the presets were merged (for the
    record), ``env_factory`` a zero-argument callable making the env (None for the toy).
    """

    spec: RunSpec
    teacher: Any
    student: Any
    test_set: TestSet | None = None
    threshold: float = 230.0
    teacher_params: dict[str, Any] = field(default_factory=dict)
    env_factory: Callable[[], Any] | None = None

    @classmethod
    def from_objects(
        cls,
        teacher: Any,
        student: Any,
        *,
        total_steps: int,
        test_set: TestSet | None = None,
        threshold: float | None = None,
        seed: int = 0,
        eval_every: int | None = None,
        checkpoint_every: int | None = None,
    ) -> Run:
        """A run of your own teacher and student objects (built and seeded by you).

        The spec records the teacher's ``name`` and the student's class name, with no env;
        the test set object is saved to ``test_set.json``. ``threshold`` (mastered: return
        strictly above it) defaults to the student's ``mastered_threshold`` (the toy student:
        0.765), else its env's (``student.env``, e.g. PointMassReach: 50), else 230 (the
        walkers').
        """
        if threshold is None:
            threshold = _object_threshold(student)
        spec = RunSpec(
            env=None, total_steps=total_steps, teacher=str(getattr(teacher, "name", type(teacher).__name__)),
            student=type(student).__name__, seed=seed, eval_every=eval_every,
            checkpoint_every=checkpoint_every, test_set=None, threshold=threshold,
        )
        return cls(spec=spec, teacher=teacher, student=student, test_set=test_set,
                   threshold=float(spec.threshold))


def _object_threshold(student: Any) -> float:
    """The mastery threshold a student object declares (itself, then its env), else 230."""
    thr = getattr(student, "mastered_threshold", None)
    env = getattr(student, "env", None)
    if thr is None and env is not None:
        thr = getattr(getattr(env, "unwrapped", env), "mastered_threshold", None)
    return 230.0 if thr is None else float(thr)


def _env_kwargs(spec: RunSpec) -> dict[str, Any]:
    kwargs = dict(spec.env_kwargs)
    if spec.env in WALKER_ENVS:
        kwargs.update(walker=spec.walker, backend=spec.backend)
        if spec.task_bounds is not None:
            kwargs["task_bounds"] = spec.task_bounds
    elif spec.task_bounds is not None:
        if spec.env == "point-mass":  # PointMassReach takes (low, high)
            b = np.asarray(spec.task_bounds)
            kwargs["task_bounds"] = (b[:, 0].tolist(), b[:, 1].tolist())
        else:
            kwargs["task_bounds"] = spec.task_bounds
    return kwargs


def _make_test_set(spec: RunSpec, student: Any,
                   declared: dict[str, dict[str, Any]] | None = None) -> TestSet | None:
    from ..spaces import make_task_space

    ts = spec.test_set
    if ts is None:
        return None
    space = student.task_space
    if ts["kind"] == "target":
        target = (declared or {}).get("*", {}).get("target_distribution")
        if target is None:
            raise ValueError(f"test_set 'target' needs a target distribution; env {spec.env!r} "
                             "declares none (teacher_defaults '*' target_distribution)")
        ts_ = TestSet.from_distribution(space, target, n=ts["n"], seed=ts["seed"])
        return TestSet(space, ts_.tasks, "target", {**ts_.params, "gamma": ts["gamma"]})
    if ts.get("bounds") is not None:
        b = np.asarray(ts["bounds"], dtype=np.float64)
        if b.shape[0] != space.shape[0]:
            raise ValueError(f"test_set bounds have {b.shape[0]} dimensions; the task space has "
                             f"{space.shape[0]}")
        from ..spaces import dim_names

        space = make_task_space(b[:, 0], b[:, 1], dim_names(student.task_space))
    if ts["kind"] == "uniform":
        return TestSet.uniform(space, n=ts["n"], seed=ts["seed"])
    if ts["kind"] == "grid":
        return TestSet.grid(space, per_dim=ts["per_dim"])
    k, n = student.cubes_per_dim, student.n_dims
    centres = (np.arange(k) + 0.5) / k
    grids = np.meshgrid(*([centres] * n), indexing="ij")
    tasks = np.stack([g.ravel() for g in grids], axis=1)
    extra = np.full((tasks.shape[0], space.shape[0] - n), 0.5)
    return TestSet(space, np.hstack([tasks, extra]), "cubes", {"cubes_per_dim": k})


def _check_student_params(cls: type, params: dict[str, Any], what: str,
                          builder_set: tuple[str, ...] = ("seed",)) -> None:
    """ValueError naming each unknown student parameter and the allowed ones (those of
    ``cls``'s constructor, less the ones the builder sets itself)."""

    sig = inspect.signature(cls.__init__)
    config_class = getattr(cls, "config_class", None)  # PPOStudent: its PPOConfig's fields
    if config_class is None and any(p.kind == p.VAR_KEYWORD for p in sig.parameters.values()):
        return  # the constructor takes any keyword: it checks them itself
    allowed = sorted({n for n, p in sig.parameters.items()
                      if n != "self" and n not in builder_set
                      and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}
                     | (set(config_class.fields() if config_class is not None else ()) - set(builder_set)))
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ValueError(f"student_params for {what}: unknown parameter(s) {unknown}; "
                         f"allowed: {allowed}")


def _make_student(spec: RunSpec, seed: int) -> tuple[Any, Any, Callable[[], Any] | None]:
    """``(student, the object declaring teacher defaults and ``mastered_threshold``, env
    factory)``: the toy student itself (its declaration depends on its skill profile), or a
    gymnasium env's class."""
    params = dict(spec.student_params)
    if spec.student == "toy":
        from ..toy import ToyStudent

        _check_student_params(ToyStudent, params, "the toy student")
        try:
            student = ToyStudent(seed=seed, **params)
        except TypeError as exc:
            raise ValueError(f"student_params for the toy student: {exc}") from None
        # the instance declares (its profile sets reward bounds and thresholds)
        return student, student, None
    if spec.student not in ("sac", "ppo") and not is_factory_ref(spec.student):
        raise ValueError(f"student must be 'sac', 'ppo', 'toy' or 'module:factory' (your own); "
                         f"got {spec.student!r}")
    if spec.env is None or spec.env == "toy":
        raise ValueError(f"student {spec.student!r} needs a gymnasium env; got env {spec.env!r}")
    import gymnasium

    import teacher_student_env  # noqa: F401 (registers the env ids)

    factory = functools.partial(gymnasium.make, spec.env_id, **_env_kwargs(spec))
    probe = factory()  # the env class (its declarations) and a check of the kwargs
    env_cls = type(probe.unwrapped)
    probe.close()
    import logging

    if spec.student == "ppo":
        return _make_ppo(spec, seed, params, factory), env_cls, factory
    if is_factory_ref(spec.student):
        return _make_user_student(spec, seed, params, factory), env_cls, factory
    from ..students import SACStudent

    logging.getLogger("torchrl").setLevel(logging.WARNING)  # no INFO line per replay buffer
    _check_student_params(SACStudent, params, "SAC", ("seed", "env", "device", "num_threads"))
    try:
        student = SACStudent(factory, seed=seed, device=spec.device, num_threads=spec.num_threads,
                             **params)
    except TypeError as exc:
        raise ValueError(f"student_params for SAC: {exc}") from None
    return student, env_cls, factory


def _make_user_student(spec: RunSpec, seed: int, params: dict[str, Any],
                       factory: Callable[[], Any]) -> Any:
    """``spec.student`` = ``"module:callable"``: ``callable(env_factory, seed=seed,
    **student_params)`` (``env_factory()`` makes the run's gymnasium env), plus ``device`` and
    ``num_threads`` when the callable takes them; the result must be a Student (``task_space``
    and ``run_episode``)."""
    from .user_modules import resolve_factory

    make = resolve_factory(spec.student)
    try:
        sig = inspect.signature(make)
        takes_any = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
        extra = {k: v for k, v in (("device", spec.device), ("num_threads", spec.num_threads))
                 if takes_any or k in sig.parameters}
    except (TypeError, ValueError):
        extra = {}
    try:
        student = make(factory, seed=seed, **extra, **params)
    except TypeError as exc:
        raise ValueError(f"student {spec.student!r} with student_params {sorted(params)}: "
                         f"{exc}") from None
    missing = [a for a in ("task_space", "run_episode") if not hasattr(student, a)]
    if missing:
        raise TypeError(f"student factory {spec.student!r} returned a {type(student).__name__}, "
                        f"which lacks {missing}: a Student needs task_space and run_episode")
    return student


def _make_ppo(spec: RunSpec, seed: int, params: dict[str, Any], factory: Callable[[], Any]) -> Any:
    """A PPOStudent; its vector env (for evaluations) from the id's vector entry point."""
    import gymnasium

    from ..checks import check_int
    from ..students import PPOStudent

    has_vec = getattr(gymnasium.spec(spec.env_id), "vector_entry_point", None) is not None
    n_vec = check_int("student_params vector_envs", params.pop("vector_envs", 100 if has_vec else 0), 0)
    if n_vec and not has_vec:
        raise ValueError(f"student_params vector_envs: env {spec.env_id!r} has no vector entry point")
    vec = (gymnasium.make_vec(spec.env_id, num_envs=n_vec, vectorization_mode="vector_entry_point",
                              **_env_kwargs(spec)) if n_vec else None)
    _check_student_params(PPOStudent, params, "PPO",
                          ("seed", "env", "device", "num_threads", "vector_env", "num_envs"))
    try:
        return PPOStudent(factory, vector_env=vec, seed=seed, device=spec.device,
                          num_threads=spec.num_threads, num_envs=spec.num_envs, **params)
    except TypeError as exc:
        raise ValueError(f"student_params for PPO: {exc}") from None


def _threshold(spec: RunSpec, source: Any) -> float:
    if spec.threshold is not None:
        return spec.threshold
    thr = getattr(source, "mastered_threshold", None)
    if thr is None and spec.student == "toy":
        thr = TOY_THRESHOLD
    if thr is None and spec.test_set is not None and spec.test_set["kind"] == "target":
        # target evaluations are scored by discounted return and success rate; percent_mastered
        # then counts (undiscounted) returns above the env's success_threshold, a side metric
        thr = getattr(source, "success_threshold", None)
    if thr is None:
        if spec.test_set is None:
            return 230.0
        raise ValueError(f"env {spec.env!r} declares no mastered_threshold: give the spec a threshold")
    return float(thr)


def build_run(spec: RunSpec) -> Run:
    """The objects of ``spec`` (see the module docstring): student, teacher, test set.

    Raises ValueError naming the field when the spec cannot be built (unknown teacher or
    student, a student parameter the student does not take, ...).
    """
    if not isinstance(spec, RunSpec):
        raise TypeError(f"spec must be a RunSpec; got {type(spec).__name__}")
    if spec.env is None:
        raise ValueError("the spec names no env: build your own objects and use Run.from_objects")
    import baselines

    seeds = spec.seeds()
    student, source, factory = _make_student(spec, seeds["student"])
    declared = declared_knowledge(source, student.task_space)
    teacher_cls = baselines.teacher_class(spec.teacher)
    params = teacher_params_for(spec.teacher, teacher_cls, declared, dict(spec.teacher_params))
    teacher = baselines.make(spec.teacher, student.task_space, seed=seeds["teacher"], **params)
    _connect_value_fn(teacher, student)
    _connect_antagonist(teacher, spec)
    return Run(spec=spec, teacher=teacher, student=student, test_set=_make_test_set(spec, student, declared),
               threshold=_threshold(spec, source), teacher_params=params, env_factory=factory)


def _connect_value_fn(teacher: Any, student: Any) -> None:
    """Connect the student's units and values to a teacher that compares them.

    * ``declare_units(returns=...)``: the unit of the student's returns (``return_unit``,
      :mod:`teacher_student_env.units`);
    * ``set_value_fn(fn, unit=...)`` (SPDL, the PLR family): the student's optional
      ``value(tasks)`` with its ``value_unit``;
    * ``set_episode_values_fn(fn, unit=...)`` (the PLR family): its optional
      ``last_episode_values()`` (per-step rewards and values, for dcd's GAE scores).

    A teacher that compares numbers of different units raises a ValueError naming both (e.g.
    SPDL told to use a SAC critic's discounted values against the walkers' undiscounted
    threshold of 230). A teacher whose score needs values (``needs_values``) from a student
    without any raises a ValueError here, before training."""
    from ..student import episode_values_function, value_function
    from ..units import return_unit, value_unit

    declare = getattr(teacher, "declare_units", None)
    if callable(declare):
        declare(returns=return_unit(student), check=False)  # checked once all are connected
    fn = value_function(student)
    v_unit = value_unit(student) if fn is not None else None
    # the per-step values first: with them the PLR family never compares R with V(s_0)
    ep_setter = getattr(teacher, "set_episode_values_fn", None)
    ep_fn = episode_values_function(student)
    if callable(ep_setter) and ep_fn is not None and v_unit is not None:
        ep_setter(ep_fn, unit=v_unit)
    setter = getattr(teacher, "set_value_fn", None)
    if callable(setter) and fn is not None and v_unit is not None:
        setter(fn, unit=v_unit)
    check = getattr(teacher, "check_units", None)
    if callable(check):
        check()
    if getattr(teacher, "needs_values", False) and getattr(teacher, "value_fn", None) is None \
            and getattr(teacher, "episode_values_fn", None) is None:
        raise ValueError(
            f"teacher {getattr(teacher, 'name', type(teacher).__name__)!r} scores with "
            f"score={getattr(teacher, 'score', None)!r}, which needs the student's values; "
            f"{type(student).__name__} gives none with a declared unit (value_unit). Pass "
            "teacher_params={'score': 'learning_progress'} (|R - R_prev|), or a student with a "
            "critic")


#: The ``SeedSequence`` spawn key of the antagonist's seed (beyond the run's components).
ANTAGONIST_SPAWN_KEY = 1000


def antagonist_seed(seed: int) -> int:
    """The seed of PAIRED's antagonist in a run of ``seed``: child ``ANTAGONIST_SPAWN_KEY`` of
    ``numpy.random.SeedSequence(seed)``, independent of the teacher's and student's seeds."""
    return int(np.random.SeedSequence(seed, spawn_key=(ANTAGONIST_SPAWN_KEY,)).generate_state(1, np.uint32)[0])


def _connect_antagonist(teacher: Any, spec: RunSpec) -> None:
    """A teacher with ``set_antagonist`` (PAIRED) gets a second student of the spec's kind."""
    setter = getattr(teacher, "set_antagonist", None)
    if callable(setter):
        antagonist, _, _ = _make_student(spec, antagonist_seed(spec.seed))
        setter(antagonist)
