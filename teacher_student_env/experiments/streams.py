"""Learning streams: what a real student did under a teacher, as plain data.

A stream is one run of a ``tse bench`` student study read back from its logs: every training
episode's task, return and length (in order), and every evaluation's returns on the run's fixed
probe tasks (its test set). Streams are the data that simulated students are fitted to and
checked against (a model of how a deep-RL student's competence grows with practice).

**File format** (``.npz``, written by :func:`save_streams`, read with ``allow_pickle=False``):

* ``index``: a JSON string ``{"format": 1, "provenance": {...}, "streams": [{experiment,
  config_id, teacher, seed, student, task_names, task_low, task_high, return_unit}, ...]}``;
* per stream ``i``: ``{i}/tasks`` (n_episodes, d) float32, ``{i}/returns`` (n_episodes,)
  float32, ``{i}/lengths`` (n_episodes,) int32 environment steps, ``{i}/eval_only``
  (n_episodes,) bool (PLR-style evaluation-only episodes: no learning happened),
  ``{i}/eval_steps`` (n_evals,) int64, ``{i}/probe_tasks`` (k, d) float32,
  ``{i}/eval_returns`` (n_evals, k) float32.

Returns are in the run's declared unit (``return_unit``: ``"discounted(gamma=0.95)"`` for the
point mass, whose student reports discounted returns to the teacher; ``"undiscounted"``
otherwise), the training episodes' and the evaluations' alike (the evaluations' discounted
returns where the unit is discounted; a log without them is refused).

Command: ``python -m teacher_student_env.experiments.streams write DIR --out FILE.npz`` (a
finished ``tse bench`` results directory of a student study), ``... show FILE.npz``.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["STREAMS_FORMAT", "LearningStream", "load_streams", "save_streams", "streams_from_results"]

STREAMS_FORMAT = 1
_ARRAYS = ("tasks", "returns", "lengths", "eval_only", "eval_steps", "probe_tasks", "eval_returns")


@dataclass(frozen=True)
class LearningStream:
    """One run's training episodes and evaluations (shapes in the module docstring)."""

    experiment: str
    config_id: str
    teacher: str
    seed: int
    student: str
    task_names: tuple[str, ...]
    task_low: tuple[float, ...]
    task_high: tuple[float, ...]
    return_unit: str
    tasks: np.ndarray
    returns: np.ndarray
    lengths: np.ndarray
    eval_only: np.ndarray
    eval_steps: np.ndarray
    probe_tasks: np.ndarray
    eval_returns: np.ndarray

    @property
    def steps(self) -> np.ndarray:
        """Environment steps done at the end of each episode, (n_episodes,) int64."""
        return np.cumsum(self.lengths, dtype=np.int64)

    @property
    def run_id(self) -> str:
        return f"{self.config_id}/{self.teacher}/seed_{self.seed}"

    def meta(self) -> dict[str, Any]:
        return {"experiment": self.experiment, "config_id": self.config_id, "teacher": self.teacher,
                "seed": self.seed, "student": self.student, "task_names": list(self.task_names),
                "task_low": list(self.task_low), "task_high": list(self.task_high),
                "return_unit": self.return_unit}


def _return_unit(run_spec: dict[str, Any]) -> str:
    gamma = (run_spec.get("student_params") or {}).get("return_gamma")
    return "undiscounted" if gamma in (None, 1, 1.0) else f"discounted(gamma={float(gamma):g})"


def _eval_returns(run_dir: Path, evals: list[dict[str, Any]], unit: str) -> np.ndarray:
    """The evaluations' returns in the training returns' unit: ``discounted_returns`` (at the
    same gamma) where the teacher saw discounted returns, else ``returns``; ValueError naming
    both units when the log cannot give them."""
    from ..units import gamma_of

    gamma = gamma_of(unit)
    if gamma is None:
        return np.asarray([e["returns"] for e in evals], dtype=np.float32)
    for e in evals:
        if "discounted_returns" not in e or e.get("gamma") is None or float(e["gamma"]) != gamma:
            raise ValueError(f"{run_dir}: the training returns are {unit} but the evaluation at step "
                             f"{e.get('step')} has no discounted returns at gamma {gamma} (its gamma: "
                             f"{e.get('gamma')}); a stream holds one unit")
    return np.asarray([e["discounted_returns"] for e in evals], dtype=np.float32)


def stream_from_run(run_dir: str | os.PathLike) -> LearningStream:
    """The stream of one finished student run (``DIR/runs/<config>/<teacher>/seed_<k>``)."""
    from ..run.files import read_jsonl
    from .store import read_spec_file

    run_dir = Path(run_dir)
    spec = read_spec_file(run_dir / "spec.json")
    if spec.kind != "student":
        raise ValueError(f"{run_dir}: a {spec.kind!r} run has no student stream (student studies only)")
    train = run_dir / "train"
    config = json.loads((train / "config.json").read_text())
    test_set = json.loads((train / "test_set.json").read_text())
    episodes = read_jsonl(train / "episodes.jsonl")
    evals = read_jsonl(train / "evals.jsonl")
    if not episodes or not evals:
        raise ValueError(f"{run_dir}: no episodes or no evaluations logged")
    unit = _return_unit(config["spec"])
    eval_returns = _eval_returns(run_dir, evals, unit)
    space = test_set["task_space"]
    d = len(space["low"])
    tasks = np.asarray([e["task"] for e in episodes], dtype=np.float32).reshape(len(episodes), d)
    return LearningStream(
        experiment=spec.experiment, config_id=spec.config_id, teacher=spec.teacher, seed=spec.seed,
        student=str(config["spec"].get("student")),
        task_names=tuple(space.get("names") or [f"p{i}" for i in range(d)]),
        task_low=tuple(float(v) for v in space["low"]), task_high=tuple(float(v) for v in space["high"]),
        return_unit=unit,
        tasks=tasks,
        returns=np.asarray([e["return"] for e in episodes], dtype=np.float32),
        lengths=np.asarray([e["length"] for e in episodes], dtype=np.int32),
        eval_only=np.asarray([bool(e.get("eval_only", False)) for e in episodes], dtype=bool),
        eval_steps=np.asarray([e["step"] for e in evals], dtype=np.int64),
        probe_tasks=np.asarray(test_set["tasks"], dtype=np.float32).reshape(-1, d),
        eval_returns=eval_returns,
    )


