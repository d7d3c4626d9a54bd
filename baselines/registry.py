"""Teacher registry: build any teacher by name, from specs (as gymnasium's ``EnvSpec``).

>>> import baselines
>>> from teacher_student_env import make_task_space
>>> teacher = baselines.make("alp-gmm", make_task_space([0, 0], [1, 1]), seed=0, fit_rate=100)
>>> teacher.sample_task().shape
(2,)
>>> names = baselines.names()  # the built-in teachers, sorted (yours join them when registered)
>>> names == sorted(names) and {"alp-gmm", "covar-gmm", "oracle", "random", "riac"} <= set(names)
True
>>> baselines.spec("accel").entry_point, baselines.default_registry.defaults("accel")["mutation"]
('baselines.plr:RobustPLR', True)

Every name is a :class:`TeacherSpec`: an entry point (a :class:`teacher_student_env.Teacher`
subclass, or a lazy ``"package.module:ClassName"`` string imported on first use, so that
teachers with heavy dependencies cost nothing at ``import baselines``), keyword defaults over
it (a variant is a spec, not a subclass: ``accel`` is Robust PLR with mutation), and what the
teacher tables print (the paper, the expert knowledge it is told, its extra). Names are
case-insensitive and ``_`` equals ``-`` (``"ALP_GMM"`` is ``"alp-gmm"``).

The process-wide registry behind :func:`make`, :func:`names`, :func:`spec` and
:func:`register` is the one deliberate piece of module-level state of the package (as
``gymnasium``'s env registry); :class:`TeacherRegistry` instances can be made for isolated use.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from teacher_student_env.teacher import Teacher

__all__ = [
    "BUILTIN_TEACHERS",
    "KNOWLEDGE_PARAMETERS",
    "TeacherRegistry",
    "TeacherSpec",
    "default_registry",
    "make",
    "names",
    "register",
    "spec",
    "teacher_class",
    "teacher_table",
]

#: The constructor parameters that carry expert knowledge an env declares for teachers
#: (:mod:`teacher_student_env.knowledge`); a spec's ``knowledge`` names those its teacher takes.
KNOWLEDGE_PARAMETERS: tuple[str, ...] = (
    "success_threshold", "failure_threshold", "initial_distribution", "target_distribution",
    "new_level_distribution", "direction",
)


def _key(name: Any) -> str:
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"teacher name must be a non-empty string; got {name!r}")
    return name.strip().lower().replace("_", "-")


@dataclass(frozen=True)
class TeacherSpec:
    """One registered teacher: what :func:`make` builds under ``name``.

    Attributes
    ----------
    name:
        The registry name (lower case, ``-`` not ``_``).
    entry_point:
        A Teacher subclass or a lazy ``"package.module:ClassName"`` string.
    kwargs:
        Keyword defaults over the entry point's own (a dict, or a lazy ``"module:NAME"`` dict);
        :func:`make` puts the caller's hyperparameters over them, and an instance of a spec
        with defaults carries the spec's name (``teacher.name``, its snapshots' ``"kind"``).
    paper:
        Where the algorithm comes from (for the teacher tables).
    knowledge:
        The expert-knowledge parameters the teacher takes (a subset of
        :data:`KNOWLEDGE_PARAMETERS`), which the run builder fills from the env's declaration.
    extra:
        The optional dependency (pip extra) it needs, or ``""``.
    """

    name: str
    entry_point: type | str
    kwargs: Mapping[str, Any] | str = field(default_factory=dict)
    paper: str = ""
    knowledge: tuple[str, ...] = ()
    extra: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", _key(self.name))
        ep = self.entry_point
        if isinstance(ep, str):
            module, sep, attr = ep.partition(":")
            if not sep or not module or not attr:
                raise ValueError(f"a lazy entry_point must look like 'package.module:ClassName'; got {ep!r}")
        elif not (isinstance(ep, type) and issubclass(ep, Teacher)):
            raise TypeError(
                f"entry_point must be a subclass of teacher_student_env.Teacher or a 'module:Class' "
                f"string; got {ep!r}"
            )
        kw = self.kwargs
        if kw is None:
            object.__setattr__(self, "kwargs", {})
        elif isinstance(kw, str):
            if ":" not in kw:
                raise ValueError(f"lazy kwargs must look like 'package.module:NAME'; got {kw!r}")
        elif isinstance(kw, Mapping):
            object.__setattr__(self, "kwargs", dict(kw))
        else:
            raise TypeError(f"kwargs must be a dict, a 'module:NAME' string or None; got {kw!r}")
        if isinstance(self.knowledge, str) or not all(isinstance(k, str) for k in self.knowledge):
            raise TypeError(f"knowledge must be a tuple of parameter names; got {self.knowledge!r}")
        object.__setattr__(self, "knowledge", tuple(self.knowledge))

    @property
    def class_name(self) -> str:
        """The entry point's class name, without importing it."""
        ep = self.entry_point
        return ep.partition(":")[2] if isinstance(ep, str) else ep.__name__

    @property
    def module(self) -> str:
        """The module of the entry point, without importing it."""
        ep = self.entry_point
        return ep.partition(":")[0] if isinstance(ep, str) else ep.__module__

    @property
    def is_variant(self) -> bool:
        """True when the spec sets keyword defaults over its entry point."""
        return bool(self.kwargs)


