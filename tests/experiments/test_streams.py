"""Learning streams read back from a student study: every episode in order, every evaluation,
a lossless round trip through the .npz file (float32), and corrupt or unfinished input refused."""

from __future__ import annotations

import json

import numpy as np
import pytest
from bench_helpers import toy_student_experiment

from teacher_student_env.experiments import RunDir, run_experiment
from teacher_student_env.experiments.streams import load_streams, save_streams, streams_from_results

QUIET = {"log": lambda msg: None}


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    exp = toy_student_experiment(total_steps=4000, checkpoint_every=1000, teachers=("random", "oracle"))
    assert run_experiment(exp, root, executor="inline", **QUIET).ok
    return exp, root


def test_a_stream_holds_every_episode_and_evaluation_in_order(study):
    exp, root = study
    streams = streams_from_results(root)
    assert [s.teacher for s in streams] == ["oracle", "random"]
    for s in streams:
        spec = next(sp for sp in exp.expand(1.0) if sp.teacher == s.teacher)
        rd = RunDir(root, spec)
        lines = [json.loads(x) for x in (rd.train_dir / "episodes.jsonl").read_text().splitlines() if x]
        assert len(s.returns) == len(lines)
        np.testing.assert_array_equal(s.tasks, np.float32([e["task"] for e in lines]))
        np.testing.assert_array_equal(s.returns, np.float32([e["return"] for e in lines]))
        assert s.steps[-1] == lines[-1]["step"]
        payload = rd.read_result()
        assert s.eval_steps.tolist() == payload["x"]
        assert s.eval_returns.shape == (len(payload["x"]), 50) and s.probe_tasks.shape == (50, 2)
        assert s.return_unit == "undiscounted" and len(s.task_names) == 2


def test_the_file_round_trips_without_pickles(study, tmp_path):
    _, root = study
    streams = streams_from_results(root)
    path = save_streams(streams, tmp_path / "s.npz", provenance={"commit": "abc"})
    back, prov = load_streams(path)
    assert prov == {"commit": "abc"} and len(back) == len(streams)
    for a, b in zip(streams, back):
        assert a.meta() == b.meta()
        for name in ("tasks", "returns", "lengths", "eval_only", "eval_steps", "probe_tasks", "eval_returns"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    with np.load(path, allow_pickle=False) as data:  # readable without pickles
        assert "index" in data.files


def test_corrupt_files_and_unfinished_runs_are_refused(study, tmp_path):
    _, root = study
    path = save_streams(streams_from_results(root), tmp_path / "s.npz")
    arrays = dict(np.load(path, allow_pickle=False))
    del arrays["0/returns"]
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ValueError, match=r"stream 0 lacks \['returns'\]"):
        load_streams(tmp_path / "bad.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a streams file"):
        load_streams(tmp_path / "junk.npz")
    with pytest.raises(ValueError, match="must end in .npz"):
        save_streams([], tmp_path / "s.json")
    result = next((root / "runs").glob("*/random/seed_0")) / "result.json"
    kept = result.read_bytes()
    result.unlink()
    try:
        with pytest.raises(ValueError, match="unfinished or corrupt"):
            streams_from_results(root)
    finally:
        result.write_bytes(kept)


def test_discounted_training_returns_take_the_discounted_evaluations(study, tmp_path):
    """The point mass's teacher sees discounted returns; its evaluations log both. A stream
    must not mix the discounted training returns with undiscounted evaluation returns."""
    import shutil

    from teacher_student_env.experiments.streams import stream_from_run

    _, root = study
    src = next((root / "runs").glob("*/random/seed_0"))
    run = tmp_path / "runs" / "toy2d" / "random" / "seed_0"
    shutil.copytree(src, run)
    cfg = json.loads((run / "train" / "config.json").read_text())
    cfg["spec"]["student_params"] = {"return_gamma": 0.95}
    (run / "train" / "config.json").write_text(json.dumps(cfg))
    evals_path = run / "train" / "evals.jsonl"
    lines = [json.loads(x) for x in evals_path.read_text().splitlines() if x]
    with pytest.raises(ValueError, match=r"discounted\(gamma=0.95\) but the evaluation at step 0"):
        stream_from_run(run)
    for e in lines:
        e["gamma"], e["discounted_returns"] = 0.95, [r / 10 for r in e["returns"]]
    evals_path.write_text("".join(json.dumps(e) + "\n" for e in lines))
    s = stream_from_run(run)
    assert s.return_unit == "discounted(gamma=0.95)"
    np.testing.assert_allclose(s.eval_returns, np.float32([e["discounted_returns"] for e in lines]))


def test_the_walker_studys_streams_are_the_records_runs():
    """``benchmarks/data/stump_tracks_ppo_streams.npz``: the 40 runs of the Stump Tracks PPO
    study (8 teachers x 5 seeds, 2M steps), whose record ships in the package. Each stream's
    mean evaluation return is the record's, at every evaluation, and its steps reach the budget."""
    from pathlib import Path

    from teacher_student_env.experiments.reference import load_record

    path = Path(__file__).resolve().parents[2] / "benchmarks" / "data" / "stump_tracks_ppo_streams.npz"
    streams, provenance = load_streams(path)
    record = {(r["spec"]["teacher"], r["spec"]["seed"]): r["payload"]
              for r in load_record("stump_tracks_ppo")["runs"]}
    study = {"alp-gmm", "covar-gmm", "currot", "oracle", "random", "riac", "robust-plr", "spdl"}
    assert sorted((s.teacher, s.seed) for s in streams) == sorted(k for k in record if k[0] in study)
    assert len(streams) == 40 and provenance["commit"].startswith("a51e3e2")
    for s in streams:
        want = record[(s.teacher, s.seed)]
        np.testing.assert_allclose(s.eval_returns.mean(axis=1), want["mean_return"], rtol=0, atol=1e-4)
        assert s.eval_steps.tolist() == want["x"] and s.steps[-1] >= 2_000_000
        assert s.return_unit == "undiscounted" and s.probe_tasks.shape == (50, 2)
