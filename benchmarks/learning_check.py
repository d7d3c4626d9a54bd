"""Learning check: SACStudent with ALP-GMM on Stump Tracks; the learning curve must rise.

The paper's setting (default walker, Box2D, Stump Tracks bounds, ALP-GMM with
``return_bounds=(-150, 350)``, SAC with the paper's hyperparameters by default, the 50-task
uniform test set, mastery = return > 230), through :func:`teacher_student_env.run.train`.
The reference is the same student before training, on the same test set, in the same run
(the step-0 evaluation); the check passes when the mean test return of the last evaluation
beats it by ``--min-gain`` and the training returns of the last tenth of the budget beat
those of the first tenth.

    # the budget that fits about an hour here and passes (RESULTS.md, "Learning check"):
    OMP_NUM_THREADS=1 python -m benchmarks.learning_check --steps 200000 --eval-every 25000 \\
        --batch-size 256 --update-every 1 --precision bfloat16
    OMP_NUM_THREADS=1 python -m benchmarks.learning_check                 # paper settings, 500k steps
    OMP_NUM_THREADS=1 python -m benchmarks.learning_check --steps 30000 --eval-every 10000 \\
        --test-tasks 10 --precision bfloat16                              # a few minutes

``--learner sb3`` runs the reference instead: stable-baselines3's SAC with the same
hyperparameters on ``CurriculumWrapper(env, ALP-GMM)`` (same seeds, same test set, same
evaluation schedule and report), to tell a slow budget from a defect of the student. Run both
(two processes, one a core) and compare the printed tables. ``--batch-size 256 --update-every
1`` gives ten times the paper's updates per step: at the paper's one update per 10 steps an
hour here is 29,000 updates, and the curve does not rise. With it the curve rises (200k steps:
-117 to -80) but the walker does not walk yet, and nothing is mastered.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=500_000)
    p.add_argument("--eval-every", type=int, default=50_000)
    p.add_argument("--test-tasks", type=int, default=50)
    p.add_argument("--random-steps", type=int, default=10_000)
    p.add_argument("--precision", default="float32", choices=["float32", "bfloat16"])
    p.add_argument("--batch-size", type=int, default=1000, help="SAC batch (paper: 1000)")
    p.add_argument("--update-every", type=int, default=10,
                   help="environment steps per gradient step (paper: 10)")
    p.add_argument("--walker", default="default")
    p.add_argument("--backend", default="box2d")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--min-gain", type=float, default=10.0, help="required rise of the mean test return")
    p.add_argument("--out", type=Path, default=Path("benchmarks/out/learning_check"))
    p.add_argument("--resume", action="store_true")
    p.add_argument("--learner", default="sac-student", choices=["sac-student", "sb3"],
                   help="the library's SACStudent, or stable-baselines3's SAC as the reference")
    args = p.parse_args(argv)
    if args.learner == "sb3" and (args.resume or args.precision != "float32"):
        p.error("--learner sb3 runs float32 from scratch: --resume and --precision are SACStudent's")

    from teacher_student_env.run import RunSpec, build_run, read_jsonl, train

    if args.out.exists() and not args.resume:
        shutil.rmtree(args.out)

    # one spec, built by the library's run builder (seeds, the walkers' reward bounds for
    # ALP-GMM) for both learners
    spec = RunSpec(env="stump-tracks", walker=args.walker, backend=args.backend, teacher="alp-gmm",
                   student="sac", seed=args.seed, total_steps=args.steps, eval_every=args.eval_every,
                   test_set={"kind": "uniform", "n": args.test_tasks, "seed": 0},
                   student_params={"random_steps": args.random_steps, "batch_size": args.batch_size,
                                   "update_every": args.update_every, "precision": args.precision})
    run = build_run(spec)
    t0 = time.perf_counter()
    c0 = time.process_time()
    if args.learner == "sb3":
        config = {"benchmark": "learning_check", "learner": args.learner, "spec": spec.to_dict()}
        train_sb3(run.env_factory, run.student, run.teacher, run.test_set, args, config)
    else:
        train(run, args.out, resume=args.resume, progress=sys.stderr.isatty())
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0

    evals = read_jsonl(args.out / "evals.jsonl")
    eps = read_jsonl(args.out / "episodes.jsonl")
    name = "stable-baselines3 SAC (reference)" if args.learner == "sb3" else "SACStudent"
    print(f"\nStump Tracks ({args.walker}, {args.backend}), ALP-GMM, {name} "
          f"(precision={args.precision}, batch {args.batch_size}, one update per "
          f"{args.update_every} steps, random_steps={args.random_steps}); "
          f"{args.steps} steps, {len(eps)} episodes, {wall / 60:.1f} min wall, {cpu / 60:.1f} min CPU\n")
    print("| step | mean test return | vs step 0 | % mastered (> 230) |")
    print("|---|---|---|---|")
    ref = evals[0]["mean_return"]
    for e in evals:
        print(f"| {e['step']} | {e['mean_return']:.1f} | {e['mean_return'] - ref:+.1f} | "
              f"{e['percent_mastered']:.1f} |")
    steps = np.array([e["step"] for e in eps])
    rets = np.array([e["return"] for e in eps])
    tenth = args.steps / 10
    print("\n| training steps | episodes | mean training return |")
    print("|---|---|---|")
    for k in range(10):
        m = (steps > k * tenth) & (steps <= (k + 1) * tenth)
        if m.any():
            print(f"| {int(k * tenth)}-{int((k + 1) * tenth)} | {int(m.sum())} | {rets[m].mean():.1f} |")
    first = rets[steps <= tenth].mean() if np.any(steps <= tenth) else np.nan
    last = rets[steps > 9 * tenth].mean() if np.any(steps > 9 * tenth) else np.nan
    gain = evals[-1]["mean_return"] - ref
    ok = gain >= args.min_gain and last > first
    print(f"\ntest-return gain {gain:+.1f} (needs >= {args.min_gain}); training return first tenth "
          f"{first:.1f} -> last tenth {last:.1f}: {'PASS' if ok else 'FAIL'}")
    return 0 if ok else 1


def train_sb3(make, student, teacher, test_set, args, config) -> None:
    """The reference: ``stable_baselines3.SAC`` with the student's hyperparameters on
    ``CurriculumWrapper(env, teacher)``, evaluated on ``test_set`` by ``student.evaluate``'s
    protocol (same eval env and reset seeds) with SB3's deterministic policy; writes the same
    ``episodes.jsonl`` / ``evals.jsonl`` as :func:`teacher_student_env.run.train`."""
    import json

    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    from teacher_student_env.envs.curriculum import CurriculumWrapper
    from teacher_student_env.evaluation import evaluate

    torch.set_num_threads(1)
    h = student.hyperparameters()
    env = CurriculumWrapper(make(), teacher)
    model = SAC(
        "MlpPolicy", env, learning_rate=h["lr"], buffer_size=h["buffer_size"],
        learning_starts=h["random_steps"], batch_size=h["batch_size"], tau=1 - h["polyak"],
        gamma=h["gamma"], train_freq=(h["update_every"], "step"), gradient_steps=1,
        ent_coef=h["alpha"], policy_kwargs={"net_arch": list(h["hidden_sizes"])},
        seed=args.seed + 1, device="cpu", verbose=0,
    )

    class Judge:
        """Plays the test set with SB3's deterministic policy on the student's eval env."""

        task_space = student.task_space

        def evaluate(self, tasks):
            student_act = student.act
            student.act = lambda obs, deterministic=False: model.predict(obs, deterministic=True)[0]
            try:
                return student.evaluate(tasks)
            finally:
                student.act = student_act

    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "config.json").write_text(json.dumps(config))
    with open(args.out / "episodes.jsonl", "w") as ep_log, open(args.out / "evals.jsonl", "w") as ev_log:
        t0 = time.perf_counter()
        state = {"ret": 0.0, "len": 0, "episode": 0, "next_eval": 0}

        def run_eval(step: int) -> None:
            ev = evaluate(Judge(), test_set)
            ev_log.write(json.dumps({"step": step, "episode": state["episode"],
                                     "time": time.perf_counter() - t0,
                                     "mean_return": float(np.mean(ev.returns)),
                                     "percent_mastered": float(ev.percent_mastered)}) + "\n")
            ev_log.flush()
            state["next_eval"] += args.eval_every

        class Log(BaseCallback):
            def _on_step(self) -> bool:
                state["ret"] += float(self.locals["rewards"][0])
                state["len"] += 1
                if self.locals["dones"][0]:
                    step = self.model.num_timesteps
                    ep_log.write(json.dumps({"episode": state["episode"], "step": step,
                                             "task": self.locals["infos"][0]["curriculum_task"].tolist(),
                                             "return": state["ret"],
                                             "length": state["len"],
                                             "time": time.perf_counter() - t0}) + "\n")
                    ep_log.flush()
                    state.update(ret=0.0, len=0, episode=state["episode"] + 1)
                    if step >= state["next_eval"]:
                        run_eval(step)
                return True

        run_eval(0)
        model.learn(total_timesteps=args.steps, callback=Log())
        if state["next_eval"] - args.eval_every < model.num_timesteps:
            run_eval(model.num_timesteps)


if __name__ == "__main__":
    sys.exit(main())