#: The built-in teachers, in the order of the teacher tables (the paper's five first).
BUILTIN_TEACHERS: tuple[TeacherSpec, ...] = (
    TeacherSpec("random", "baselines.random_teacher:RandomTeacher", paper='Portelas et al. 2019, Sec. 4.2 "Random"'),
    TeacherSpec("oracle", "baselines.oracle:OracleTeacher", paper="Portelas et al. 2019, Sec. 4.2, App. B (Alg. 2)",
                knowledge=("success_threshold", "direction")),
    TeacherSpec("riac", "baselines.riac:RIAC", paper="Baranes & Oudeyer 2009; Portelas et al. 2019, App. B"),
    TeacherSpec("covar-gmm", "baselines.covar_gmm:CovarGMM", paper="Moulin-Frier et al. 2014; Portelas et al. 2019, App. B"),
    TeacherSpec("alp-gmm", "baselines.alp_gmm:ALPGMM", paper="Portelas et al. 2019, Sec. 4.1 (Alg. 1)"),
    TeacherSpec("adr", "baselines.adr:ADR", paper="OpenAI et al. 2019, as in TeachMyAgent",
                knowledge=("success_threshold", "failure_threshold", "initial_distribution")),
    TeacherSpec("spdl", "baselines.spdl:SPDL", paper="Klink et al. 2020/2021 (self-paced)",
                knowledge=("success_threshold", "initial_distribution", "target_distribution")),
    TeacherSpec("currot", "baselines.currot:CURROT", paper="Klink et al. 2022 (optimal transport)",
                knowledge=("success_threshold", "initial_distribution", "target_distribution")),
    TeacherSpec("target", "baselines.target_teacher:TargetTeacher", paper='the target distribution ("Default")',
                knowledge=("target_distribution",)),
    TeacherSpec("goal-gan", "baselines.goal_gan:GoalGAN", paper="Florensa et al. 2018, as in TeachMyAgent",
                knowledge=("success_threshold", "initial_distribution"), extra="torch"),
    TeacherSpec("setter-solver", "baselines.setter_solver:SetterSolver", paper="Racanière et al. 2020, as in TeachMyAgent",
                knowledge=("success_threshold",), extra="torch"),
    TeacherSpec("robust-plr", "baselines.plr:RobustPLR", paper="Jiang et al. 2021 (robust level replay)",
                knowledge=("new_level_distribution",)),
    TeacherSpec("plr", "baselines.plr:RobustPLR", kwargs="baselines.plr:PLR_DEFAULTS",
                paper="Jiang et al. 2021 (level replay)", knowledge=("new_level_distribution",)),
    TeacherSpec("accel", "baselines.plr:RobustPLR", kwargs="baselines.plr:ACCEL_DEFAULTS",
                paper="Parker-Holder et al. 2022", knowledge=("new_level_distribution",)),
    TeacherSpec("sfl", "baselines.sfl:SFL", paper="Rutherford et al. 2024", knowledge=("success_threshold",)),
    TeacherSpec("acl", "baselines.acl:ACL", paper="Graves et al. 2017 (Exp3.S)"),
    TeacherSpec("vds", "baselines.vds:VDS", paper="Zhang, Abbeel & Pinto 2020"),
    TeacherSpec("paired", "baselines.paired:PAIRED", paper="Dennis et al. 2020 (regret)"),
    TeacherSpec("cell-lp", "baselines.cell_lp:CellLP", paper="a reference LP bandit over cells"),
    TeacherSpec("rl-teacher", "baselines.rl_teacher:RLTeacher", paper="this library (PPO over toy spaces)",
                extra="torch"),
    TeacherSpec("rl-teacher-v1", "baselines.rl_teacher:RLTeacher", kwargs={"checkpoint": "v1"},
                paper="this library: the first shipped checkpoint", extra="torch"),
    TeacherSpec("rl-teacher-v2", "baselines.rl_teacher:RLTeacher", kwargs={"checkpoint": "v2"},
                paper="this library: the second shipped checkpoint", extra="torch"),
    TeacherSpec("rl-teacher-mastery", "baselines.rl_teacher:MasteryRLTeacher",
                paper="this library: the default policy told the success threshold (mapped returns), a search share that follows the window, half of it from the target",
                knowledge=("success_threshold", "target_distribution"), extra="torch"),
)


