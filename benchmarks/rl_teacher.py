"""RL teacher benchmark: train a teacher with torchrl (PPO) on random toy spaces, then compare
it with Random, ALP-GMM and Covar-GMM on held-out toy spaces never drawn during training.

Training (:func:`baselines.rl_teacher_training.train_rl_teacher`) draws, for each training
episode of each student, a toy space from the groups of
:data:`baselines.rl_teacher_training.DEFAULT_GROUPS` (relevant dims 1-3, irrelevant dims 0-3,
cube counts from a fixed list) and a budget (1,000-20,000 episodes, log-uniform).
Evaluation runs every teacher through :func:`benchmarks.toy_space.run_one` (the faithful
one-task-per-episode loop with a :class:`~teacher_student_env.toy.ToyStudent`) on the
:data:`HELD_OUT` spaces, whose (relevant dims, irrelevant dims, cubes per dim) triples are
none of the training ones, with seeds the training never used. It prints, per space, the
median over seeds of % mastered (cubes with more than 75 tasks) and % unlocked after the
fixed number of episodes, and the ratio of each median % mastered to Random's.

Examples::

    # the recorded run: train (29 minutes on the shared machine, about 15 alone), save, evaluate
    python -m benchmarks.rl_teacher --train-steps 10000000 --seeds 5 --workers 2 \\
        --checkpoint baselines/checkpoints/rl_teacher_default.pt
    # evaluate an existing checkpoint only (the shipped default when --checkpoint is omitted)
    python -m benchmarks.rl_teacher --train-steps 0 --seeds 5 --workers 2
    # issue 19: the skill profiles (every named profile, and held-out random combinations)
    python -m benchmarks.rl_teacher --profiles --seeds 5 --workers 2 --out /tmp/rl_profiles \
        --teachers rl-teacher,rl-teacher-v1,random,alp-gmm,covar-gmm

``--profiles`` runs every teacher, one task per episode (``loop="episode"``, a
:class:`~teacher_student_env.toy.ToyStudent`), on every named profile of the
``skill_profiles`` experiment (its spaces and budgets) and on ``--held-out`` random profile
combinations drawn from :data:`baselines.rl_teacher_training.HELD_OUT_PROFILE_SEED` (never
drawn in training), with seeds 1000 + s, and prints the median final % mastered per profile,
each teacher's count of profiles at or above Random's median and above ALP-GMM's, and writes
the radar chart (ratio to Random, the skill-profile style) to ``OUT/radar.png``.
"""

from __future__ import annotations

import argparse
import functools
import json
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.toy_space import ToyConfig, make_baseline, run_all

#: Held-out evaluation spaces: no (n_dims, irrelevant_dims, cubes_per_dim) here is ever drawn
#: in training (the paper's reference space 2-D/10 cubes included), two dimensions (4-D, and
#: 2 + 5 irrelevant = 7) were never trained at all.
HELD_OUT: tuple[ToyConfig, ...] = (
    ToyConfig(n_dims=2, cubes_per_dim=10, irrelevant_dims=0, episodes=20000),
    ToyConfig(n_dims=2, cubes_per_dim=20, irrelevant_dims=0, episodes=20000),
    ToyConfig(n_dims=3, cubes_per_dim=6, irrelevant_dims=0, episodes=20000),
    ToyConfig(n_dims=4, cubes_per_dim=4, irrelevant_dims=0, episodes=20000),
    ToyConfig(n_dims=2, cubes_per_dim=10, irrelevant_dims=5, episodes=20000),
    ToyConfig(n_dims=1, cubes_per_dim=50, irrelevant_dims=0, episodes=5000),
)

#: Evaluation seeds start here (training uses seed --train-seed only for its generators).
EVAL_SEED_OFFSET = 1000


def rl_factory(name: str, task_space: Any, seed: int, *, checkpoint: str | None,
               budget: int, **kwargs: Any) -> Any:
    """Build the RL teacher (``name == "rl-teacher"``) or a baseline; picklable via partial."""
    if name == "rl-teacher":
        from baselines.rl_teacher import RLTeacher

        return RLTeacher(task_space, seed=seed, checkpoint=checkpoint, max_episodes=budget, **kwargs)
    return make_baseline(name, task_space, seed, **kwargs)


