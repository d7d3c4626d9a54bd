"""``VectorToyTeacherEnv``: ``B`` toy-space teacher envs stepped together in numpy.

A ``gymnasium.vector.VectorEnv`` for training RL teachers fast: sub-env ``b`` is the
:class:`~teacher_student_env.envs.teacher_env.TeacherEnv` of a fresh
:class:`~teacher_student_env.toy.ToyStudent` (``n_dims`` relevant and ``irrelevant_dims``
irrelevant dimensions, ``cubes_per_dim[b]`` cubes per dimension) with a budget of
``max_episodes[b]`` student episodes. All ``B`` students live in one
:class:`~teacher_student_env.toy.VectorToyStudent` and the teacher bookkeeping in one
:class:`~teacher_student_env.loop.VectorCTSLoop`, the vectorised twin of the loop that
``TeacherEnv`` uses, so sub-env ``b`` gives the same observations and rewards as that
``TeacherEnv`` (tested).

Random configurations: ``cubes_per_dim`` and ``max_episodes`` are each an int or an inclusive
range ``(lo, hi)``; with a range, each sub-env draws its own value from the env's
``np_random`` at each of its resets (the task dimension ``d = n_dims + irrelevant_dims`` is
fixed per vector env). ``reset(options={"cubes_per_dim": ..., "max_episodes": ...})`` sets them
explicitly (an int, or an array over all sub-envs).

Infos (arrays over sub-envs, each with its ``"_key"`` mask as gymnasium's vector envs do):
``"task"`` (raw task played, ``(B, d)``), ``"episode_return"`` (the student's return),
``"n_episodes"``, ``"max_episodes"`` (also as ``"budget"``, its name before issue 31, for one
release), ``"cubes_per_dim"``, ``"percent_mastered"`` and
``"percent_unlocked"`` (in [0, 100]). With ``"same_step"`` autoreset, a restarted sub-env's
entries describe its new teacher episode and ``infos["final_info"]`` holds the finished
one's (its ``"percent_mastered"`` at the end of the budget is the score to report).

Autoreset: ``autoreset_mode="same_step"`` (default: finished sub-envs restart in the same
step, their last observation in ``infos["final_obs"]``, so a loop of ``step`` calls by hand
runs on past the budget; torchrl's ``GymWrapper`` and
:class:`~teacher_student_env.integrations.sb3.SB3VecEnv` take it), ``"disabled"`` (reset
finished sub-envs yourself with ``reset(options={"reset_mask": mask})``; stepping a finished
sub-env raises ``ResetNeeded``: the RL teacher's trainer does this) or ``"next_step"``
(gymnasium's default: the step after the end restarts them, with reward 0).
"""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..checks import check_seed, numeric_array, renamed_argument
from ..envs.teacher_env import TeacherEnv
from ..loop import VectorCTSLoop, make_teacher_observation_space
from ..serialization import rng_from_state, rng_state
from ..spaces import denormalise_task
from .profiles import ProfileDistribution
from .student import ToyStudent
from .vector import VectorToyStudent

__all__ = ["ToyTeacherEnv", "VectorToyTeacherEnv"]


def _int_or_range(value: Any, name: str, lo: int, hi: int) -> tuple[int, int]:
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        a = b = int(value)
    else:
        try:
            a, b = (int(v) for v in value)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be an int or a range (lo, hi); got {value!r}") from None
    if not lo <= a <= b <= hi:
        raise ValueError(f"{name} must lie in [{lo}, {hi}] with lo <= hi; got {value!r}")
    return a, b


def _renamed_options(options: dict[str, Any] | None) -> dict[str, Any]:
    """``options`` with the deprecated key ``"budget"`` under ``"max_episodes"``."""
    opts = dict(options or {})
    if "budget" in opts:
        warnings.warn("options['budget'] is deprecated; pass options['max_episodes']",
                      DeprecationWarning, stacklevel=3)
        if "max_episodes" in opts:
            raise ValueError("options give both 'budget' and 'max_episodes' ('budget' is its deprecated name)")
        opts["max_episodes"] = opts.pop("budget")
    return opts