def streams_from_results(root: str | os.PathLike) -> list[LearningStream]:
    """The streams of every finished run of a ``tse bench`` results directory (sorted by run
    id); unfinished or corrupt runs are refused (ValueError naming them)."""
    from .analysis import load_results

    rs = load_results(root)
    if rs.invalid:
        raise ValueError(f"{root}: {len(rs.invalid)} runs are unfinished or corrupt "
                         f"({rs.invalid[0][0]}: {rs.invalid[0][1]}); finish them first")
    return [stream_from_run(Path(root) / "runs" / r.spec.run_id)
            for r in sorted(rs.runs, key=lambda r: r.spec.run_id)]


def save_streams(streams: Sequence[LearningStream], path: str | os.PathLike, *,
                 provenance: dict[str, Any] | None = None) -> Path:
    """Write ``streams`` as one compressed ``.npz`` (no pickles; format above)."""
    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"path must end in .npz; got {str(path)!r}")
    index = {"format": STREAMS_FORMAT, "provenance": provenance or {},
             "streams": [s.meta() for s in streams]}
    arrays: dict[str, np.ndarray] = {"index": np.array(json.dumps(index, sort_keys=True))}
    for i, s in enumerate(streams):
        for name in _ARRAYS:
            arrays[f"{i}/{name}"] = getattr(s, name)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, path)
    return path


def load_streams(path: str | os.PathLike) -> tuple[list[LearningStream], dict[str, Any]]:
    """``(streams, provenance)`` from a file of :func:`save_streams`; ValueError naming the
    file and the field when it is corrupt."""
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a streams file ({exc})") from None
    with data:
        if "index" not in data.files:
            raise ValueError(f"{path}: the streams file lacks its 'index'")
        index = json.loads(str(data["index"]))
        if index.get("format") != STREAMS_FORMAT:
            raise ValueError(f"{path}: streams format {index.get('format')!r} is not {STREAMS_FORMAT}")
        out = []
        for i, meta in enumerate(index["streams"]):
            missing = [n for n in _ARRAYS if f"{i}/{n}" not in data.files]
            if missing:
                raise ValueError(f"{path}: stream {i} lacks {missing}")
            arrays = {n: data[f"{i}/{n}"] for n in _ARRAYS}
            n_ep, n_ev = len(arrays["returns"]), len(arrays["eval_steps"])
            if (arrays["tasks"].shape[0], len(arrays["lengths"]), len(arrays["eval_only"])) != (n_ep,) * 3 \
                    or arrays["eval_returns"].shape != (n_ev, arrays["probe_tasks"].shape[0]):
                raise ValueError(f"{path}: stream {i} ({meta.get('teacher')}, seed {meta.get('seed')}): "
                                 "array shapes disagree")
            out.append(LearningStream(
                experiment=meta["experiment"], config_id=meta["config_id"], teacher=meta["teacher"],
                seed=int(meta["seed"]), student=meta["student"], task_names=tuple(meta["task_names"]),
                task_low=tuple(meta["task_low"]), task_high=tuple(meta["task_high"]),
                return_unit=meta["return_unit"], **arrays))
    return out, index.get("provenance", {})


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m teacher_student_env.experiments.streams",
                                     description="learning streams of student studies, as plain data")
    sub = parser.add_subparsers(dest="cmd", required=True)
    w = sub.add_parser("write", help="the streams of a finished tse bench results directory")
    w.add_argument("dir")
    w.add_argument("--out", required=True, help="FILE.npz")
    w.add_argument("--command", default="", help="the tse bench command that produced DIR")
    w.add_argument("--provenance-from", help="a reference record of the same study (name or path): "
                   "its provenance (the code that ran the study) instead of this code's")
    s = sub.add_parser("show", help="list the streams of a file")
    s.add_argument("file")
    args = parser.parse_args(argv)
    try:
        if args.cmd == "write":
            from .reference import provenance

            exp = json.loads((Path(args.dir) / "experiment.json").read_text())
            streams = streams_from_results(args.dir)
            prov = provenance(experiment_file=exp.get("source"), scale=exp.get("scale", 1.0),
                              command=args.command)
            if args.provenance_from:
                from .reference import load_record

                written_by = prov
                prov = dict(load_record(args.provenance_from)["provenance"])
                prov["streams_written_by"] = {"commit": written_by["commit"], "date": written_by["date"]}
            path = save_streams(streams, args.out, provenance=prov)
            print(f"{len(streams)} streams -> {path} ({path.stat().st_size} bytes)")
        else:
            streams, prov = load_streams(args.file)
            print(f"{len(streams)} streams; commit {prov.get('commit')}; {prov.get('date')}")
            for st in streams:
                print(f"{st.run_id:40s} {len(st.returns):6d} episodes {int(st.steps[-1]):8d} steps "
                      f"{len(st.eval_steps):3d} evals x {st.probe_tasks.shape[0]} probes; "
                      f"final mean eval {float(st.eval_returns[-1].mean()):.3f} ({st.return_unit})")
    except (OSError, ValueError) as exc:
        parser.exit(2, f"error: {exc}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
