"""Crash and resume of ``tse bench`` at several kill points (issue 14).

The driver runs a small toy-space experiment on a local process pool in a subprocess; it is
killed (SIGKILL or SIGTERM) before any result, after the first result, or as it starts; its
pool workers and resource tracker must be gone within a few seconds, and a second
``tse bench`` must finish every run with the results of an uninterrupted run. Also: a
corrupt or missing ``spec.json`` is redone and never silently dropped by ``tse plot``, and
the CLI refuses bad arguments with a message naming them.
"""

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
from bench_helpers import tiny_toy_experiment

from teacher_student_env.experiments import RunDir, run_experiment
from teacher_student_env.experiments.analysis import load_results

REPO = Path(__file__).resolve().parents[2]
QUIET = {"log": lambda msg: None}
EXP_KW = {"episodes": 10000, "teachers": ("riac",), "seeds": 2}  # 4 runs of about 0.35 s
TIMINGS = ("wall_s", "busy_s", "teacher_s", "cpu_s")

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def _children(pid: int) -> list[int]:
    """Pids whose parent is ``pid`` (from /proc)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _payloads(out: Path, specs) -> dict[str, dict]:
    res = {}
    for s in specs:
        p = dict(RunDir(out, s).read_result())
        res[s.run_id] = {k: v for k, v in p.items() if k not in TIMINGS}
    return res


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    exp = tiny_toy_experiment(**EXP_KW)
    out = tmp_path_factory.mktemp("clean")
    summary = run_experiment(exp, out, executor="inline", **QUIET)
    assert summary.ok and summary["done"] == 4
    return exp, _payloads(out, exp.expand(1.0))


def _start_driver(out: Path) -> subprocess.Popen:
    code = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {str(REPO / "tests")!r})
        from bench_helpers import tiny_toy_experiment
        from teacher_student_env.experiments import run_experiment
        run_experiment(tiny_toy_experiment(**{EXP_KW!r}), {str(out)!r}, executor="local",
                       workers=2, log=lambda m: None)
        """
    )
    return subprocess.Popen([sys.executable, "-c", code], cwd=REPO,
                            env={**os.environ, "PYTHONPATH": str(REPO)})


@pytest.mark.parametrize("when, sig", [("workers-up", signal.SIGKILL),
                                       ("first-result", signal.SIGTERM)])
