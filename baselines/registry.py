"""Teacher registry: build any teacher by name.

>>> import baselines
>>> from teacher_student_env import make_task_space
>>> teacher = baselines.make("alp-gmm", make_task_space([0, 0], [1, 1]), seed=0, fit_rate=100)
>>> teacher.sample_task().shape
(2,)
>>> names = baselines.names()  # the built-in teachers, sorted (yours join them when registered)
>>> names == sorted(names) and {"alp-gmm", "covar-gmm", "oracle", "random", "riac"} <= set(names)
True

An entry is either a :class:`teacher_student_env.Teacher` subclass or a lazy
``"package.module:ClassName"`` string, imported on first use (so that teachers with heavy
dependencies, such as a torch-based one, cost nothing at ``import baselines``). Names are
case-insensitive and ``_`` equals ``-`` (``"ALP_GMM"`` is ``"alp-gmm"``).

The process-wide registry behind :func:`make`, :func:`names` and :func:`register` is the one
deliberate piece of module-level state of the package (as ``gymnasium``'s env registry);
:class:`TeacherRegistry` instances can be made for isolated use.
"""

from __future__ import annotations

import importlib
from typing import Any

from teacher_student_env.teacher import Teacher

__all__ = ["TeacherRegistry", "default_registry", "make", "names", "register", "teacher_class"]

#: The built-in teachers (the paper's five, the RL teacher, GoalGAN, Setter-Solver), imported lazily.
BUILTIN: dict[str, str] = {
    "random": "baselines.random_teacher:RandomTeacher",
    "oracle": "baselines.oracle:OracleTeacher",
    "riac": "baselines.riac:RIAC",
    "covar-gmm": "baselines.covar_gmm:CovarGMM",
    "alp-gmm": "baselines.alp_gmm:ALPGMM",
    "cell-lp": "baselines.cell_lp:CellLP",
    "rl-teacher": "baselines.rl_teacher:RLTeacher",
    "rl-teacher-v1": "baselines.rl_teacher:RLTeacherV1",
    "rl-teacher-v2": "baselines.rl_teacher:RLTeacherV2",
    "adr": "baselines.adr:ADR",
    "spdl": "baselines.spdl:SPDL",
    "target": "baselines.target_teacher:TargetTeacher",
    "currot": "baselines.currot:CURROT",
    "robust-plr": "baselines.plr:RobustPLR",
    "accel": "baselines.plr:ACCEL",
    "sfl": "baselines.sfl:SFL",
    "goal-gan": "baselines.goal_gan:GoalGAN",
    "setter-solver": "baselines.setter_solver:SetterSolver",
}

#: Variants registered as specs: an entry point and keyword defaults over it (a lazy
#: ``"module:NAME"`` dict), as gymnasium registers env ids; not subclasses.
BUILTIN_SPECS: dict[str, tuple[str, str]] = {
    "plr": ("baselines.plr:RobustPLR", "baselines.plr:PLR_DEFAULTS"),  # Jiang et al. 2021
}


def _key(name: Any) -> str:
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"teacher name must be a non-empty string; got {name!r}")
    return name.strip().lower().replace("_", "-")


