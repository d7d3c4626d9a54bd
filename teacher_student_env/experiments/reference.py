"""Reference results: every registered teacher's runs of a study, shipped with the package.

A researcher with a new teacher runs it alone and compares it with these records instead of
re-running the baselines (``tse bench EXP --teachers mine --import my.py --compare reference``).

**A record** (``experiments/reference/<experiment>.json.gz``, gzipped JSON, plain data) is::

    {"format": 1, "experiment": name, "fingerprint": <experiment fingerprint>,
     "provenance": {package, version, commit, libraries: {numpy, torch, ...}, experiment_file,
                    experiment_file_sha256, scale, command, date, machine},
     "added": [{"teachers": [...], "provenance": {...}}, ...]   (optional: later parts),
     "runs": [{"spec": BenchRun.to_dict(), "payload": {x_name, x, y, final, metric, curves,
               episodes, env_steps, test_map?, mastered_cubes?, wall_s?}}, ...]}

one entry per finished run (per seed), with the per-test-task outcomes where the run has them
(``test_map``: the test tasks' returns; ``mastered_cubes``: the toy's cubes mastered at the end).

**The experiment fingerprint** is the SHA-256 of the runs' *conditions*: every field of a run's
spec but the teacher (config, budget, seed, metric, kind, experiment). Two results directories
are comparable exactly when their conditions agree; :func:`check_comparable` refuses a record
whose conditions differ from a run's and names what differs (the budget after ``--scale``, the
seeds, a config's parameters, a config missing from the record): a silently mixed comparison is
what it prevents.

**Commands** (``python -m teacher_student_env.experiments.reference ...``):

* ``write DIR --command "..."``: a record from a finished results directory (``tse bench``'s);
  ``--add-to RECORD`` adds that directory's teachers to an existing record of the same
  conditions instead (a study finished in parts, at different commits: each part keeps its
  own provenance in the record's ``added`` list; :func:`provenance_of` says which produced a
  teacher's runs);
* ``diff OLD NEW``: which rows (condition, seed) moved between two records, and by how much;
* ``verify RECORD``: re-run a sample of each teacher's runs with the code installed now (exit 1
  when one differs);
* ``leaderboard [--out docs/leaderboard.md]``: the Markdown leaderboard of every shipped record;
* ``regenerate EXP --out DIR [--teachers a,b] [--workers N]``: the one command after a change
  meant to alter results: runs the study (resuming DIR), prints the rows that moved against
  the shipped record, replaces it (only the named teachers' runs with ``--teachers``) and
  regenerates ``docs/leaderboard.md`` when it sits beside the package (a clone).

To regenerate a record after a change that is meant to alter results: ``regenerate EXP --out
DIR`` (or by hand: ``tse bench EXP --out DIR``, ``write DIR --out NEW``, ``diff OLD NEW`` to see
the rows that moved, replace the file, then regenerate the leaderboard).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import gzip
import hashlib
import json
import os
import platform
import re
import subprocess
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from .spec import BenchRun, canonical_json

__all__ = [
    "RECORD_FORMAT",
    "REFERENCE_SUFFIX",
    "add_to_record",
    "check_comparable",
    "condition",
    "diff_records",
    "experiment_fingerprint",
    "import_reference_runs",
    "leaderboard_markdown",
    "load_record",
    "provenance",
    "provenance_of",
    "record_from_results",
    "reference_path",
    "regenerate",
    "shipped_records",
    "verify_record",
    "write_record",
]

RECORD_FORMAT = 1
#: a reference teacher's label in a user's results directory: ``"alp-gmm@ref"``
REFERENCE_SUFFIX = "@ref"
_REFERENCE_DIR = Path(__file__).resolve().parent / "reference"
#: payload keys a record keeps (snapshots and timings of the teacher are left out)
_KEPT = ("x_name", "x", "y", "final", "metric", "curves", "episodes", "env_steps", "test_map",
         "mastered_cubes", "mean_return", "wall_s")
#: what ``--commit`` accepts: a git commit id (7-40 hex digits), ``-dirty`` allowed
_COMMIT_RE = re.compile(r"[0-9a-f]{7,40}(-dirty)?")
_LIBRARIES = ("numpy", "scipy", "scikit-learn", "torch", "torchrl", "tensordict", "gymnasium",
              "pettingzoo", "Box2D", "pymunk")


# ------------------------------------------------------------------------------ conditions
def condition(spec: BenchRun | dict[str, Any]) -> dict[str, Any]:
    """A run's condition: its spec without the teacher (``teacher``, ``teacher_kwargs``)."""
    d = spec.to_dict() if isinstance(spec, BenchRun) else dict(spec)
    d.pop("teacher", None)
    d.pop("teacher_kwargs", None)
    return d


