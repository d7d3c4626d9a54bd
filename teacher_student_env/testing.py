"""Checks every teacher must pass, public like gymnasium's ``check_env``: run them on your own teacher.

    from teacher_student_env.testing import check_teacher

    check_teacher(lambda space, seed=None, **kw: MyTeacher(space, seed=seed, **kw))

``make_teacher(task_space, seed=..., **hyperparameters)`` must build a fresh teacher on the given
2-D task space (``[0, 1] x [-1, 3]``). :func:`check_teacher` runs each check below and raises an
``AssertionError`` naming the check and what failed; it returns nothing when all pass. The checks
(each public, with the episode counts as arguments):

* :func:`check_bounds`: tasks are float64 ``(d,)`` / ``(n, d)`` arrays inside the bounds, for
  ``sample_task`` and ``sample_tasks``; ``snapshot()`` is plain data and reading it changes nothing;
* :func:`check_reproducible`: the same seed gives the same tasks, another seed other tasks;
* :func:`check_round_trip`: a teacher restored from ``state_dict()`` (directly and through JSON)
  continues exactly as the original;
* :func:`check_batched`: ``update_many`` over chunks equals sequential ``update`` calls;
* :func:`check_bad_inputs`: wrong values raise ``ValueError`` and wrong types ``TypeError``, and
  neither changes the state; corrupt state dicts are refused without changing the teacher;
  unknown hyperparameters are refused by name;
* :func:`check_copy_guard`: a copy of the teacher (pickled, or inherited by a forked worker)
  refuses to sample or learn in another process unless it calls ``claim_process()``, so that no
  worker learns from episodes the original never sees; a claimed copy continues exactly.

The probe student (:class:`ProbeStudent`) is deterministic and needs no RL: its returns grow with
practice in the lower-left quarter of the space, so learning-progress teachers see progress.
"""

from __future__ import annotations

import copy
import os
import pickle
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .serialization import from_json, to_json
from .spaces import make_task_space
from .teacher import Teacher

__all__ = [
    "ProbeStudent",
    "check_bad_inputs",
    "check_batched",
    "check_bounds",
    "check_copy_guard",
    "check_reproducible",
    "check_round_trip",
    "check_teacher",
    "probe_space",
    "run_episodes",
]

MakeTeacher = Callable[..., Teacher]


class ProbeStudent:
    """Return = progress in the lower-left quarter (grows with practice there, up to 1 after 200
    episodes there), 0.2 elsewhere, plus a deterministic task-dependent wobble of 0.01.

    Returns are on [0, 1] times ``scale`` (for teachers that expect another return range)."""

    def __init__(self, space, scale: float = 1.0) -> None:
        self.low, self.high = np.asarray(space.low), np.asarray(space.high)
        self.count = 0
        self.scale = scale

    def __call__(self, task: np.ndarray) -> float:
        x = (np.asarray(task) - self.low) / np.where(self.high > self.low, self.high - self.low, 1)
        wobble = 0.01 * float(np.sin(13.0 * x.sum()))
        if np.all(x[:2] < 0.5):
            self.count += 1
            return self.scale * (min(1.0, self.count / 200.0) + wobble)
        return self.scale * (0.2 + wobble)

    def many(self, tasks: np.ndarray) -> np.ndarray:
        return np.array([self(t) for t in tasks])


def probe_space():
    """The checks' task space: ``[0, 1] x [-1, 3]``, dimensions named ``a`` and ``b``."""
    return make_task_space([0.0, -1.0], [1.0, 3.0], names=["a", "b"])


def run_episodes(teacher: Teacher, student: ProbeStudent, n: int) -> np.ndarray:
    """``n`` sequential episodes (sample, play, update); returns the tasks, shape ``(n, d)``."""
    out = []
    for _ in range(n):
        t = teacher.sample_task()
        out.append(t)
        teacher.update(t, student(t))
    return np.array(out)


def _state(teacher: Teacher) -> str:
    return to_json(teacher.state_dict())


def _fail(check: str, what: str) -> AssertionError:
    return AssertionError(f"{check}: {what}")


def _expect(check: str, ok: bool, what: str) -> None:
    if not ok:
        raise _fail(check, what)


def _expect_raises(check: str, exc: type[BaseException], call: Callable[[], Any], what: str,
                   match: str | None = None) -> None:
    try:
        call()
    except exc as e:
        if match is not None and match not in str(e):
            raise _fail(check, f"{what} raised {exc.__name__} without naming {match!r}: {e}") from e
        return
    except Exception as e:
        raise _fail(check, f"{what} raised {type(e).__name__} ({e}), expected {exc.__name__}") from e
    raise _fail(check, f"{what} raised nothing, expected {exc.__name__}")


