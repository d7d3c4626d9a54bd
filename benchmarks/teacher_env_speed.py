"""Teacher steps per second of the vectorised toy teacher env (target: >= 1,000,000 at B = 1024).

Rows: ``VectorToyTeacherEnv`` on the 2-D toy space (10 cubes per dimension), one core,
seeded uniform actions in [-1, 1]^2, ``same_step`` autoreset (finished teacher episodes
restart inside the timed loop), for each teacher reward and budget. Reference, measured in
the same run: the scalar view, one ``TeacherEnv(ToyStudent)`` stepped in a Python loop (same
reward, budget and actions). Each row's ratio is against that reference and against the
1,000,000 steps/s target.

Usage::

    OMP_NUM_THREADS=1 python -m benchmarks.teacher_env_speed [--num-envs 1024] [--steps 300]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence

import numpy as np

from teacher_student_env.envs.teacher_env import TeacherEnv
from teacher_student_env.envs.vector_toy import VectorToyTeacherEnv
from teacher_student_env.toy import ToyStudent

TARGET = 1_000_000


def vector_rate(num_envs: int, steps: int, reward: str, budget: int, repeats: int) -> float:
    """Median teacher steps per second of the vector env (``num_envs * steps`` per round)."""
    env = VectorToyTeacherEnv(num_envs, budget=budget, teacher_reward=reward,
                              autoreset_mode="same_step", seed=0)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (64, num_envs, 2)).astype(np.float32)
    for i in range(min(steps, 20)):  # warm-up
        env.step(actions[i % 64])
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for i in range(steps):
            env.step(actions[i % 64])
        rates.append(num_envs * steps / (time.perf_counter() - t0))
    return float(np.median(rates))


def scalar_rate(steps: int, reward: str, budget: int) -> float:
    """Teacher steps per second of one TeacherEnv(ToyStudent) in a Python loop."""
    env = TeacherEnv(ToyStudent(seed=0), max_episodes=budget, teacher_reward=reward, seed=0)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 2)).astype(np.float32)
    t0 = time.perf_counter()
    for a in actions:
        _, _, _, trunc, _ = env.step(a)
        if trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def main(argv: Sequence[str] | None = None) -> str:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--num-envs", type=int, default=1024)
    p.add_argument("--steps", type=int, default=300, help="vector steps per timed round")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--scalar-steps", type=int, default=5000)
    p.add_argument("--budgets", type=int, nargs="+", default=[100, 1000])
    args = p.parse_args(argv)

    lines = [
        f"| view | teacher_reward | budget | teacher steps/s | / scalar TeacherEnv | / target {TARGET:,} |",
        "|---|---|---|---|---|---|",
    ]
    for reward in ("return", "alp"):
        for budget in args.budgets:
            ref = scalar_rate(args.scalar_steps, reward, budget)
            lines.append(
                f"| TeacherEnv(ToyStudent), Python loop (reference) | {reward} | {budget} | "
                f"{ref:,.0f} | 1.00 | {ref / TARGET:.3f} |"
            )
            rate = vector_rate(args.num_envs, args.steps, reward, budget, args.repeats)
            lines.append(
                f"| VectorToyTeacherEnv B={args.num_envs} | {reward} | {budget} | {rate:,.0f} | "
                f"{rate / ref:,.0f} | {rate / TARGET:.2f} |"
            )
    table = "\n".join(lines)
    print(table)
    return table


if __name__ == "__main__":
    main()