def evaluate(teachers: Sequence[str], configs: Sequence[ToyConfig], seeds: Sequence[int], *,
             checkpoint: str | None, workers: int) -> list[dict[str, Any]]:
    """Records of every (config, teacher, seed) run (see :mod:`benchmarks.toy_space`)."""
    records: list[dict[str, Any]] = []
    for config in configs:
        factory = functools.partial(rl_factory, checkpoint=checkpoint, budget=config.episodes)
        records += run_all(teachers, seeds, [config], workers=workers, factory=factory,
                           record_every=config.episodes)
    return records


def table(records: Sequence[dict[str, Any]], teachers: Sequence[str],
          configs: Sequence[ToyConfig]) -> str:
    """Median final % mastered / % unlocked per (config, teacher) and ratios vs Random."""
    def _finals(t: str, c: ToyConfig) -> list[dict[str, Any]]:
        by_seed: dict[int, dict[str, Any]] = {}
        for r in records:
            latest = r["episode"] >= by_seed.get(r["seed"], {"episode": -1})["episode"]
            if r["teacher"] == t and r["config"] == asdict(c) and latest:
                by_seed[r["seed"]] = r
        return list(by_seed.values())

    def final(t: str, c: ToyConfig, key: str) -> list[float]:
        return [r[key] for r in _finals(t, c)]

    head = ["space", "episodes", "teacher", "seeds", "%mastered", "%unlocked", "vs random",
            "eps/CPU-s"]
    rows = []
    for c in configs:
        ref = np.median(final("random", c, "percent_mastered") or [np.nan])
        for t in teachers:
            m = final(t, c, "percent_mastered")
            if not m:
                continue
            u = final(t, c, "percent_unlocked")
            cpu = [r.get("cpu_seconds", r["total_seconds"]) for r in _finals(t, c)]
            med = float(np.median(m))
            ratio = "-" if not np.isfinite(ref) else ("inf" if ref == 0 and med > 0 else
                                                      f"{med / ref:.2f}x" if ref > 0 else "-")
            irr = f"+{c.irrelevant_dims}irr" if c.irrelevant_dims else ""
            rows.append([f"{c.n_dims}-D {c.cubes_per_dim}c{irr}", f"{c.episodes:,}", t,
                         str(len(m)), f"{med:.1f}", f"{np.median(u):.1f}", ratio,
                         f"{c.episodes / max(np.median(cpu), 1e-9):,.0f}"])
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths))]
    lines += ["  ".join(x.rjust(w) for x, w in zip(r, widths)) for r in rows]
    lines.append("reference: Random in the same run; 'vs random' = median % mastered / Random's.")
    return "\n".join(lines)


def mirrored_check(teachers: Sequence[str], seeds: Sequence[int], *, checkpoint: str | None,
                   episodes: int = 20000) -> str:
    """Median % mastered on the 2-D/10-cube space as is and mirrored (the student plays
    ``1 - p``, so learning starts at the high corner): does a teacher rely on the corner?"""
    from teacher_student_env.toy import ToyStudent

    lines = [("   teacher    normal  mirrored   (2-D, 10 cubes, "
              f"{episodes:,} episodes, median % mastered over seeds {list(seeds)})")]
    for name in teachers:
        cols = []
        for mirrored in (False, True):
            scores = []
            for seed in seeds:
                student = ToyStudent(2, 10)
                teacher = rl_factory(name, student.task_space, seed, checkpoint=checkpoint,
                                     budget=episodes)
                for _ in range(episodes):
                    task = teacher.sample_task()
                    teacher.update(task, student.run_episode(1.0 - task if mirrored else task))
                scores.append(student.percent_mastered())
            cols.append(f"{np.median(scores):8.1f}")
        lines.append(f"{name:>10}  " + "  ".join(cols))
    return "\n".join(lines)