# ---------------------------------------------------------------------------------- checks
def check_bounds(make: MakeTeacher, n: int = 300, scale: float = 1.0) -> None:
    """Tasks inside the bounds with the right dtype and shapes; ``snapshot()`` is plain data."""
    name = "check_bounds"
    space = probe_space()
    t = make(space, seed=3)
    tasks = run_episodes(t, ProbeStudent(space, scale), n)
    _expect(name, tasks.shape == (n, 2) and tasks.dtype == np.float64,
            f"sample_task must give float64 arrays of shape (2,); got {tasks.dtype} {tasks.shape[1:]}")
    _expect(name, bool(np.all(tasks >= space.low) and np.all(tasks <= space.high)),
            "sample_task proposed a task outside the task space")
    batch = t.sample_tasks(500)
    _expect(name, batch.shape == (500, 2), f"sample_tasks(500) must have shape (500, 2); got {batch.shape}")
    _expect(name, bool(np.all(batch >= space.low) and np.all(batch <= space.high)),
            "sample_tasks proposed a task outside the task space")
    _expect(name, t.sample_tasks(0).shape == (0, 2), "sample_tasks(0) must have shape (0, 2)")
    before = _state(t)
    snap = t.snapshot()
    _expect(name, snap.get("kind") == t.name, "snapshot() must name its kind (teacher.name)")
    from_json(to_json(snap))
    _expect(name, _state(t) == before, "reading snapshot() or state_dict() changed the teacher")
    h = t.sampling_horizon()
    _expect(name, h is None or (isinstance(h, int) and h >= 1),
            f"sampling_horizon() must be None or an int >= 1; got {h!r}")


def check_reproducible(make: MakeTeacher, n: int = 200, scale: float = 1.0) -> None:
    """The same seed gives the same tasks; another seed gives other tasks."""
    space = probe_space()
    a = run_episodes(make(space, seed=7), ProbeStudent(space, scale), n)
    b = run_episodes(make(space, seed=7), ProbeStudent(space, scale), n)
    c = run_episodes(make(space, seed=8), ProbeStudent(space, scale), n)
    _expect("check_reproducible", np.array_equal(a, b), "two teachers with seed 7 proposed different tasks")
    _expect("check_reproducible", not np.array_equal(a, c), "seeds 7 and 8 proposed the same tasks")


def check_round_trip(make: MakeTeacher, n_before: int = 137, n_after: int = 120, scale: float = 1.0) -> None:
    """A teacher restored mid-run (directly and through JSON) continues identically."""
    name = "check_round_trip"
    space = probe_space()
    stu = ProbeStudent(space, scale)
    t = make(space, seed=11)
    run_episodes(t, stu, n_before)
    state = t.state_dict()
    text = to_json(state)
    stu_b, stu_c = copy.deepcopy(stu), copy.deepcopy(stu)
    b = make(space, seed=999)
    b.load_state_dict(copy.deepcopy(state))
    c = make(space, seed=None)
    c.load_state_dict(from_json(text))
    _expect(name, to_json(b.state_dict()) == text == to_json(c.state_dict()),
            "state_dict() after load_state_dict() differs from the state loaded")
    ta = run_episodes(t, stu, n_after)
    _expect(name, np.array_equal(ta, run_episodes(b, stu_b, n_after)),
            "a teacher restored from state_dict() proposed other tasks than the original")
    _expect(name, np.array_equal(ta, run_episodes(c, stu_c, n_after)),
            "a teacher restored through JSON proposed other tasks than the original")
    _expect(name, _state(t) == _state(b) == _state(c), "restored teachers ended in another state")


def check_batched(make: MakeTeacher, n: int = 300, chunks: Sequence[int] = (1, 9, 10, 55, 3, 122, 100),
                  scale: float = 1.0) -> None:
    """``update_many`` over ``chunks`` (summing to ``n``) equals sequential updates."""
    name = "check_batched"
    if sum(chunks) != n:
        raise ValueError(f"chunks must sum to n={n}; got {sum(chunks)}")
    space = probe_space()
    rng = np.random.default_rng(0)
    tasks = space.low + rng.random((n, 2)) * (space.high - space.low)
    returns = ProbeStudent(space, scale).many(tasks)
    a, b = make(space, seed=5), make(space, seed=5)
    for t, r in zip(tasks, returns):
        a.update(t, r)
    i = 0
    for m in chunks:
        b.update_many(tasks[i : i + m], returns[i : i + m])
        i += m
    _expect(name, a.n_updates == b.n_updates == n, f"n_updates must be {n} after {n} updates")
    _expect(name, _state(a) == _state(b), "update_many reached another state than sequential updates")
    _expect(name, np.array_equal(np.array([a.sample_task() for _ in range(20)]),
                                 np.array([b.sample_task() for _ in range(20)])),
            "after update_many the teacher proposes other tasks than after sequential updates")
    _expect(name, np.array_equal(a.sample_tasks(30), b.sample_tasks(30)),
            "after update_many sample_tasks differs from after sequential updates")


