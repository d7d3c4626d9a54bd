"""The cost of checking every task a teacher proposes (issue 28, item 7).

``Teacher.sample_task`` / ``sample_tasks`` check what ``_sample`` / ``_sample_many`` return
(NaN, shape, bounds) instead of clipping it. This benchmark times, in CPU microseconds per
call (best of ``--repeats``), ``sample_task`` of Random and of a fitted ALP-GMM and
``sample_tasks(256)`` of Random on the 2-D unit space. Run it in a checkout of the commit
before the change and in this one, on the same machine, to compare::

    OMP_NUM_THREADS=1 python -m benchmarks.sample_check_speed
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import baselines
from teacher_student_env import make_task_space


def per_call_us(fn: Callable[[], object], n: int, repeats: int) -> float:
    """Best CPU microseconds per call of ``fn`` over ``repeats`` runs of ``n`` calls."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(n):
            fn()
        best = min(best, (time.process_time() - t0) / n * 1e6)
    return best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--calls", type=int, default=100_000)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    space = make_task_space([0.0, 0.0], [1.0, 1.0])
    rand = baselines.make("random", space, seed=0)
    gmm = baselines.make("alp-gmm", space, seed=0)
    for _ in range(2000):  # past its first refits: Gaussian draws, clipped by the teacher
        x = gmm.sample_task()
        gmm.update(x, float(x.sum()))
    rows = [("random.sample_task()", per_call_us(rand.sample_task, args.calls, args.repeats)),
            ("alp-gmm.sample_task()", per_call_us(gmm.sample_task, args.calls, args.repeats)),
            ("random.sample_tasks(256)", per_call_us(lambda: rand.sample_tasks(256),
                                                     max(1, args.calls // 30), args.repeats))]
    print("| call | CPU us per call |\n|---|---|")
    for name, us in rows:
        print(f"| {name} | {us:.2f} |")


if __name__ == "__main__":
    main()
