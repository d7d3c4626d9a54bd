"""ALP nearest-neighbour speed: the KD-tree method against the exhaustive matrix-product one.

ALP-GMM's cost per episode is dominated, in many dimensions, by the nearest-neighbour search
of :class:`teacher_student_env.alp.NearestNeighbourALP` (each new task against all earlier
ones). This benchmark feeds ``--episodes`` uniform tasks in batches of 250 (ALP-GMM computes
its pending ALPs at each refit, every 250 episodes) to both methods and reports the CPU
seconds, in the same run. Reference: ``method="kdtree"`` (scipy's ``cKDTree`` plus a
brute-force buffer, the only method before the matrix-product one). Both methods return
identical values (checked here on every row); ``method="auto"`` picks the KD-tree up to
``NearestNeighbourALP.KDTREE_MAX_DIM`` (8) dimensions.

    OMP_NUM_THREADS=1 python -m benchmarks.alp_speed
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from teacher_student_env.alp import NearestNeighbourALP


def feed(dim: int, method: str, tasks: np.ndarray, returns: np.ndarray) -> tuple[float, np.ndarray]:
    """CPU seconds to add every pair in batches of 250, and the ALP values."""
    db = NearestNeighbourALP(dim, method=method)
    out = []
    c0 = time.process_time()
    for i in range(0, tasks.shape[0], 250):
        out.append(db.add_many(tasks[i : i + 250], returns[i : i + 250]))
    return time.process_time() - c0, np.concatenate(out)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--episodes", type=int, default=50_000)
    p.add_argument("--dims", default="2,6,8,10,12,22,52")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    print(f"{args.episodes} uniform tasks in [0, 1]^d, batches of 250; CPU seconds per method\n")
    print("| dims | kdtree s (reference) | matmul s | kdtree / matmul | auto picks | same values |")
    print("|---|---|---|---|---|---|")
    for dim in (int(d) for d in args.dims.split(",")):
        rng = np.random.default_rng(args.seed)
        tasks, returns = rng.random((args.episodes, dim)), rng.random(args.episodes)
        t_tree, v_tree = feed(dim, "kdtree", tasks, returns)
        t_mm, v_mm = feed(dim, "matmul", tasks, returns)
        auto = NearestNeighbourALP(dim).method
        print(f"| {dim} | {t_tree:.2f} | {t_mm:.2f} | {t_tree / t_mm:.2f} | {auto} | "
              f"{bool(np.array_equal(v_tree, v_mm))} |", flush=True)


if __name__ == "__main__":
    main()
