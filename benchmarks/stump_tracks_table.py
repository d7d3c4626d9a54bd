"""The table and curves of a (possibly unfinished) Stump Tracks study, from its results directory.

    python -m benchmarks.stump_tracks_table /work/study/st-ppo [--config default] [--figure out.png]
        [--also /work/study/st-mine ...]

Reads every finished run (``runs/<config>/<teacher>/seed_<k>/result.json`` present) and its
evaluations (``train/evals.jsonl``: the returns on the test set at each evaluation) and prints,
per teacher, the final % of test tasks mastered (return > 230) and mean test return (mean ±
s.e. over seeds, each seed, Welch's t-test against Random), then the mean curves. With
``--figure``, a PNG of both curves (mean ± 2 s.e.). Unfinished runs are left out (the bench
resumes them); ``tse plot DIR`` gives the full report once the study is done. ``--also DIR``
(repeatable) adds the teachers of another results directory of the same experiment in the same
conditions (its ``experiment.json`` equal but for the teacher list, run count and file path), e.g. a teacher run later
beside the study; a teacher in two directories is refused.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from pathlib import Path

MASTERED = 230.0


def curves(root: Path, config: str) -> dict[str, list[list[tuple[int, float, float]]]]:
    """``{teacher: [one curve per finished seed: (step, mean return, % mastered), ...]}``."""
    out: dict[str, list[list[tuple[int, float, float]]]] = {}
    for tdir in sorted((root / "runs" / config).iterdir()):
        for sdir in sorted(tdir.iterdir()):
            if not (sdir / "result.json").exists():
                continue
            rows = [json.loads(line) for line in (sdir / "train" / "evals.jsonl").read_text().splitlines()]
            out.setdefault(tdir.name, []).append(
                [(int(r["step"]), statistics.mean(r["returns"]),
                  100.0 * sum(x > MASTERED for x in r["returns"]) / len(r["returns"])) for r in rows])
    return out


def conditions(root: Path) -> dict:
    """A results directory's experiment (``experiment.json``) without what names its runs
    rather than their conditions: the teacher list, the run count, the experiment file's path."""
    path = root / "experiment.json"
    if not path.exists():
        raise SystemExit(f"{root} is not a tse bench results directory (no experiment.json)")
    exp = json.loads(path.read_text())
    for key in ("teachers", "n_runs", "source"):
        exp.pop(key, None)
    return exp


def merged_curves(roots: list[Path], config: str) -> dict[str, list[list[tuple[int, float, float]]]]:
    """:func:`curves` of several results directories of one experiment in the same conditions."""
    base = conditions(roots[0])
    out: dict[str, list[list[tuple[int, float, float]]]] = {}
    for root in roots:
        if conditions(root) != base:
            raise SystemExit(f"{root} ran other conditions than {roots[0]} (experiment.json differs "
                             "beyond its teachers)")
        for teacher, cs in curves(root, config).items():
            if teacher in out:
                raise SystemExit(f"teacher {teacher!r} is in more than one results directory")
            out[teacher] = cs
    return out


def _mean_se(v: list[float]) -> tuple[float, float]:
    return statistics.mean(v), (statistics.stdev(v) / math.sqrt(len(v)) if len(v) > 1 else float("nan"))


def table(data: dict[str, list[list[tuple[int, float, float]]]]) -> str:
    from scipy import stats

    base = data.get("random", [])
    lines = ["| teacher | seeds | % mastered (mean ± s.e.) | per seed | Welch p | mean test return | Welch p |",
             "|---|---|---|---|---|---|---|"]
    for t, cs in data.items():
        fin, ret = [c[-1][2] for c in cs], [c[-1][1] for c in cs]
        (m, se), (mr, ser) = _mean_se(fin), _mean_se(ret)
        ps = ["-", "-"]
        if t != "random" and len(base) > 1 and len(cs) > 1:
            ps = [f"{stats.ttest_ind(a, [c[-1][k] for c in base], equal_var=False).pvalue:.2f}"
                  for a, k in ((fin, 2), (ret, 1))]
        lines.append(f"| {t} | {len(cs)} | {m:.1f} ± {se:.1f} | {', '.join(f'{x:.0f}' for x in fin)} | "
                     f"{ps[0]} | {mr:.1f} ± {ser:.1f} | {ps[1]} |")
    return "\n".join(lines)


def figure(data: dict[str, list[list[tuple[int, float, float]]]], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for t, cs in data.items():
        n = min(len(c) for c in cs)
        x = [statistics.mean(c[i][0] for c in cs) / 1e6 for i in range(n)]
        for ax, k in zip(axes, (2, 1)):
            ms = [_mean_se([c[i][k] for c in cs]) for i in range(n)]
            m = [a for a, _ in ms]
            se = [0.0 if math.isnan(b) else b for _, b in ms]
            ax.plot(x, m, label=f"{t} ({len(cs)} seeds)")
            ax.fill_between(x, [a - 2 * b for a, b in zip(m, se)], [a + 2 * b for a, b in zip(m, se)], alpha=0.2)
    axes[0].set_ylabel(f"% of test tasks mastered (return > {MASTERED:g})")
    axes[1].set_ylabel("mean test return")
    for ax in axes:
        ax.set_xlabel("student steps (millions)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    p.add_argument("results", type=Path)
    p.add_argument("--config", default="default")
    p.add_argument("--figure", type=Path, default=None)
    p.add_argument("--also", type=Path, action="append", default=[],
                   help="another results directory of the same experiment and conditions")
    args = p.parse_args(argv)
    data = merged_curves([args.results, *args.also], args.config)
    print(table(data))
    for t, cs in data.items():
        n = min(len(c) for c in cs)
        print(t, "% mastered:", [round(statistics.mean(c[i][2] for c in cs), 1) for i in range(n)])
        print(t, "mean return:", [round(statistics.mean(c[i][1] for c in cs), 1) for i in range(n)])
    if args.figure is not None:
        name = conditions(args.results).get("name", args.results.name)
        figure(data, args.figure, f"{name}: mean ± 2 s.e. over seeds")
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
