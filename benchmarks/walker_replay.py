"""Paper-mode replay of the original walker env's recorded rollouts: the per-case table.

For every case of a reference file (``--kind stump``: ``tests/data/walker_reference.json.gz``,
48 cases: default walker on four Stump Tracks tasks, short walker on two, quadruped on two;
three open-loop gaits; seeds 0 and 1. ``--kind hexagon``:
``tests/data/walker_reference_hexagon.json.gz``, 48 cases: the 36 open-loop Hexagon cases and 12
scripted ones that walk into a hexagon), plays the actions in ``fidelity="paper"`` with no push
and prints one row per case: per run (backend, track, actions) the first step at which an
observation (at the recorded steps, every 3rd) or a reward (every step) departs from the
original's by more than ``--tolerance`` (``-``: never; 0 is the reset observation), the largest
difference, the summed-return difference (our episode's return minus the original's, each
within the recorded steps), the step at which our episode ends (``-``: still running at the last
recorded step), beside the original's, and for Hexagon Tracks on Box2D the number of steps at
which a walker body touched a hexagon (the original's in its own column); then a summary per
run. Tracks: ``exact`` (rebuilt from (task, seed) with the original's generators) or
``recorded``; actions: ``exact`` (rebuilt at full precision by ``reference.gait_actions``) or
``recorded`` (the Stump file's 7-digit rounding). The reference is the original's own numbers,
so the comparison is in the same run by construction.

    python -m benchmarks.walker_replay --kind stump \\
        --runs box2d:exact:exact,box2d:exact:recorded,box2d:recorded:exact,pymunk:exact:exact
    python -m benchmarks.walker_replay --kind hexagon --runs box2d:recorded:exact,box2d:exact:exact
"""

from __future__ import annotations

import argparse
import os

from teacher_student_env.envs.walkers.reference import load_reference, replay

_HERE = os.path.dirname(__file__)
DATA = {
    "stump": os.path.join(_HERE, os.pardir, "tests", "data", "walker_reference.json.gz"),
    "hexagon": os.path.join(_HERE, os.pardir, "tests", "data", "walker_reference_hexagon.json.gz"),
}
DEFAULT_RUNS = {
    "stump": "box2d:exact:exact,box2d:exact:recorded,box2d:recorded:exact,pymunk:exact:exact",
    "hexagon": "box2d:recorded:exact,box2d:exact:exact",
}


def _fmt(v: object) -> str:
    return "-" if v is None else str(v)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kind", choices=sorted(DATA), default="stump")
    parser.add_argument("--runs", default=None,
                        help="comma-separated backend:track:actions triples (track, actions: exact or "
                             "recorded; actions default to exact)")
    parser.add_argument("--tolerance", type=float, default=1e-6)
    args = parser.parse_args(argv)
    ref = load_reference(DATA[args.kind])
    hexagon = args.kind == "hexagon"
    runs = []
    for r in (args.runs or DEFAULT_RUNS[args.kind]).split(","):
        parts = r.split(":")
        runs.append((parts + ["exact"] * (3 - len(parts)))[:3])
    runs = [tuple(r) for r in runs]
    n = len(ref["cases"])
    results = {run: [replay(ref, i, backend=run[0], track=run[1], actions=run[2], tolerance=args.tolerance)
                     for i in range(n)] for run in runs}
    tol = f"{args.tolerance:g}"
    head = ["case", "walker", "task", "gait", "seed", "original ends"]
    if hexagon:
        head.append("original touches")
    for b, t, a in runs:
        head += [f"{b} {t} track, {a} actions: first > {tol}", "max diff", "return diff", "ends"]
        if hexagon and b == "box2d":
            head.append("touches")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for i, case in enumerate(ref["cases"]):
        task = ", ".join(f"{v:g}" for v in case["task"])
        row = [str(i), case["walker"], f"({task})", case["gait"], str(case["seed"]), _fmt(case["end"])]
        if hexagon:
            row.append(str(len(case.get("hexagon_contact_steps", []))))
        for run in runs:
            r = results[run][i]
            row += [_fmt(r.first_departure), f"{r.max_error:.2g}", f"{r.return_difference:+.3g}", _fmt(r.end)]
            if hexagon and run[0] == "box2d":
                row.append(str(len(r.hexagon_contact_steps)))
        print("| " + " | ".join(row) + " |")
    print()
    for run in runs:
        rs = results[run]
        firsts = [r.first_departure for r in rs if r.first_departure is not None]
        line = (f"- {run[0]}, {run[1]} track, {run[2]} actions: {sum(r.first_departure is None for r in rs)}/{n} "
                f"cases within {tol} at every compared step (earliest departure: "
                f"{min(firsts) if firsts else '-'}); {sum(r.end == r.reference_end for r in rs)}/{n} end at "
                f"the original's step; largest |return diff| {max(abs(r.return_difference) for r in rs):.3g}; "
                f"largest reset error {max(r.reset_error for r in rs):.2g}")
        if hexagon and run[0] == "box2d":
            same = sum(r.hexagon_contact_steps == tuple(c.get("hexagon_contact_steps", ()))
                       for r, c in zip(rs, ref["cases"]))
            line += f"; {same}/{n} touch hexagons at the original's steps"
        print(line)


if __name__ == "__main__":
    main()