def check_bad_inputs(make: MakeTeacher, n: int = 55, scale: float = 1.0, other: MakeTeacher | None = None,
                     truncate: tuple[str, ...] = ()) -> None:
    """Bad input raises (ValueError for values, TypeError for types) and leaves the state exactly
    as it was. ``other`` builds a teacher of another class (its state must be refused);
    ``truncate`` names algorithm-state arrays (``"key"`` or ``"key/sub"``) whose truncation must
    be refused."""
    name = "check_bad_inputs"
    space = probe_space()
    t = make(space, seed=2)
    run_episodes(t, ProbeStudent(space, scale), n)
    before = _state(t)
    good = np.array([0.5, 1.0])
    bad_values = [
        ("update(task of shape (1,))", lambda: t.update(np.array([0.5]), 0.1)),
        ("update(task of shape (3,))", lambda: t.update(np.array([0.5, 1.0, 0.0]), 0.1)),
        ("update(task above the bounds)", lambda: t.update(np.array([1.5, 1.0]), 0.1)),
        ("update(task below the bounds)", lambda: t.update(np.array([0.5, -1.1]), 0.1)),
        ("update(NaN task)", lambda: t.update(np.array([np.nan, 1.0]), 0.1)),
        ("update(NaN return)", lambda: t.update(good, float("nan"))),
        ("update(inf return)", lambda: t.update(good, float("inf"))),
        ("update(1e308 return)", lambda: t.update(good, 1e308)),
        ("update_many(2 tasks, 1 return)", lambda: t.update_many(np.array([good, good]), np.array([0.1]))),
        ("update_many(a task out of bounds)",
         lambda: t.update_many(np.array([good, [2.0, 0.0]]), np.array([0.1, 0.2]))),
        ("update_many(a NaN return)", lambda: t.update_many(np.array([good, good]), np.array([0.1, np.nan]))),
        ("update_many(1-D tasks)", lambda: t.update_many(good, np.array([0.1]))),
        ("sample_tasks(-1)", lambda: t.sample_tasks(-1)),
    ]
    for what, call in bad_values:
        _expect_raises(name, ValueError, call, what)
        _expect(name, _state(t) == before, f"{what} changed the teacher's state")
    wrong_types = [
        ("update(return 'abc')", lambda: t.update(good, "abc")),
        ("update(return '0.5')", lambda: t.update(good, "0.5")),
        ("update(return True)", lambda: t.update(good, True)),
        ("update(boolean task)", lambda: t.update([True, False], 0.1)),
        ("update(task of strings)", lambda: t.update(["0.5", "1.0"], 0.1)),
        ("update_many(returns of strings)", lambda: t.update_many(np.array([good, good]), ["0.1", "0.2"])),
        ("sample_tasks(True)", lambda: t.sample_tasks(True)),
        ("sample_tasks(2.0)", lambda: t.sample_tasks(2.0)),
    ]
    for what, call in wrong_types:
        _expect_raises(name, TypeError, call, what)
        _expect(name, _state(t) == before, f"{what} changed the teacher's state")
    _expect_raises(name, ValueError, lambda: make(space, seed=0, not_a_hyperparameter=3),
                   "an unknown hyperparameter", match="not_a_hyperparameter")
    state = t.state_dict()
    wrong_space = make(make_task_space([0.0, -1.0], [1.0, 4.0]), seed=0)
    _expect_raises(name, ValueError, lambda: wrong_space.load_state_dict(copy.deepcopy(state)),
                   "loading a state saved on another task space", match="task space")
    if other is not None:
        o = other(space, seed=0)
        _expect_raises(name, ValueError, lambda: o.load_state_dict(copy.deepcopy(state)),
                       "loading the state into a teacher of another class", match="teacher")
    fresh = make(space, seed=0)
    fresh_before = _state(fresh)
    for what, broken in _broken_states(state, truncate):
        _expect_raises(name, ValueError, lambda b=broken: fresh.load_state_dict(b), f"loading a state {what}")
        _expect(name, _state(fresh) == fresh_before, f"refusing a state {what} changed the teacher")


