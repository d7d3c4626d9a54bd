"""Toy-space benchmark (paper, Appendix A): teachers x seeds x toy configurations.

The per-run function lives in the library: :func:`teacher_student_env.experiments.toy_runs.run_one`
(its records, loops and chunking are documented there; ``tse bench toy_space`` uses it too).
This script runs every (config, teacher, seed) through it, in parallel processes with
``--workers``, writes the records to ``OUT/records.jsonl``, prints a table per configuration
(median % unlocked over seeds at chosen episode counts, median final % mastered, episodes per
second, and the speed against the original implementation's reference numbers as a ratio) and,
when matplotlib is installed, writes the Appendix-A figure (median % unlocked, each run faint,
one panel per configuration) to ``OUT/toy_space.png``. On a shared machine episodes per CPU
second are the robust speed; the reference was measured on one full core.

Example (the recorded target experiment)::

    python -m benchmarks.toy_space --teachers random,oracle,riac,covar-gmm,alp-gmm \\
        --seeds 5 --episodes 20000 --workers 2
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from teacher_student_env.experiments.toy_runs import (  # noqa: F401  (re-exported for scripts)
    ALL_TEACHERS,
    TOY_TEACHER_KWARGS,
    ToyConfig,
    auto_chunk,
    make_baseline,
    run_one,
)
from teacher_student_env.toy import ToyStudent

#: The original implementation (flowersteam/teachDeepRL), 2-D toy space, 10 cubes per
#: dimension, 20,000 episodes, one full core of this machine kind (FACTS.md): episodes/s.
REFERENCE_EPS = {"alp-gmm": 700.0, "covar-gmm": 950.0, "riac": 390.0, "random": 3900.0}
#: This project's targets (issue 2): at least 10x the reference; Random through batched calls.
TARGET_EPS = {"alp-gmm": 7000.0, "covar-gmm": 7000.0, "riac": 4000.0, "random": 100000.0}

# ---------------------------------------------------------------------- parallel runs
def _pin_threads() -> None:
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def _job(args: tuple) -> list[dict[str, Any]]:
    name, seed, config, kwargs = args
    if name.startswith("rl-teacher-mastery-"):  # the ablations register in each spawned worker
        import benchmarks.rl_teacher_ablations  # noqa: F401
    return run_one(name, seed, config, **kwargs)


def run_all(
    teachers: Sequence[str],
    seeds: Sequence[int],
    configs: Sequence[ToyConfig],
    *,
    workers: int = 1,
    out: Path | None = None,
    per_teacher_kwargs: dict[str, dict[str, Any]] | None = None,
    **kwargs: Any,
) -> list[dict[str, Any]]:
    """Run every (config, teacher, seed) through :func:`run_one` (``kwargs`` passed on,
    ``per_teacher_kwargs[name]`` as that teacher's hyperparameters); with ``workers > 1`` in
    spawned processes with BLAS/OpenMP pinned to one thread each. Writes the records to
    ``out/records.jsonl`` as runs finish."""
    per_teacher_kwargs = per_teacher_kwargs or {}
    jobs = [(t, s, c, {**kwargs, "teacher_kwargs": per_teacher_kwargs.get(t, {})})
            for c in configs for t in teachers for s in seeds]
    sink = None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        sink = open(out / "records.jsonl", "w")  # noqa: SIM115
    records: list[dict[str, Any]] = []

    def collect(recs: list[dict[str, Any]]) -> None:
        records.extend(recs)
        last = recs[-1]
        print(f"  {last['teacher']:>10} seed {last['seed']}: {last['percent_unlocked']:5.1f}% "
              f"unlocked after {last['episode']} episodes, "
              f"{last['episode'] / max(last['total_seconds'], 1e-9):,.0f} eps/s", flush=True)
        if sink is not None:
            sink.writelines(json.dumps(r) + "\n" for r in recs)
            sink.flush()

    try:
        if workers <= 1:
            from teacher_student_env.threads import single_threaded

            with single_threaded():
                for job in jobs:
                    collect(_job(job))
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
                os.environ[var] = "1"  # inherited by the spawned workers before numpy loads
            ctx = mp.get_context("spawn")
            with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_pin_threads) as pool:
                for recs in pool.map(_job, jobs):
                    collect(recs)
    finally:
        if sink is not None:
            sink.close()
    return records


# ---------------------------------------------------------------------- summaries
def _curves(records: Sequence[dict[str, Any]], config: ToyConfig, teacher: str,
            key: str = "percent_unlocked") -> tuple[np.ndarray, np.ndarray]:
    """Episodes ``(m,)`` and per-seed curves ``(seeds, m)`` of one (config, teacher)."""
    runs: dict[int, list[tuple[int, float]]] = {}
    for r in records:
        if r["teacher"] == teacher and r["config"] == asdict(config):
            runs.setdefault(r["seed"], []).append((r["episode"], r[key]))
    if not runs:
        return np.zeros(0), np.zeros((0, 0))
    common = sorted(set.intersection(*({e for e, _ in run} for run in runs.values())))
    curves = [[dict(run)[e] for e in common] for _, run in sorted(runs.items())]
    return np.asarray(common), np.asarray(curves, dtype=np.float64).reshape(len(curves), -1)


def _speed(records: Sequence[dict[str, Any]], config: ToyConfig,
           teacher: str) -> tuple[float, float, float]:
    """Medians over seeds: episodes per CPU second and per wall second of the whole loop, and
    teacher CPU microseconds per episode, estimated as the teacher's share of the loop's wall
    time times the loop's CPU time (timing every call on the CPU clock would cost more than
    the Random teacher itself)."""
    finals = {}
    for r in records:
        same = r["teacher"] == teacher and r["config"] == asdict(config)
        if same and r["episode"] >= finals.get(r["seed"], {"episode": -1})["episode"]:
            finals[r["seed"]] = r
    eps = [f["episode"] / max(f["total_seconds"], 1e-12) for f in finals.values()]
    cpu = [f["episode"] / max(f.get("cpu_seconds", f["total_seconds"]), 1e-12)
           for f in finals.values()]
    tus = [1e6 * f["teacher_seconds"] / max(f["total_seconds"], 1e-12)
           * f.get("cpu_seconds", f["total_seconds"]) / max(f["episode"], 1)
           for f in finals.values()]
    return float(np.median(cpu)), float(np.median(eps)), float(np.median(tus))


def summary_table(records: Sequence[dict[str, Any]], teachers: Sequence[str],
                  configs: Sequence[ToyConfig], at: Sequence[int]) -> str:
    """The printed table: one block per configuration, one row per teacher."""
    lines = []
    for config in configs:
        points = [a for a in at if a <= config.episodes] or [config.episodes]
        if config.episodes not in points:
            points.append(config.episodes)
        loops = {r["loop"] for r in records if r["config"] == asdict(config)}
        lines.append(f"\n{config.label} (loop: {', '.join(sorted(loops))}); median over seeds")
        head = ["teacher", "seeds"] + [f"%unl@{p:,}" for p in points] + [
            "%mast", "eps/CPU-s", "eps/wall-s", "teacher CPU us/ep", "reference eps/s", "ratio",
            "target"]
        rows = []
        for t in teachers:
            episodes, curves = _curves(records, config, t)
            if curves.size == 0:
                continue
            cols = [t, str(curves.shape[0])]
            for p in points:
                j = int(np.searchsorted(episodes, p))
                cols.append(f"{np.median(curves[:, j]):.1f}" if j < len(episodes) else "-")
            _, mast = _curves(records, config, t, "percent_mastered")
            eps, wall, tus = _speed(records, config, t)
            # the reference was measured on the 2-D 10-cube space only
            on_ref = (config.n_dims, config.cubes_per_dim, config.irrelevant_dims) == (2, 10, 0)
            ref = REFERENCE_EPS.get(t) if on_ref else None
            tgt = TARGET_EPS.get(t) if on_ref else None
            cols += [f"{np.median(mast[:, -1]):.1f}", f"{eps:,.0f}", f"{wall:,.0f}", f"{tus:.1f}",
                     f"{ref:,.0f}" if ref else "-", f"{eps / ref:.1f}x" if ref else "-",
                     f"{tgt:,.0f}" if tgt else "-"]
            rows.append(cols)
        widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
        lines.append("  ".join(h.rjust(w) for h, w in zip(head, widths)))
        lines.extend("  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows)
    lines.append(
        "\nreference: the original implementation (flowersteam/teachDeepRL) on the 2-D toy space, "
        "10 cubes/dim, one full core of this machine kind (FACTS.md); ratio = eps/CPU-s / reference.\n"
        "target: this project's goal on the 2-D 10-cube space (>= 10x the reference; Random's "
        "100,000 is through the batched calls, --loop chunked)."
    )
    return "\n".join(lines)


COLOURS = {"random": "grey", "oracle": "black", "riac": "tab:orange", "covar-gmm": "tab:green",
           "alp-gmm": "tab:blue"}


def write_figure(records: Sequence[dict[str, Any]], teachers: Sequence[str],
                 configs: Sequence[ToyConfig], path: Path) -> bool:
    """Median % unlocked (bold) and each run (faint) per teacher, one panel per config.
    Returns False (and prints why) when matplotlib is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("no figure: matplotlib is missing (pip install 'teacher-student-env[plot]')")
        return False
    n = len(configs)
    fig, axes = plt.subplots(1, n, figsize=(4.6 * n, 3.8), squeeze=False)
    for ax, config in zip(axes[0], configs):
        for t in teachers:
            episodes, curves = _curves(records, config, t)
            if curves.size == 0:
                continue
            colour = COLOURS.get(t)
            for c in curves:
                ax.plot(episodes, c, color=colour, alpha=0.2, linewidth=0.8)
            ax.plot(episodes, np.median(curves, axis=0), color=colour, linewidth=2.2, label=t)
        ax.set_title(config.label, fontsize=9)
        ax.set_xlabel("episodes")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("% unlocked cubes (median, runs faint)")
    axes[0][-1].legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


