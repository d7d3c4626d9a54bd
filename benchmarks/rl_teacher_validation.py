"""Choosing ``rl-teacher-mastery``'s defaults on a validation pool (issue 30).

The RL teacher's ``random_task_ratio`` (the share of uniform tasks it plays instead of the
policy's; the checkpoints were trained with 0.5) and its checkpoint are chosen here, on toy
profile combinations drawn from a pool used for nothing else
(:data:`VALIDATION_PROFILE_SEED`; training draws from 19, the held-out profile report from
1019), never on the testbeds the teacher is judged on (the named skill profiles, the held-out
toy layouts of :mod:`benchmarks.rl_teacher_transfer`, the point-mass gate).

Every variant is ``rl-teacher-mastery`` with one ``(checkpoint, random_task_ratio)`` pair, run
one task per episode (:func:`benchmarks.toy_space.run_all`) on ``--draws`` profile
combinations (2-D spaces of 5 or 7 cubes, as :func:`benchmarks.rl_teacher.held_out_configs`)
with seeds 2000 + s. The table gives each variant's median final % mastered per draw, the
mean of those medians, and the draws where it is at least Random's and above ALP-GMM's
median; the chosen variant is the one with the highest mean.

    OMP_NUM_THREADS=1 python -m benchmarks.rl_teacher_validation --workers 2 --out runs/rlt-validation

``--noise SIGMA`` runs the pool's noisy twin: the same draws, each with Gaussian noise of that
standard deviation on its [0, 1] returns (as the skill profile ``noisy``, 0.2), named
``validation-i+noise``. The pool itself has no noisy draw, which is how the failure floor of
session 13 passed it and then lost ``noisy``; a candidate that reads returns differently should
be run on both.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: Seed of the validation profile pool (training: 19; held-out report: 1019).
VALIDATION_PROFILE_SEED = 2019
#: The (checkpoint, random_task_ratio) pairs compared: three fixed shares per checkpoint (the
#: first run, which chose default@0.25), then the share that follows the window (added after).
#: Then (after the point-mass runs) the adaptive share with a failure floor: a third entry,
#: ``failure_quantile``, named ``default@adaptive+floor-q``; then (session 14) the floor without
#: its clip, a fourth entry ``clip_below_floor=False``, named ``...+floor-q-linear``.
VARIANTS: tuple[tuple, ...] = tuple(
    (c, r) for c in ("mastery", "default") for r in (0.1, 0.25, 0.5)) + (
    ("default", "adaptive"), ("default", "adaptive", 0.25), ("default", "adaptive", 0.5),
    ("default", "adaptive", 0.5, False))


def variant_name(checkpoint: str, ratio: float | str, failure_quantile: float | None = None,
                 clip_below_floor: bool = True) -> str:
    """``checkpoint@share``, e.g. ``default@0.25`` or ``default@adaptive``; with a failure
    floor ``default@adaptive+floor-0.5``, ``...-linear`` without its clip."""
    name = f"{checkpoint}@{ratio}" if isinstance(ratio, str) else f"{checkpoint}@{ratio:g}"
    if failure_quantile is None:
        return name
    return f"{name}+floor-{failure_quantile:g}" + ("" if clip_below_floor else "-linear")


def variant_kwargs(variant: tuple) -> dict[str, Any]:
    """The teacher's keyword arguments of a :data:`VARIANTS` entry (all search uniformly, as
    when their columns were recorded: ``target_search_share=0``)."""
    kw: dict[str, Any] = {"checkpoint": variant[0], "random_task_ratio": variant[1],
                          "target_search_share": 0.0}
    if len(variant) > 2:
        kw["failure_quantile"] = variant[2]
    if len(variant) > 3:
        kw["clip_below_floor"] = variant[3]
    return kw


def parse_variants(text: str) -> tuple[tuple, ...]:
    """``"default@0.25,default@adaptive"`` -> the pairs, each one of :data:`VARIANTS`; a
    registered ``rl-teacher-mastery-*`` name of :mod:`benchmarks.rl_teacher_ablations` (e.g.
    ``rl-teacher-mastery-target-search``), or ``rl-teacher-mastery`` (the current defaults), runs
    that teacher as registered: ``("registered", name)``."""
    import benchmarks.rl_teacher_ablations  # noqa: F401  (registers the ablations)
    from baselines.registry import default_registry

    known = {variant_name(*v): v for v in VARIANTS}
    out = []
    for name in filter(None, (t.strip() for t in text.split(","))):
        if name in known:
            out.append(known[name])
        elif name.startswith("rl-teacher-mastery") and name in default_registry:
            out.append(("registered", name))
        else:
            raise SystemExit(f"--variants: unknown variant {name!r}; choose from {sorted(known)} "
                             "or a registered rl-teacher-mastery-* ablation")
    return tuple(out)


def validation_configs(draws: int, noise: float = 0.0) -> list[tuple[str, Any]]:
    """The pool's first ``draws`` draws; with ``noise`` > 0 their noisy twins (each profile's
    ``noise`` set to it, the name suffixed ``+noise``)."""
    import dataclasses

    from benchmarks.rl_teacher import held_out_configs
    from teacher_student_env.toy.profiles import SkillProfile

    configs = held_out_configs(draws, VALIDATION_PROFILE_SEED, "validation")
    if not noise:
        return configs
    if not (np.isfinite(noise) and noise > 0.0):
        raise SystemExit(f"--noise must be a standard deviation > 0; got {noise!r}")
    out = []
    for cid, c in configs:
        prof = SkillProfile.coerce(c.profile)
        noisy = dataclasses.replace(prof, name=f"{prof.name}+noise", noise=float(noise))
        out.append((f"{cid}+noise", dataclasses.replace(c, profile=noisy.to_dict())))
    return out


def run(draws: int, seeds: Sequence[int], workers: int,
        variants: Sequence[tuple] = VARIANTS, noise: float = 0.0) -> tuple[list[dict[str, Any]], list[Any]]:
    """Records of every variant and of Random and ALP-GMM on the validation draws (their noisy
    twins with ``noise`` > 0)."""
    from benchmarks.toy_space import run_all

    configs = validation_configs(draws, noise)
    records: list[dict[str, Any]] = []
    for _, c in configs:
        for r in run_all(["random", "alp-gmm"], seeds, [c], workers=workers,
                         record_every=c.episodes):
            records.append({**r, "variant": r["teacher"]})
        for v in variants:
            if v[0] == "registered":  # a registered name, run as registered
                name, kw, label = v[1], {}, v[1]
            else:
                name, kw, label = "rl-teacher-mastery", {"rl-teacher-mastery": variant_kwargs(v)}, variant_name(*v)
            for r in run_all([name], seeds, [c], workers=workers,
                             record_every=c.episodes, per_teacher_kwargs=kw):
                records.append({**r, "variant": label})
    return records, configs


def table(records: Sequence[dict[str, Any]], configs: Sequence[Any]) -> tuple[str, str]:
    """(markdown table, chosen variant)."""
    from benchmarks.rl_teacher import profile_medians

    names = list(dict.fromkeys(r["variant"] for r in records))
    finals = profile_medians([{**r, "teacher": r["variant"]} for r in records], names, configs)
    med = {(cid, v): float(np.median(finals[cid][v])) for cid, _ in configs for v in names}
    lines = ["| draw | episodes | " + " | ".join(names) + " |", "|---" * (len(names) + 2) + "|"]
    for cid, c in configs:
        lines.append(f"| {cid} | {c.episodes:,} | " + " | ".join(f"{med[(cid, v)]:.1f}" for v in names) + " |")
    means = {v: float(np.mean([med[(cid, v)] for cid, _ in configs])) for v in names}
    lines.append("| **mean** | | " + " | ".join(f"**{means[v]:.1f}**" for v in names) + " |")
    rl = [v for v in names if v not in ("random", "alp-gmm")]
    lines.append("")
    for v in rl:
        ge = sum(med[(cid, v)] >= med[(cid, "random")] for cid, _ in configs)
        gt = sum(med[(cid, v)] > med[(cid, "alp-gmm")] for cid, _ in configs)
        lines.append(f"{v}: >= Random on {ge}/{len(configs)}, > ALP-GMM on {gt}/{len(configs)}")
    chosen = max(rl, key=lambda v: means[v])
    lines.append(f"\nchosen (highest mean): {chosen}")
    return "\n".join(lines), chosen


def main(argv: Sequence[str] | None = None) -> str:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--draws", type=int, default=10)
    p.add_argument("--seeds", default="2000,2001")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--variants", default=None,
                   help="comma-separated checkpoint@share names (default: all of VARIANTS)")
    p.add_argument("--noise", type=float, default=0.0,
                   help="run the pool's noisy twin: this noise (std) on every draw's returns")
    args = p.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    variants = VARIANTS if args.variants is None else parse_variants(args.variants)
    records, configs = run(args.draws, seeds, args.workers, variants, args.noise)
    text, _ = table(records, configs)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        with open(args.out / "records.jsonl", "w") as fh:
            fh.writelines(json.dumps(r) + "\n" for r in records)
        (args.out / "table.md").write_text(text + "\n")
    print(text)
    return text


if __name__ == "__main__":
    main()
