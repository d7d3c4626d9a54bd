"""RL teachers on toy spaces laid out unlike their training mixture (issue 30, item 4).

The issue's held-out check "as a new user would": the paper's toy student behind a small
wrapper that changes only how the task space is laid out, and every teacher built with
``baselines.make`` on the box it sees:

``mirrored-2d``
    2 relevant dimensions, 10 cubes each, both axes reversed (learning starts at the far corner);
``relevant-last``
    2 relevant dimensions (10 cubes) after 3 irrelevant ones (columns 3 and 4 matter);
``mirror-first-3d``
    3 relevant dimensions, 5 cubes each, the first axis reversed.

and, with ``--calibrated``, on calibrated student models whose parameters were never drawn in
training (:func:`baselines.rl_teacher_students.draw_calibrated_params` around the point-mass
fit, spread 1, from the generators seeded ``HELD_OUT_CALIBRATED_SEED + i``; training draws every
block from the config's seed): ``calibrated-<d>d-<i>`` on the unit box ``[0, 1]^d``, returns in
the fit's discounted unit, the point mass's declared bounds (0, 20) and success threshold 4.0;
the score is the share of the space whose expected return reaches the threshold (%).

Each run plays ``episodes`` one-task episodes (sample, play, update) and reports the student's
final % mastered; the table gives the median over the seeds (default 31-35) and whether
each RL teacher is above ALP-GMM's median. The teachers are given what the toy declares
(:func:`teacher_student_env.experiments.toy_runs.toy_knowledge`: a success threshold of 0.765,
the toy's mastery, read by ``rl-teacher-mastery`` only) and their budget as ``max_episodes``.

    OMP_NUM_THREADS=1 python -m benchmarks.rl_teacher_transfer --workers 2 \\
        --teachers rl-teacher-mastery,rl-teacher,random,alp-gmm --out runs/transfer
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class TransferSpace:
    """A toy space seen through a layout: the teacher's column ``j`` is the student's
    ``order[j]``; ``mirror`` marks the student's relevant axes that run reversed."""

    name: str
    n_dims: int
    cubes: int
    irrelevant_dims: int
    order: tuple[int, ...]
    mirror: tuple[bool, ...]
    episodes: int = 20_000


#: The issue's three layouts (see the module docstring).
SPACES: tuple[TransferSpace, ...] = (
    TransferSpace("mirrored-2d", 2, 10, 0, (0, 1), (True, True)),
    TransferSpace("relevant-last", 2, 10, 3, (2, 3, 4, 0, 1), (False, False)),
    TransferSpace("mirror-first-3d", 3, 5, 0, (0, 1, 2), (True, False, False)),
)


class LaidOutStudent:
    """The toy student behind a layout (what a user writes to try a teacher on a new space)."""

    def __init__(self, space: TransferSpace, seed: int) -> None:
        from teacher_student_env.toy import ToyStudent

        self.student = ToyStudent(space.n_dims, space.cubes, space.irrelevant_dims, seed=seed)
        self.task_space = self.student.task_space  # every column spans the same interval
        self.space = space
        self.inverse = np.argsort(np.asarray(space.order))

    def to_student(self, task: np.ndarray) -> np.ndarray:
        lo, hi = self.task_space.low, self.task_space.high
        s = np.asarray(task, dtype=np.float64)[self.inverse]
        for i, flip in enumerate(self.space.mirror):
            if flip:
                s[i] = lo[i] + hi[i] - s[i]
        return s

    def run_episode(self, task: np.ndarray) -> float:
        return float(self.student.run_episode(self.to_student(task)))


#: Held-out calibrated students: parameters from ``default_rng(HELD_OUT_CALIBRATED_SEED + i)``.
HELD_OUT_CALIBRATED_SEED = 30_000
#: The point mass's declared return bounds and success threshold (discounted, gamma 0.95).
CALIBRATED_BOUNDS, CALIBRATED_THRESHOLD = (0.0, 20.0), 4.0


@dataclass(frozen=True)
class CalibratedSpace:
    """A held-out calibrated student of ``n_dims`` dimensions (draw ``index``)."""

    n_dims: int
    index: int
    episodes: int = 5_000

    @property
    def name(self) -> str:
        return f"calibrated-{self.n_dims}d-{self.index}"


#: Two held-out draws per dimension 1-3.
CALIBRATED_SPACES: tuple[CalibratedSpace, ...] = tuple(
    CalibratedSpace(d, i) for d in (1, 2, 3) for i in range(2))


def run_calibrated(teacher: str, seed: int, space: CalibratedSpace) -> dict[str, Any]:
    """One teacher teaching one held-out calibrated student (``seed``: teacher and return noise)."""
    from threadpoolctl import threadpool_limits

    from baselines.rl_teacher_students import CalibratedBlock, draw_calibrated_params
    from teacher_student_env import make_task_space
    from teacher_student_env.experiments.toy_runs import _takes, make_baseline

    with threadpool_limits(1):
        params = draw_calibrated_params(
            np.random.default_rng(HELD_OUT_CALIBRATED_SEED + 97 * space.n_dims + space.index),
            None, space.n_dims, 1.0)
        box = make_task_space([0.0] * space.n_dims, [1.0] * space.n_dims)
        # one student; competence() is the share of its anchors reaching the threshold
        student = CalibratedBlock(params, num_students=1, seed=seed,
                                  success_threshold=CALIBRATED_THRESHOLD)
        kwargs: dict[str, Any] = {}
        if _takes(teacher, "return_bounds"):
            kwargs["return_bounds"] = CALIBRATED_BOUNDS
        if _takes(teacher, "success_threshold"):
            kwargs["success_threshold"] = CALIBRATED_THRESHOLD
            if _takes(teacher, "success_threshold_unit"):
                kwargs["success_threshold_unit"] = params.return_unit
        if _takes(teacher, "max_episodes"):
            kwargs["max_episodes"] = space.episodes
        t = make_baseline(teacher, box, seed, **kwargs)
        if callable(getattr(t, "declare_units", None)):
            t.declare_units(returns=params.return_unit)
        start = time.process_time()
        for _ in range(space.episodes):
            task = t.sample_task()
            t.update(task, float(student.run_episodes_batch(task[None])[0]))
        seconds = time.process_time() - start
        share = float(student.competence()[0]) * 100.0
    return {"teacher": teacher, "seed": seed, "space": space.name, "percent_mastered": share,
            "percent_unlocked": float("nan"), "seconds": seconds}


