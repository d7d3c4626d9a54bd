"""What a teacher proposes over time on the held-out toy layouts (issue 30, item 4).

For each layout of :mod:`benchmarks.rl_teacher_transfer` and each teacher, one run (seed 31 by
default) classifies every proposed task by the state of the student's cube it falls in at the
time it is proposed: locked (the toy returns 0), being learned (open, at most
``MASTERED_COUNT`` episodes so far) or mastered. Prints, per quarter of the run, the shares in %
as ``locked / learning / mastered``, and the final % mastered:

    OMP_NUM_THREADS=1 python -m benchmarks.rl_teacher_transfer_trace --teachers rl-teacher-mastery,alp-gmm,random
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from benchmarks.rl_teacher_transfer import SPACES, LaidOutStudent, TransferSpace, laid_out_teacher


def trace(teacher: str, space: TransferSpace, seed: int) -> tuple[np.ndarray, float]:
    """Cube states (0 locked, 1 being learned, 2 mastered) of every proposed task, in order,
    and the student's final % mastered."""
    from teacher_student_env.toy.student import MASTERED_COUNT

    laid = LaidOutStudent(space, seed)
    t = laid_out_teacher(teacher, laid, seed)
    toy = laid.student
    states = np.empty(space.episodes, dtype=np.int8)
    for i in range(space.episodes):
        task = t.sample_task()
        cube = laid.to_student(task)[None]
        states[i] = 0 if not toy.is_unlocked(cube)[0] else (2 if toy.counts(cube)[0] > MASTERED_COUNT else 1)
        t.update(task, laid.run_episode(task))
    return states, float(toy.percent_mastered())


def row(space: TransferSpace, teacher: str, states: np.ndarray, final: float) -> str:
    """One Markdown row: per quarter ``locked / learning / mastered`` in %."""
    n = len(states)
    quarters = [states[i * n // 4:(i + 1) * n // 4] for i in range(4)]
    cells = " | ".join(f"{(q == 0).mean() * 100:.0f} / {(q == 1).mean() * 100:.0f} / "
                       f"{(q == 2).mean() * 100:.0f}" for q in quarters)
    return f"| {space.name} | {teacher} | {cells} | {final:.1f} |"


def main(argv: Sequence[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--teachers", default="rl-teacher-mastery,alp-gmm,random")
    p.add_argument("--seed", type=int, default=31)
    args = p.parse_args(argv)
    print("| space | teacher | 1st quarter | 2nd | 3rd | 4th | final % mastered |")
    print("|---|---|---|---|---|---|---|")
    for space in SPACES:
        for teacher in args.teachers.split(","):
            states, final = trace(teacher, space, args.seed)
            print(row(space, teacher, states, final), flush=True)


if __name__ == "__main__":
    main()