# ---------------------------------------------------------------------- skill profiles (issue 19)
def named_profile_configs() -> list[tuple[str, ToyConfig]]:
    """``(id, config)`` of every profile of the ``skill_profiles`` experiment (its toy space
    and budget per profile)."""
    import teacher_student_env.experiments as exps

    exp = json.loads((Path(exps.__file__).parent / "files" / "skill_profiles.json").read_text())
    toy0, budget0 = exp["defaults"]["toy"], exp["defaults"]["budget"]["episodes"]
    out = []
    for c in exp["configs"]:
        toy = {**toy0, **c.get("toy", {})}
        episodes = int(c.get("budget", {}).get("episodes", budget0))
        out.append((c["id"], ToyConfig(n_dims=int(toy["n_dims"]),
                                       cubes_per_dim=int(toy["cubes_per_dim"]),
                                       irrelevant_dims=int(toy.get("irrelevant_dims", 0)),
                                       episodes=episodes, profile=toy["profile"])))
    return out


def held_out_configs(n: int, pool_seed: int | None = None,
                     prefix: str = "held-out") -> list[tuple[str, ToyConfig]]:
    """``n`` random profile combinations of the held-out pool (``pool_seed``, default
    ``HELD_OUT_PROFILE_SEED``; names ``f"{prefix}-{i}"``), each on a 2-D space of 5 or 7 cubes
    per dimension (2 irrelevant dims when permuted), with a budget of 2.7 times the counted
    tasks that master every learnable cube (1,000-20,000)."""
    from baselines.rl_teacher_training import HELD_OUT_PROFILE_SEED, profile_mixture

    seed = HELD_OUT_PROFILE_SEED if pool_seed is None else pool_seed
    out = []
    for i, prof in enumerate(profile_mixture(n, seed, prefix).profiles):
        k = 5 if i % 2 == 0 else 7
        learnable = k * k * (1.0 - prof.unfeasible_share - prof.trivial_share)
        episodes = int(np.clip(round(2.7 * (prof.unlock_count + 1) * learnable, -2), 1000, 20000))
        out.append((prof.name, ToyConfig(n_dims=2, cubes_per_dim=k,
                                         irrelevant_dims=2 if prof.permuted else 0,
                                         episodes=episodes, profile=prof.to_dict())))
    return out


def describe_profile(profile: Any) -> str:
    """Short text of a profile's challenges (what differs from the reference)."""
    from teacher_student_env.toy.profiles import SkillProfile

    p = SkillProfile.coerce(profile)
    parts = []
    if p.start == "random":
        parts.append(f"{p.n_starts} random start{'s' if p.n_starts > 1 else ''}"
                     + (" (all nb)" if p.spread == "all" else ""))
    parts += [name for name in ("mirror", "permuted", "rugged") if getattr(p, name)]
    if p.unfeasible_share:
        parts.append(f"unfeasible {p.unfeasible_share:.2f}")
    if p.trivial_share:
        parts.append(f"trivial {p.trivial_share:.2f}")
    if p.forget_every:
        parts.append(f"forget /{p.forget_every}")
    if p.noise:
        parts.append(f"noise {p.noise:.2f}")
    if p.unlock_count != 75:
        parts.append(f"{p.unlock_count}/cube")
    if p.return_range != (0.0, 1.0):
        parts.append(f"returns {p.return_range[0]:.0f}..{p.return_range[1]:.0f}")
    return ", ".join(parts) or "reference"


def profile_medians(records: Sequence[dict[str, Any]], teachers: Sequence[str],
                    configs: Sequence[tuple[str, ToyConfig]]) -> dict[str, dict[str, list[float]]]:
    """``{config id: {teacher: final % mastered per seed}}``."""
    out: dict[str, dict[str, list[float]]] = {}
    for cid, c in configs:
        key = asdict(c)
        last: dict[tuple[str, int], dict[str, Any]] = {}
        for r in records:
            if r["config"] == key and r["teacher"] in teachers:
                k = (r["teacher"], r["seed"])
                if r["episode"] >= last.get(k, {"episode": -1})["episode"]:
                    last[k] = r
        out[cid] = {t: [v["percent_mastered"] for (tt, _), v in sorted(last.items()) if tt == t]
                    for t in teachers}
    return out