def test_killed_bench_driver_takes_its_workers_along_and_resumes(tmp_path, clean, when, sig):
    exp, expected = clean
    out = tmp_path / "bench"
    proc = _start_driver(out)
    kids: set[int] = set()
    try:
        deadline = time.time() + 60
        while True:
            assert proc.poll() is None, "the driver ended before the kill point"
            assert time.time() < deadline, "the kill point never came"
            kids |= set(_children(proc.pid))
            n_results = len(list(out.glob("runs/*/*/seed_*/result.json")))
            if when == "workers-up" and len(kids) >= 3 and n_results == 0:
                break  # two workers and the resource tracker
            if when == "first-result" and n_results >= 1:
                break
            time.sleep(0.02)
        kids |= set(_children(proc.pid))
        proc.send_signal(sig)
        proc.wait(timeout=10)
        gone_by = time.time() + 5.0
        while any(_alive(k) for k in kids) and time.time() < gone_by:
            time.sleep(0.05)
        left = [k for k in kids if _alive(k)]
        assert not left, f"{len(left)} of {len(kids)} children outlived the driver by 5 s"
        assert len(kids) >= 2
    finally:
        for k in kids:
            if _alive(k):
                os.kill(k, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    n_before = len(list(out.glob("runs/*/*/seed_*/result.json")))
    assert n_before < 4, "the kill must come before the end"
    summary = run_experiment(exp, out, executor="inline", **QUIET)
    assert summary.ok and summary["done"] == 4 and summary["skipped"] == n_before
    assert _payloads(out, exp.expand(1.0)) == expected


def _small(tmp_path):
    exp = tiny_toy_experiment(episodes=400, teachers=("random",), seeds=1)
    out = tmp_path / "b"
    assert run_experiment(exp, out, executor="inline", **QUIET).ok
    return exp, out


@pytest.mark.parametrize("damage", ["truncated", "garbage-bytes", "foreign", "missing",
                                    "bad-fingerprint"])
def test_a_bad_spec_json_is_redone_and_never_silently_dropped(tmp_path, damage):
    exp, out = _small(tmp_path)
    specs = exp.expand(1.0)
    rd = RunDir(out, specs[0])
    other = RunDir(out, specs[1])
    good = rd.spec_path.read_text()
    if damage == "truncated":
        rd.spec_path.write_text(good[: len(good) // 2])
    elif damage == "garbage-bytes":
        rd.spec_path.write_bytes(b"\xff\x00\x9c garbage")
    elif damage == "foreign":
        rd.spec_path.write_text(other.spec_path.read_text())
    elif damage == "missing":
        rd.spec_path.unlink()
    else:
        doc = json.loads(good)
        doc["spec"]["seed"] = 99
        rd.spec_path.write_text(json.dumps(doc))
    # tse plot lists it as left out, with the reason naming spec.json
    rs = load_results(out)
    assert len(rs.runs) == len(specs) - 1
    assert [r for r, _ in rs.invalid] == [specs[0].run_id]
    assert "spec.json" in rs.invalid[0][1]
    assert rd.status() == "corrupt"
    summary = run_experiment(exp, out, executor="inline", **QUIET)
    assert summary.ok and summary["ran"] == 1 and summary["done"] == len(specs)
    rs = load_results(out)
    assert len(rs.runs) == len(specs) and not rs.invalid
    if damage != "missing":
        assert (rd.path / "spec.json.corrupt-0").exists()


def test_plot_prints_every_run_it_leaves_out(tmp_path, capsys):
    exp, out = _small(tmp_path)
    rd = RunDir(out, exp.expand(1.0)[0])
    rd.spec_path.write_text("{")
    rc, text = _cli(capsys, "plot", str(out), "--no-figures")
    assert rc == 0
    assert "1 left out" in text and rd.spec.run_id in text and "spec.json" in text


def _cli(capsys, *args) -> tuple[int, str]:
    from teacher_student_env.cli import main

    try:
        rc = main(list(args))
    except SystemExit as exc:  # argparse refusals
        rc = int(exc.code or 0)
    out = capsys.readouterr()
    return rc, out.out + out.err


def test_bench_cli_bad_arguments_are_refused_with_a_clear_message(tmp_path, capsys):
    base = ["bench", "toy_space", "--scale", "0.01", "--executor", "inline", "--seeds", "1"]
    afile = tmp_path / "afile"
    afile.write_text("x")
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / "experiment.json").write_bytes(b"{\xff not json")
    cases = [
        ([*base, "--teachers", ",", "--out", str(tmp_path / "a")], ["--teachers"]),
        ([*base, "--teachers", " , ,", "--out", str(tmp_path / "a")], ["--teachers"]),
        ([*base, "--configs", ",", "--out", str(tmp_path / "a")], ["--configs"]),
        ([*base, "--teachers", "random", "--out", str(afile)], ["afile", "not a directory"]),
        ([*base, "--teachers", "random", "--out", str(corrupt)], ["experiment.json", "corrupt"]),
    ]
    for args, words in cases:
        rc, text = _cli(capsys, *args)
        assert rc != 0, args
        assert "Traceback" not in text, text
        for w in words:
            assert w in text, (w, text)
    assert not (tmp_path / "a").exists(), "a refused command made its directory"
    assert afile.read_text() == "x"


def test_plot_names_a_corrupt_experiment_json(tmp_path, capsys):
    _, out = _small(tmp_path)
    (out / "experiment.json").write_text("{nope")
    rc, text = _cli(capsys, "plot", str(out), "--no-figures")
    assert rc != 0 and "experiment.json" in text


# ------------------------------------------------------------------------------ tse train
# (the mid-run SIGKILL after several checkpoints is tests/run/test_run.py's; these are the other
# kill points: before the first checkpoint, right as a checkpoint appears, and SIGTERM)
def _train_clean(out: Path, total: int):
    sys.path.insert(0, str(REPO / "tests"))
    from _run_helpers import scripted

    from teacher_student_env.run import train

    run = scripted(total)
    train(run, out, progress=False)
    return run


def _strip(records):
    return [{k: v for k, v in r.items() if k not in ("time", "duration")} for r in records]


@pytest.mark.parametrize("when, sig", [("before-checkpoint", signal.SIGKILL),
                                       ("at-checkpoint", signal.SIGKILL),
                                       ("mid-run", signal.SIGTERM)])
def test_train_killed_at_several_points_resumes_to_the_uninterrupted_run(tmp_path, when, sig):
    from teacher_student_env.run import latest_checkpoint, read_jsonl, train

    sys.path.insert(0, str(REPO / "tests"))
    from _run_helpers import scripted

    out = tmp_path / "killed"
    sleep = "0.02" if when == "before-checkpoint" else "0.002"
    proc = subprocess.Popen([sys.executable, str(REPO / "tests" / "_run_helpers.py"), str(out),
                             "100000", sleep], cwd=REPO,
                            env={**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"})
    latest = out / "checkpoints" / "latest.json"
    try:
        deadline = time.time() + 60
        while True:
            assert proc.poll() is None, "the run ended before the kill point"
            assert time.time() < deadline, "the kill point never came"
            eps = out / "episodes.jsonl"
            if when == "before-checkpoint" and eps.exists() and eps.stat().st_size > 0:
                assert not latest.exists(), "too slow to catch the run before its checkpoint"
                break
            if when == "at-checkpoint" and latest.exists():
                break
            if when == "mid-run" and latest.exists() and int(
                    latest_checkpoint(out).name.split("-")[1]) >= 70:
                break
            time.sleep(0.002)
        proc.send_signal(sig)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    logged = read_jsonl(out / "episodes.jsonl")  # whole lines only: every one parses
    total = (logged[-1]["step"] if logged else 0) + 140
    if when == "before-checkpoint":
        assert not latest.exists()  # a resume then starts the run over, logs included
    run = scripted(total)
    train(run, out, resume=True, progress=False)
    clean = _train_clean(tmp_path / "clean", total)
    assert run.student.skill == clean.student.skill
    assert run.teacher.state_dict() == clean.teacher.state_dict()
    for name in ("episodes.jsonl", "evals.jsonl"):
        assert _strip(read_jsonl(out / name)) == _strip(read_jsonl(tmp_path / "clean" / name)), name


def test_train_cli_bad_arguments_are_refused_before_anything_is_written(tmp_path, capsys):
    base = ["train", "--env", "toy", "--student", "toy", "--teacher", "random", "--steps", "200",
            "--no-progress"]
    afile = tmp_path / "afile"
    afile.write_text("x")
    new = tmp_path / "new"
    cases = [
        (["--out", str(afile)], ["afile", "not a directory"]),
        (["--out", str(new), "--student-param", "bogus=1"], ["bogus", "allowed", "n_dims"]),
        (["--out", str(new), "--threshold", "nan"], ["threshold", "finite"]),
        (["--out", str(new), "--threshold", "inf"], ["threshold", "finite"]),
        (["--out", str(new), "--teacher", "nope"], ["nope", "random"]),
    ]
    for args, words in cases:
        rc, text = _cli(capsys, *base, *args)
        assert rc != 0, args
        assert "Traceback" not in text, text
        for w in words:
            assert w in text, (w, text)
        assert not new.exists(), f"{args}: a refused command made its directory"
    assert afile.read_text() == "x"