# ---------------------------------------------------------------------- student speed
#: The original implementation's toy env: about 250 microseconds an episode (215-315, FACTS.md).
REFERENCE_TOY_ENV_US = 250.0


def student_speed(repeats: int = 5) -> str:
    """Microseconds per student episode of ToyStudent and VectorToyStudent (best of
    ``repeats``), against the original toy env's 250 us/episode, as a table."""
    from teacher_student_env.toy import VectorToyStudent

    rng = np.random.default_rng(0)
    clock = time.perf_counter

    def best(fn: Callable[[], Any], n_eps: int) -> float:
        times = []
        for _ in range(repeats):
            t0 = clock()
            fn()
            times.append(clock() - t0)
        return 1e6 * min(times) / n_eps

    rows = []
    t2 = rng.random((20000, 2))
    s = ToyStudent(2, 10)
    rows.append(("ToyStudent.run_episode, 2-D x10", best(lambda: [s.run_episode(t) for t in t2[:2000]], 2000)))
    s = ToyStudent(2, 10)
    rows.append(("ToyStudent.run_episodes (20k), 2-D x10", best(lambda: s.run_episodes(t2), 20000)))
    t10 = np.where(rng.random((20000, 1)) < 0.5, rng.random((20000, 10)) * 0.009,
                   rng.random((20000, 10)) * 0.03)
    s = ToyStudent(10, 100)
    rows.append(("ToyStudent.run_episodes (20k), 10-D x100", best(lambda: s.run_episodes(t10), 20000)))
    v = VectorToyStudent(1024, 2, 10)
    tb = rng.random((1024, 2)) * 0.5
    rows.append(("VectorToyStudent B=1024 (per student), 2-D x10",
                 best(lambda: [v.run_episodes_batch(tb) for _ in range(200)], 200 * 1024)))
    rows.append(("  same, validate=False",
                 best(lambda: [v.run_episodes_batch(tb, validate=False) for _ in range(200)], 200 * 1024)))
    head = ("student call", "us/episode", "reference us", "ratio")
    body = [(n, f"{us:.3f}", f"{REFERENCE_TOY_ENV_US:.0f}", f"{REFERENCE_TOY_ENV_US / us:,.0f}x")
            for n, us in rows]
    widths = [max(len(r[i]) for r in [head, *body]) for i in range(4)]
    lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
             for r in [head, *body]]
    b1024 = rows[3][1] * 1024 / 1000
    lines.append(f"VectorToyStudent.run_episodes_batch, B=1024: {b1024:.3f} ms per call")
    lines.append("reference: the original implementation's ToyEnv.episode, ~250 us (FACTS.md)")
    return "\n".join(lines)


