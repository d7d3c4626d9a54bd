"""The Teacher base class: every teacher (baselines, RL-trained, yours) derives from it.

A teacher proposes tasks ``p`` in a bounded task space and learns from the episodic return
the student obtained on each. Subclasses implement four hooks and never validate input
themselves: the public methods validate first, so a rejected call changes nothing.

========================  =====================================================
hook                      contract
========================  =====================================================
``_sample()``             one task, shape ``(d,)``, inside the bounds
``_sample_many(n)``       ``(n, d)`` draws (default: ``n`` calls of ``_sample``)
``_update(task, r)``      learn from one (task, scaled return) pair
``_update_many(T, R)``    same as ``len(T)`` ``_update`` calls in order (default loop)
``_get_state()``          the algorithm's own state as plain data
``_set_state(state)``     inverse of ``_get_state``; raise ValueError if inconsistent
========================  =====================================================

Hyperparameters are keyword-only constructor arguments with the paper's values as defaults,
stored under their own names (scikit-learn's convention); :meth:`get_params` lists them.
"""

from __future__ import annotations

import copy
import inspect
import os
import warnings
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from .checks import check_int, check_return_bounds, check_seed, renamed_argument
from .serialization import rng_from_state, rng_state
from .spaces import (
    as_task_space,
    check_return,
    check_returns,
    check_task,
    check_tasks,
    task_space_from_dict,
    task_space_to_dict,
)

__all__ = ["Teacher"]

STATE_FORMAT = 1

#: The largest magnitude of a return (after ``return_bounds`` scaling) that a teacher accepts.
#: Beyond it :meth:`Teacher.update` raises ValueError: the GMM fits lose precision past about
#: 1e6 (a feature of 1e9 makes Covar-GMM's fits fail) and an overflowing scaling gives inf.
MAX_ABS_RETURN = 1e6


