"""``rl-teacher-mastery`` candidates on the point-mass gate at seeds the record never uses (issue 30).

The point-mass gate record (``tse bench point_mass_gate``) runs seeds 0-4; a change to the
RL teacher that was designed after looking at those runs is compared here first, at seeds
``--first-seed`` .. ``--first-seed + --seeds - 1`` (default 10-14: students, envs and teachers
seeded differently; the same 100-task test set, the same budget and evaluations), so that the
choice is not made on the seeds it is then judged on. Prints each teacher's final discounted
test return per seed, mean ± s.e., and Welch's p between the first two teachers.

    OMP_NUM_THREADS=1 python -m benchmarks.rl_teacher_point_mass_validation \\
        --teachers rl-teacher-mastery-adaptive,rl-teacher-mastery-floor-0.5 --workers 2 \\
        --out runs/pmg-validation
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: The record's seeds are 0-4; the validation's start here.
FIRST_SEED = 10


def shifted_experiment(first_seed: int):
    """The shipped ``point_mass_gate`` experiment whose runs use seeds ``first_seed + s``."""
    from teacher_student_env.experiments.spec import Experiment, load_experiment

    base = load_experiment("point_mass_gate")

    class ShiftedSeeds(Experiment):
        def expand(self, *args: Any, **kwargs: Any):
            return [dataclasses.replace(r, seed=r.seed + first_seed)
                    for r in super().expand(*args, **kwargs)]

    return ShiftedSeeds(**{f.name: getattr(base, f.name) for f in dataclasses.fields(base)})


def finals(out: Path, teacher: str) -> dict[int, float]:
    """seed -> final discounted test return of ``teacher``'s finished runs under ``out``."""
    from teacher_student_env.experiments.analysis import load_results

    return {r.spec.seed: float(r.payload["final"]) for r in load_results(out).runs
            if r.spec.teacher == teacher}


def main(argv: Sequence[str] | None = None) -> str:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--teachers", required=True)
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=FIRST_SEED)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    if args.first_seed < 5:
        raise SystemExit("--first-seed must be >= 5: seeds 0-4 are the record's")
    from teacher_student_env.experiments.bench import run_experiment

    teachers = [t.strip() for t in args.teachers.split(",") if t.strip()]
    run_experiment(shifted_experiment(args.first_seed), args.out, teachers=teachers, seeds=args.seeds,
          workers=args.workers, imports=["benchmarks.rl_teacher_ablations"])
    lines = ["| teacher | " + " | ".join(f"seed {args.first_seed + s}" for s in range(args.seeds))
             + " | mean ± s.e. |", "|---" * (args.seeds + 2) + "|"]
    values = {}
    for t in teachers:
        f = finals(args.out, t)
        v = np.array([f[s] for s in sorted(f)])
        values[t] = v
        se = v.std(ddof=1) / np.sqrt(v.size) if v.size > 1 else float("nan")
        lines.append(f"| {t} | " + " | ".join(f"{x:.2f}" for x in v) + f" | {v.mean():.2f} ± {se:.2f} |")
    if len(teachers) >= 2 and all(values[t].size > 1 for t in teachers[:2]):
        from teacher_student_env.experiments.analysis import welch_p

        p_value = welch_p(values[teachers[1]], values[teachers[0]])
        lines.append(f"\nWelch p ({teachers[1]} vs {teachers[0]}): {p_value:.2f}")
    text = "\n".join(lines)
    (args.out / "table.md").write_text(text + "\n")
    print(text)
    return text


if __name__ == "__main__":
    main()
