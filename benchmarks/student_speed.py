"""Speed of the full CTS loop with the SAC student, against stable-baselines3's SAC.

Both learners train on Stump Tracks (default walker, Box2D) with ALP-GMM picking every
episode's task, with the paper's SAC hyperparameters (400x300 networks, batch 1000, lr 1e-3,
gamma 0.99, target smoothing 0.995 / tau 0.005, fixed entropy coefficient 0.005, one gradient
step per 10 environment steps, 2M replay):

* ``SACStudent``: the library's loop (``teacher.sample_task`` -> ``student.run_episode`` ->
  ``teacher.update``), as :func:`teacher_student_env.run.train` runs it (without the logs);
* reference, ``stable_baselines3.SAC``: ``model.learn`` on ``CurriculumWrapper(env, teacher)``
  (the teacher picks each reset's task and learns from each episode's return).

The random-action phase is shortened to ``--warmup`` steps for both (SB3's ``learning_starts``,
the student's ``random_steps`` and ``update_after``); then a window of ``--window`` steps is
timed, in CPU seconds of this process (``time.process_time``; one torch thread; robust to
other jobs on a shared machine) and in wall seconds. Rounds alternate the two learners.

    OMP_NUM_THREADS=1 python -m benchmarks.student_speed            # about 2-3 minutes
    OMP_NUM_THREADS=1 python -m benchmarks.student_speed --rounds 1 --window 500   # quick
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym

PAPER = {"lr": 1e-3, "gamma": 0.99, "polyak": 0.995, "batch_size": 1000, "alpha": 0.005,
         "buffer_size": 2_000_000, "update_every": 10, "hidden_sizes": (400, 300)}
ENV_ID = "teacher_student_env/StumpTracks-v0"


def make_env(walker: str, backend: str) -> gym.Env:
    import teacher_student_env  # noqa: F401

    return gym.make(ENV_ID, walker=walker, backend=backend)


def make_teacher(task_space, seed: int):
    import baselines

    return baselines.make("alp-gmm", task_space, seed=seed, return_bounds=(-150.0, 350.0))


def time_sac_student(args, seed: int, precision: str = "float32") -> tuple[float, float, int]:
    from teacher_student_env.students import SACStudent

    student = SACStudent(lambda: make_env(args.walker, args.backend), seed=seed,
                         random_steps=args.warmup, update_after=args.warmup, num_threads=1,
                         precision=precision, device=args.device, **PAPER)
    teacher = make_teacher(student.task_space, seed)

    def episode() -> None:
        task = teacher.sample_task()
        teacher.update(task, student.run_episode(task))

    while student.total_steps < args.warmup:
        episode()
    s0, c0, w0 = student.total_steps, time.process_time(), time.perf_counter()
    while student.total_steps < s0 + args.window:
        episode()
    steps = student.total_steps - s0
    return steps / (time.process_time() - c0), steps / (time.perf_counter() - w0), student.n_updates


def time_sb3(args, seed: int) -> tuple[float, float, int]:
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    from teacher_student_env.envs.curriculum import CurriculumWrapper

    torch.set_num_threads(1)
    base = make_env(args.walker, args.backend)
    teacher = make_teacher(base.unwrapped.task_space, seed)
    env = CurriculumWrapper(base, teacher)
    model = SAC(
        "MlpPolicy", env, learning_rate=PAPER["lr"], buffer_size=PAPER["buffer_size"],
        learning_starts=args.warmup, batch_size=PAPER["batch_size"], tau=1 - PAPER["polyak"],
        gamma=PAPER["gamma"], train_freq=(PAPER["update_every"], "step"), gradient_steps=1,
        ent_coef=PAPER["alpha"], policy_kwargs={"net_arch": list(PAPER["hidden_sizes"])},
        seed=seed, device=args.device, verbose=0,
    )
    marks: dict[str, float] = {}

    class Clock(BaseCallback):
        def _on_step(self) -> bool:
            n = self.model.num_timesteps
            if n == args.warmup:
                marks["c0"], marks["w0"] = time.process_time(), time.perf_counter()
            elif n == args.warmup + args.window:
                marks["c1"], marks["w1"] = time.process_time(), time.perf_counter()
                return False
            return True

    model.learn(total_timesteps=args.warmup + args.window + 1, callback=Clock())
    updates = int(model._n_updates)
    return (args.window / (marks["c1"] - marks["c0"]), args.window / (marks["w1"] - marks["w0"]),
            updates)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--walker", default="default")
    p.add_argument("--backend", default="box2d")
    p.add_argument("--warmup", type=int, default=1000, help="random-action steps first (both)")
    p.add_argument("--window", type=int, default=2000, help="timed steps after the warm-up")
    p.add_argument("--rounds", type=int, default=2, help="alternating rounds per learner")
    p.add_argument("--device", default="cpu", help="cpu or cuda (both learners)")
    p.add_argument("--bf16", action="store_true",
                   help="add a row for SACStudent(precision='bfloat16') (opt-in numerics)")
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    rows: dict[str, list[tuple[float, float, int]]] = {"stable-baselines3 SAC": [], "SACStudent": []}
    if args.bf16:
        rows["SACStudent, precision=bfloat16"] = []
    for r in range(args.rounds):
        rows["stable-baselines3 SAC"].append(time_sb3(args, seed=r))
        rows["SACStudent"].append(time_sac_student(args, seed=r))
        if args.bf16:
            rows["SACStudent, precision=bfloat16"].append(time_sac_student(args, r, "bfloat16"))
        print(f"round {r + 1}: " + ", ".join(f"{k} {v[-1][0]:.1f}" for k, v in rows.items())
              + " steps per CPU second", flush=True)
    ref_cpu = statistics.median(x[0] for x in rows["stable-baselines3 SAC"])
    ref_wall = statistics.median(x[1] for x in rows["stable-baselines3 SAC"])
    print(f"\nStump Tracks ({args.walker} walker, {args.backend}), ALP-GMM, device {args.device}, paper SAC "
          f"hyperparameters; warm-up {args.warmup} random steps, timed window {args.window} "
          f"steps, median of {args.rounds} round(s)\n")
    print("| learner | env steps / CPU s | ratio | env steps / wall s | ratio |")
    print("|---|---|---|---|---|")
    for name, vals in rows.items():
        cpu = statistics.median(x[0] for x in vals)
        wall = statistics.median(x[1] for x in vals)
        print(f"| {name} | {cpu:.1f} | {cpu / ref_cpu:.2f} | {wall:.1f} | {wall / ref_wall:.2f} |")


if __name__ == "__main__":
    main()
