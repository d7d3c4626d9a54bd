"""Reliability of ``tse bench``: finished runs are skipped, corrupt results are redone and never
read, a held lock keeps a second process off a run, and a run killed with SIGKILL resumes from
its last checkpoint."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from bench_helpers import tiny_toy_experiment, toy_student_experiment

from teacher_student_env.experiments import RunDir, run_experiment
from teacher_student_env.experiments.analysis import load_results

QUIET = {"log": lambda msg: None}
REPO = Path(__file__).resolve().parents[2]


def _attempts(out, spec):
    return len(RunDir(out, spec).attempts())


def test_finished_runs_are_skipped(tmp_path):
    exp = tiny_toy_experiment()
    first = run_experiment(exp, tmp_path, executor="inline", **QUIET)
    assert first["ran"] == first["total"] == 8 and first.ok
    before = {s.run_id: RunDir(tmp_path, s).result_path.read_bytes() for s in exp.expand(1.0)}
    second = run_experiment(exp, tmp_path, executor="inline", **QUIET)
    assert second["ran"] == 0 and second["skipped"] == 8 and second["done"] == 8
    for s in exp.expand(1.0):
        assert _attempts(tmp_path, s) == 1
        assert RunDir(tmp_path, s).result_path.read_bytes() == before[s.run_id]


def test_corrupt_or_partial_results_are_excluded_and_redone(tmp_path):
    exp = tiny_toy_experiment()
    run_experiment(exp, tmp_path, executor="inline", **QUIET)
    specs = exp.expand(1.0)
    truncated, tampered, other_spec = specs[0], specs[3], specs[5]
    p = RunDir(tmp_path, truncated).result_path
    p.write_text(p.read_text()[: len(p.read_text()) // 2])  # a partial write
    p = RunDir(tmp_path, tampered).result_path
    doc = json.loads(p.read_text())
    doc["payload"]["final"] = doc["payload"]["y"][-1] = 99.0  # consistent, but checksum fails
    p.write_text(json.dumps(doc))
    p = RunDir(tmp_path, other_spec).result_path
    doc = json.loads(p.read_text())
    doc["fingerprint"] = "0" * 64  # a result of another spec (e.g. another scale)
    p.write_text(json.dumps(doc))

    rs = load_results(tmp_path)
    assert len(rs.runs) == 5
    reasons = dict(rs.invalid)
    assert set(reasons) == {truncated.run_id, tampered.run_id, other_spec.run_id}
    assert "not valid JSON" in reasons[truncated.run_id]
    assert "checksum" in reasons[tampered.run_id]
    assert "another run spec" in reasons[other_spec.run_id]
    assert all(r.final != 99.0 for r in rs.runs)  # never averaged in

    summary = run_experiment(exp, tmp_path, executor="inline", **QUIET)
    assert summary["ran"] == 3 and summary["done"] == 8
    for s in (truncated, tampered, other_spec):
        assert _attempts(tmp_path, s) == 2
        assert (RunDir(tmp_path, s).path / "result.json.corrupt-0").exists()
        assert RunDir(tmp_path, s).read_result()["final"] != 99.0
    assert len(load_results(tmp_path).runs) == 8


def test_a_held_lock_means_skip(tmp_path):
    exp = tiny_toy_experiment()
    specs = exp.expand(1.0)
    held = RunDir(tmp_path, specs[2])
    with held.lock():
        summary = run_experiment(exp, tmp_path, executor="inline", **QUIET)
        assert summary["locked"] == [specs[2].run_id]
        assert summary["done"] == 7 and summary.ok
        assert not held.result_path.exists() and _attempts(tmp_path, specs[2]) == 0
    summary = run_experiment(exp, tmp_path, executor="inline", **QUIET)
    assert summary["ran"] == 1 and summary["done"] == 8


def test_two_bench_processes_never_write_the_same_run(tmp_path):
    code = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {str(REPO / "tests")!r})
        from bench_helpers import tiny_toy_experiment
        from teacher_student_env.experiments import run_experiment
        s = run_experiment(tiny_toy_experiment(episodes=6000, seeds=3), {str(tmp_path)!r},
                           executor="inline", log=lambda m: None)
        print(s["ran"], len(s["locked"]), s["done"])
        """
    )
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=env,
                              cwd=REPO, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=120)[0].split() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    specs = tiny_toy_experiment(episodes=6000, seeds=3).expand(1.0)
    assert sum(int(o[0]) for o in outs) == len(specs)  # each run ran in exactly one process
    for s in specs:
        attempts = RunDir(tmp_path, s).attempts()
        assert len(attempts) == 1, s.run_id
        RunDir(tmp_path, s).read_result()