def _condition_key(cond: dict[str, Any]) -> tuple[str, int]:
    return (cond["config_id"], int(cond["seed"]))


def experiment_fingerprint(specs: Iterable[BenchRun | dict[str, Any]]) -> str:
    """SHA-256 over the distinct conditions of ``specs`` (sorted): equal for two sets of runs
    exactly when they ran the same configs, budgets and seeds, whatever the teachers."""
    conds = {canonical_json(condition(s)) for s in specs}
    return hashlib.sha256("\n".join(sorted(conds)).encode()).hexdigest()


# ------------------------------------------------------------------------------ provenance
def _git_commit(where: Path) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(where), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    commit = out.stdout.strip()
    if out.returncode != 0 or len(commit) != 40:
        return None
    dirty = subprocess.run(["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True, timeout=10, check=False).stdout.strip()
    return commit + ("-dirty" if dirty else "")


def _version(dist: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def provenance(*, experiment_file: str | os.PathLike | None, scale: float, command: str,
               commit: str | None = None) -> dict[str, Any]:
    """Where a record comes from: package version and git commit, the library versions, the
    experiment file and its SHA-256, the scale, the command, the date (UTC) and the machine.
    ``commit``: the commit of the code that made the runs, when that was another checkout
    than this package's (a detached worktree of a fixed commit); default: this package's."""
    if commit is not None and not (isinstance(commit, str) and _COMMIT_RE.fullmatch(commit)):
        raise ValueError(f"commit must be a git commit id (7-40 lowercase hex digits, optionally "
                         f"'-dirty'); got {commit!r}")
    file_sha = None
    if experiment_file is not None and Path(experiment_file).is_file():
        file_sha = hashlib.sha256(Path(experiment_file).read_bytes()).hexdigest()
    return {
        "package": "teacher-student-env",
        "version": _version("teacher-student-env"),
        "commit": commit if commit is not None else _git_commit(Path(__file__).resolve().parent),
        "libraries": {name: _version(name) for name in _LIBRARIES},
        "python": platform.python_version(),
        "experiment_file": None if experiment_file is None else Path(experiment_file).name,
        "experiment_file_sha256": file_sha,
        "scale": scale,
        "command": command,
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "machine": {"system": platform.system(), "machine": platform.machine(),
                    "processor": platform.processor() or None, "cpus": os.cpu_count()},
    }


# --------------------------------------------------------------------------------- records
def record_from_results(root: str | os.PathLike, *, command: str,
                        teachers: Sequence[str] | None = None,
                        commit: str | None = None) -> dict[str, Any]:
    """A record of every valid finished run of the results directory ``root``.

    Refuses (ValueError) a directory with runs left out (unfinished or corrupt): a record holds
    a whole study or nothing. The runs a ``tse bench --compare`` wrote beside the user's
    (teachers labelled ``<name>@ref``) are copies of a record, not runs of this directory, and
    are left out. ``teachers``: only these teachers' runs (a part of a study made at another
    commit, to add with :func:`add_to_record`); ValueError naming one the directory lacks.
    ``commit``: the commit of the code that made the runs (see :func:`provenance`).
    """
    from .analysis import load_results

    rs = load_results(root)
    invalid = rs.invalid
    if teachers is not None:  # an invalid run's id is "<config>/<teacher>/seed_<k>"
        teachers = list(teachers)
        have = {r.spec.teacher for r in rs.runs} | {run_id.split("/")[1] for run_id, _ in invalid}
        unknown = sorted(set(teachers) - have)
        if unknown:
            raise ValueError(f"{root} holds no runs of teachers {unknown}; it has {sorted(have)}")
        invalid = [(run_id, why) for run_id, why in invalid if run_id.split("/")[1] in teachers]
    if invalid:
        listed = "; ".join(f"{r}: {why}" for r, why in invalid[:5])
        raise ValueError(f"{root}: {len(invalid)} runs are unfinished or corrupt ({listed}); "
                         "finish them (tse bench resumes) before writing a record")
    own = [r for r in rs.runs if not r.spec.teacher.endswith(REFERENCE_SUFFIX)
           and (teachers is None or r.spec.teacher in teachers)]
    if not own:
        raise ValueError(f"{root}: no finished runs" + (
            f" other than the {len(rs.runs)} '<teacher>{REFERENCE_SUFFIX}' copies of a record"
            if rs.runs else ""))
    runs = []
    for r in sorted(own, key=lambda r: (r.spec.config_id, r.spec.teacher, r.spec.seed)):
        runs.append({"spec": r.spec.to_dict(),
                     "payload": {k: r.payload[k] for k in _KEPT if k in r.payload}})
    exp = rs.experiment
    return {
        "format": RECORD_FORMAT,
        "experiment": exp.get("name", Path(root).name),
        "fingerprint": experiment_fingerprint(r["spec"] for r in runs),
        "provenance": provenance(experiment_file=exp.get("source"), scale=exp.get("scale", 1.0),
                                 command=command, commit=commit),
        "runs": runs,
    }


def write_record(record: dict[str, Any], path: str | os.PathLike) -> Path:
    """Write ``record`` as gzipped canonical JSON (byte-identical for equal records: no
    timestamp in the gzip header)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = canonical_json(record).encode()
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh, gzip.GzipFile(fileobj=fh, mode="wb", mtime=0, filename="") as gz:
        gz.write(data)
    os.replace(tmp, path)
    return path


def reference_path(experiment: str) -> Path:
    """The shipped record of ``experiment`` (it may not exist)."""
    return _REFERENCE_DIR / f"{experiment}.json.gz"


def shipped_records() -> list[str]:
    """Names of the experiments that ship a reference record."""
    if not _REFERENCE_DIR.is_dir():
        return []
    return sorted(p.name[: -len(".json.gz")] for p in _REFERENCE_DIR.glob("*.json.gz"))


def load_record(name_or_path: str | os.PathLike) -> dict[str, Any]:
    """A record by experiment name (the shipped one) or path, checked: ValueError naming the
    file and the field when it is corrupt."""
    p = Path(name_or_path)
    if not p.suffix and not p.exists():
        p = reference_path(str(name_or_path))
        if not p.exists():
            raise ValueError(f"no reference record ships for experiment {str(name_or_path)!r}; "
                             f"shipped: {shipped_records()}")
    try:
        with gzip.open(p, "rt", encoding="utf-8") as fh:
            record = json.load(fh)
    except FileNotFoundError:
        raise
    except (OSError, EOFError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{p}: not a gzipped JSON reference record ({exc})") from None
    if not isinstance(record, dict):
        raise ValueError(f"{p}: a reference record is a JSON object")  # noqa: TRY004 (a corrupt file)
    for key in ("format", "experiment", "fingerprint", "provenance", "runs"):
        if key not in record:
            raise ValueError(f"{p}: the record lacks the field {key!r}")
    if record["format"] != RECORD_FORMAT:
        raise ValueError(f"{p}: record format {record['format']!r} is not {RECORD_FORMAT}")
    if not isinstance(record["runs"], list) or not record["runs"]:
        raise ValueError(f"{p}: the field 'runs' must be a non-empty list")
    specs = []
    for i, run in enumerate(record["runs"]):
        if not isinstance(run, dict) or "spec" not in run or "payload" not in run:
            raise ValueError(f"{p}: runs[{i}] must hold 'spec' and 'payload'")
        try:
            specs.append(BenchRun.from_dict(run["spec"]))
        except ValueError as exc:
            raise ValueError(f"{p}: runs[{i}].spec: {exc}") from None
        from .store import CorruptResult, validate_payload

        try:
            validate_payload(run["payload"])
        except CorruptResult as exc:
            raise ValueError(f"{p}: runs[{i}].payload: {exc}") from None
    if experiment_fingerprint(specs) != record["fingerprint"]:
        raise ValueError(f"{p}: the field 'fingerprint' is not that of the record's runs")
    added = record.get("added", [])
    teachers = {s.teacher for s in specs}
    if not isinstance(added, list) or not all(
            isinstance(a, dict) and isinstance(a.get("teachers"), list) and isinstance(a.get("provenance"), dict)
            and set(a["teachers"]) <= teachers for a in added):
        raise ValueError(f"{p}: the field 'added' must list {{'teachers': [names of the record's "
                         "teachers], 'provenance': {...}}")
    return record


def provenance_of(record: dict[str, Any], teacher: str) -> dict[str, Any]:
    """The provenance of the part of ``record`` that holds ``teacher``'s runs."""
    for part in reversed(record.get("added", [])):
        if teacher in part["teachers"]:
            return part["provenance"]
    return record["provenance"]


def add_to_record(record: dict[str, Any], part: dict[str, Any], *, replace: bool = False) -> dict[str, Any]:
    """``record`` with the runs of ``part`` (a record of other teachers under the same
    conditions) added; ``part``'s provenance goes to the ``added`` list. ValueError when the
    experiments or the conditions differ (naming the first difference), or when ``part``
    holds a teacher the record has (unless ``replace``: then that teacher's old runs go)."""
    if part["experiment"] != record["experiment"]:
        raise ValueError(f"cannot add runs of experiment {part['experiment']!r} to a record of "
                         f"{record['experiment']!r}")
    if part["fingerprint"] != record["fingerprint"]:
        try:  # the part's conditions that differ from the record's, or that it lacks
            check_comparable(record, [BenchRun.from_dict(r["spec"]) for r in part["runs"]])
        except ValueError as exc:
            why = str(exc)
        else:  # the part is a subset: the record's conditions it lacks
            new = {_condition_key(condition(r["spec"])) for r in part["runs"]}
            missing = sorted({_condition_key(condition(r["spec"])) for r in record["runs"]} - new)
            why = f"conditions the part lacks: {', '.join(f'{c} seed {s}' for c, s in missing[:5])}"
        raise ValueError(f"the runs to add were made under other conditions than the record's: {why}")
    old_teachers = {r["spec"]["teacher"] for r in record["runs"]}
    new_teachers = sorted({r["spec"]["teacher"] for r in part["runs"]})
    both = sorted(old_teachers & set(new_teachers))
    if both and not replace:
        raise ValueError(f"the record already holds teachers {both}; pass replace=True "
                         "(--replace) to replace their runs")
    runs = [r for r in record["runs"] if r["spec"]["teacher"] not in both] + list(part["runs"])
    runs.sort(key=lambda r: (r["spec"]["config_id"], r["spec"]["teacher"], r["spec"]["seed"]))
    added = [dict(a, teachers=[t for t in a["teachers"] if t not in both]) for a in record.get("added", [])]
    added = [a for a in added if a["teachers"]]
    out = dict(record, runs=runs, added=[*added, {"teachers": new_teachers, "provenance": part["provenance"]}])
    out["fingerprint"] = experiment_fingerprint(r["spec"] for r in runs)
    return out


# ----------------------------------------------------------------------------- comparison
def _first_difference(a: Any, b: Any, path: str = "") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{path}{k}: {a.get(k, 'missing')!r} vs {b.get(k, 'missing')!r}"
            d = _first_difference(a[k], b[k], f"{path}{k}.")
            if d:
                return d
        return None
    return None if a == b else f"{path.rstrip('.')}: {a!r} vs {b!r}"


def check_comparable(record: dict[str, Any], specs: Sequence[BenchRun]) -> None:
    """Refuse (ValueError) ``record`` for the runs ``specs`` unless each of their conditions
    (config, budget, seed, ...) is in the record exactly; the message names what differs
    (the run's value first, then the record's)."""
    ref = {}
    for run in record["runs"]:
        c = condition(run["spec"])
        ref[_condition_key(c)] = c
    problems = []
    for s in specs:
        c = condition(s)
        key = _condition_key(c)
        if key in ref:
            d = _first_difference(c, ref[key])
            if d:
                problems.append(f"config {key[0]!r} seed {key[1]}: {d}")
            continue
        same_config = [v for (cid, _), v in ref.items() if cid == key[0]]
        if not same_config:
            problems.append(f"config {key[0]!r} is not in the record (it has "
                            f"{sorted({cid for cid, _ in ref})})")
        else:
            seeds = sorted(int(v["seed"]) for v in same_config)
            problems.append(f"config {key[0]!r}: seed {key[1]} is not in the record (seeds {seeds})")
    if problems:
        unique = list(dict.fromkeys(problems))
        shown = "; ".join(unique[:4]) + (f"; ... ({len(unique)} differences)" if len(unique) > 4 else "")
        raise ValueError(
            f"the reference record of {record['experiment']!r} (scale "
            f"{record['provenance'].get('scale')}) was run under other conditions than this run, "
            f"so the two cannot be compared: {shown}. Run at the record's scale and seeds "
            "(see its provenance), or run the baselines yourself."
        )


def import_reference_runs(record: dict[str, Any], root: str | os.PathLike, specs: Sequence[BenchRun],
                          *, skip_teachers: Iterable[str] = ()) -> int:
    """Write the record's runs of the conditions of ``specs`` into the results directory
    ``root`` as teachers labelled ``<name>@ref``, so that ``tse plot`` puts them beside the new
    runs, marked. Checks comparability first; returns the number of runs written."""
    from .store import RunDir

    check_comparable(record, specs)
    wanted = {_condition_key(condition(s)) for s in specs}
    skip = set(skip_teachers)
    n = 0
    for run in record["runs"]:
        spec = BenchRun.from_dict(run["spec"])
        if spec.teacher in skip or (spec.config_id, spec.seed) not in wanted:
            continue
        labelled = BenchRun.from_dict({**spec.to_dict(), "teacher": spec.teacher + REFERENCE_SUFFIX})
        rd = RunDir(root, labelled)
        rd.path.mkdir(parents=True, exist_ok=True)
        rd.write_spec()
        rd.write_result(run["payload"])
        n += 1
    return n


# ------------------------------------------------------------------------------ verifying
#: payload keys a re-run must reproduce exactly
_REPRODUCED = ("x", "y", "final", "curves", "mastered_cubes", "test_map")


def verify_record(record: dict[str, Any], *, per_teacher: int = 2, seed: int = 0,
                  teachers: Iterable[str] | None = None,
                  workdir: str | os.PathLike | None = None) -> dict[str, list[str]]:
    """Re-run ``per_teacher`` runs of each teacher of ``record`` (drawn with ``seed``) with the
    code installed now; returns ``{teacher: [run ids whose curve, final or per-task outcomes
    differ]}`` (an empty list: reproduced exactly). Toy runs are numpy-deterministic; student
    runs may differ where torch kernels do (compare with a tolerance there)."""
    import random
    import tempfile

    from .kinds import run as execute

    by_teacher: dict[str, list[dict[str, Any]]] = {}
    for r in record["runs"]:
        by_teacher.setdefault(r["spec"]["teacher"], []).append(r)
    wanted = set(teachers) if teachers is not None else set(by_teacher)
    rng = random.Random(seed)
    out: dict[str, list[str]] = {}
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        from .store import RunDir

        for t in sorted(wanted & set(by_teacher)):
            runs = by_teacher[t]
            differ = []
            for r in rng.sample(runs, min(per_teacher, len(runs))):
                spec = BenchRun.from_dict(r["spec"])
                payload, _ = execute(spec, RunDir(tmp, spec))
                if any(payload.get(k) != r["payload"].get(k) for k in _REPRODUCED):
                    differ.append(spec.run_id)
            out[t] = differ
    return out


# ---------------------------------------------------------------------------------- diffs
def diff_records(old: dict[str, Any], new: dict[str, Any], *, tol: float = 0.0) -> list[str]:
    """Rows (``config/teacher/seed_k``) whose final value or curve moved by more than ``tol``,
    were added, or were removed between two records; an empty list when none did."""
    def rows(rec):
        return {BenchRun.from_dict(r["spec"]).run_id: r["payload"] for r in rec["runs"]}

    a, b = rows(old), rows(new)
    out = []
    for rid in sorted(set(a) | set(b)):
        if rid not in b:
            out.append(f"removed {rid}")
        elif rid not in a:
            out.append(f"added   {rid}: final {b[rid]['final']:g}")
        else:
            fa, fb = float(a[rid]["final"]), float(b[rid]["final"])
            ya, yb = a[rid]["y"], b[rid]["y"]
            curve_moved = len(ya) != len(yb) or any(abs(float(p) - float(q)) > tol for p, q in zip(ya, yb))
            if abs(fa - fb) > tol or curve_moved:
                out.append(f"moved   {rid}: final {fa:g} -> {fb:g}" + ("" if abs(fa - fb) > tol else " (curve only)"))
    return out


# ---------------------------------------------------------------------------- leaderboard
def _finals_by_teacher(record: dict[str, Any]) -> tuple[list[str], dict[str, Any]]:
    """Per teacher, the final metric as a ``(n_seeds, n_configs)`` matrix (configs sorted);
    teachers lacking some (config, seed) are left out."""
    import numpy as np

    cells: dict[str, dict[tuple[str, int], float]] = {}
    for r in record["runs"]:
        s = r["spec"]
        cells.setdefault(s["teacher"], {})[(s["config_id"], int(s["seed"]))] = float(r["payload"]["final"])
    configs = sorted({cid for c in cells.values() for cid, _ in c})
    seeds = sorted({seed for c in cells.values() for _, seed in c})
    out = {}
    for t, c in cells.items():
        if all((cid, s) in c for cid in configs for s in seeds):
            out[t] = np.array([[c[(cid, s)] for cid in configs] for s in seeds])
    return configs, out


def leaderboard_markdown(records: Sequence[dict[str, Any]] | None = None, *, reps: int = 5000,
                         seed: int = 0) -> str:
    """The leaderboard page: per shipped record (testbed), every teacher's IQM of the final
    metric over seeds x configs with its stratified-bootstrap 95% CI, the mean, and the
    probability of improving on Random; sorted by IQM. Deterministic given ``reps`` and
    ``seed``."""
    from .aggregate import aggregate_mean, iqm, probability_of_improvement, stratified_bootstrap_ci

    if records is None:
        records = [load_record(n) for n in shipped_records()]
    lines = ["# Leaderboard", "",
             ("Generated from the reference records shipped in "
             "`teacher_student_env/experiments/reference/` by "
             "`python -m teacher_student_env.experiments.reference leaderboard --out docs/leaderboard.md`; "
             "`make test` checks that it is current. Scores: each run's final value of its testbed's metric "
             "(named under each testbed); IQM over seeds x configs (the interquartile mean, Agarwal et al. 2021) with a "
             f"stratified bootstrap 95% CI ({reps} resamples); P(> Random): probability that a run "
             "beats a Random run on the same config. Each testbed's provenance is in its record."), ""]
    for rec in records:
        configs, finals = _finals_by_teacher(rec)
        prov = rec["provenance"]
        n_seeds = next(iter(finals.values())).shape[0] if finals else 0
        lines += [f"## {rec['experiment']}", "",
                  (f"{len(configs)} configs x {n_seeds} seeds; metric "
                  f"`{rec['runs'][0]['payload'].get('metric', rec['runs'][0]['spec']['metric'])}`; "
                  f"scale {prov.get('scale')}; commit `{prov.get('commit')}`; {prov.get('date')}."
                  + "".join(f" Added later: {', '.join(a['teachers'])} (commit `{a['provenance'].get('commit')}`; "
                            f"{a['provenance'].get('date')})." for a in rec.get("added", []))), "",
                  "| rank | teacher | IQM | 95% CI | mean | P(> Random) |", "|---|---|---|---|---|---|"]
        rows = []
        for t, m in finals.items():
            est, lo, hi = stratified_bootstrap_ci(iqm, m, reps=reps, seed=seed)
            poi = probability_of_improvement(m, finals["random"]) if "random" in finals and t != "random" else None
            rows.append((est, t, lo, hi, aggregate_mean(m), poi))
        rows.sort(key=lambda r: (-r[0], r[1]))
        for est, t, lo, hi, mean, poi in rows:
            rank = 1 + sum(r[0] > est for r in rows)  # ties share a rank
            p = "" if poi is None else f"{poi:.2f}"
            lines.append(f"| {rank} | {t} | {est:.1f} | [{lo:.1f}, {hi:.1f}] | {mean:.1f} | {p} |")
        absent = _absent_builtins(rec)
        if absent:
            lines += ["", "Built-in teachers without runs here: " + "; ".join(
                f"{t} ({LEFT_OUT.get((rec['experiment'], t), 'not run yet')})" for t in absent) + "."]
        lines.append("")
    return "\n".join(lines)


#: Why a built-in teacher has no runs in a record, per (experiment, teacher).
LEFT_OUT: dict[tuple[str, str], str] = {
    ("point_mass_gate", "oracle"): ("the env declares no expert curriculum, and a spec-built Oracle "
                                    "is refused without one: `Teacher.required_knowledge`"),
}


def _absent_builtins(rec: dict[str, Any]) -> list[str]:
    """The built-in teachers (``baselines.registry``'s own table, not what a process has
    registered since) with no run in ``rec`` (a knowledge-level condition ``name+level``
    counts for ``name``)."""
    from baselines.registry import BUILTIN_TEACHERS

    present = {r["spec"]["teacher"].split("+", 1)[0] for r in rec["runs"]}
    return sorted({s.name for s in BUILTIN_TEACHERS} - present)


# ----------------------------------------------------------------------------- regenerate
#: the leaderboard page of a clone (absent from an installed package)
_LEADERBOARD = Path(__file__).resolve().parents[2] / "docs" / "leaderboard.md"


def regenerate(experiment: Any, out: str | os.PathLike, *, workers: int | None = None,
               teachers: Sequence[str] | None = None, record_path: str | os.PathLike | None = None,
               log: Any = print) -> int:
    """Re-run ``experiment`` (a name or an Experiment) at full budget into ``out`` (resuming), log the rows that moved
    against its record (``record_path``, default the shipped one), replace the record (only
    ``teachers``' runs when given, the others kept) and regenerate the clone's leaderboard.
    Returns 0."""
    from .bench import run_experiment

    name = experiment if isinstance(experiment, str) else experiment.name
    target = Path(record_path) if record_path is not None else reference_path(name)
    old = load_record(target) if target.exists() else None
    summary = run_experiment(experiment, out, workers=workers, teachers=teachers)
    if not summary.ok:
        raise ValueError(f"{out}: some runs failed; the record is left as it was")
    command = f"tse bench {name} --out {out}" + (f" --teachers {','.join(teachers)}" if teachers else "")
    new = record_from_results(out, command=command)
    if teachers is not None and old is not None:
        new = add_to_record(old, new, replace=True)
    moved = diff_records(old, new) if old is not None else [f"new record: {len(new['runs'])} runs"]
    log("\n".join(moved) if moved else "no row moved")
    write_record(new, target)
    log(f"{len(new['runs'])} runs -> {target}")
    if record_path is None and _LEADERBOARD.parent.is_dir():
        _LEADERBOARD.write_text(leaderboard_markdown() + "\n")
        log(f"leaderboard -> {_LEADERBOARD}")
    return 0


# ------------------------------------------------------------------------------------ CLI
def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m teacher_student_env.experiments.reference",
                                     description="write, compare and tabulate reference records")
    sub = parser.add_subparsers(dest="cmd", required=True)
    w = sub.add_parser("write", help="a record from a finished tse bench results directory")
    w.add_argument("dir")
    w.add_argument("--out", help="record path (default: the shipped record of the experiment)")
    w.add_argument("--command", required=True, help="the tse bench command that made DIR")
    w.add_argument("--add-to", help="add DIR's teachers to this record (name or path) instead")
    w.add_argument("--replace", action="store_true", help="with --add-to: replace teachers it holds")
    w.add_argument("--teachers", help="comma-separated: record only these teachers of DIR")
    w.add_argument("--commit", help="the git commit of the code that made DIR, when it was another "
                                    "checkout (a detached worktree); default: this package's")
    d = sub.add_parser("diff", help="rows that moved between two records")
    d.add_argument("old")
    d.add_argument("new")
    d.add_argument("--tol", type=float, default=0.0)
    v = sub.add_parser("verify", help="re-run a sample of a record's runs per teacher, now")
    v.add_argument("record", help="experiment name (the shipped record) or path")
    v.add_argument("--per-teacher", type=int, default=2)
    lb = sub.add_parser("leaderboard", help="the Markdown leaderboard of the shipped records")
    lb.add_argument("--out", help="write it there (default: print)")
    rg = sub.add_parser("regenerate", help="re-run a study, show the rows that moved, replace its record")
    rg.add_argument("experiment")
    rg.add_argument("--out", required=True, help="results directory of the re-run (resumed if present)")
    rg.add_argument("--teachers", help="comma-separated: re-record only these teachers")
    rg.add_argument("--workers", type=int, default=None)
    args = parser.parse_args(argv)
    try:
        if args.cmd == "write":
            rec = record_from_results(args.dir, command=args.command, commit=args.commit,
                                      teachers=args.teachers.split(",") if args.teachers else None)
            if args.add_to:
                base = load_record(args.add_to)
                rec = add_to_record(base, rec, replace=args.replace)
            path = write_record(rec, args.out or reference_path(rec["experiment"]))
            print(f"{len(rec['runs'])} runs of {rec['experiment']} -> {path} ({path.stat().st_size} bytes)")
        elif args.cmd == "verify":
            result = verify_record(load_record(args.record), per_teacher=args.per_teacher)
            for t, differ in result.items():
                print(f"{t:20s} {'reproduced' if not differ else 'DIFFERS: ' + ', '.join(differ)}")
            return 1 if any(result.values()) else 0
        elif args.cmd == "regenerate":
            return regenerate(args.experiment, args.out, workers=args.workers,
                              teachers=args.teachers.split(",") if args.teachers else None)
        elif args.cmd == "diff":
            moved = diff_records(load_record(args.old), load_record(args.new), tol=args.tol)
            print("\n".join(moved) if moved else "no row moved")
        else:
            text = leaderboard_markdown()
            if args.out:
                Path(args.out).write_text(text + "\n")
            else:
                print(text)
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