def _new_names(entry_point: Any, kwargs: Any, cls: Any, defaults: Any, *, stacklevel: int) -> tuple[Any, Any]:
    """``register``'s ``entry_point`` and ``kwargs`` from their deprecated names ``cls`` and
    ``defaults`` (a DeprecationWarning at the caller; TypeError when both forms are given)."""
    for old, new, value, current in (("cls", "entry_point", cls, entry_point),
                                     ("defaults", "kwargs", defaults, kwargs)):
        if value is not None:
            warnings.warn(f"register({old}=...) is deprecated; pass {new}", DeprecationWarning,
                          stacklevel=stacklevel)
            if current is not None:
                raise TypeError(f"pass {new} or {old} (deprecated), not both")
    entry_point = cls if cls is not None else entry_point
    if entry_point is None:
        raise TypeError("register() needs an entry_point: a Teacher subclass or a 'module:Class' string")
    return entry_point, (defaults if defaults is not None else kwargs)


class TeacherRegistry:
    """A name -> :class:`TeacherSpec` table with lazy entry points and keyword defaults.

    ``TeacherRegistry(BUILTIN_TEACHERS)`` holds the built-in teachers only;
    ``TeacherRegistry()`` is empty. The older form, a ``{name: entry_point}`` dict and a
    ``{name: (entry_point, kwargs)}`` dict, is still accepted.
    """

    def __init__(self, specs: Iterable[TeacherSpec] | Mapping[str, type | str] | None = None,
                 variants: Mapping[str, tuple[type | str, Mapping[str, Any] | str]] | None = None) -> None:
        self._specs: dict[str, TeacherSpec] = {}
        self._classes: dict[str, type[Teacher]] = {}
        self._kwargs: dict[str, dict[str, Any]] = {}
        if isinstance(specs, Mapping):
            specs = [TeacherSpec(name, target) for name, target in specs.items()]
        for s in specs or ():
            self.add(s)
        for name, (target, kwargs) in (variants or {}).items():
            self.add(TeacherSpec(name, target, kwargs=kwargs))

    # ------------------------------------------------------------------ registering
    def add(self, spec: TeacherSpec, *, overwrite: bool = False) -> None:
        """Add a :class:`TeacherSpec` (ValueError when its name is taken, unless ``overwrite``)."""
        if not isinstance(spec, TeacherSpec):
            raise TypeError(f"spec must be a TeacherSpec; got {type(spec).__name__}")
        if spec.name in self._specs and not overwrite:
            raise ValueError(
                f"teacher name {spec.name!r} is already registered; pass overwrite=True to replace it"
            )
        self._specs[spec.name] = spec
        self._classes.pop(spec.name, None)
        self._kwargs.pop(spec.name, None)

    def register(self, name: str, entry_point: type | str | None = None, *,
                 kwargs: Mapping[str, Any] | str | None = None, paper: str = "",
                 knowledge: Iterable[str] = (), extra: str = "", overwrite: bool = False,
                 cls: type | str | None = None, defaults: Mapping[str, Any] | str | None = None) -> TeacherSpec:
        """Register ``entry_point`` (a Teacher subclass or a ``"module:Class"`` string) under
        ``name``, with optional keyword defaults ``kwargs`` (a dict or a lazy ``"module:NAME"``
        dict: a variant of a class registered as a spec, whose instances carry ``name``) and the
        table's ``paper``, ``knowledge`` and ``extra``. Returns the :class:`TeacherSpec`.

        Raises ValueError when the name is taken (unless ``overwrite``) or a string is not of
        the ``"module:Class"`` form, TypeError when ``entry_point`` is neither a Teacher
        subclass nor a string. ``cls=`` and ``defaults=`` are the deprecated names of
        ``entry_point`` and ``kwargs``.
        """
        entry_point, kwargs = _new_names(entry_point, kwargs, cls, defaults, stacklevel=3)
        know = knowledge if isinstance(knowledge, str) else tuple(knowledge)  # a str: refused by the spec
        s = TeacherSpec(name, entry_point, kwargs=kwargs, paper=paper, knowledge=know, extra=extra)
        self.add(s, overwrite=overwrite)
        return s

    def unregister(self, name: str) -> TeacherSpec:
        """Remove ``name`` and return its spec (ValueError when it is not registered)."""
        s = self.spec(name)
        del self._specs[s.name]
        self._classes.pop(s.name, None)
        self._kwargs.pop(s.name, None)
        return s

    # ------------------------------------------------------------------ looking up
    def spec(self, name: str) -> TeacherSpec:
        """The :class:`TeacherSpec` registered under ``name`` (ValueError listing the known ones)."""
        key = _key(name)
        if key not in self._specs:
            raise ValueError(f"unknown teacher {name!r}; known teachers: {self.names()}")
        return self._specs[key]

    def specs(self) -> list[TeacherSpec]:
        """Every registered spec, in registration order."""
        return list(self._specs.values())

    def names(self) -> list[str]:
        """The registered names, sorted."""
        return sorted(self._specs)

    def defaults(self, name: str) -> dict[str, Any]:
        """The keyword defaults of ``name``'s spec (a copy; {} for a plain class)."""
        key = self.spec(name).name
        if key not in self._kwargs:
            kw = self._specs[key].kwargs
            if isinstance(kw, str):
                module, _, attr = kw.partition(":")
                kw = getattr(importlib.import_module(module), attr)
            self._kwargs[key] = dict(kw)
        return dict(self._kwargs[key])

    def teacher_class(self, name: str) -> type[Teacher]:
        """The class of ``name``'s entry point (importing a lazy one on first use).

        Raises ValueError for an unknown name (listing the known ones), ImportError, naming
        the entry, when a lazy entry cannot be imported, and TypeError when it names something
        that is not a Teacher subclass.
        """
        s = self.spec(name)
        if s.name in self._classes:
            return self._classes[s.name]
        target = s.entry_point
        if isinstance(target, str):
            module, _, attr = target.partition(":")
            try:
                cls = getattr(importlib.import_module(module), attr)
            except ImportError as exc:
                raise ImportError(f"teacher {s.name!r} ({target}) could not be imported: {exc}") from exc
            except AttributeError:
                raise ImportError(f"teacher {s.name!r}: module {module!r} has no {attr!r}") from None
            if not (isinstance(cls, type) and issubclass(cls, Teacher)):
                raise TypeError(f"teacher {s.name!r}: {target} is not a Teacher subclass")
            target = cls
        self._classes[s.name] = target
        return target

    def make(self, name: str, task_space: Any = None, seed: int | None = 0, *, knowledge: Any = None,
             **hyperparameters: Any) -> Teacher:
        """Build the teacher registered under ``name`` on ``task_space``.

        ``seed`` seeds the teacher's generator (0 by default, so runs are reproducible);
        ``hyperparameters`` go over the spec's keyword defaults into the constructor (unknown
        ones: ValueError). ``knowledge``: an env (class or instance, wrapped or not), a student
        (the toy student, or one with an ``env``) or a ``teacher_defaults`` dict; what it
        declares for this teacher (``success_threshold``, ``initial_distribution``,
        ``return_bounds``, ...) fills the parameters not given, exactly as the run builder
        does. ``task_space`` may then be left out: the knowledge source's ``task_space`` is used.
        """
        s = self.spec(name)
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
        if s.is_variant:
            teacher.name = s.name  # a variant: its snapshots and state name the spec
        return teacher

    def __contains__(self, name: object) -> bool:
        try:
            return _key(name) in self._specs
        except ValueError:
            return False


