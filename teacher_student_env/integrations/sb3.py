"""One teacher in the parent process of a stable-baselines3 ``VecEnv`` (extra ``sb3``).

stable-baselines3's ``SubprocVecEnv`` cloudpickles each env factory into its worker, so a
teacher inside ``CurriculumWrapper(env, teacher)`` would become one copy per worker (and
refuses to work there: :meth:`teacher_student_env.teacher.Teacher.claim_process`). Instead::

    from stable_baselines3 import SAC
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import SubprocVecEnv
    from teacher_student_env import CurriculumWrapper
    from teacher_student_env.integrations.sb3 import CurriculumVecEnv

    def make_env():  # importable (module level): SubprocVecEnv pickles it
        return CurriculumWrapper(Monitor(gymnasium.make(ENV_ID)))   # teacher=None

    if __name__ == "__main__":
        teacher = baselines.make("alp-gmm", task_space, seed=0)
        venv = CurriculumVecEnv(SubprocVecEnv([make_env] * 4), teacher)
        SAC("MlpPolicy", venv).learn(100_000)

stable-baselines3 resets a sub-env inside the same ``step`` that ended its episode, before
the parent sees the return. The adapter therefore makes each sub-env's ``CurriculumWrapper``
defer that reset: after every step it updates the teacher with every finished episode's
``(task, return)`` (sub-env index order), samples each finished sub-env's next task, resets
those sub-envs on them (one ``env_method`` round trip for all of them, only at steps where
an episode ended) and puts their first observations into the step's result (and
``reset_infos``). The teacher so sees the same calls as with gymnasium's
:class:`~teacher_student_env.CurriculumVectorEnv`; ``DummyVecEnv`` and ``SubprocVecEnv``
give identical runs.

Requirements (checked, with a clear error): each sub-env is ``CurriculumWrapper(env,
teacher=None)`` as its *outermost* wrapper (``Monitor`` and friends inside it), and the
adapter wraps the base ``VecEnv`` directly (``VecNormalize``, ``VecFrameStack``,
``VecMonitor`` go on top of it).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvWrapper
except ImportError:  # pragma: no cover - depends on the installation
    raise ImportError(
        "teacher_student_env.integrations.sb3 needs stable-baselines3: "
        "pip install 'teacher-student-env[sb3]'",
        name="stable_baselines3",
    ) from None

from ..envs.curriculum import check_outermost, sample_for, update_then_sample, write_batch_item
from ..teacher import Teacher

__all__ = ["CurriculumVecEnv", "SB3VecEnv", "curriculum_env_fn"]


def _make_curriculum_env(env_id: str, monitor: bool, make_kwargs: dict[str, Any]) -> gym.Env:
    import teacher_student_env  # noqa: F401  (registers the library's env ids in the worker)

    from ..envs.curriculum import CurriculumWrapper

    env = gym.make(env_id, **make_kwargs)
    if monitor:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env)
    return CurriculumWrapper(env)


def curriculum_env_fn(env_id: str, *, monitor: bool = True, **make_kwargs: Any) -> Callable[[], gym.Env]:
    """A picklable zero-argument factory of ``CurriculumWrapper([Monitor](gym.make(env_id,
    **make_kwargs)))`` without a teacher, for ``SubprocVecEnv([curriculum_env_fn(...)] * n)``
    (works with every start method: it is a ``functools.partial`` of a module function)."""
    if not isinstance(env_id, str):
        raise TypeError(f"env_id must be a registered gymnasium id (str); got {env_id!r}")
    return functools.partial(_make_curriculum_env, env_id, bool(monitor), dict(make_kwargs))


class CurriculumVecEnv(VecEnvWrapper):
    """A stable-baselines3 ``VecEnvWrapper`` whose teacher (in this process) picks the task
    of every sub-env's every episode and learns from every finished episode, in order.

    Parameters
    ----------
    venv:
        A ``SubprocVecEnv`` or ``DummyVecEnv`` (not a ``VecEnvWrapper``) whose sub-envs are
        ``CurriculumWrapper(env, teacher=None)``, outermost.
    teacher:
        The one teacher of the run.

    Attributes
    ----------
    tasks:
        ``(num_envs, d)`` float64: the task each sub-env is playing.
    n_episodes:
        Episodes finished (and given to the teacher) since construction.
    """

    def __init__(self, venv: VecEnv, teacher: Teacher) -> None:
        if not isinstance(venv, VecEnv):
            raise TypeError(f"venv must be a stable-baselines3 VecEnv; got {type(venv).__name__}")
        if isinstance(venv, VecEnvWrapper):
            raise TypeError(
                f"wrap the base VecEnv (SubprocVecEnv, DummyVecEnv) directly, not a "
                f"{type(venv).__name__}: put VecNormalize/VecFrameStack/VecMonitor on top of "
                "CurriculumVecEnv"
            )
        if not isinstance(teacher, Teacher):
            raise TypeError(f"teacher must be a Teacher; got {type(teacher).__name__}")
        if not venv.has_attr("curriculum_reset"):
            raise TypeError("every sub-env must be CurriculumWrapper(env, teacher=None)")
        super().__init__(venv)
        check_outermost(venv.set_attr, venv.env_method)
        for i in range(venv.num_envs):
            venv.env_method("curriculum_configure", i, True, indices=[i])
        self.teacher = teacher
        self.tasks = np.zeros((venv.num_envs, teacher.task_space.shape[0]))
        self.n_episodes = 0

    def reset(self) -> Any:
        """Sample one task per sub-env (index order) and reset all sub-envs on them."""
        tasks, flags = sample_for(self.teacher, range(self.num_envs))
        for i, task in tasks.items():
            self.tasks[i] = task
        self.venv.env_method("curriculum_set_pending", tasks, flags)
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        finished = np.flatnonzero(dones)
        if finished.size == 0:
            return obs, rewards, dones, infos
        missing = [int(i) for i in finished if "curriculum_return" not in infos[i]]
        if missing:
            raise RuntimeError(
                f"sub-env(s) {missing} ended an episode without reporting its return: is every "
                "sub-env a CurriculumWrapper stepped only through this adapter?"
            )
        new, flags = update_then_sample(
            self.teacher,
            finished,
            [infos[i]["curriculum_task"] for i in finished],
            [infos[i]["curriculum_return"] for i in finished],
        )
        self.n_episodes += int(finished.size)
        results = self.venv.env_method("curriculum_reset", new, flags,
                                       indices=[int(i) for i in finished])
        reset_infos = getattr(self.venv, "reset_infos", None)
        if reset_infos is not None:
            reset_infos = self.venv.reset_infos = list(reset_infos)  # SubprocVecEnv: a tuple
        for i, (first_obs, reset_info) in zip(finished, results):
            write_batch_item(obs, int(i), first_obs)
            if reset_infos is not None:
                reset_infos[int(i)] = reset_info
            self.tasks[i] = new[int(i)]
        return obs, rewards, dones, infos


class SB3VecEnv(VecEnv):
    """A gymnasium ``VectorEnv`` (``VectorToyTeacherEnv``, say) as a stable-baselines3
    ``VecEnv``, so that SB3's algorithms and ``VecEnv`` wrappers take it::

        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecMonitor
        from teacher_student_env.toy.teacher_env import VectorToyTeacherEnv
        from teacher_student_env.integrations.sb3 import SB3VecEnv

        venv = VecMonitor(SB3VecEnv(VectorToyTeacherEnv(64, max_episodes=100, seed=0)))
        PPO("MlpPolicy", venv, n_steps=100).learn(12_800)

    SB3 refuses a gymnasium vector env ("not a Gymnasium environment": it is no
    ``gymnasium.Env``). The vector env must restart its finished sub-envs itself in the step
    that ends them (``metadata["autoreset_mode"]`` ``SAME_STEP``, ``VectorToyTeacherEnv``'s
    default); anything else is refused, naming the mode. Per step, SB3's conventions: ``dones
    = terminated | truncated``; each sub-env's info dict holds the vector infos' entries whose
    ``"_key"`` mask is set for it, and a finished one gets ``"terminal_observation"`` (from
    ``infos["final_obs"]``), ``"TimeLimit.truncated"`` (truncated, not terminated) and its
    finished episode's entries from ``infos["final_info"]`` (e.g. ``"percent_mastered"`` at
    the end of the budget). Seeding: :meth:`seed` (or ``seed`` of the vector env) feeds the
    next :meth:`reset`.

    ``get_attr``/``set_attr`` reach the vector env itself (one object serves every index);
    ``env_method`` is refused (there is no per-sub-env object to call).
    """

    def __init__(self, venv: Any) -> None:
        from gymnasium.vector import AutoresetMode, VectorEnv

        if not isinstance(venv, VectorEnv):
            raise TypeError(f"venv must be a gymnasium.vector.VectorEnv; got {type(venv).__name__}")
        mode = (getattr(venv, "metadata", None) or {}).get("autoreset_mode",
                                                            AutoresetMode.NEXT_STEP)
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"SB3VecEnv needs a vector env that restarts finished sub-envs in the same step "
                f"(autoreset_mode SAME_STEP, e.g. VectorToyTeacherEnv(..., "
                f"autoreset_mode='same_step')); got {mode!r}"
            )
        self.venv = venv
        super().__init__(int(venv.num_envs), venv.single_observation_space,
                         venv.single_action_space)
        self._actions: np.ndarray | None = None
        self._reset_seed: int | None = None

    def _split(self, infos: dict[str, Any]) -> list[dict[str, Any]]:
        """gymnasium's dict of arrays with ``"_key"`` masks -> one dict per sub-env."""
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for key, value in infos.items():
            if key.startswith("_") or key in ("final_obs", "final_info"):
                continue
            mask = infos.get("_" + key)
            for i in range(self.num_envs):
                if mask is None or bool(mask[i]):
                    out[i][key] = value[i]
        return out

    def reset(self) -> np.ndarray:
        seed, self._reset_seed = self._reset_seed, None
        obs, infos = self.venv.reset(seed=seed)
        self.reset_infos = self._split(infos)
        return np.asarray(obs)

    def seed(self, seed: int | None = None) -> list[int | None]:
        """The seed of the next :meth:`reset` (one generator serves the vector env)."""
        self._reset_seed = None if seed is None else int(seed)
        return [self._reset_seed] * self.num_envs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> Any:
        if self._actions is None:
            raise RuntimeError("SB3VecEnv.step_wait() without step_async(actions)")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, infos = self.venv.step(actions)
        dones = np.asarray(terminated, dtype=bool) | np.asarray(truncated, dtype=bool)
        per_env = self._split(infos)
        if dones.any():
            final_obs = infos.get("final_obs")
            if final_obs is None:
                raise RuntimeError("the vector env ended sub-envs without infos['final_obs']: "
                                   "it does not follow gymnasium's same-step autoreset")
            final = self._split(infos.get("final_info") or {})
            for i in np.flatnonzero(dones):
                per_env[i] = {**per_env[i], **final[i]}
                per_env[i]["terminal_observation"] = np.asarray(final_obs[i])
                per_env[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return (np.asarray(obs), np.asarray(rewards, dtype=np.float32), dones, per_env)

    def close(self) -> None:
        self.venv.close()

    def _indices(self, indices: Any) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, (int, np.integer)):
            return [int(indices)]
        return [int(i) for i in indices]

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        if indices is not None and len(self._indices(indices)) != self.num_envs:
            raise ValueError("SB3VecEnv.set_attr sets the vector env's attribute for every "
                             "sub-env at once; pass indices=None")
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                   **method_kwargs: Any) -> list[Any]:
        raise NotImplementedError(
            f"SB3VecEnv wraps one gymnasium vector env, not one object per sub-env: call "
            f"{method_name!r} on .venv instead"
        )

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._indices(indices)]