class TeacherRegistry:
    """A name -> teacher-class table with lazy ``"module:Class"`` entries."""

    def __init__(self, entries: dict[str, type | str] | None = None,
                 specs: dict[str, tuple[type | str, dict[str, Any] | str]] | None = None) -> None:
        self._entries: dict[str, type | str] = {}
        self._defaults: dict[str, dict[str, Any] | str] = {}
        for name, target in (entries or {}).items():
            self.register(name, target)
        for name, (target, defaults) in (specs or {}).items():
            self.register(name, target, defaults=defaults)

    def register(self, name: str, cls: type | str, *, overwrite: bool = False,
                 defaults: dict[str, Any] | str | None = None) -> None:
        """Add ``cls`` (a Teacher subclass or a ``"module:Class"`` string) under ``name``,
        with optional keyword ``defaults`` (a dict, or a lazy ``"module:NAME"`` dict): a
        variant of a class registered as a spec, whose instances carry ``name``.

        Raises ValueError when the name is taken (unless ``overwrite``) or a string is not of
        the ``"module:Class"`` form, TypeError when ``cls`` is neither a class nor a string.
        """
        if defaults is not None and not isinstance(defaults, (dict, str)):
            raise TypeError(f"defaults must be a dict, a 'module:NAME' string or None; got {defaults!r}")
        key = _key(name)
        if key in self._entries and not overwrite:
            raise ValueError(
                f"teacher name {key!r} is already registered; pass overwrite=True to replace it"
            )
        if isinstance(cls, str):
            module, sep, attr = cls.partition(":")
            if not sep or not module or not attr:
                raise ValueError(f"a lazy entry must look like 'package.module:ClassName'; got {cls!r}")
        elif not (isinstance(cls, type) and issubclass(cls, Teacher)):
            raise TypeError(
                f"cls must be a subclass of teacher_student_env.Teacher or a 'module:Class' "
                f"string; got {cls!r}"
            )
        self._entries[key] = cls
        if defaults is None:
            self._defaults.pop(key, None)
        else:
            self._defaults[key] = defaults

    def defaults(self, name: str) -> dict[str, Any]:
        """The keyword defaults registered with ``name`` (a copy; {} for a plain class)."""
        key = _key(name)
        d = self._defaults.get(key)
        if isinstance(d, str):
            module, _, attr = d.partition(":")
            d = dict(getattr(importlib.import_module(module), attr))
            self._defaults[key] = d
        return dict(d or {})

    def names(self) -> list[str]:
        """The registered names, sorted."""
        return sorted(self._entries)

    def teacher_class(self, name: str) -> type[Teacher]:
        """The class registered under ``name`` (importing a lazy entry on first use).

        Raises ValueError for an unknown name (listing the known ones), ImportError, naming
        the entry, when a lazy entry cannot be imported, and TypeError when it names something
        that is not a Teacher subclass.
        """
        key = _key(name)
        if key not in self._entries:
            raise ValueError(f"unknown teacher {name!r}; known teachers: {self.names()}")
        target = self._entries[key]
        if isinstance(target, str):
            module, _, attr = target.partition(":")
            try:
                cls = getattr(importlib.import_module(module), attr)
            except ImportError as exc:
                raise ImportError(f"teacher {key!r} ({target}) could not be imported: {exc}") from exc
            except AttributeError:
                raise ImportError(f"teacher {key!r}: module {module!r} has no {attr!r}") from None
            if not (isinstance(cls, type) and issubclass(cls, Teacher)):
                raise TypeError(f"teacher {key!r}: {target} is not a Teacher subclass")
            self._entries[key] = cls
            return cls
        return target

    def make(self, name: str, task_space: Any = None, seed: int | None = 0, *, knowledge: Any = None,
             **hyperparameters: Any) -> Teacher:
        """Build the teacher registered under ``name`` on ``task_space``.

        ``seed`` seeds the teacher's generator (0 by default, so runs are reproducible);
        ``hyperparameters`` are passed to its constructor (unknown ones: ValueError).
        ``knowledge``: an env (class or instance, wrapped or not), a student (the toy student,
        or one with an ``env``) or a ``teacher_defaults`` dict; what it declares for this
        teacher (``success_threshold``, ``initial_distribution``, ``reward_bounds``, ...) fills
        the parameters not given, exactly as the run builder does. ``task_space`` may then be
        left out: the knowledge source's ``task_space`` is used.
        """
        key = _key(name)
        cls = self.teacher_class(name)
        if knowledge is not None:
            from teacher_student_env.knowledge import declared_knowledge, teacher_params_for

            if task_space is None:
                task_space = _task_space_of(knowledge)
            declared = declared_knowledge(knowledge, task_space)
            hyperparameters = teacher_params_for(name, cls, declared, hyperparameters)
        elif task_space is None:
            raise TypeError(f"make({name!r}) needs a task_space (or knowledge= an env or student that has one)")
        teacher = cls(task_space, seed=seed, **{**self.defaults(name), **hyperparameters})
        if key in self._defaults:
            teacher.name = key  # a spec: its snapshots and state name the variant
        return teacher

    def __contains__(self, name: object) -> bool:
        try:
            return _key(name) in self._entries
        except ValueError:
            return False


#: The process-wide registry used by :func:`make`, :func:`names` and :func:`register`.
default_registry = TeacherRegistry(BUILTIN, BUILTIN_SPECS)


def make(name: str, task_space: Any = None, seed: int | None = 0, *, knowledge: Any = None,
         **hyperparameters: Any) -> Teacher:
    """Build a registered teacher: ``make("alp-gmm", space, seed=0, fit_rate=250)``.

    ``make("spdl", knowledge=env)`` (or ``knowledge=student``) builds it with what the env declares
    for teachers (``teacher_defaults``) under the hyperparameters given, on the env's task space.
    Unknown names raise ValueError listing the known ones.
    """
    return default_registry.make(name, task_space, seed=seed, knowledge=knowledge, **hyperparameters)


def _task_space_of(source: Any) -> Any:
    """The task space of a knowledge source: its ``task_space``, or its unwrapped env's."""
    for obj in (source, getattr(source, "unwrapped", None), getattr(source, "env", None)):
        space = getattr(obj, "task_space", None)
        if space is not None and not callable(space):
            return space
    raise TypeError(
        f"knowledge={type(source).__name__} has no task_space: pass task_space= as well"
    )


def names() -> list[str]:
    """Names of the registered teachers (the five baselines plus any registered since)."""
    return default_registry.names()


def register(name: str, cls: type | str, *, overwrite: bool = False,
             defaults: dict[str, Any] | str | None = None) -> None:
    """Register a Teacher subclass (or a lazy ``"module:Class"`` string) under ``name``, with
    optional keyword ``defaults`` (a spec); :func:`make` then builds it like a baseline."""
    default_registry.register(name, cls, overwrite=overwrite, defaults=defaults)


def teacher_class(name: str) -> type[Teacher]:
    """The class registered under ``name``."""
    return default_registry.teacher_class(name)