def profile_report(records: Sequence[dict[str, Any]], teachers: Sequence[str],
                   configs: Sequence[tuple[str, ToyConfig]]) -> str:
    """Markdown table of median final % mastered per profile (rows) and teacher (columns),
    then per teacher the number of profiles at or above Random's median and above
    ALP-GMM's."""
    finals = profile_medians(records, teachers, configs)
    head = "| profile | episodes | " + " | ".join(teachers) + " |"
    lines = [head, "|" + "---|" * (len(teachers) + 2)]
    wins = {t: [0, 0, 0] for t in teachers}  # >= random, > alp-gmm, profiles
    for cid, c in configs:
        med = {t: float(np.median(v)) if v else float("nan") for t, v in finals[cid].items()}
        best = max((m for m in med.values() if np.isfinite(m)), default=float("nan"))
        cells = [f"**{m:.1f}**" if m == best else f"{m:.1f}" for m in med.values()]
        label = cid if isinstance(c.profile, str) else f"{cid} ({describe_profile(c.profile)})"
        lines.append(f"| {label} | {c.episodes:,} | " + " | ".join(cells) + " |")
        for t in teachers:
            if not np.isfinite(med[t]):
                continue
            wins[t][2] += 1
            if "random" in med and med[t] >= med["random"]:
                wins[t][0] += 1
            if "alp-gmm" in med and med[t] > med["alp-gmm"]:
                wins[t][1] += 1
    lines.append("")
    for t in teachers:
        lines.append(f"{t}: >= Random on {wins[t][0]}/{wins[t][2]}, > ALP-GMM on "
                     f"{wins[t][1]}/{wins[t][2]}")
    return "\n".join(lines)


class _Finals:
    """The few ResultSet attributes :func:`plot_profile_radars` reads, over records."""

    metric = "percent_mastered"

    def __init__(self, finals: dict[str, dict[str, list[float]]], teachers: Sequence[str]):
        self._finals, self.teachers, self.config_ids = finals, list(teachers), list(finals)

    def select(self, config_id: str, teacher: str) -> list[Any]:
        from types import SimpleNamespace

        return [SimpleNamespace(final=v) for v in self._finals[config_id].get(teacher, [])]


def profile_radar(records: Sequence[dict[str, Any]], teachers: Sequence[str],
                  configs: Sequence[tuple[str, ToyConfig]], path: Path) -> Path:
    """The skill-profile radar (ratio to Random per profile, one chart per teacher)."""
    from teacher_student_env.experiments.profile_report import plot_profile_radars

    return plot_profile_radars(_Finals(profile_medians(records, teachers, configs), teachers),
                               path)


def read_records(paths: Sequence[Path]) -> list[dict[str, Any]]:
    """The records of every records.jsonl file in ``paths``, in order."""
    records: list[dict[str, Any]] = []
    for path in paths:
        with open(path) as fh:
            records += [json.loads(line) for line in fh if line.strip()]
    return records


