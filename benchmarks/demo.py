"""``make demo``: a miniature of the paper's main study (a few minutes on 2 cores).

A slice of the toy-space grid of Appendix A and a short Stump Tracks run with the SAC student,
through the benchmark suite (``tse bench`` / ``tse plot``); see
:mod:`teacher_student_env.experiments.demo`. Prints the tables and writes the figures to
``demo_out/toy`` and ``demo_out/stump_tracks``.

``python -m benchmarks.demo --toy-benchmark [flags]`` runs the earlier demo instead: all five
baseline teachers on the reference toy space, 3 seeds, 10,000 episodes each, through the
faithful per-episode loop, with the toy benchmark's speed table (flags are passed on to
:mod:`benchmarks.toy_space`, e.g. ``--episodes 20000 --seeds 5``).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from benchmarks import toy_space

DEMO_ARGS = [
    "--teachers", ",".join(toy_space.ALL_TEACHERS),
    "--seeds", "3",
    "--n-dims", "2",
    "--cubes-per-dim", "10",
    "--episodes", "10000",
    "--record-every", "500",
    "--at", "2500,5000,10000",
    "--workers", "2",
    "--out", "demo_out",
]


def main(argv: Sequence[str] | None = None) -> None:
    extra = list(sys.argv[1:] if argv is None else argv)
    if extra[:1] == ["--toy-benchmark"]:
        toy_space.main(DEMO_ARGS + extra[1:])  # later flags override the demo's
        return
    from teacher_student_env.experiments.demo import run_demo

    run_demo("demo_out")


if __name__ == "__main__":
    main()