def _broken_states(state: dict, truncate: tuple[str, ...]) -> list[tuple[str, dict]]:
    out = []
    for key in ("algorithm", "rng", "task_space", "params"):
        s = copy.deepcopy(state)
        del s[key]
        out.append((f"without {key!r}", s))
    s = copy.deepcopy(state)
    s["rng"] = {"bit_generator": "PCG64"}
    out.append(("with an incomplete generator state", s))
    s = copy.deepcopy(state)
    s["teacher"] = "SomethingElse"
    out.append(("of another teacher class", s))
    for key in state["algorithm"]:
        s = copy.deepcopy(state)
        del s["algorithm"][key]
        out.append((f"without algorithm[{key!r}]", s))
    for path in truncate:
        s = copy.deepcopy(state)
        parent = s["algorithm"]
        parts = path.split("/")
        for p in parts[:-1]:
            parent = parent[p]
        val = np.asarray(parent[parts[-1]])
        if val.size < 2:
            raise ValueError(f"truncate names {path!r}, which has fewer than 2 values to truncate")
        parent[parts[-1]] = val.reshape(-1)[:-1].copy()
        out.append((f"with algorithm[{path!r}] truncated", s))
    s = copy.deepcopy(state)
    s["algorithm"]["unexpected_key"] = 1
    out.append(("with an unexpected algorithm key", s))
    return out


def check_copy_guard(make: MakeTeacher, n: int = 40, scale: float = 1.0) -> None:
    """A copy in another process refuses to sample or learn unless it calls ``claim_process()``.

    A teacher copied into a worker (pickled into a subprocess vector env, or inherited by a forked
    one) would learn from the worker's episodes while the original never sees them: the guard
    turns that silent failure into a ``RuntimeError``. The teacher must either refuse pickling
    with a ``TypeError`` or pickle into a copy that (a) in a forked child refuses ``sample_task``
    and ``update`` with a ``RuntimeError``, and (b) once claimed, continues exactly as the
    original. Where ``os.fork`` is missing (Windows), (a) is checked on the copy with its owner
    pid set to another process's.
    """
    name = "check_copy_guard"
    space = probe_space()
    stu = ProbeStudent(space, scale)
    t = make(space, seed=13)
    run_episodes(t, stu, n)
    try:
        blob = pickle.dumps(t)
    except TypeError:
        return  # refusing to be copied is an explicit guard too
    clone = pickle.loads(blob)
    if hasattr(os, "fork"):
        _expect(name, _refused_in_forked_child(clone),
                "a copy used in another (forked) process sampled or learnt without claim_process()")
    else:  # pragma: no cover - Windows
        clone._owner_pid = -1
        _expect_raises(name, RuntimeError, clone.sample_task, "sample_task() on a copy in another process")
    clone.claim_process()
    stu_b = copy.deepcopy(stu)
    _expect(name, np.array_equal(run_episodes(t, stu, 30), run_episodes(clone, stu_b, 30)),
            "a claimed copy proposed other tasks than the original")


def _refused_in_forked_child(teacher: Teacher) -> bool:
    pid = os.fork()
    if pid == 0:  # child: exit 0 only if both calls are refused
        code = 1
        try:
            try:
                teacher.sample_task()
            except RuntimeError:
                try:
                    teacher.update(np.array([0.5, 1.0]), 0.1)
                except RuntimeError:
                    code = 0
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    return os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0


def check_teacher(make_teacher: MakeTeacher, *, n_episodes: int = 300, return_scale: float = 1.0,
                  other: MakeTeacher | None = None, truncate: tuple[str, ...] = ()) -> None:
    """Run every check of this module on ``make_teacher`` (see the module docstring).

    ``make_teacher(task_space, seed=None, **hyperparameters)`` builds a fresh teacher.
    ``n_episodes`` (>= 50) sets the length of the longer probe runs (lower it for a slow teacher,
    raise it for one that only refits after many episodes); ``return_scale`` multiplies the probe
    student's [0, 1] returns; ``other`` and ``truncate`` as in :func:`check_bad_inputs`. Raises
    ``AssertionError`` naming the failed check.
    """
    from .checks import check_float, check_int

    n = check_int("n_episodes", n_episodes, 50)
    scale = check_float("return_scale", return_scale, 0.0, lo_open=True)
    if not callable(make_teacher):
        raise TypeError(f"make_teacher must be callable; got {make_teacher!r}")
    check_bounds(make_teacher, n, scale)
    check_reproducible(make_teacher, max(50, (2 * n) // 3), scale)
    check_round_trip(make_teacher, n // 2, n // 2, scale)
    third = n // 3
    check_batched(make_teacher, n, [1, 9, third - 10, 3, n - third - 3], scale)
    check_bad_inputs(make_teacher, max(10, n // 5), scale, other=other, truncate=truncate)
    check_copy_guard(make_teacher, max(10, n // 8), scale)