def run_profiles(teachers: Sequence[str], seeds: Sequence[int], *, checkpoint: str | None,
                 held_out: int, workers: int, out: Path | None,
                 from_records: Sequence[Path] = ()) -> str:
    """The ``--profiles`` evaluation: records, table and (with ``out``) the radar.

    ``from_records``: records.jsonl files of earlier ``--profiles`` runs (e.g. the baselines
    run once, the RL teacher after training): only the table and radar are made from them.
    """
    from benchmarks.toy_space import run_all

    named = named_profile_configs()
    drawn = held_out_configs(held_out) if held_out else []
    per_teacher = {"rl-teacher": {"checkpoint": checkpoint}} if checkpoint else {}
    records: list[dict[str, Any]] = []
    records += read_records(from_records)
    if not from_records:
        for _, c in named + drawn:
            records += run_all(teachers, seeds, [c], workers=workers, record_every=c.episodes,
                               per_teacher_kwargs=per_teacher)
    parts = ["Named profiles (skill_profiles experiment, one task per episode):",
             profile_report(records, teachers, named)]
    if drawn:
        from baselines.rl_teacher_training import HELD_OUT_PROFILE_SEED

        parts += ["", f"Held-out profile draws (pool seed {HELD_OUT_PROFILE_SEED}):",
                  profile_report(records, teachers, drawn)]
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "profile_records.jsonl", "w") as fh:
            fh.writelines(json.dumps(r) + "\n" for r in records)
        try:
            profile_radar(records, teachers, named, out / "radar.png")
            if drawn:
                profile_radar(records, teachers, drawn, out / "radar_held_out.png")
        except ImportError as exc:  # matplotlib missing: the table still stands
            parts.append(f"(no radar: {exc})")
    return "\n".join(parts)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--train-steps", type=int, default=10_000_000,
                   help="teacher steps of PPO training (0: evaluate --checkpoint only)")
    p.add_argument("--train-seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads during training")
    p.add_argument("--window", type=int, default=None,
                   help="observation window H (default: train_rl_teacher's)")
    p.add_argument("--entropy-coeff", type=float, default=None,
                   help="PPO entropy bonus (default: train_rl_teacher's)")
    p.add_argument("--max-scale", default=None,
                   help="bound of the policy's scale, or 'none' (default: train_rl_teacher's)")
    p.add_argument("--checkpoint", default=None,
                   help="where training writes the checkpoint / which one to evaluate "
                        "(default: train to /tmp/rl_teacher_bench.pt; evaluate the shipped one)")
    p.add_argument("--teachers", default="rl-teacher,random,alp-gmm,covar-gmm")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", type=Path, default=None, help="write records.jsonl and train.json here")
    p.add_argument("--mirrored-check", action="store_true",
                   help="only compare the teachers on the 2-D/10-cube space and its mirror image")
    p.add_argument("--profiles", action="store_true",
                   help="only evaluate on the skill profiles (named and held-out draws)")
    p.add_argument("--held-out", type=int, default=8,
                   help="held-out random profile combinations for --profiles")
    p.add_argument("--from-records", type=Path, default=None, nargs="+",
                   help="only print the table of records.jsonl files written by earlier runs "
                        "(several with --profiles)")
    return p


def main(argv: Sequence[str] | None = None) -> str:
    args = build_parser().parse_args(argv)
    teachers = [t.strip() for t in args.teachers.split(",") if t.strip()]
    if args.mirrored_check:
        text = mirrored_check(teachers, list(range(3)), checkpoint=args.checkpoint)
        print(text)
        return text
    if args.profiles:
        seeds = [EVAL_SEED_OFFSET + s for s in range(args.seeds)]
        text = run_profiles(teachers, seeds, checkpoint=args.checkpoint, held_out=args.held_out,
                            workers=args.workers, out=args.out,
                            from_records=args.from_records or ())
        print(text)
        return text
    if args.from_records is not None:
        text = table(read_records(args.from_records), teachers, HELD_OUT)
        print(text)
        return text
    checkpoint = args.checkpoint
    if args.train_steps > 0:
        from baselines.rl_teacher_training import train_rl_teacher

        checkpoint = checkpoint or "/tmp/rl_teacher_bench.pt"
        t0 = time.perf_counter()
        extra: dict[str, Any] = {}
        if args.window is not None:
            extra["window"] = args.window
        if args.entropy_coeff is not None:
            extra["entropy_coeff"] = args.entropy_coeff
        if args.max_scale is not None:
            extra["max_scale"] = None if args.max_scale.lower() == "none" else float(args.max_scale)
        _, summary = train_rl_teacher(seed=args.train_seed, total_steps=args.train_steps,
                                      num_threads=args.threads, checkpoint=checkpoint,
                                      log=lambda s: print(s, flush=True), **extra)
        print(f"trained {args.train_steps:,} teacher steps in {time.perf_counter() - t0:.0f} s "
              f"-> {checkpoint}", flush=True)
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / "train.json").write_text(json.dumps(summary))
    seeds = [EVAL_SEED_OFFSET + s for s in range(args.seeds)]
    records = evaluate(teachers, HELD_OUT, seeds, checkpoint=checkpoint, workers=args.workers)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        with open(args.out / "records.jsonl", "w") as fh:
            fh.writelines(json.dumps(r) + "\n" for r in records)
    text = table(records, teachers, HELD_OUT)
    print(text)
    return text


if __name__ == "__main__":
    main()
