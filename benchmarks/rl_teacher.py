"""RL teacher benchmark: train a teacher with torchrl (PPO) on random toy spaces, then compare
it with Random, ALP-GMM and Covar-GMM on held-out toy spaces never drawn during training.

Training (:func:`baselines.rl_teacher_training.train_rl_teacher`) draws, for each training
episode of each student, a toy space from the groups of
:data:`baselines.rl_teacher_training.DEFAULT_GROUPS` (relevant dims 1-3, irrelevant dims 0-3,
cube counts from a fixed list) and a budget (1,000-20,000 episodes, log-uniform).
Evaluation runs every teacher through :func:`benchmarks.toy_space.run_one` (the faithful
one-task-per-episode loop with a :class:`~teacher_student_env.toy.ToyStudent`) on the
:data:`HELD_OUT` spaces, whose (relevant dims, irrelevant dims, cubes per dim) triples are
none of the training ones, with seeds the training never used. It prints, per space, the
median over seeds of % mastered (cubes with more than 75 tasks) and % unlocked after the
fixed number of episodes, and the ratio of each median % mastered to Random's.

Examples::

    # the recorded run: train (29 minutes on the shared machine, about 15 alone), save, evaluate
    python -m benchmarks.rl_teacher --train-steps 10000000 --seeds 5 --workers 2 \\
        --checkpoint baselines/checkpoints/rl_teacher_default.pt
    # evaluate an existing checkpoint only (the shipped default when --checkpoint is omitted)
    python -m benchmarks.rl_teacher --train-steps 0 --seeds 5 --workers 2
"""

from __future__ import annotations

import argparse
import functools
import json
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.toy_space import ToyConfig, make_baseline, run_all

#: Held-out evaluation spaces: no (n_dims, irrelevant_dims, cubes_per_dim) here is ever drawn
#: in training (the paper's reference space 2-D/10 cubes included), two dimensions (4-D, and
#: 2 + 5 irrelevant = 7) were never trained at all.
HELD_OUT: tuple[ToyConfig, ...] = (
    ToyConfig(n_dims=2, cubes_per_dim=10, irrelevant_dims=0, episodes=20000),
    ToyConfig(n_dims=2, cubes_per_dim=20, irrelevant_dims=0, episodes=20000),
    ToyConfig(n_dims=3, cubes_per_dim=6, irrelevant_dims=0, episodes=20000),
    ToyConfig(n_dims=4, cubes_per_dim=4, irrelevant_dims=0, episodes=20000),
    ToyConfig(n_dims=2, cubes_per_dim=10, irrelevant_dims=5, episodes=20000),
    ToyConfig(n_dims=1, cubes_per_dim=50, irrelevant_dims=0, episodes=5000),
)

#: Evaluation seeds start here (training uses seed --train-seed only for its generators).
EVAL_SEED_OFFSET = 1000


def rl_factory(name: str, task_space: Any, seed: int, *, checkpoint: str | None,
               budget: int, **kwargs: Any) -> Any:
    """Build the RL teacher (``name == "rl-teacher"``) or a baseline; picklable via partial."""
    if name == "rl-teacher":
        from baselines.rl_teacher import RLTeacher

        return RLTeacher(task_space, seed=seed, checkpoint=checkpoint, budget=budget, **kwargs)
    return make_baseline(name, task_space, seed, **kwargs)


def evaluate(teachers: Sequence[str], configs: Sequence[ToyConfig], seeds: Sequence[int], *,
             checkpoint: str | None, workers: int) -> list[dict[str, Any]]:
    """Records of every (config, teacher, seed) run (see :mod:`benchmarks.toy_space`)."""
    records: list[dict[str, Any]] = []
    for config in configs:
        factory = functools.partial(rl_factory, checkpoint=checkpoint, budget=config.episodes)
        records += run_all(teachers, seeds, [config], workers=workers, factory=factory,
                           record_every=config.episodes)
    return records


def table(records: Sequence[dict[str, Any]], teachers: Sequence[str],
          configs: Sequence[ToyConfig]) -> str:
    """Median final % mastered / % unlocked per (config, teacher) and ratios vs Random."""
    def _finals(t: str, c: ToyConfig) -> list[dict[str, Any]]:
        by_seed: dict[int, dict[str, Any]] = {}
        for r in records:
            latest = r["episode"] >= by_seed.get(r["seed"], {"episode": -1})["episode"]
            if r["teacher"] == t and r["config"] == asdict(c) and latest:
                by_seed[r["seed"]] = r
        return list(by_seed.values())

    def final(t: str, c: ToyConfig, key: str) -> list[float]:
        return [r[key] for r in _finals(t, c)]

    head = ["space", "episodes", "teacher", "seeds", "%mastered", "%unlocked", "vs random",
            "eps/CPU-s"]
    rows = []
    for c in configs:
        ref = np.median(final("random", c, "percent_mastered") or [np.nan])
        for t in teachers:
            m = final(t, c, "percent_mastered")
            if not m:
                continue
            u = final(t, c, "percent_unlocked")
            cpu = [r.get("cpu_seconds", r["total_seconds"]) for r in _finals(t, c)]
            med = float(np.median(m))
            ratio = "-" if not np.isfinite(ref) else ("inf" if ref == 0 and med > 0 else
                                                      f"{med / ref:.2f}x" if ref > 0 else "-")
            irr = f"+{c.irrelevant_dims}irr" if c.irrelevant_dims else ""
            rows.append([f"{c.n_dims}-D {c.cubes_per_dim}c{irr}", f"{c.episodes:,}", t,
                         str(len(m)), f"{med:.1f}", f"{np.median(u):.1f}", ratio,
                         f"{c.episodes / max(np.median(cpu), 1e-9):,.0f}"])
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths))]
    lines += ["  ".join(x.rjust(w) for x, w in zip(r, widths)) for r in rows]
    lines.append("reference: Random in the same run; 'vs random' = median % mastered / Random's.")
    return "\n".join(lines)