def laid_out_teacher(teacher: str, student: LaidOutStudent, seed: int) -> Any:
    """``teacher`` built with ``baselines.make`` on the box ``student`` shows, given what the
    toy declares (its corner distributions left out: wrong under a layout) and the budget."""
    from teacher_student_env.experiments.toy_runs import _takes, make_baseline, toy_knowledge

    kwargs = toy_knowledge(teacher, student.student)
    kwargs.pop("initial_distribution", None)  # the origin corner: wrong under a layout
    kwargs.pop("target_distribution", None)
    if _takes(teacher, "max_episodes"):
        kwargs["max_episodes"] = student.space.episodes
    return make_baseline(teacher, student.task_space, seed, **kwargs)


def run_one(teacher: str, seed: int, space: TransferSpace) -> dict[str, Any]:
    """One run: ``{"teacher", "seed", "space", "percent_mastered", "percent_unlocked", "seconds"}``."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        student = LaidOutStudent(space, seed)
        t = laid_out_teacher(teacher, student, seed)
        start = time.process_time()
        for _ in range(space.episodes):
            task = t.sample_task()
            t.update(task, student.run_episode(task))
        seconds = time.process_time() - start
    return {"teacher": teacher, "seed": seed, "space": space.name,
            "percent_mastered": float(student.student.percent_mastered()),
            "percent_unlocked": float(student.student.percent_unlocked()), "seconds": seconds}


def _job(args: tuple[str, int, Any]) -> dict[str, Any]:
    if args[0].startswith("rl-teacher-mastery-"):  # the observation ablations register here
        import benchmarks.rl_teacher_ablations  # noqa: F401
    if isinstance(args[2], CalibratedSpace):
        return run_calibrated(*args)
    return run_one(*args)


def table(records: Sequence[dict[str, Any]], teachers: Sequence[str]) -> str:
    """Median final % mastered per (space, teacher) and, per RL teacher, the spaces where it is
    above ALP-GMM's median."""
    names = [s.name for s in (*SPACES, *CALIBRATED_SPACES) if any(r["space"] == s.name for r in records)]
    med = {(s, t): float(np.median([r["percent_mastered"] for r in records
                                    if r["space"] == s and r["teacher"] == t]))
           for s in names for t in teachers
           if any(r["space"] == s and r["teacher"] == t for r in records)}
    lines = ["| space | " + " | ".join(teachers) + " |", "|---" * (len(teachers) + 1) + "|"]
    for s in names:
        lines.append(f"| {s} | " + " | ".join(f"{med[(s, t)]:.1f}" if (s, t) in med else "-"
                                             for t in teachers) + " |")
    for ref in ("alp-gmm", "random"):
        if ref not in teachers:
            continue
        for t in teachers:
            if t.startswith("rl-teacher"):
                above = sum(med.get((s, t), -1) > med.get((s, ref), np.inf) for s in names)
                at_least = sum(med.get((s, t), -1) >= med.get((s, ref), np.inf) for s in names)
                lines.append(f"\n{t}: above {ref} on {above} of {len(names)} (at least on {at_least})")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> str:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--teachers", default="rl-teacher-mastery,rl-teacher,random,alp-gmm")
    p.add_argument("--seeds", default="31,32,33,34,35")
    p.add_argument("--spaces", default=",".join(s.name for s in SPACES))
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", type=Path, default=None, help="write records.jsonl and table.md here")
    p.add_argument("--episodes", type=int, default=None, help="override every space's budget")
    p.add_argument("--calibrated", action="store_true",
                   help="the held-out calibrated students instead of the toy layouts")
    args = p.parse_args(argv)
    teachers = [t.strip() for t in args.teachers.split(",") if t.strip()]
    seeds = [int(s) for s in args.seeds.split(",")]
    wanted = {s.strip() for s in args.spaces.split(",")}
    spaces: list[Any] = [s for s in SPACES if s.name in wanted]
    if args.calibrated:
        spaces = list(CALIBRATED_SPACES)
    if not spaces:
        raise SystemExit(f"--spaces: none of {sorted(wanted)}; known: {[s.name for s in SPACES]}")
    if args.episodes is not None:
        spaces = [dataclasses.replace(s, episodes=args.episodes) for s in spaces]
    jobs = [(t, s, sp) for sp in spaces for t in teachers for s in seeds]
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            records = list(pool.map(_job, jobs))
    else:
        records = [_job(j) for j in jobs]
    text = table(records, teachers)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "records.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
        (args.out / "table.md").write_text(text + "\n")
    print(text)
    return text


if __name__ == "__main__":
    main()
