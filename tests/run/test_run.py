"""The training loop: logs, evaluations, checkpoints, exact resume, SIGKILL, refusals."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from teacher_student_env.evaluation import TestSet
from teacher_student_env.run import Run, latest_checkpoint, load_run, read_jsonl, train
from teacher_student_env.serialization import to_plain

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from _run_helpers import SPACE, MeanTeacher, ScriptedStudent, scripted

TESTS = Path(__file__).resolve().parents[1]


def scripted_run(out, total=140, resume=False, **kw):
    run = scripted(total)
    res = train(run, out, resume=resume, progress=False, **kw)
    return run.teacher, run.student, res


def strip_times(records):
    return [{k: v for k, v in r.items() if k not in ("time", "duration")} for r in records]


def test_logs_config_and_evaluations(tmp_path):
    teacher, student, res = scripted_run(tmp_path / "run")
    run = load_run(res.out_dir, teacher=MeanTeacher(SPACE), student=ScriptedStudent())
    eps = run.episodes
    assert res.steps == 140 and res.episodes == 20 == len(eps)  # 7 steps per episode
    assert [e["step"] for e in eps] == list(range(7, 141, 7))
    assert set(eps[0]) >= {"episode", "step", "task", "return", "length", "time"}
    assert eps[0]["length"] == 7 and len(eps[0]["task"]) == 2
    # evaluations at step 0, at the first episode past 70, and at the end
    assert [e["step"] for e in run.evals] == [0, 70, 140] == run.curves["step"]
    assert run.evals[0]["percent_mastered"] == 0.0
    last = run.evals[-1]
    # skill 0.2 after 20 episodes: returns 60 * (1 - d) <= 60, never above 230
    assert last["percent_mastered"] == 0.0 and len(last["returns"]) == 9
    cfg = run.config
    assert run.spec.seed == 0 and run.spec.total_steps == 140 and cfg["teacher"]["class"] == "MeanTeacher"
    assert run.test_set == TestSet.grid(SPACE, per_dim=3)
    assert teacher.n_updates == 20
    # load_run restores the teacher and student of the last checkpoint into the given objects
    assert to_plain(run.teacher.state_dict()) == to_plain(teacher.state_dict())
    assert run.student.skill == student.skill > 0
    ckpt = latest_checkpoint(res.out_dir)
    assert ckpt is not None and ckpt.name == "ckpt-000000000140"
    assert len(list((res.out_dir / "checkpoints").glob("ckpt-*"))) == 2  # keep_checkpoints


def test_steps_without_episode_lengths(tmp_path):
    class NoLength(ScriptedStudent):
        def run_episode(self, task):
            r = super().run_episode(task)
            del self.last_episode_length
            return r

    student = NoLength(seed=0)
    res = train(Run.from_objects(MeanTeacher(SPACE, seed=0), student, total_steps=5),
                tmp_path / "r", progress=False)
    assert res.episodes == 5 and res.steps == 5  # one step per episode


def test_existing_run_needs_resume(tmp_path):
    scripted_run(tmp_path / "run", total=14)
    with pytest.raises(ValueError, match="resume=True"):
        scripted_run(tmp_path / "run", total=14)
    with pytest.raises(ValueError, match="seed"):
        train(scripted(28, seed=5), tmp_path / "run", resume=True, progress=False)


def test_resume_equals_uninterrupted_scripted(tmp_path):
    ta, sa, _ = scripted_run(tmp_path / "a", total=140)
    scripted_run(tmp_path / "b", total=63)
    tb, sb, res = scripted_run(tmp_path / "b", total=140, resume=True)
    assert res.steps == 140
    assert ta.state_dict() == tb.state_dict()
    assert sa.skill == sb.skill and sa.rng.bit_generator.state == sb.rng.bit_generator.state
    for name in ("episodes.jsonl", "evals.jsonl"):
        assert strip_times(read_jsonl(tmp_path / "a" / name)) == strip_times(
            read_jsonl(tmp_path / "b" / name)
        )


def test_resume_equals_uninterrupted_sac(tmp_path):
    """SACStudent (CPU, same seeds): stopped at step k and resumed == uninterrupted."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from teacher_student_env.students import SACStudent

    def make():
        student = SACStudent("teacher_student_env/PointMassReach-v0", seed=4, hidden_sizes=(16, 16),
                             batch_size=16, random_steps=100, update_after=16, update_every=10,
                             buffer_size=5000)
        teacher = MeanTeacher(student.task_space, seed=3)
        return teacher, student

    def run(out, total, resume=False):
        teacher, student = make()
        ts = TestSet.uniform(student.task_space, n=3, seed=0)
        train(Run.from_objects(teacher, student, total_steps=total, eval_every=200, test_set=ts,
                               seed=7, checkpoint_every=100), out, resume=resume, progress=False)
        return teacher, student

    ta, sa = run(tmp_path / "a", 400)
    run(tmp_path / "b", 200)
    tb, sb = run(tmp_path / "b", 400, resume=True)
    assert ta.state_dict() == tb.state_dict()
    stA, stB = sa.state_dict(), sb.state_dict()
    for key, va in stA["modules"]["loss_module"].items():
        assert torch.equal(va, stB["modules"]["loss_module"][key]), key
    assert stA["counters"] == stB["counters"] and stA["rng"] == stB["rng"]
    assert torch.equal(stA["torch_rng"], stB["torch_rng"])
    assert strip_times(read_jsonl(tmp_path / "a" / "evals.jsonl")) == strip_times(
        read_jsonl(tmp_path / "b" / "evals.jsonl")
    )