def mirrored_check(teachers: Sequence[str], seeds: Sequence[int], *, checkpoint: str | None,
                   episodes: int = 20000) -> str:
    """Median % mastered on the 2-D/10-cube space as is and mirrored (the student plays
    ``1 - p``, so learning starts at the high corner): does a teacher rely on the corner?"""
    from teacher_student_env.toy import ToyStudent

    lines = [("   teacher    normal  mirrored   (2-D, 10 cubes, "
              f"{episodes:,} episodes, median % mastered over seeds {list(seeds)})")]
    for name in teachers:
        cols = []
        for mirrored in (False, True):
            scores = []
            for seed in seeds:
                student = ToyStudent(2, 10)
                teacher = rl_factory(name, student.task_space, seed, checkpoint=checkpoint,
                                     budget=episodes)
                for _ in range(episodes):
                    task = teacher.sample_task()
                    teacher.update(task, student.run_episode(1.0 - task if mirrored else task))
                scores.append(student.percent_mastered())
            cols.append(f"{np.median(scores):8.1f}")
        lines.append(f"{name:>10}  " + "  ".join(cols))
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--train-steps", type=int, default=10_000_000,
                   help="teacher steps of PPO training (0: evaluate --checkpoint only)")
    p.add_argument("--train-seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads during training")
    p.add_argument("--window", type=int, default=None,
                   help="observation window H (default: train_rl_teacher's)")
    p.add_argument("--entropy-coeff", type=float, default=None,
                   help="PPO entropy bonus (default: train_rl_teacher's)")
    p.add_argument("--max-scale", default=None,
                   help="bound of the policy's scale, or 'none' (default: train_rl_teacher's)")
    p.add_argument("--checkpoint", default=None,
                   help="where training writes the checkpoint / which one to evaluate "
                        "(default: train to /tmp/rl_teacher_bench.pt; evaluate the shipped one)")
    p.add_argument("--teachers", default="rl-teacher,random,alp-gmm,covar-gmm")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", type=Path, default=None, help="write records.jsonl and train.json here")
    p.add_argument("--mirrored-check", action="store_true",
                   help="only compare the teachers on the 2-D/10-cube space and its mirror image")
    p.add_argument("--from-records", type=Path, default=None,
                   help="only print the table of a records.jsonl written by an earlier run")
    return p


def main(argv: Sequence[str] | None = None) -> str:
    args = build_parser().parse_args(argv)
    teachers = [t.strip() for t in args.teachers.split(",") if t.strip()]
    if args.mirrored_check:
        text = mirrored_check(teachers, list(range(3)), checkpoint=args.checkpoint)
        print(text)
        return text
    if args.from_records is not None:
        with open(args.from_records) as fh:
            text = table([json.loads(line) for line in fh], teachers, HELD_OUT)
        print(text)
        return text
    checkpoint = args.checkpoint
    if args.train_steps > 0:
        from baselines.rl_teacher_training import train_rl_teacher

        checkpoint = checkpoint or "/tmp/rl_teacher_bench.pt"
        t0 = time.perf_counter()
        extra: dict[str, Any] = {}
        if args.window is not None:
            extra["window"] = args.window
        if args.entropy_coeff is not None:
            extra["entropy_coeff"] = args.entropy_coeff
        if args.max_scale is not None:
            extra["max_scale"] = None if args.max_scale.lower() == "none" else float(args.max_scale)
        _, summary = train_rl_teacher(seed=args.train_seed, total_steps=args.train_steps,
                                      num_threads=args.threads, checkpoint=checkpoint,
                                      log=lambda s: print(s, flush=True), **extra)
        print(f"trained {args.train_steps:,} teacher steps in {time.perf_counter() - t0:.0f} s "
              f"-> {checkpoint}", flush=True)
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / "train.json").write_text(json.dumps(summary))
    seeds = [EVAL_SEED_OFFSET + s for s in range(args.seeds)]
    records = evaluate(teachers, HELD_OUT, seeds, checkpoint=checkpoint, workers=args.workers)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        with open(args.out / "records.jsonl", "w") as fh:
            fh.writelines(json.dumps(r) + "\n" for r in records)
    text = table(records, teachers, HELD_OUT)
    print(text)
    return text


if __name__ == "__main__":
    main()