# ---------------------------------------------------------------------- command line
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.toy_space",
        description="Teachers x seeds x toy spaces (paper, Appendix A).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Loops: 'episode' is the faithful per-episode CTS loop (headline numbers); "
               "'chunked' uses sample_tasks/run_episodes/update_many (see the module docstring).",
    )
    p.add_argument("--teachers", default=",".join(ALL_TEACHERS),
                   help="comma-separated baselines names (default: all five)")
    p.add_argument("--seeds", type=int, default=5, help="number of seeds (default 5)")
    p.add_argument("--first-seed", type=int, default=0, help="seeds are first-seed.. (default 0)")
    p.add_argument("--n-dims", type=int, default=2)
    p.add_argument("--cubes-per-dim", type=int, default=10)
    p.add_argument("--irrelevant-dims", type=int, default=0)
    p.add_argument("--episodes", type=int, default=20000)
    p.add_argument("--config", action="append", default=[], metavar="K=V,...",
                   help="a toy configuration, e.g. 'n_dims=3,episodes=50000' (repeatable; "
                        "unset keys take the single-config flags above); default: those flags")
    p.add_argument("--record-every", type=int, default=1000, help="episodes between records")
    p.add_argument("--at", default="", help="episode counts for the table (default: 25%%, 50%%, "
                                             "100%% of the first config's episodes)")
    p.add_argument("--loop", choices=("episode", "chunked"), default="episode")
    p.add_argument("--chunk", default="auto", help="chunk size for --loop chunked (default auto)")
    p.add_argument("--teacher-kwargs", default="{}",
                   help="JSON: per-teacher hyperparameters, e.g. '{\"alp-gmm\": {\"fit_rate\": 100}}'")
    p.add_argument("--workers", type=int, default=1, help="parallel processes (seeds in parallel)")
    p.add_argument("--out", default="benchmarks/out/toy_space", help="output directory")
    p.add_argument("--no-figure", action="store_true")
    p.add_argument("--student-speed", action="store_true",
                   help="only time the toy students (no teachers) and print that table")
    return p


