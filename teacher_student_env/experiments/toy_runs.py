"""One toy-space run (paper, Appendix A): a teacher and a fresh ToyStudent, recorded.

:func:`run_one` pairs one teacher (``baselines.make(name, task_space, seed=seed)`` by default)
with a fresh :class:`teacher_student_env.toy.ToyStudent` and plays ``config.episodes`` episodes.
Every ``record_every`` episodes (and at 0 and at the end) it appends one record::

    {"teacher", "seed", "config": {n_dims, cubes_per_dim, irrelevant_dims, episodes},
     "loop", "chunk", "episode", "percent_unlocked", "percent_mastered",
     "teacher_seconds", "total_seconds", "cpu_seconds"}

(cumulative since the start of the run: ``teacher_seconds`` wall time inside the teacher's
sample and update calls, ``total_seconds`` wall time of the whole loop with the student and
bookkeeping, ``cpu_seconds`` the process's CPU time over the same loop).

Loops (``loop=``):

* ``"episode"`` (default; the faithful CTS loop): one ``sample_task()`` / ``run_episode()`` /
  ``update()`` per episode. A teacher that plays episodes itself (PAIRED's antagonist, a second
  ``ToyStudent`` of the same config given here) spends budget: the episode counter adds its
  ``pop_extra_steps()`` (one per antagonist episode), so PAIRED's protagonist plays about half
  the budget (a record point may be passed by that one extra episode). A task the teacher marks for evaluation only
  (``teacher.last_task_eval_only``: Robust PLR's and ACCEL's new tasks, SFL's rollouts) is
  played with ``run_episode(task, learn=False)``: its reward, nothing learnt. It still counts
  as an episode of the budget.
* ``"chunked"``: ``sample_tasks(k)`` / ``run_episodes()`` / ``update_many()`` per chunk of ``k``
  episodes. The student's batch is exactly its sequential self; the teacher's batched calls
  draw ``k`` tasks from its *current* distribution, so this is the same process in
  distribution (not the same random stream) only while that distribution does not change
  inside a chunk. ``chunk=None`` (auto) asks the teacher before each chunk:
  ``Teacher.sampling_horizon()`` is the number of next tasks that come from its current
  distribution, capped at the next record point (:func:`auto_chunk`). An explicit ``chunk=K``
  forces chunks of ``K`` starting at multiples of ``K`` for every teacher.

The student may carry a skill profile (``config.profile``, :mod:`teacher_student_env.toy.profiles`).
A teacher whose constructor takes ``budget`` (the RL teacher) is given ``config.episodes``. Under
a profile whose returns are not on the toy's [0, 1] scale (``walker-scale``), teachers get what
the student declares (``student.teacher_defaults``, as the walkers' ``WalkerEnv.teacher_defaults``):
``return_bounds`` = the profile's return range, and the Oracle raw returns with the mastery
threshold (230) instead of the toy's 0.5.

This is the library's toy-space runner: ``tse bench toy_space`` (through
:mod:`teacher_student_env.experiments.kinds`) and the benchmark script
``benchmarks/toy_space.py`` (tables, speed against the reference, figure) both call it.
Needs numpy (and the teachers' scikit-learn) only.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

from ..run.context import extra_steps
from ..toy import ToyStudent

__all__ = ["ALL_TEACHERS", "TOY_TEACHER_KWARGS", "ToyConfig", "auto_chunk", "make_baseline",
           "run_one", "usable_teachers"]

#: The paper's five toy-space teachers (baselines registry names).
ALL_TEACHERS = ("random", "oracle", "riac", "covar-gmm", "alp-gmm")

#: Hyperparameters the toy space needs beyond the paper's defaults. The Oracle's defaults are
#: for the walkers (returns around 230); on the toy space returns lie in [0, 1], so its window
#: moves when the mean return of the last 50 tasks exceeds 0.5 (half of the cube's saturation).
TOY_TEACHER_KWARGS: dict[str, dict[str, Any]] = {"oracle": {"success_threshold": 0.5}}


@dataclass(frozen=True)
class ToyConfig:
    """One toy space and its episode budget."""

    n_dims: int = 2
    cubes_per_dim: int = 10
    irrelevant_dims: int = 0
    episodes: int = 20000
    #: the student's skill profile: a name of :data:`teacher_student_env.toy.profiles.PROFILES`
    #: or a profile dict (``SkillProfile.to_dict()`` keys, any subset)
    profile: Any = "reference"

    @property
    def label(self) -> str:
        irr = f" +{self.irrelevant_dims} irrelevant" if self.irrelevant_dims else ""
        name = self.profile if isinstance(self.profile, str) else self.profile.get("name", "custom")
        prof = "" if name == "reference" else f", {name} student"
        return (f"{self.n_dims}-D, {self.cubes_per_dim} cubes/dim{irr}, {self.episodes} "
                f"episodes{prof}")

    @classmethod
    def parse(cls, text: str, default: ToyConfig) -> ToyConfig:
        """``"n_dims=3,cubes_per_dim=10,irrelevant_dims=0,episodes=50000"`` (any subset)."""
        values = asdict(default)
        for part in filter(None, (p.strip() for p in text.split(","))):
            key, sep, value = part.partition("=")
            key = key.strip().replace("-", "_")
            if not sep or key not in values:
                raise ValueError(f"--config: expected key=value with keys {sorted(values)}; got {part!r}")
            values[key] = value.strip() if key == "profile" else int(value)
        return cls(**values)


def auto_chunk(teacher: Any, remaining: int) -> int:
    """Episodes the next chunk of ``--chunk auto`` may hold: the teacher's
    ``sampling_horizon()`` (tasks left from its current distribution; ``None`` = it never
    changes), capped by ``remaining``; 1 for a teacher without the method."""
    horizon_fn = getattr(teacher, "sampling_horizon", None)
    horizon = horizon_fn() if horizon_fn is not None else 1
    if horizon is None:
        return remaining
    return max(1, min(int(horizon), remaining))


def make_baseline(name: str, task_space: Any, seed: int, *, toy_scale: bool = True,
                  **kwargs: Any) -> Any:
    """``baselines.make`` with the toy-space hyperparameters of :data:`TOY_TEACHER_KWARGS`
    (``toy_scale=False``: without them, for students whose returns are not on the toy's [0, 1]
    scale, e.g. the ``walker-scale`` profile, where teachers meet walker-like raw returns)."""
    import baselines

    extra = TOY_TEACHER_KWARGS.get(name, {}) if toy_scale else {}
    return baselines.make(name, task_space, seed=seed, **{**extra, **kwargs})


def _takes(name: str, arg: str) -> bool:
    """Whether the registered teacher's constructor takes the argument ``arg``: a parameter
    declared along its MRO (:meth:`~teacher_student_env.Teacher.param_names`; a subclass
    declares only what it adds), not only in its own ``__init__``."""
    import baselines

    from ..knowledge import accepted_parameters

    try:
        accepted = accepted_parameters(baselines.teacher_class(name))
    except (TypeError, ValueError):
        return False
    return accepted is not None and arg in accepted


def toy_knowledge(name: str, student: ToyStudent) -> dict[str, Any]:
    """What the toy space can tell a teacher that asks for it (TeachMyAgent's *high* expert
    knowledge, :func:`teacher_student_env.knowledge.toy_knowledge`), each name only for a
    teacher whose constructor takes it: ``success_threshold``, the return above which an
    episode's cube is mastered (``student.mastered_threshold``: 0.765 on the paper's toy,
    232.5 under ``walker-scale``); ``initial_distribution`` (the origin corner) and
    ``target_distribution`` (the uniform moments); and ADR's ``failure_threshold``, the
    return of a task in a locked cube (the low end of the profile's return range: 0 on the
    paper's toy). A run's own ``teacher_kwargs`` override them (``"adr+low"`` in
    ``toy_teachers.json``)."""
    # the student's own declaration (as the run builder reads it), less what run_one sets
    # itself: the reward bounds and the Oracle's entry
    declared = student.teacher_defaults(student.task_space)
    key = name.strip().lower().replace("_", "-")
    if key == "oracle":  # its success_threshold is its own (run_one's), not the toy's mastery
        return {}
    own = declared.get(key, {})
    star = {k: v for k, v in declared["*"].items() if k != "return_bounds"}
    return {k: v for k, v in {**star, **own}.items() if _takes(name, k)}


def usable_teachers(
    names: list[str], config: dict[str, Any], kwargs_for: Callable[[str], dict[str, Any]]
) -> tuple[list[str], dict[str, str]]:
    """Which of ``names`` can be built on the toy space of ``config`` (an experiment config
    with ``toy`` settings): ``(usable, {skipped name: reason})``. A teacher whose constructor
    refuses (a TypeError or ValueError, e.g. a required ``target_distribution``) is skipped."""
    toy = config.get("toy", {})
    student = ToyStudent(int(toy.get("n_dims", 2)), int(toy.get("cubes_per_dim", 10)),
                         int(toy.get("irrelevant_dims", 0)), seed=0)
    ok: list[str] = []
    skipped: dict[str, str] = {}
    for name in names:
        try:
            make_baseline(name, student.task_space, 0,
                          **{**toy_knowledge(name, student), **kwargs_for(name)})
        except (TypeError, ValueError) as exc:
            skipped[name] = f"{type(exc).__name__}: {exc}"
        else:
            ok.append(name)
    return ok, skipped


def run_one(
    teacher_name: str,
    seed: int,
    config: ToyConfig,
    *,
    record_every: int = 1000,
    loop: str = "episode",
    chunk: int | None = None,
    teacher_kwargs: dict[str, Any] | None = None,
    factory: Callable[..., Any] | None = None,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Play one (teacher, seed, config) run; returns its records (see module docstring).

    ``factory(name, task_space, seed, **kwargs)`` builds the teacher (default
    :func:`make_baseline`); ``chunk`` only matters for ``loop="chunked"`` (None: auto);
    ``on_record(record)`` is called with each record as it is made (progress reports).
    """
    if loop not in ("episode", "chunked"):
        raise ValueError(f"loop must be 'episode' or 'chunked'; got {loop!r}")
    if record_every < 1:
        raise ValueError(f"record_every must be >= 1; got {record_every}")
    student = ToyStudent(config.n_dims, config.cubes_per_dim, config.irrelevant_dims, seed=seed,
                         profile=config.profile)
    if factory is None:
        toy_scale = student.profile.return_range == (0.0, 1.0)
        kwargs = {**toy_knowledge(teacher_name, student), **(teacher_kwargs or {})}
        if "max_episodes" not in kwargs and _takes(teacher_name, "max_episodes"):
            kwargs["max_episodes"] = config.episodes  # e.g. the RL teacher observes the budget used
        if not toy_scale:  # the student's declaration: what the walkers tell teachers
            declared = student.teacher_defaults(student.task_space)
            if teacher_name == "oracle":
                kwargs = {**declared["oracle"], **kwargs}
            elif _takes(teacher_name, "return_bounds"):
                kwargs = {"return_bounds": declared["*"]["return_bounds"], **kwargs}
        teacher = make_baseline(teacher_name, student.task_space, seed, toy_scale=toy_scale,
                                **kwargs)
    else:
        teacher = factory(teacher_name, student.task_space, seed, **(teacher_kwargs or {}))
    if callable(getattr(teacher, "set_antagonist", None)) and getattr(teacher, "antagonist", None) is None:
        # PAIRED: a second toy student of the same kind; its episodes count in the budget
        from ..run.builder import antagonist_seed

        teacher.set_antagonist(ToyStudent(config.n_dims, config.cubes_per_dim, config.irrelevant_dims,
                                          seed=antagonist_seed(0 if seed is None else seed),
                                          profile=config.profile))
    if loop == "episode":
        chunk = 1
    elif chunk is not None and int(chunk) < 1:
        raise ValueError(f"chunk must be >= 1 or None (auto); got {chunk}")
    base = {"teacher": teacher_name, "seed": seed, "config": asdict(config), "loop": loop,
            "chunk": "auto" if chunk is None else int(chunk)}
    records: list[dict[str, Any]] = []
    t_teacher = 0.0
    t_total = 0.0
    t_cpu = 0.0

    def record(ep: int) -> None:
        records.append({**base, "episode": ep, "percent_unlocked": student.percent_unlocked(),
                        "percent_mastered": student.percent_mastered(),
                        "teacher_seconds": t_teacher, "total_seconds": t_total,
                        "cpu_seconds": t_cpu})
        if on_record is not None:
            on_record(records[-1])

    record(0)
    clock = time.perf_counter
    ep = 0
    while ep < config.episodes:
        stop = min(ep + record_every - ep % record_every, config.episodes)
        start, start_cpu = clock(), time.process_time()
        if loop == "episode":
            sample, play, update = teacher.sample_task, student.run_episode, teacher.update
            while ep < stop:
                t0 = clock()
                task = sample()
                t1 = clock()
                # an evaluation-only task (Robust PLR, ACCEL, SFL) is played without learning
                r = play(task, learn=False) if getattr(teacher, "last_task_eval_only", False) else play(task)
                t2 = clock()
                update(task, r)
                t_teacher += (t1 - t0) + (clock() - t2)
                ep += 1 + extra_steps(teacher)  # PAIRED: its antagonist's episode costs budget too
        else:
            while ep < stop:
                t0 = clock()
                if chunk is None:
                    n = auto_chunk(teacher, stop - ep)
                else:  # fixed chunks start at multiples of chunk
                    n = min(chunk - ep % chunk, stop - ep)
                tasks = teacher.sample_tasks(n)
                t1 = clock()
                flags = getattr(teacher, "last_tasks_eval_only", None)
                if flags is not None and flags.any():  # evaluation-only tasks: rewards without learning, in order
                    rewards = [student.run_episode(t, learn=not f) for t, f in zip(tasks, flags)]
                else:
                    rewards = student.run_episodes(tasks)
                t2 = clock()
                teacher.update_many(tasks, rewards)
                t_teacher += (t1 - t0) + (clock() - t2)
                ep += n + extra_steps(teacher)
        t_total += clock() - start
        t_cpu += time.process_time() - start_cpu
        record(ep)
    records[-1]["mastered_cubes"] = student.mastered_cubes()  # the per-cube outcome at the end
    return records