class ToyTeacherEnv(TeacherEnv):
    """The scalar twin of :class:`VectorToyTeacherEnv`: ``TeacherEnv`` over a fresh
    :class:`~teacher_student_env.toy.ToyStudent` at every reset, with the same keyword
    arguments (``cubes_per_dim`` and ``max_episodes``: an int or an inclusive range drawn from
    ``np_random`` at each reset).

    Registered as ``teacher_student_env/ToyTeacher-v0``; ``gymnasium.make_vec`` of that id with
    ``vectorization_mode="vector_entry_point"`` gives :class:`VectorToyTeacherEnv`.
    """

    def __init__(
        self,
        *,
        n_dims: int = 2,
        irrelevant_dims: int = 0,
        cubes_per_dim: int | tuple[int, int] = 10,
        max_episodes: int | tuple[int, int] = 1000,
        teacher_reward: str = "alp",
        history: int = 10,
        return_bounds: tuple[float, float] | None = None,
        clip_actions: bool = False,
        seed: int | None = None,
        budget: int | tuple[int, int] | None = None,
    ) -> None:
        if budget is not None:  # the name before issue 31 (max_episodes has a default)
            max_episodes = renamed_argument(type(self).__name__, "budget", budget, "max_episodes", None)
        self.cubes_range = _int_or_range(cubes_per_dim, "cubes_per_dim", 1, 1000)
        self.budget_range = _int_or_range(max_episodes, "max_episodes", 1, 10_000_000)
        self.n_dims, self.irrelevant_dims = n_dims, irrelevant_dims
        self.cubes_per_dim = self.cubes_range[1]
        super().__init__(
            self._make_student,
            max_episodes=self.budget_range[1],
            teacher_reward=teacher_reward,
            history=history,
            return_bounds=return_bounds,
            clip_actions=clip_actions,
            seed=seed,
        )

    def _make_student(self, seed: int) -> ToyStudent:
        return ToyStudent(self.n_dims, self.cubes_per_dim, self.irrelevant_dims, seed=seed)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw this teacher episode's cubes per dimension and budget, then a fresh student.

        ``options["cubes_per_dim"]`` / ``options["max_episodes"]`` (ints) fix them.
        """
        if seed is None and not self._started:
            seed = self.seed
        super(TeacherEnv, self).reset(seed=seed)  # seeds np_random
        self._started = True
        opts = _renamed_options(options)
        draws = []
        for key, (lo, hi) in (("cubes_per_dim", self.cubes_range), ("max_episodes", self.budget_range)):
            value = opts.get(key)
            if value is None:
                value = lo if lo == hi else int(self.np_random.integers(lo, hi + 1))
            elif not lo <= int(value) <= hi and key == "max_episodes":
                raise ValueError(f"options['max_episodes'] must lie in [1, {hi}]; got {value!r}")
            draws.append(int(value))
        self.cubes_per_dim, budget = draws
        self.max_episodes = budget
        self.loop.max_episodes = budget
        obs, info = super().reset(seed=None)
        info["cubes_per_dim"] = self.cubes_per_dim
        info["max_episodes"] = info["budget"] = budget  # "budget": the name before issue 31
        return obs, info


class VectorToyTeacherEnv(VectorEnv):
    """``num_envs`` toy-space teacher envs in one numpy vector env (see the module docstring).

    Parameters
    ----------
    num_envs:
        ``B`` >= 1.
    n_dims, irrelevant_dims:
        Relevant and irrelevant toy dimensions (``d = n_dims + irrelevant_dims``).
    cubes_per_dim:
        Int, or inclusive range drawn per sub-env reset (default 10).
    max_episodes:
        Student episodes per teacher episode: int or inclusive range (default 1000); the
        budget's name in every view (``budget``: its deprecated name, before issue 31).
    teacher_reward:
        ``"alp"`` (default) or ``"return"`` (as in :class:`~teacher_student_env.loop.CTSLoop`).
    history:
        ``H`` (default 10).
    return_bounds:
        Optional ``(lo, hi)`` scaling of returns (toy returns are already in [0, 1]).
    clip_actions:
        Clip actions outside [-1, 1] instead of raising ValueError.
    autoreset_mode:
        ``"same_step"`` (default), ``"disabled"`` or ``"next_step"`` (see the module
        docstring).
    seed:
        Default seed of the first :meth:`reset`.
    profiles:
        None (every student the paper's toy), or the students' skill profiles: a profile
        (name, dict or :class:`~teacher_student_env.toy.profiles.SkillProfile`), a list of
        them (uniform mixture) or a
        :class:`~teacher_student_env.toy.profiles.ProfileDistribution`. Each sub-env owns a
        generator (spawned from the reset seed) from which it draws its student's profile
        and layout seed at each of its resets; ``infos["profile"]`` names them.
    """

    def __init__(
        self,
        num_envs: int = 1024,
        *,
        n_dims: int = 2,
        irrelevant_dims: int = 0,
        cubes_per_dim: int | tuple[int, int] = 10,
        max_episodes: int | tuple[int, int] = 1000,
        teacher_reward: str = "alp",
        history: int = 10,
        return_bounds: tuple[float, float] | None = None,
        clip_actions: bool = False,
        autoreset_mode: str | AutoresetMode = AutoresetMode.SAME_STEP,
        seed: int | None = None,
        profiles: Any = None,
        budget: int | tuple[int, int] | None = None,
    ) -> None:
        if budget is not None:  # the name before issue 31 (max_episodes has a default)
            max_episodes = renamed_argument(type(self).__name__, "budget", budget, "max_episodes", None)
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1; got {num_envs!r}")
        self.num_envs = int(num_envs)
        self.cubes_range = _int_or_range(cubes_per_dim, "cubes_per_dim", 1, 1000)
        self.budget_range = _int_or_range(max_episodes, "max_episodes", 1, 10_000_000)
        try:
            mode = (
                autoreset_mode
                if isinstance(autoreset_mode, AutoresetMode)
                else AutoresetMode(
                    {"disabled": "Disabled", "same_step": "SameStep", "next_step": "NextStep"}.get(
                        str(autoreset_mode).lower(), str(autoreset_mode)
                    )
                )
            )
        except ValueError:
            raise ValueError(
                f'autoreset_mode must be "disabled", "same_step" or "next_step"; '
                f"got {autoreset_mode!r}"
            ) from None
        self.autoreset_mode = mode
        seed = check_seed(seed)
        self.seed = seed
        self.clip_actions = bool(clip_actions)
        self.profiles = None if profiles is None else ProfileDistribution.coerce(profiles)
        self.students = VectorToyStudent(
            self.num_envs, n_dims, self.cubes_range[1], irrelevant_dims
        )
        self._sub_rngs: list[np.random.Generator] = []
        self.profile_names = np.full(self.num_envs, "reference", dtype=object)
        self.task_space = self.students.task_space
        self.d = int(self.task_space.shape[0])
        self.loop = VectorCTSLoop(
            self.num_envs,
            self.task_space,
            capacity=self.budget_range[1],
            teacher_reward=teacher_reward,
            history=history,
            return_bounds=return_bounds,
        )
        self.teacher_reward = teacher_reward
        self.history = self.loop.history
        self.single_observation_space = make_teacher_observation_space(self.d, self.history)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(self.d,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"autoreset_mode": self.autoreset_mode}
        self.render_mode = None
        self.closed = False
        self._done = np.ones(self.num_envs, dtype=bool)  # needs a reset
        self._started = False
        self._all = np.ones(self.num_envs, dtype=bool)
        self._low = self.task_space.low
        self._half_span = 0.5 * (self.task_space.high - self.task_space.low)

    # ------------------------------------------------------------------ helpers
    def _draw(self, value: Any, rng_range: tuple[int, int], idx: np.ndarray, name: str) -> np.ndarray:
        if value is not None:
            arr = np.asarray(value, dtype=np.int64)
            arr = np.broadcast_to(arr, (self.num_envs,))[idx] if arr.ndim else np.full(idx.size, int(arr))
            return arr
        lo, hi = rng_range
        if lo == hi:
            return np.full(idx.size, lo, dtype=np.int64)
        return self.np_random.integers(lo, hi + 1, size=idx.size)

    def _reset_envs(self, mask: np.ndarray, options: dict[str, Any]) -> None:
        idx = np.flatnonzero(mask)
        ks = self._draw(options.get("cubes_per_dim"), self.cubes_range, idx, "cubes_per_dim")
        options = _renamed_options(options)
        budgets = self._draw(options.get("max_episodes"), self.budget_range, idx, "max_episodes")
        if np.any(budgets > self.budget_range[1]) or np.any(budgets < 1):
            raise ValueError(
                f"options['max_episodes'] must lie in [1, {self.budget_range[1]}] (the "
                f"constructor's largest max_episodes); got {budgets.tolist()}"
            )
        if self.profiles is None:
            self.students.reset_students(idx, ks)
        else:
            if not self._sub_rngs:
                self._spawn_rngs(None)
            profs, seeds = [], np.empty(idx.size, dtype=np.int64)
            for i, b in enumerate(idx.tolist()):
                g = self._sub_rngs[b]
                profs.append(self.profiles.sample(g))
                seeds[i] = g.integers(0, 1 << 62)
                self.profile_names[b] = profs[-1].name
            self.students.reset_students(idx, ks, profiles=profs, structure_seeds=seeds)
        self.loop.reset(mask, budgets)
        self._done[idx] = False

    def _spawn_rngs(self, seed: int | None) -> None:
        """One generator per sub-env for its profile draws (spawned from ``seed``)."""
        children = np.random.SeedSequence(seed).spawn(self.num_envs)
        self._sub_rngs = [np.random.default_rng(c) for c in children]

    def _infos(self, tasks: np.ndarray | None, returns: np.ndarray | None) -> dict[str, Any]:
        mask = self._all
        info: dict[str, Any] = {
            "n_episodes": self.loop.n.copy(),
            "max_episodes": self.loop.max_episodes.copy(),
            "budget": self.loop.max_episodes.copy(),  # the name before issue 31
            "cubes_per_dim": self.students.cubes_per_dim.copy(),
            "percent_mastered": self.students.percent_mastered(),
            "percent_unlocked": self.students.percent_unlocked(),
        }
        if self.profiles is not None:
            info["profile"] = self.profile_names.copy()
        if tasks is not None:
            info["task"] = tasks
            info["episode_return"] = returns
        for key in list(info):
            info["_" + key] = mask
        return info

    # ------------------------------------------------------------------ VectorEnv API
    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all sub-envs, or those in ``options["reset_mask"]`` (bool ``(B,)``).

        ``seed`` is one int (a list is accepted; its first entry is used: one generator
        serves the whole vector env). ``options["cubes_per_dim"]``/``["max_episodes"]`` fix the
        reset sub-envs' configurations.
        """
        if isinstance(seed, (list, tuple)):
            seed = seed[0] if seed else None
        if seed is None and not self._started:
            seed = self.seed
        self._started = True
        if seed is not None:
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(int(seed))
            if self.profiles is not None:
                self._spawn_rngs(int(seed))
        opts = dict(options) if options else {}
        mask = opts.pop("reset_mask", None)
        if mask is None:
            mask = self._all
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({self.num_envs},); "
                    f"got {mask!r}"
                )
        self._reset_envs(mask, opts)
        return self.loop.observation(), self._infos(None, None)

    def _tasks_from(self, actions: Any) -> np.ndarray:
        a = numeric_array(actions, "actions")  # TypeError for strings, bools, objects
        if a.shape != (self.num_envs, self.d):
            raise ValueError(
                f"actions must have shape ({self.num_envs}, {self.d}); got shape {a.shape}"
            )
        if not np.isfinite(a).all():
            raise ValueError("actions must be finite (no NaN or inf)")
        if (np.abs(a) > 1.0).any():
            if not self.clip_actions:
                bad = int(np.argmax((np.abs(a) > 1.0).any(axis=1)))
                raise ValueError(
                    f"actions[{bad}] = {a[bad].tolist()} is outside [-1, 1]^{self.d} "
                    "(pass clip_actions=True to clip instead)"
                )
            a = np.clip(a, -1.0, 1.0)
        return denormalise_task(a, self.task_space)

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One task per sub-env; returns ``(obs, rewards, terminations, truncations, infos)``."""
        if not self._started:
            raise gym.error.ResetNeeded("VectorToyTeacherEnv: call reset() before step()")
        restart = None
        if self._done.any():
            if self.autoreset_mode != AutoresetMode.NEXT_STEP:
                raise gym.error.ResetNeeded(
                    f"sub-envs {np.flatnonzero(self._done)[:10].tolist()} are done; reset them "
                    "with reset(options={'reset_mask': mask})"
                )
            restart = self._done.copy()
        tasks = self._tasks_from(actions)
        if restart is not None:
            self._reset_envs(restart, {})
        returns = self.students.run_episodes_batch(tasks, validate=False)
        rewards = self.loop.record(tasks, returns)
        truncations = self.loop.exhausted.copy()
        terminations = np.zeros(self.num_envs, dtype=bool)
        if restart is not None:
            # NEXT_STEP: a restarted sub-env ignores its action and returns its first
            # observation (the batch played it; undo that with a second fresh start).
            self.loop.reset(restart)
            self.students.reset_students(restart)
            rewards = np.where(restart, 0.0, rewards)
            truncations &= ~restart
        infos = self._infos(tasks, returns)
        if restart is not None:
            for key in ("task", "episode_return"):
                infos["_" + key] = ~restart
        obs = self.loop.observation()
        if truncations.any():
            if self.autoreset_mode == AutoresetMode.SAME_STEP:
                # gymnasium's convention: the restarted sub-envs' infos describe their new
                # episode (configuration, metrics); the finished one is in "final_info".
                final_info = infos
                self._reset_envs(truncations, {})
                infos = self._infos(tasks, returns)
                infos["final_obs"] = obs
                infos["_final_obs"] = truncations.copy()
                infos["final_info"] = final_info
                infos["_final_info"] = truncations.copy()
                obs = self.loop.observation()
            else:
                self._done |= truncations
        return obs, rewards, terminations, truncations, infos

    def state_dict(self) -> dict[str, Any]:
        """Plain data of the whole vector env (students, loops, generators, per-row profile
        names), so that :meth:`load_state_dict` continues exactly as this env would have.
        Needs ``teacher_reward="return"`` (see :meth:`VectorCTSLoop.state_dict`)."""
        if not self._started:
            raise ValueError("VectorToyTeacherEnv.state_dict(): call reset() first")
        return {
            "env": "VectorToyTeacherEnv",
            "students": self.students.state_dict(),
            "loop": self.loop.state_dict(),
            "np_random": rng_state(self.np_random),
            "sub_rngs": [rng_state(g) for g in self._sub_rngs],
            "profile_names": [str(n) for n in self.profile_names],
            "done": self._done.copy(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output of an env built with the same arguments;
        ValueError naming what does not fit."""
        if not isinstance(state, dict) or state.get("env") != "VectorToyTeacherEnv":
            raise ValueError("state must be a dict from VectorToyTeacherEnv.state_dict()")
        names = state["profile_names"]
        done = np.asarray(state["done"])
        if len(names) != self.num_envs or done.shape != (self.num_envs,) or done.dtype != np.bool_:
            raise ValueError(f"VectorToyTeacherEnv state: profile_names and done must have "
                             f"{self.num_envs} entries")
        if len(state["sub_rngs"]) not in (0, self.num_envs):
            raise ValueError(f"VectorToyTeacherEnv state: sub_rngs must have 0 or {self.num_envs} entries")
        np_random = rng_from_state(state["np_random"])
        sub_rngs = [rng_from_state(g) for g in state["sub_rngs"]]
        before = (self.loop.state_dict(), self.students.state_dict())
        try:
            self.loop.load_state_dict(state["loop"])
            self.students.load_state_dict(state["students"])
        except Exception:  # leave this env as it was
            self.loop.load_state_dict(before[0])
            self.students.load_state_dict(before[1])
            raise
        self._np_random = np_random
        self._sub_rngs = sub_rngs
        self.profile_names = np.array(names, dtype=object)
        self._done = done.copy()
        self._started = True

    def close_extras(self, **kwargs: Any) -> None:
        pass