#: The process-wide registry used by :func:`make`, :func:`names`, :func:`spec` and :func:`register`.
default_registry = TeacherRegistry(BUILTIN_TEACHERS)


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
    """Names of the registered teachers (the built-in ones plus any registered since)."""
    return default_registry.names()


def spec(name: str) -> TeacherSpec:
    """The :class:`TeacherSpec` registered under ``name``."""
    return default_registry.spec(name)


def register(name: str, entry_point: type | str | None = None, *,
             kwargs: Mapping[str, Any] | str | None = None, paper: str = "",
             knowledge: Iterable[str] = (), extra: str = "", overwrite: bool = False,
             cls: type | str | None = None, defaults: Mapping[str, Any] | str | None = None) -> TeacherSpec:
    """Register a Teacher subclass (or a lazy ``"module:Class"`` string) under ``name``, with
    optional keyword defaults ``kwargs`` (a variant); :func:`make` then builds it like a
    baseline. See :meth:`TeacherRegistry.register`."""
    entry_point, kwargs = _new_names(entry_point, kwargs, cls, defaults, stacklevel=3)
    return default_registry.register(name, entry_point, kwargs=kwargs, paper=paper, knowledge=knowledge,
                                     extra=extra, overwrite=overwrite)


def teacher_class(name: str) -> type[Teacher]:
    """The class registered under ``name``."""
    return default_registry.teacher_class(name)


