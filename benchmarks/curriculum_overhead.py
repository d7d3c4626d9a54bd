"""Cost of keeping one teacher in the parent of a stable-baselines3 SubprocVecEnv.

stable-baselines3 SAC (the paper's hyperparameters: 400x300 networks, batch 1000, lr 1e-3,
gamma 0.99, tau 0.005, fixed entropy coefficient 0.005, one gradient step per 10 env steps)
trains on Stump Tracks (default walker, Box2D) over 2 ``SubprocVecEnv`` workers, three ways,
same seeds, rounds alternating:

* reference, **no teacher**: the workers' envs draw each episode's task uniformly from their
  own generator (a parametric env reset without a task);
* **adapter + Random**: ``CurriculumVecEnv(SubprocVecEnv([CurriculumWrapper(Monitor(env))]
  * 2), RandomTeacher)``: the same task distribution, drawn by a teacher in the parent; the
  difference is the adapter's cost (teacher calls plus one ``env_method`` round trip at
  each step where an episode ended);
* **adapter + ALP-GMM** (``return_bounds`` (-150, 350)): the paper's teacher, adding its own
  sampling/fitting cost (with few episodes, mostly its random bootstrap phase).

Times: wall seconds of ``model.learn`` and CPU seconds of the parent process (where SAC's
updates and the adapter run; the workers' CPU is not counted), each as a ratio to the
reference; and, measured directly, the seconds spent in the adapter itself (its
``step_wait`` minus the inner ``SubprocVecEnv.step_wait``), as a share of the run's wall
time. Workers start with ``fork`` (closures as factories; the steady state is the same with
``forkserver`` and ``curriculum_env_fn``).

    OMP_NUM_THREADS=1 python -m benchmarks.curriculum_overhead            # about 3 minutes
    OMP_NUM_THREADS=1 python -m benchmarks.curriculum_overhead --steps 1500 --rounds 1   # quick
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym

ENV_ID = "teacher_student_env/StumpTracks-v0"
CONFIGS = ("no teacher", "adapter + Random", "adapter + ALP-GMM")


def _base_env(walker: str, backend: str) -> gym.Env:
    from stable_baselines3.common.monitor import Monitor

    import teacher_student_env  # noqa: F401

    return Monitor(gym.make(ENV_ID, walker=walker, backend=backend))


def run(config: str, args: argparse.Namespace, seed: int) -> dict[str, float]:
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import SubprocVecEnv

    import baselines
    from teacher_student_env.envs.curriculum import CurriculumWrapper
    from teacher_student_env.integrations.sb3 import CurriculumVecEnv

    torch.set_num_threads(1)
    walker, backend = args.walker, args.backend
    clock = {"adapter": 0.0, "inner": 0.0}
    teacher = None
    if config == "no teacher":
        venv = SubprocVecEnv([lambda: _base_env(walker, backend)] * 2, start_method="fork")
    else:
        inner = SubprocVecEnv([lambda: CurriculumWrapper(_base_env(walker, backend))] * 2,
                              start_method="fork")
        space = inner.get_attr("task_space")[0]
        if config == "adapter + Random":
            teacher = baselines.make("random", space, seed=seed)
        else:
            teacher = baselines.make("alp-gmm", space, seed=seed, return_bounds=(-150.0, 350.0))
        venv = CurriculumVecEnv(inner, teacher)
        inner_wait, outer_wait = inner.step_wait, venv.step_wait

        def timed_inner():
            t = time.perf_counter()
            out = inner_wait()
            clock["inner"] += time.perf_counter() - t
            return out

        def timed_outer():
            t = time.perf_counter()
            out = outer_wait()
            clock["adapter"] += time.perf_counter() - t
            return out

        inner.step_wait, venv.step_wait = timed_inner, timed_outer
    venv.seed(seed)
    model = SAC(
        "MlpPolicy", venv, learning_rate=1e-3, buffer_size=args.steps + 10, batch_size=1000,
        learning_starts=args.learning_starts, tau=0.005, gamma=0.99, train_freq=(5, "step"),
        gradient_steps=1, ent_coef=0.005, policy_kwargs={"net_arch": [400, 300]}, seed=seed,
        device="cpu", verbose=0,
    )
    c0, w0 = time.process_time(), time.perf_counter()
    model.learn(total_timesteps=args.steps)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    venv.close()
    episodes = len(model.ep_info_buffer) if config == "no teacher" else venv.n_episodes
    if teacher is not None and teacher.n_updates != venv.n_episodes:
        raise RuntimeError(f"teacher saw {teacher.n_updates} of {venv.n_episodes} episodes")
    return {"wall": wall, "cpu": cpu, "adapter": clock["adapter"] - clock["inner"],
            "episodes": episodes, "updates": int(model._n_updates)}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--walker", default="default")
    p.add_argument("--backend", default="box2d")
    p.add_argument("--steps", type=int, default=3000, help="env steps per run (both workers)")
    p.add_argument("--learning-starts", type=int, default=300, help="random-action steps first")
    p.add_argument("--rounds", type=int, default=2, help="alternating rounds per configuration")
    args = p.parse_args(argv)
    rows: dict[str, list[dict[str, float]]] = {c: [] for c in CONFIGS}
    for r in range(args.rounds):
        for config in CONFIGS:
            rows[config].append(run(config, args, seed=r))
            last = rows[config][-1]
            print(f"round {r + 1} {config}: {last['wall']:.1f} s wall, {last['cpu']:.1f} s CPU, "
                  f"{last['episodes']} episodes, {last['updates']} updates", flush=True)
    med = {c: {k: statistics.median(x[k] for x in v) for k in v[0]} for c, v in rows.items()}
    ref = med["no teacher"]
    print(f"\nSB3 SAC (paper hyperparameters) on Stump Tracks ({args.walker} walker, {args.backend}), "
          f"2 SubprocVecEnv workers, {args.steps} env steps, learning_starts {args.learning_starts}; "
          f"median of {args.rounds} round(s)\n")
    print("| configuration | episodes | wall s | ratio | parent CPU s | ratio | in adapter s | share of wall |")
    print("|---|---|---|---|---|---|---|---|")
    for c, m in med.items():
        share = "-" if c == "no teacher" else f"{100 * m['adapter'] / m['wall']:.2f}%"
        adapter = "-" if c == "no teacher" else f"{m['adapter']:.3f}"
        print(f"| {c} | {m['episodes']:.0f} | {m['wall']:.1f} | {m['wall'] / ref['wall']:.3f} | "
              f"{m['cpu']:.1f} | {m['cpu'] / ref['cpu']:.3f} | {adapter} | {share} |")


if __name__ == "__main__":
    main()
