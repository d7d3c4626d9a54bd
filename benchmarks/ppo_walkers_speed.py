"""PPOStudent on Stump Tracks against stable-baselines3's PPO + VecNormalize: env steps per CPU second.

Same envs: ``--envs`` Stump Tracks envs (default walker, Box2D) in one process, each on its own
task from one Random teacher (seeded alike for both); the teacher learns from every finished
episode. Ours: ``PPOStudent(num_envs=N)`` driven through ``run_next_episode`` as ``tse train``
drives it; reference: ``stable_baselines3.PPO`` on ``VecNormalize(DummyVecEnv([CurriculumWrapper
(env, teacher)] * N))``. Same settings: rl-baselines3-zoo's BipedalWalker-v3 (``hyperparams/ppo.yml``:
normalised observations and rewards, gamma 0.999, GAE lambda 0.95, clip 0.18, 10 epochs,
minibatch 64, lr 3e-4, two tanh layers of 64 for each of policy and value, SB3's other defaults)
with a rollout of ``--steps-per-env`` steps per env (the zoo: 2048 x 32 envs; the default here,
512 x 8, keeps the zoo's ratio of gradient steps to env steps, 10 / 64, and fits a minute).

Each round trains ``--rollouts`` rollouts from scratch, updates included; CPU seconds of this
process (``time.process_time``; torch on one thread), rounds interleaved, median. A third row is PPOStudent with the autograd update
(``fused_update=False``), for the fused step's gain. The shares
split each learner's CPU time into the env (vector steps and resets), acting (ours: the numpy
policy; SB3: everything in ``collect_rollouts`` but the env: policy forward, VecNormalize,
buffer) and the update (``train``), the rest being bookkeeping (the teacher, the stream).

    OMP_NUM_THREADS=1 python -m benchmarks.ppo_walkers_speed [--envs 8] [--steps-per-env 512]
        [--rollouts 2] [--rounds 3] [--batch-size 64]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import defaultdict

import numpy as np

ENV_ID = "teacher_student_env/StumpTracks-v0"
ZOO = {"gamma": 0.999, "gae_lambda": 0.95, "clip_range": 0.18, "n_epochs": 10, "lr": 3e-4,
       "ent_coef": 0.0, "hidden_sizes": (64, 64)}


def _teacher(seed: int):
    import baselines
    import teacher_student_env  # noqa: F401
    from teacher_student_env.envs.walkers.stump_tracks import StumpTracksEnv

    return baselines.make("random", StumpTracksEnv().task_space, seed=seed)


class _Done(Exception):
    pass


class _Clock:
    """Accumulates CPU time of wrapped calls by name."""

    def __init__(self) -> None:
        self.t: dict[str, float] = defaultdict(float)

    def wrap(self, name: str, fn):
        def timed(*a, **k):
            t0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                self.t[name] += time.process_time() - t0
        return timed


def run_ours(args, seed: int, fused: bool = True) -> tuple[float, dict[str, float], float]:
    from teacher_student_env.students import PPOStudent

    n = args.envs * args.steps_per_env
    s = PPOStudent(ENV_ID, seed=seed, num_envs=args.envs, n_steps=n, batch_size=args.batch_size,
                   normalize_obs=True, normalize_reward=True, fused_update=fused, **ZOO)
    teacher = _teacher(seed)
    clock = _Clock()
    venv = s._stream.venv
    venv.step = clock.wrap("env", venv.step)
    venv.reset = clock.wrap("env", venv.reset)
    s._sample = clock.wrap("acting", s._sample)
    update = clock.wrap("update", s._update)

    def update_then_stop() -> None:
        update()
        if s.n_updates >= args.rollouts:
            raise _Done  # stop at the last update, as SB3's learn does

    s._update = update_then_stop

    def next_task():
        return teacher.sample_task(), True

    t0 = time.process_time()
    try:
        while True:
            task, ret, _, _ = s.run_next_episode(next_task)
            teacher.update(task, ret)
    except _Done:
        pass
    total = time.process_time() - t0
    steps = args.rollouts * n
    per_grad = clock.t["update"] / max(s.n_gradient_steps, 1)
    return steps / total, {k: v / total for k, v in clock.t.items()}, per_grad


def run_sb3(args, seed: int) -> tuple[float, dict[str, float], float]:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import teacher_student_env  # noqa: F401
    from teacher_student_env.envs.curriculum import CurriculumWrapper

    teacher = _teacher(seed)
    venv = DummyVecEnv([lambda: CurriculumWrapper(gym.make(ENV_ID), teacher)] * args.envs)
    clock = _Clock()
    venv.step_wait = clock.wrap("env", venv.step_wait)
    venv.reset = clock.wrap("env", venv.reset)
    norm = VecNormalize(venv, gamma=ZOO["gamma"])
    model = PPO("MlpPolicy", norm, n_steps=args.steps_per_env, batch_size=args.batch_size,
                gamma=ZOO["gamma"], gae_lambda=ZOO["gae_lambda"], clip_range=ZOO["clip_range"],
                n_epochs=ZOO["n_epochs"], learning_rate=ZOO["lr"], ent_coef=ZOO["ent_coef"],
                seed=seed, device="cpu", verbose=0,
                policy_kwargs={"net_arch": list(ZOO["hidden_sizes"]), "activation_fn": torch.nn.Tanh})
    model.train = clock.wrap("update", model.train)
    model.collect_rollouts = clock.wrap("collect", model.collect_rollouts)
    t0 = time.process_time()
    model.learn(total_timesteps=args.rollouts * args.steps_per_env * args.envs)
    total = time.process_time() - t0
    steps = args.rollouts * args.steps_per_env * args.envs
    shares = {"env": clock.t["env"] / total, "acting": (clock.t["collect"] - clock.t["env"]) / total,
              "update": clock.t["update"] / total}
    grads = args.rollouts * ZOO["n_epochs"] * int(np.ceil(args.steps_per_env * args.envs / args.batch_size))
    return steps / total, shares, clock.t["update"] / grads


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--steps-per-env", type=int, default=512)
    p.add_argument("--rollouts", type=int, default=2)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--batch-size", type=int, default=64)
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    rows: dict[str, list] = {"stable-baselines3 PPO + VecNormalize": [], "PPOStudent": [],
                             "PPOStudent, autograd update (fused_update=False)": []}
    for r in range(args.rounds):
        rows["stable-baselines3 PPO + VecNormalize"].append(run_sb3(args, r))
        rows["PPOStudent"].append(run_ours(args, r))
        rows["PPOStudent, autograd update (fused_update=False)"].append(run_ours(args, r, fused=False))
        print(f"round {r + 1}: " + ", ".join(f"{k} {v[-1][0]:,.0f}" for k, v in rows.items())
              + " env steps per CPU second", flush=True)
    ref = statistics.median(x[0] for x in rows["stable-baselines3 PPO + VecNormalize"])
    print(f"\nStump Tracks (default walker, Box2D), Random teacher, {args.envs} envs x "
          f"{args.steps_per_env} steps per rollout, minibatch {args.batch_size}, "
          f"{args.rollouts} rollouts per round, median of {args.rounds} rounds\n")
    print("| learner | env steps / CPU s | ratio | env | acting | update | other | ms per gradient step |")
    print("|---|---|---|---|---|---|---|---|")
    for name, vals in rows.items():
        rate = statistics.median(x[0] for x in vals)
        sh = {k: statistics.median(x[1].get(k, 0.0) for x in vals) for k in ("env", "acting", "update")}
        other = 1.0 - sum(sh.values())
        ms = 1e3 * statistics.median(x[2] for x in vals)
        print(f"| {name} | {rate:,.0f} | {rate / ref:.2f} | {sh['env']:.0%} | {sh['acting']:.0%} | "
              f"{sh['update']:.0%} | {other:.0%} | {ms:.2f} |")


if __name__ == "__main__":
    main()