def test_sigkill_mid_run_then_resume(tmp_path):
    out = tmp_path / "killed"
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(TESTS.parent))
    proc = subprocess.Popen(
        [sys.executable, str(TESTS / "_run_helpers.py"), str(out), "100000", "0.002"], env=env
    )
    try:
        deadline = time.monotonic() + 60
        # wait for a few checkpoints and some episodes logged after the last one
        while time.monotonic() < deadline:
            ckpt = latest_checkpoint(out) if (out / "checkpoints" / "latest.json").exists() else None
            if ckpt is not None and int(ckpt.name.split("-")[1]) >= 140:
                break
            time.sleep(0.05)
        else:
            pytest.fail("the run wrote no checkpoint in time")
        time.sleep(0.2)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    logged = read_jsonl(out / "episodes.jsonl")  # whole lines only, every one parses
    ckpt_step = int(latest_checkpoint(out).name.split("-")[1])
    assert logged and logged[-1]["step"] >= ckpt_step
    # resume to a budget a little past the kill point: identical to an uninterrupted run
    total = logged[-1]["step"] + 70
    _, sb, _ = scripted_run(out, total=total, resume=True)
    _, sa, _ = scripted_run(tmp_path / "clean", total=total)
    assert sa.skill == sb.skill
    for name in ("episodes.jsonl", "evals.jsonl"):
        a = strip_times(read_jsonl(tmp_path / "clean" / name))
        b = strip_times(read_jsonl(out / name))
        assert a == b, name
    assert [e["episode"] for e in read_jsonl(out / "episodes.jsonl")] == list(
        range(1, len(read_jsonl(out / "episodes.jsonl")) + 1)
    )


def _resume(out):
    return scripted_run(out, total=280, resume=True)


def test_refuses_checkpoint_of_another_run(tmp_path):
    scripted_run(tmp_path / "a", total=70)
    scripted_run(tmp_path / "b", total=70)
    ca, cb = latest_checkpoint(tmp_path / "a"), latest_checkpoint(tmp_path / "b")
    shutil.copy(ca / "student.json", cb / "student.json")
    with pytest.raises(ValueError, match="another run"):
        _resume(tmp_path / "b")