def main(argv: Sequence[str] | None = None) -> list[dict[str, Any]]:
    args = build_parser().parse_args(argv)
    if args.student_speed:
        print(student_speed())
        return []
    teachers = [t.strip() for t in args.teachers.split(",") if t.strip()]
    single = ToyConfig(args.n_dims, args.cubes_per_dim, args.irrelevant_dims, args.episodes)
    configs = [ToyConfig.parse(c, single) for c in args.config] or [single]
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    per_teacher = json.loads(args.teacher_kwargs)
    chunk = None if args.chunk == "auto" else int(args.chunk)
    if args.at:
        at = [int(a) for a in args.at.split(",")]
    else:
        e = configs[0].episodes
        at = sorted({max(args.record_every, e // 4 // args.record_every * args.record_every),
                     e // 2 // args.record_every * args.record_every, e})
    out = Path(args.out)
    print(f"toy space: {len(configs)} config(s) x {teachers} x seeds {seeds}, loop {args.loop}, "
          f"{args.workers} worker(s) -> {out}", flush=True)
    t0 = time.perf_counter()
    records = run_all(teachers, seeds, configs, workers=args.workers, out=out,
                      per_teacher_kwargs=per_teacher, record_every=args.record_every,
                      loop=args.loop, chunk=chunk)
    print(summary_table(records, teachers, configs, at))
    print(f"\nwall time {time.perf_counter() - t0:.1f} s; records: {out / 'records.jsonl'}")
    if not args.no_figure and write_figure(records, teachers, configs, out / "toy_space.png"):
        print(f"figure: {out / 'toy_space.png'}")
    return records


if __name__ == "__main__":
    main(sys.argv[1:])