# ----------------------------------------------------------------------------- tables
TABLE_BEGIN = "<!-- teachers:begin (generated by baselines.registry.teacher_table; do not edit) -->"
TABLE_END = "<!-- teachers:end -->"


def teacher_table(registry: TeacherRegistry | None = None) -> str:
    """The teacher table of the README and ``docs/teachers.md`` (Markdown), from the specs:
    name, what it builds (a class, or a class with keyword defaults), source, the expert
    knowledge it is told, and its extra. ``registry``: the built-in one by default."""
    reg = registry if registry is not None else TeacherRegistry(BUILTIN_TEACHERS)
    rows = ["| name | builds | source | knowledge | extra |", "|---|---|---|---|---|"]
    for s in reg.specs():
        where = "baselines" if s.module.startswith("baselines.") else s.module
        builds = f"`{where}.{s.class_name}`"
        if s.is_variant:
            kw = reg.defaults(s.name)
            shown = ", ".join(f"{k}={v!r}" for k, v in list(kw.items())[:3])
            builds += f" with {shown}{', ...' if len(kw) > 3 else ''}"
        know = ", ".join(f"`{k}`" for k in s.knowledge) or "none"
        rows.append(f"| `{s.name}` | {builds} | {s.paper} | {know} | {s.extra or '-'} |")
    return "\n".join(rows)


def replace_table(text: str, table: str) -> str:
    """``text`` with what stands between :data:`TABLE_BEGIN` and :data:`TABLE_END` replaced
    by ``table`` (ValueError when the markers are missing)."""
    start, end = text.find(TABLE_BEGIN), text.find(TABLE_END)
    if start < 0 or end < start:
        raise ValueError("the teacher table's markers are missing")
    return text[: start + len(TABLE_BEGIN)] + "\n" + table + "\n" + text[end:]
