"""Teacher steps per second of the vectorised toy teacher env (target: >= 1,000,000 at B = 1024).

Rows: ``VectorToyTeacherEnv`` on the 2-D toy space (10 cubes per dimension), one core,
seeded uniform actions in [-1, 1]^2, ``same_step`` autoreset (finished teacher episodes
restart inside the timed loop), for each teacher reward and budget. Reference, measured in
the same run: the scalar view, one ``TeacherEnv(ToyStudent)`` stepped in a Python loop (same
reward, budget and actions). Each row's ratio is against that reference and against the
1,000,000 steps/s target.

A second table times ALP's nearest neighbour at budget 1,000 in the same run: the exhaustive
method of the first vectorised loop (``alp_method="brute"``, the reference) against the numpy
grid (``"grid"``, the default without numba) and the compiled grid (``"numba"``, the default
with the ``fast`` extra), with fresh uniform actions at every step (``fresh``) and with the
first table's 64 actions repeated (``cyclic``: every task repeats, many exact ties), and a
skill-profile mixture (every profile of ``toy.profiles.PROFILES`` but ``permuted``, which
needs irrelevant dimensions) against the reference student, both with the compiled search
(target: at most 20% slower).

Usage::

    OMP_NUM_THREADS=1 python -m benchmarks.teacher_env_speed [--num-envs 1024] [--steps 300]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Sequence

import numpy as np

from teacher_student_env.envs.teacher_env import TeacherEnv
from teacher_student_env.loop import VectorCTSLoop
from teacher_student_env.toy import ToyStudent
from teacher_student_env.toy.profiles import PROFILES, ProfileDistribution
from teacher_student_env.toy.teacher_env import VectorToyTeacherEnv

TARGET = 1_000_000


def vector_rate(num_envs: int, steps: int, reward: str, budget: int, repeats: int,
                actions: np.ndarray | None = None, alp_method: str = "auto",
                profiles: object = None) -> float:
    """Median teacher steps per second of the vector env (``num_envs * steps`` per round);
    ``actions`` ``(m, B, 2)`` are cycled (default: 64 seeded uniform ones)."""
    env = VectorToyTeacherEnv(num_envs, max_episodes=budget, teacher_reward=reward,
                              autoreset_mode="same_step", seed=0, profiles=profiles)
    if reward == "alp":
        env.loop = VectorCTSLoop(num_envs, env.task_space, capacity=budget, teacher_reward="alp",
                                 history=env.history, alp_method=alp_method)
    env.reset(seed=0)
    if actions is None:
        actions = np.random.default_rng(0).uniform(-1, 1, (64, num_envs, 2)).astype(np.float32)
    m = actions.shape[0]
    for i in range(min(steps, 20)):  # warm-up
        env.step(actions[i % m])
    rates = []
    i = 20
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(actions[i % m])
            i += 1
        rates.append(num_envs * steps / (time.perf_counter() - t0))
    return float(np.median(rates))


def alternating_rates(num_envs: int, budget: int, episodes: int, actions: np.ndarray,
                      configs: dict[str, tuple[str, object]]) -> dict[str, float]:
    """Teacher steps per second of several ALP vector envs (``configs``: name -> (ALP method,
    profiles)), each stepped through one whole teacher episode (``budget`` steps) at a time,
    the envs taking turns for ``episodes`` rounds, with the cycled ``actions``: every env meets
    the same machine state over time, yet runs alone while it is timed (its history stays in
    the caches, as in use; stepping the envs step by step in turn made them evict each
    other's arrays). After 20 warm-up steps each (the compiled search compiles or loads from
    its cache). Returns the rates by wall clock and by CPU time (``time.process_time``, less
    affected by a shared machine)."""
    envs = {}
    for key, (method, profiles) in configs.items():
        env = VectorToyTeacherEnv(num_envs, max_episodes=budget, teacher_reward="alp",
                                  autoreset_mode="same_step", seed=0, profiles=profiles)
        env.loop = VectorCTSLoop(num_envs, env.task_space, capacity=budget, teacher_reward="alp",
                                 history=env.history, alp_method=method)
        env.reset(seed=0)
        for i in range(20):
            env.step(actions[i % actions.shape[0]])
        env.reset(seed=0)
        envs[key] = env
    m = actions.shape[0]
    spent = dict.fromkeys(envs, 0.0)
    cpu = dict.fromkeys(envs, 0.0)
    for r in range(episodes):
        for key, env in envs.items():
            c0 = time.process_time()
            t0 = time.perf_counter()
            for i in range(r * budget, (r + 1) * budget):
                env.step(actions[i % m])
            spent[key] += time.perf_counter() - t0
            cpu[key] += time.process_time() - c0
    steps = episodes * budget
    return ({k: num_envs * steps / v for k, v in spent.items()},
            {k: num_envs * steps / v for k, v in cpu.items()})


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
    p.add_argument("--alp-episodes", type=int, default=2,
                   help="teacher episodes (of 1,000 steps) per env in the ALP comparison")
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
    print(table, flush=True)
    # ALP at budget 1,000: brute vs numpy grid vs compiled grid, fresh and cyclic actions;
    # profiles.
    # The envs of one comparison take turns, a whole teacher episode each.
    B, budget = args.num_envs, 1000
    fresh = np.random.default_rng(1).uniform(-1, 1, (budget, B, 2)).astype(np.float32)
    cyclic = np.random.default_rng(0).uniform(-1, 1, (64, B, 2)).astype(np.float32)
    mix = ProfileDistribution(tuple(p for n, p in PROFILES.items() if n != "permuted"))
    lines2 = [
        ("| ALP method | actions | students | teacher steps/s (wall) | / brute | / target "
         "| steps/s of CPU time | / brute | / target | CPU us per vector step |"),
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    load0 = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    for acts_name, acts in (("fresh", fresh), ("cyclic", cyclic)):
        cfgs = {"brute": ("brute", None), "grid": ("grid", None), "numba": ("numba", None)}
        if acts_name == "fresh":
            cfgs["mix"] = ("numba", mix)
        rates, cpu = alternating_rates(B, budget, args.alp_episodes, acts, cfgs)
        brute = rates["brute"]
        for key, (method, prof) in cfgs.items():
            who = "reference" if prof is None else f"profile mix ({len(mix.profiles)})"
            extra = "" if prof is None else (
                f" (profile mix / reference: {rates[key] / rates['numba']:.2f} wall, "
                f"{cpu[key] / cpu['numba']:.2f} CPU)")
            label = {"brute": "brute (first loop)", "grid": "grid (numpy)",
                     "numba": "numba (compiled, default)"}[method]
            lines2.append(f"| {label} | {acts_name} | "
                          f"{who} | {rates[key]:,.0f} | {rates[key] / brute:.2f} | "
                          f"{rates[key] / TARGET:.2f}{extra} | {cpu[key]:,.0f} | "
                          f"{cpu[key] / cpu['brute']:.2f} | {cpu[key] / TARGET:.2f} | "
                          f"{B / cpu[key] * 1e6:,.0f} |")
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    lines2.append(f"\nload average before / after the ALP table: {load0[0]:.2f} / {load[0]:.2f} "
                  f"(1 min)")
    table2 = "\n".join(lines2)
    print("\n" + table2)
    return table + "\n\n" + table2


if __name__ == "__main__":
    main()