def _kill_after_checkpoint(spec_dict, out: Path, train_dir: Path) -> int:
    """Start a run in a subprocess, SIGKILL it after its first checkpoint; return the number
    of steps it had logged when it died."""
    code = textwrap.dedent(
        f"""
        import json, sys
        from teacher_student_env.experiments.runner import execute_run
        execute_run(json.loads(sys.argv[1]), {str(out)!r})
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", code, json.dumps(spec_dict)], cwd=REPO,
                            env={**os.environ, "OMP_NUM_THREADS": "1"})
    try:
        deadline = time.time() + 60
        while not (train_dir / "checkpoints" / "latest.json").exists():
            assert proc.poll() is None, "the run ended before its first checkpoint"
            assert time.time() < deadline
            time.sleep(0.005)
        time.sleep(0.05)  # a little past the checkpoint, well before the end
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    lines = (train_dir / "episodes.jsonl").read_bytes().split(b"\n")
    last = [json.loads(x) for x in lines[:-1] if x][-1]
    return int(last["step"])


def test_sigkill_loses_at_most_one_checkpoint_interval_and_resumes_exactly(tmp_path):
    exp = toy_student_experiment(total_steps=20000, checkpoint_every=1000, teachers=("oracle",))
    spec = exp.expand(1.0)[0]
    rd = RunDir(tmp_path / "killed", spec)
    steps_at_kill = _kill_after_checkpoint(spec.to_dict(), tmp_path / "killed", rd.train_dir)
    assert 0 < steps_at_kill < 20000, "the kill must come mid-run"
    assert not rd.result_path.exists() and rd.status() == "partial"

    summary = run_experiment(exp, tmp_path / "killed", executor="inline", **QUIET)
    assert summary.ok and summary["resumed"] == [spec.run_id]
    resumed_from = rd.attempts()[-1]["resumed_from"]
    assert 0 < resumed_from <= steps_at_kill
    assert steps_at_kill - resumed_from <= 1000  # at most one checkpoint interval lost

    run_experiment(exp, tmp_path / "clean", executor="inline", **QUIET)
    killed = rd.read_result()
    clean = RunDir(tmp_path / "clean", spec).read_result()
    for key in ("x", "y", "episodes", "env_steps", "snapshots", "test_map"):
        assert killed[key] == clean[key], key


def test_a_corrupt_log_line_means_the_run_is_redone(tmp_path):
    exp = toy_student_experiment(total_steps=4000, checkpoint_every=1000)
    spec = exp.expand(1.0)[0]
    rd = RunDir(tmp_path, spec)
    run_experiment(exp, tmp_path, executor="inline", **QUIET)
    good = rd.read_result()
    rd.result_path.unlink()  # as if killed just before the result was written
    log = rd.train_dir / "episodes.jsonl"
    lines = log.read_text().split("\n")
    lines[10] = lines[10][:7] + "#garbage"
    log.write_text("\n".join(lines))
    summary = run_experiment(exp, tmp_path, executor="inline", **QUIET)
    assert summary.ok and summary["ran"] == 1
    assert (rd.path / "train.corrupt-0").is_dir()
    assert rd.attempts()[-1]["resumed_from"] == 0
    assert rd.read_result()["y"] == good["y"]


@pytest.mark.parametrize("damage", ["checkpoint"])
def test_an_unreadable_checkpoint_means_the_run_is_redone(tmp_path, damage):
    exp = toy_student_experiment(total_steps=4000, checkpoint_every=1000)
    spec = exp.expand(1.0)[0]
    rd = RunDir(tmp_path, spec)
    run_experiment(exp, tmp_path, executor="inline", **QUIET)
    good = rd.read_result()
    rd.result_path.unlink()
    latest = json.loads((rd.train_dir / "checkpoints" / "latest.json").read_text())["checkpoint"]
    (rd.train_dir / "checkpoints" / latest / "teacher.json").write_text("{not json")
    summary = run_experiment(exp, tmp_path, executor="inline", **QUIET)
    assert summary.ok and summary["ran"] == 1
    assert (rd.path / "train.corrupt-0").is_dir()
    assert rd.read_result()["y"] == good["y"]


def test_student_runs_each_get_a_fresh_worker_process(tmp_path):
    """A bench worker that plays student run after student run kept what each left allocated
    (a Stump Tracks PPO study's two workers held 10 and 12 GB after five runs each): student runs
    now get a new process each, toy runs share their workers."""
    from teacher_student_env.experiments.executors import fresh_worker_per_run

    marker = tmp_path / "inits.txt"
    mod = tmp_path / "count_inits.py"
    mod.write_text(f"import os\nwith open({str(marker)!r}, 'a') as f:\n    f.write(str(os.getpid()) + '\\n')\n")
    exp = toy_student_experiment(total_steps=300, checkpoint_every=300, seeds=3)
    assert fresh_worker_per_run(exp.expand(1.0)) == 1
    assert fresh_worker_per_run(tiny_toy_experiment().expand(1.0)) is None
    summary = run_experiment(exp, tmp_path / "out", executor="local", workers=1, imports=[str(mod)],
                             log=lambda m: None)
    assert summary.ok and summary["ran"] == 3
    pids = marker.read_text().split()
    assert len(set(pids)) >= 4  # this process, then one worker per run
