"""``make demo``: the toy-space benchmark at a small size (well under a minute on 2 cores).

All five baseline teachers on the paper's reference toy space (2-D, 10 cubes per dimension),
3 seeds, 10,000 episodes each, through the faithful per-episode loop. Prints the benchmark's
table (median % unlocked, episodes per second against the original implementation) and
writes the Appendix-A style figure and the JSON-lines records to ``demo_out/``.

Extra arguments are passed on to :mod:`benchmarks.toy_space`, e.g.
``python -m benchmarks.demo --episodes 20000 --seeds 5``.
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
    toy_space.main(DEMO_ARGS + extra)  # later flags override the demo's


if __name__ == "__main__":
    main()