def test_refuses_truncated_and_wrong_student_files(tmp_path):
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from teacher_student_env.students import SACStudent

    def make():
        s = SACStudent("teacher_student_env/PointMassReach-v0", seed=0, hidden_sizes=(8,),
                       batch_size=8, random_steps=50, update_after=8, update_every=50)
        return MeanTeacher(s.task_space, seed=0), s

    def run_(total, resume=False):
        train(Run.from_objects(*make(), total_steps=total, checkpoint_every=100), out,
              resume=resume, progress=False)

    out = tmp_path / "run"
    run_(200)
    ckpt = latest_checkpoint(out)
    pt = ckpt / "student.pt"
    assert torch.load(pt, weights_only=True)["kind"] == "student"
    data = pt.read_bytes()
    pt.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="truncated"):
        run_(400, resume=True)
    shutil.copy(ckpt / "teacher.json", pt)  # a wrong file in its place
    with pytest.raises(ValueError, match="student checkpoint"):
        run_(400, resume=True)
    torch.save({"format": "something else"}, pt)
    with pytest.raises(ValueError, match="not a student checkpoint"):
        run_(400, resume=True)


def test_refuses_wrong_teacher_file(tmp_path):
    out = tmp_path / "run"
    scripted_run(out, total=70)
    ckpt = latest_checkpoint(out)
    (ckpt / "teacher.json").write_text(json.dumps({"hello": 1}))
    with pytest.raises(ValueError, match="teacher checkpoint"):
        _resume(out)
    (ckpt / "teacher.json").write_text('{"format": "teacher_student')
    with pytest.raises(ValueError, match="teacher.json"):
        _resume(out)


def test_tensorboard_events(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("tensorboard")
    scripted_run(tmp_path / "tb", total=140, tensorboard=True)
    events = list((tmp_path / "tb" / "tb").glob("events.out.tfevents.*"))
    assert events and events[0].stat().st_size > 0


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="total_steps"):
        train(Run.from_objects(MeanTeacher(SPACE), ScriptedStudent(), total_steps=0), tmp_path / "x")
    with pytest.raises(TypeError, match="student"):
        train(Run.from_objects(MeanTeacher(SPACE), object(), total_steps=5), tmp_path / "y")
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_progress_line_without_tqdm(tmp_path, capsys, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_tqdm(name, *args, **kwargs):
        if name.startswith("tqdm"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_tqdm)
    train(Run.from_objects(MeanTeacher(SPACE, seed=0), ScriptedStudent(seed=0), total_steps=20),
          tmp_path / "p", progress=True)
    err = capsys.readouterr().err
    # the count is the steps run: 3 episodes of 7 steps overshoot the budget of 20
    assert "step 21/21" in err and "episodes 3" in err


def test_large_teacher_arrays_go_to_an_npz_beside_the_json(tmp_path):
    """A neural teacher's weights are written as binary (teacher.npz), not as JSON numbers,
    and read back bit for bit; a missing or corrupt sidecar is refused naming the file."""
    from teacher_student_env.serialization import load_state, save_state

    rng = np.random.default_rng(0)
    state = {"w": rng.normal(size=(300, 40)).astype(np.float32), "small": np.arange(3),
             "nested": [{"b": rng.normal(size=5000)}], "n": 7}
    side = save_state(tmp_path / "teacher.json", state)
    assert side == tmp_path / "teacher.npz" and side.is_file()
    assert (tmp_path / "teacher.json").stat().st_size < 2000  # only the structure is JSON
    back = load_state(tmp_path / "teacher.json")
    assert back["w"].dtype == np.float32 and np.array_equal(back["w"], state["w"])
    assert np.array_equal(back["nested"][0]["b"], state["nested"][0]["b"])
    assert np.array_equal(back["small"], state["small"]) and back["n"] == 7
    side.write_bytes(b"garbage")
    with pytest.raises(ValueError, match="teacher.npz"):
        load_state(tmp_path / "teacher.json")
    side.unlink()
    with pytest.raises(ValueError, match="teacher.npz"):
        load_state(tmp_path / "teacher.json")
