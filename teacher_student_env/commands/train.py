"""``tse train``: run the CTS loop (teacher, student, env) into a run directory.

Example (the paper's Stump Tracks setting)::

    tse train --env stump-tracks --walker default --teacher alp-gmm --student sac \\
        --steps 2e6 --seed 0 --out runs/x

Quick runs: ``--env point-mass`` (small parametric env, SAC) and ``--env toy`` (toy space,
``--student toy``). Hyperparameters: ``--teacher-param fit_rate=100``,
``--student-param batch_size=256`` (values are JSON: ``hidden_sizes=[64,64]``).
``--resume`` continues an interrupted run from its last checkpoint.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._setup import ENVS, STUDENTS, parse_bounds, parse_count, parse_params

HELP = "train a student with a teacher's curriculum (the CTS loop)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", default="stump-tracks", choices=sorted(ENVS),
                   help="environment (default: stump-tracks)")
    p.add_argument("--walker", default=None, help="walker morphology: default, short, quadruped")
    p.add_argument("--backend", default=None, help="walker physics backend: box2d (default), pymunk")
    p.add_argument("--task-bounds", default=None,
                   help="task-space bounds of the walker env, '[[0,4],[0,6]]' or '0:4,0:6'")
    p.add_argument("--teacher", default="alp-gmm", help="teacher name in baselines (default: alp-gmm)")
    p.add_argument("--teacher-param", action="append", metavar="NAME=VALUE",
                   help="teacher hyperparameter (repeatable), e.g. fit_rate=100")
    p.add_argument("--student", default=None, choices=STUDENTS,
                   help="student (default: sac; toy for --env toy)")
    p.add_argument("--student-param", action="append", metavar="NAME=VALUE",
                   help="student hyperparameter (repeatable), e.g. batch_size=256")
    p.add_argument("--steps", required=True, help="budget in student steps, e.g. 2e6")
    p.add_argument("--seed", type=int, default=0, help="run seed (teacher: seed, student: seed+1)")
    p.add_argument("--out", required=True, type=Path, help="run directory")
    p.add_argument("--eval-every", default=None, help="steps between evaluations (default: steps/20)")
    p.add_argument("--checkpoint-every", default=None, help="steps between checkpoints (default: eval-every)")
    p.add_argument("--test-set", default=None,
                   help="uniform:N (default uniform:50), grid:K, or cubes (toy)")
    p.add_argument("--test-seed", type=int, default=0, help="seed of a uniform test set (default 0)")
    p.add_argument("--threshold", type=float, default=None,
                   help="mastery threshold (default: 230 for walkers, the env's otherwise)")
    p.add_argument("--device", default="cpu", help="student device: cpu or cuda")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("--no-buffer", action="store_true", help="checkpoint without the replay buffer")
    p.add_argument("--tensorboard", action="store_true", help="also write TensorBoard events")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def spec_from_args(args: argparse.Namespace) -> dict:
    """The plain-data run spec (see :mod:`teacher_student_env.commands._setup`)."""
    from ._setup import WALKER_ENVS

    walker_opts = {"walker": args.walker, "backend": args.backend, "task_bounds": args.task_bounds}
    if args.env not in WALKER_ENVS and any(v is not None for v in walker_opts.values()):
        raise ValueError("--walker, --backend and --task-bounds apply to the walker envs only")
    env_kwargs = {}
    if args.env in WALKER_ENVS:
        env_kwargs = {"walker": args.walker or "default", "backend": args.backend or "box2d",
                      "task_bounds": parse_bounds(args.task_bounds)}
    student = args.student or ("toy" if args.env == "toy" else "sac")
    return {
        "env": args.env,
        "env_kwargs": env_kwargs,
        "teacher": args.teacher,
        "teacher_params": parse_params(args.teacher_param, "--teacher-param"),
        "student": student,
        "student_params": parse_params(args.student_param, "--student-param"),
        "seed": args.seed,
        "device": args.device,
        "num_threads": args.threads,
        "test_set": args.test_set,
        "test_seed": args.test_seed,
    }


def run(args: argparse.Namespace) -> int:
    from teacher_student_env.run import train

    from ._setup import build_student, build_teacher, build_test_set, default_threshold

    steps = parse_count(args.steps, "--steps")
    eval_every = parse_count(args.eval_every, "--eval-every") if args.eval_every else max(1, steps // 20)
    ckpt_every = parse_count(args.checkpoint_every, "--checkpoint-every") if args.checkpoint_every else None
    spec = spec_from_args(args)
    student = build_student(spec)
    teacher = build_teacher(spec, student.task_space)
    test_set = build_test_set(spec, student)
    threshold = args.threshold if args.threshold is not None else default_threshold(spec, student)
    spec["threshold"] = threshold
    result = train(
        teacher, student, total_steps=steps, eval_every=eval_every, test_set=test_set,
        seed=args.seed, out_dir=args.out, checkpoint_every=ckpt_every, resume=args.resume,
        progress=not args.no_progress, tensorboard=args.tensorboard, threshold=threshold,
        save_buffer=not args.no_buffer, config={"spec": spec},
    )
    ev = result.last_evaluation
    summary = f"{result.steps} steps, {result.episodes} episodes"
    if ev:
        summary += f", mean return {ev['mean_return']:.2f}, {ev['percent_mastered']:.1f}% mastered"
    print(f"done: {summary} -> {result.out_dir}", file=sys.stdout)
    return 0