class Teacher:
    """Base class of every teacher.

    Parameters
    ----------
    task_space:
        A bounded 1-D ``gymnasium.spaces.Box``; tasks are float64 arrays of its shape.
    seed:
        Seed of the teacher's own ``np.random.Generator`` (``None``: fresh entropy; ``0`` is
        a seed like any other).
    return_bounds:
        Optional ``(lo, hi)``: returns are mapped linearly onto [0, 1] by
        ``(r - lo) / (hi - lo)`` before the algorithm sees them (not clipped). The original
        implementation used ``(-150, 350)`` for the walkers. ``None``: identity.
    **hyperparameters:
        Subclasses declare theirs as keyword arguments; any unknown name is a ValueError.
    """

    #: Registry name of the teacher (set by subclasses, e.g. ``"alp-gmm"``).
    name: ClassVar[str] = "teacher"
    #: Parameters a run built from a spec must get from the env's own entry for this teacher
    #: (``teacher_defaults()[name]``) or from the user, never from the class defaults: their
    #: defaults hold for one testbed only (the Oracle's 230 is a walker return).
    #: :func:`~teacher_student_env.knowledge.teacher_params_for` refuses the run otherwise.
    required_knowledge: ClassVar[tuple[str, ...]] = ()
    #: Other class names whose states :meth:`load_state_dict` accepts (a class that replaced a
    #: deprecated subclass: ``RobustPLR`` loads ``ACCEL``'s).
    state_aliases: ClassVar[tuple[str, ...]] = ()
    #: Deprecated parameter names -> their names now (kept out of :meth:`param_names`; the
    #: constructor that takes one warns). ``reward_bounds`` is the base class's.
    deprecated_params: ClassVar[dict[str, str]] = {"reward_bounds": "return_bounds"}

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        **hyperparameters: Any,
    ) -> None:
        return_bounds = renamed_argument(type(self).__name__, "reward_bounds",  # before issue 31
                                         hyperparameters.pop("reward_bounds", None), "return_bounds",
                                         return_bounds, stacklevel=4)
        if hyperparameters:
            allowed = sorted(type(self).param_names())
            unknown = sorted(hyperparameters)
            raise ValueError(
                f"unknown hyperparameter(s) {unknown} for {type(self).__name__}; "
                f"allowed: {allowed}"
            )
        self.task_space = as_task_space(task_space)
        # the bounds as Python floats: the fast path of sample_task's check (small d)
        self._bounds_lists = (self.task_space.low.tolist(), self.task_space.high.tolist())
        self.seed = seed = check_seed(seed)
        self.return_bounds = check_return_bounds(return_bounds)
        self.rng = np.random.default_rng(seed)
        self.n_updates = 0
        #: whether the last sampled task is for evaluation only (a teacher such as Robust PLR
        #: sets it in ``_sample``; see :attr:`last_task_eval_only`), and the flags of the last
        #: ``sample_tasks`` batch (None: none was)
        self._last_eval_only = False
        self._last_eval_only_many: list[bool] | None = None
        #: id of the process that owns this teacher (see :meth:`claim_process`)
        self._owner_pid = os.getpid()

    # ------------------------------------------------------------------ parameters
    @classmethod
    def param_names(cls) -> list[str]:
        """The hyperparameters' names: every keyword-only parameter declared along the MRO
        (a subclass declares only what it adds and passes ``**hyperparameters`` on), without
        ``seed``. They are what :meth:`get_params` returns and the run builder accepts."""
        names: list[str] = []
        for klass in cls.__mro__:
            init = klass.__dict__.get("__init__")
            if init is None:
                continue
            for p in inspect.signature(init).parameters.values():
                if p.kind == p.KEYWORD_ONLY and p.name not in names:
                    names.append(p.name)
        old: set[str] = set()
        for klass in cls.__mro__:
            old |= set(getattr(klass, "deprecated_params", {}))
        return [n for n in names if n != "seed" and n not in old]

    @classmethod
    def renamed_params(cls) -> dict[str, str]:
        """Every deprecated parameter name along the MRO -> its name now."""
        out: dict[str, str] = {}
        for klass in reversed(cls.__mro__):
            out.update(getattr(klass, "deprecated_params", {}) or {})
        return out

    _param_names = param_names  # the private name before issue 31

    def get_params(self) -> dict[str, Any]:
        """The constructor's hyperparameters (without ``task_space`` and ``seed``)."""
        return {n: copy.deepcopy(getattr(self, n)) for n in self.param_names()}

    @property
    def reward_bounds(self) -> tuple[float, float] | None:
        """Deprecated: :attr:`return_bounds` (the name before issue 31)."""
        warnings.warn("Teacher.reward_bounds is deprecated; read return_bounds", DeprecationWarning,
                      stacklevel=2)
        return self.return_bounds

    def scale_return(self, episodic_return: float | np.ndarray) -> float | np.ndarray:
        """Map raw returns through ``return_bounds`` onto [0, 1] (identity when unset)."""
        if self.return_bounds is None:
            return episodic_return
        lo, hi = self.return_bounds
        return (np.asarray(episodic_return, dtype=np.float64) - lo) / (hi - lo) if isinstance(
            episodic_return, np.ndarray
        ) else (float(episodic_return) - lo) / (hi - lo)

    # ------------------------------------------------------------------ process guard
    def _check_process(self) -> None:
        """Refuse to sample or learn in a process other than the owner's.

        A teacher pickled (or forked) into a worker process (a subprocess vector env, a
        torchrl collector worker, a process pool) would learn from the worker's episodes
        while the original in the parent never sees them: a silent failure. Every public
        sampling and update method checks first.
        """
        owner = getattr(self, "_owner_pid", None)
        if owner is not None and owner != os.getpid():
            raise RuntimeError(
                f"this {type(self).__name__} was created in process {owner} and copied into "
                f"process {os.getpid()} (for example pickled into a SubprocVecEnv/AsyncVectorEnv "
                "worker): its updates would never reach the original teacher. Keep one teacher "
                "in the parent: build the workers' envs as CurriculumWrapper(env, teacher=None) "
                "and wrap the vector env with teacher_student_env.integrations.sb3."
                "CurriculumVecEnv (stable-baselines3) or teacher_student_env.CurriculumVectorEnv "
                "(gymnasium), or serve it with teacher_student_env.integrations.ray_service. "
                "If this copy is meant to be an independent teacher, call "
                "teacher.claim_process() in this process first."
            )

    def claim_process(self) -> None:
        """Declare this object the owner teacher in the current process.

        Call it on a copy that is *meant* to live on in another process (e.g. a teacher
        sent to the one process that serves it); without it such a copy refuses
        :meth:`sample_task` and :meth:`update` with a RuntimeError.
        """
        self._owner_pid = os.getpid()

    # ------------------------------------------------------------------ public API
    def sample_task(self) -> np.ndarray:
        """Propose one task: a float64 array of shape ``(d,)`` inside the task space.

        What ``_sample`` returns is checked, never repaired: TypeError for a result that is not
        numbers, ValueError for NaN/inf, a shape other than ``(d,)`` (no broadcast) or a value
        outside the bounds (no clip; 1e-12 of the range is tolerated, as in
        :func:`~teacher_student_env.spaces.check_task`), naming the teacher's class. A teacher
        that wants clipping clips inside its ``_sample``.
        """
        self._check_process()
        task = self._sample()
        # fast path: a float64 (d,) array inside the bounds (NaN fails the comparisons)
        if type(task) is np.ndarray and task.dtype == np.float64 and task.shape == self.task_space.shape:
            lows, highs = self._bounds_lists
            if all(lo <= v <= hi for v, lo, hi in zip(task.tolist(), lows, highs)):
                return task.copy()
        return check_task(task, self.task_space, f"{type(self).__name__}._sample()'s task")

    def sample_tasks(self, n: int) -> np.ndarray:
        """Propose ``n`` tasks from the current distribution, shape ``(n, d)``.

        Vectorised where the teacher allows; it need not consume the generator as ``n``
        calls of :meth:`sample_task` would.
        """
        n = check_int("n", n, 0)  # before the generator moves: TypeError for True or 2.0
        self._check_process()
        d = self.task_space.shape[0]
        self._last_eval_only_many = None
        self._last_n_sampled = n
        if n == 0:
            return np.empty((0, d))
        # checked, never repaired: a (d, n) result is not reshaped, nothing is clipped
        name = f"{type(self).__name__}._sample_many({n})'s tasks"
        tasks = check_tasks(self._sample_many(int(n)), self.task_space, name)
        if tasks.shape[0] != n:
            raise ValueError(f"{name} must have shape ({n}, {d}); got shape {tasks.shape}")
        return tasks

    # ------------------------------------------------------------------ eval-only tasks
    @property
    def last_task_eval_only(self) -> bool:
        """Whether the task of the last :meth:`sample_task` is for **evaluation only**.

        Some teachers (Robust PLR, ACCEL, SFL) score tasks on episodes that must not train
        the student: the student plays such a task *without learning* and its return still
        goes to :meth:`update`. The views honour the flag: ``CurriculumWrapper`` and
        ``TeacherStudentEnv`` put it in ``info["eval_only"]`` (learners skip those
        transitions), ``TeacherEnv`` and the training driver (``run.train``) play the task
        with ``student.evaluate`` instead of ``student.run_episode``. False for every teacher
        that never sets it (the default).
        """
        return bool(self._last_eval_only)

    @property
    def last_tasks_eval_only(self) -> np.ndarray:
        """The flags of the tasks of the last :meth:`sample_tasks` call, bool ``(n,)``."""
        flags = self._last_eval_only_many
        n = int(getattr(self, "_last_n_sampled", 0))
        return np.zeros(n, dtype=bool) if flags is None else np.asarray(flags, dtype=bool).copy()

    def sample_task_with_info(self) -> tuple[np.ndarray, dict[str, Any]]:
        """:meth:`sample_task` and ``{"eval_only": bool}`` (see :attr:`last_task_eval_only`)."""
        task = self.sample_task()
        return task, {"eval_only": self.last_task_eval_only}

    def sampling_horizon(self) -> int | None:
        """How many of the next tasks come from the current sampling distribution.

        A loop may draw ``sample_tasks(h)`` for up to ``h`` episodes, run them and give them
        back with ``update_many``, and follow the same algorithm as one-by-one calls
        (e.g. ALP-GMM: the tasks left until the next refit). ``None``: the distribution
        never changes (Random). The default, 1, is always safe.
        """
        return 1

    def update(self, task: Any, episodic_return: float) -> None:
        """Learn from the return a student obtained on ``task`` (raw, before scaling).

        TypeError when ``task`` or ``episodic_return`` is not numbers (strings such as
        ``"1.5"``, bools); ValueError for a task outside the space, a non-finite return, or a
        return whose magnitude after ``return_bounds`` scaling exceeds :data:`MAX_ABS_RETURN`.
        RuntimeError in a process the teacher was copied into (:meth:`claim_process`).
        A rejected call changes nothing.
        """
        self._check_process()
        task_a = check_task(task, self.task_space, "task")
        r = self.scale_return(check_return(episodic_return, "episodic_return"))
        if not -MAX_ABS_RETURN <= r <= MAX_ABS_RETURN:  # NaN fails too
            self._scaled_returns(np.array([float(episodic_return)]), "episodic_return")
        self._update(task_a, r)
        self.n_updates += 1

    def update_many(self, tasks: Any, returns: Any) -> None:
        """Same effect as ``update(tasks[i], returns[i])`` for i in order (the same errors;
        a rejected batch changes nothing)."""
        self._check_process()
        tasks_a = check_tasks(tasks, self.task_space, "tasks")
        returns_a = check_returns(returns, tasks_a.shape[0], "returns")
        if tasks_a.shape[0] == 0:
            return
        self._update_many(tasks_a, self._scaled_returns(returns_a, "returns"))
        self.n_updates += tasks_a.shape[0]

    def _scaled_returns(self, raw: np.ndarray, name: str) -> np.ndarray:
        """Raw finite returns ``(n,)`` through ``return_bounds``; ValueError (naming ``name``)
        unless every scaled value lies in ``[-MAX_ABS_RETURN, MAX_ABS_RETURN]``.

        The bound is a rejection, not a clip: a return the algorithms cannot digest (the GMM
        fits lose precision beyond about 1e6, an overflowing scaling gives inf) is a loud
        error, never silently altered data.
        """
        with np.errstate(over="ignore", invalid="ignore"):
            scaled = self.scale_return(raw)
        bad = ~(np.abs(scaled) <= MAX_ABS_RETURN)  # NaN and inf are bad too
        if bad.any():
            i = int(np.argmax(bad))
            where = "" if raw.shape[0] == 1 else f"[{i}]"
            how = ("" if self.return_bounds is None else
                   f", after return_bounds={self.return_bounds} scaling: {scaled[i]}")
            raise ValueError(
                f"{name}{where} = {raw[i]}{how} is outside the range a teacher accepts, "
                f"[-{MAX_ABS_RETURN:g}, {MAX_ABS_RETURN:g}]; pass return_bounds=(lo, hi) to map "
                f"returns onto [0, 1]")
        return np.asarray(scaled, dtype=np.float64)

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        """The teacher's whole state as plain data (round-trips through JSON or ``np.savez``)."""
        return {
            "format": STATE_FORMAT,
            "teacher": type(self).__name__,
            "name": self.name,
            "task_space": task_space_to_dict(self.task_space),
            "params": self._plain_params(),
            "seed": self.seed,
            "rng": rng_state(self.rng),
            "n_updates": int(self.n_updates),
            "algorithm": self._get_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a state written by :meth:`state_dict` of the same class and task space.

        Raises ValueError (and leaves this teacher unchanged) when the state belongs to
        another class, another task space, other hyperparameters, or is corrupt.
        """
        if not isinstance(state, dict):
            raise TypeError(f"state must be a dict from state_dict(); got {type(state).__name__}")
        missing = {"format", "teacher", "task_space", "rng", "algorithm", "params"} - set(state)
        if missing:
            raise ValueError(f"inconsistent state dict: missing keys {sorted(missing)}")
        if state["format"] != STATE_FORMAT:
            raise ValueError(f"state dict format {state['format']!r} is not supported ({STATE_FORMAT})")
        state = self._upgrade_state(state)
        if state["teacher"] != type(self).__name__:
            raise ValueError(
                f"state dict is for teacher {state['teacher']!r}, not {type(self).__name__!r}"
            )
        space = task_space_from_dict(state["task_space"])
        if space.shape != self.task_space.shape or not (
            np.array_equal(space.low, self.task_space.low)
            and np.array_equal(space.high, self.task_space.high)
        ):
            raise ValueError(
                "state dict task space "
                f"{task_space_to_dict(space)} differs from this teacher's "
                f"{task_space_to_dict(self.task_space)}"
            )
        if _plain_equal(state["params"], self._plain_params()) is False:
            raise ValueError(
                f"state dict hyperparameters {state['params']} differ from this teacher's "
                f"{self._plain_params()}"
            )
        # validate everything before changing anything
        n_updates = state.get("n_updates", 0)
        if isinstance(n_updates, bool) or not isinstance(n_updates, (int, np.integer)) or n_updates < 0:
            raise ValueError(f"inconsistent state dict: n_updates must be an int >= 0; got {n_updates!r}")
        try:
            seed = check_seed(state.get("seed", self.seed))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"inconsistent state dict: {exc}") from None
        if not isinstance(state["algorithm"], dict):
            raise ValueError("inconsistent state dict: algorithm must be a dict; got "  # noqa: TRY004
                             f"{type(state['algorithm']).__name__}")
        bad = _first_non_finite(state["algorithm"], "algorithm")
        if bad is not None:
            raise ValueError(f"inconsistent state dict for {type(self).__name__}: {bad} is not "
                             "finite (a state holds no NaN or inf: it must round-trip through JSON)")
        rng = rng_from_state(state["rng"])
        backup = self._get_state()
        try:
            self._set_state(state["algorithm"])
        except (KeyError, TypeError, IndexError, ValueError, AttributeError, ArithmeticError,
                np.linalg.LinAlgError) as exc:
            self._set_state(backup)
            raise ValueError(f"inconsistent state dict for {type(self).__name__}: {exc}") from None
        self.rng = rng
        self.n_updates = int(n_updates)
        self.seed = None if seed is None else int(seed)

    @classmethod
    def _upgrade_state(cls, state: dict[str, Any]) -> dict[str, Any]:
        """A state written under one of :attr:`state_aliases`, renamed to this class (a copy;
        other states unchanged), with deprecated param names (:attr:`deprecated_params`) renamed.
        Subclasses may map the old state's params too."""
        if state["teacher"] in cls.state_aliases:
            state = {**state, "teacher": cls.__name__}
        params = state.get("params")
        renamed = cls.renamed_params()
        if isinstance(params, dict) and any(k in renamed and renamed[k] not in params for k in params):
            params = {(renamed[k] if k in renamed and renamed[k] not in params else k): v
                      for k, v in params.items()}
            state = {**state, "params": params}
        return state

    def _plain_params(self) -> dict[str, Any]:
        from .serialization import to_plain

        return to_plain(self.get_params())

    # ------------------------------------------------------------------ hooks
    def _sample(self) -> np.ndarray:
        raise NotImplementedError

    def _sample_many(self, n: int) -> np.ndarray:
        """Default: ``n`` calls of :meth:`_sample`, keeping each one's eval-only flag (the
        ``_last_eval_only`` a teacher such as Robust PLR sets) for :attr:`last_tasks_eval_only`."""
        tasks, flags = [], []
        for _ in range(n):
            tasks.append(self._sample())
            flags.append(bool(self._last_eval_only))
        self._last_eval_only_many = flags if any(flags) else None
        return np.stack(tasks)

    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        """Default: the teacher ignores feedback (e.g. Random)."""

    def _update_many(self, tasks: np.ndarray, returns: np.ndarray) -> None:
        for task, r in zip(tasks, returns):
            self._update(task, float(r))

    def _get_state(self) -> dict[str, Any]:
        return {}

    def _set_state(self, state: dict[str, Any]) -> None:
        if state:
            raise ValueError(f"unexpected algorithm state keys {sorted(state)}")

    # ------------------------------------------------------------------ introspection
    def snapshot(self) -> dict[str, Any]:
        """What the teacher's sampling distribution looks like now, for plots.

        Plain data with at least ``{"kind": str}``. GMM teachers add ``means``,
        ``covariances``, ``weights``; RIAC adds ``regions``; Oracle adds ``window``.
        """
        return {"kind": self.name}

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}(d={self.task_space.shape[0]}, {params})"


def _first_non_finite(obj: Any, path: str) -> str | None:
    """The path of the first NaN or infinity in nested plain data / arrays, else None."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            found = _first_non_finite(v, f"{path}[{k!r}]")
            if found:
                return found
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            found = _first_non_finite(v, f"{path}[{i}]")
            if found:
                return found
    elif isinstance(obj, np.ndarray):
        if obj.dtype.kind in "fc" and not np.all(np.isfinite(obj)):
            return path
        if obj.dtype.kind == "O":
            return _first_non_finite(obj.tolist(), path)
    elif isinstance(obj, (float, np.floating)) and not np.isfinite(obj):
        return path
    return None


def _plain_equal(a: Any, b: Any) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_plain_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_plain_equal(x, y) for x, y in zip(a, b))
    return a == b
