"""The training driver's callbacks and run-directory safety (issue 14, items 1-3), through
the Python API and the ``tse train`` command line."""

from __future__ import annotations

import io
import json
import os
import sys
from pathlib import Path

import pytest

from teacher_student_env.cli import main
from teacher_student_env.run import (
    Callback,
    Progress,
    Run,
    RunSpec,
    Snapshots,
    latest_checkpoint,
    load_run,
    read_jsonl,
    train,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from _run_helpers import SPACE, MeanTeacher, ScriptedStudent, scripted

TOY = ["train", "--env", "toy", "--teacher", "random", "--no-progress"]


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


class Recorder(Callback):
    """Records every event, and keeps a count as state (to check it survives a resume)."""

    def __init__(self):
        self.events = []
        self.count = 0

    def on_run_start(self, ctx):
        self.events.append(("start", ctx.steps))

    def on_episode_end(self, ctx, episode):
        self.count += 1
        self.events.append(("episode", episode.step))

    def on_evaluation(self, ctx, record):
        self.events.append(("evaluation", record["step"]))

    def on_checkpoint(self, ctx, path):
        self.events.append(("checkpoint", ctx.steps))

    def on_run_end(self, ctx):
        self.events.append(("end", ctx.steps))

    def state_dict(self):
        return {"count": self.count}

    def load_state_dict(self, state):
        self.count = state["count"]


def test_user_callbacks_see_every_event_in_order_and_keep_state(tmp_path):
    rec = Recorder()
    train(scripted(70), tmp_path / "r", callbacks=[rec], progress=False)
    kinds = [e[0] for e in rec.events]
    assert kinds[0] == "start" and kinds[-1] == "end" and kinds.count("episode") == rec.count == 10
    assert [s for k, s in rec.events if k == "evaluation"] == [0, 70]
    assert [s for k, s in rec.events if k == "checkpoint"] == [35, 70]
    # the evaluation of an episode comes after the episode, its checkpoint after both
    i = rec.events.index(("episode", 70))
    assert rec.events[i + 1:i + 3] == [("evaluation", 70), ("checkpoint", 70)]
    again = Recorder()
    train(scripted(140), tmp_path / "r", callbacks=[again], resume=True, progress=False)
    assert again.count == 20  # restored from the checkpoint, then 10 more episodes


def test_snapshots_callback_survives_a_resume(tmp_path):
    spec = RunSpec(env="toy", teacher="oracle", total_steps=60, eval_every=30, checkpoint_every=20)
    full = Snapshots([0, 10, 50])
    train(spec, tmp_path / "a", callbacks=[full], progress=False)
    first = Snapshots([0, 10, 50])
    train(spec.replace(total_steps=20), tmp_path / "b", callbacks=[first], progress=False)
    second = Snapshots([0, 10, 50])
    train(spec, tmp_path / "b", callbacks=[second], resume=True, progress=False)
    assert [s["episode"] for s in second.snapshots] == [0, 10, 50]
    assert json.dumps(second.snapshots) == json.dumps(full.snapshots)
    assert "window_low" in full.snapshots[0]["snapshot"]


def test_progress_stays_live_during_a_slow_evaluation(tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_tqdm(name, *args, **kwargs):
        if name.startswith("tqdm"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_tqdm)

    class SlowEval(ScriptedStudent):
        def evaluate(self, tasks):
            import time

            time.sleep(0.8)
            return super().evaluate(tasks)

    stream = io.StringIO()
    run = Run.from_objects(MeanTeacher(SPACE, seed=0), SlowEval(seed=0), total_steps=14,
                           test_set=scripted(1).test_set)
    train(run, tmp_path / "p", progress=False, callbacks=[Progress(interval=0.2, stream=stream)])
    text = stream.getvalue()
    assert text.count("evaluating 9 tasks") >= 4  # announced, then ticking while it runs
    assert "step 14/14" in text.splitlines()[-1]


# ---------------------------------------------------------------------- issue 14, item 1
def test_fresh_run_refuses_a_directory_that_is_not_its_own(tmp_path, capsys):
    out = tmp_path / "old"
    (out / "checkpoints" / "ckpt-000000999999").mkdir(parents=True)
    (out / "checkpoints" / "ckpt-000000999999" / "loop.json").write_text("{}")
    (out / "episodes.jsonl").write_text('{"episode": 1}\n' * 1000)
    (out / "evals.jsonl").write_text('{"step": 0}\n')
    before = _files(out)
    assert main([*TOY, "--steps", "50", "--eval-every", "10", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(out) in err and "not empty" in err
    assert _files(out) == before  # nothing truncated, pruned or added
    # --resume into it is refused the same way
    assert main([*TOY, "--steps", "50", "--out", str(out), "--resume"]) == 2
    assert _files(out) == before
    # another run's directory: a fresh run is refused, naming it
    other = tmp_path / "other"
    assert main([*TOY, "--steps", "20", "--out", str(other)]) == 0
    before = _files(other)
    assert main([*TOY, "--steps", "20", "--seed", "4", "--out", str(other)]) == 2
    assert str(other) in capsys.readouterr().err and _files(other) == before


# ---------------------------------------------------------------------- issue 14, item 2
def test_resume_refuses_any_field_that_defines_the_run(tmp_path, capsys):
    out = tmp_path / "run"
    base = [*TOY, "--out", str(out), "--eval-every", "50"]
    assert main([*base, "--steps", "200"]) == 0
    before = _files(out)
    capsys.readouterr()
    for flags, field in [
        (["--seed", "1"], "seed"),
        (["--teacher", "riac"], "teacher"),
        (["--student-param", "cubes_per_dim=5"], "student_params"),
        (["--teacher-param", "return_bounds=[0, 2]"], "teacher_params"),
        (["--eval-every", "40"], "eval_every"),
        (["--test-set", "grid:3"], "test_set"),
        (["--threshold", "0.5"], "threshold"),
        (["--env", "point-mass"], "env"),
        (["--checkpoint-every", "7"], "checkpoint_every"),
        (["--steps", "100"], "smaller than the 200 steps"),
    ]:
        assert main([*base, "--resume", *flags]) == 2, flags
        err = capsys.readouterr().err
        assert field in err and str(out) in err, (flags, err)
        assert _files(out) == before, flags  # config.json and the logs untouched
    # unset flags take the run's values: a plain resume with a larger budget continues it
    assert main([*TOY, "--out", str(out), "--resume", "--steps", "300"]) == 0
    assert load_run(out).curves["step"] == [0, 50, 100, 150, 200, 250, 300]


def test_resume_refuses_another_walker_or_backend(tmp_path):
    pytest.importorskip("torchrl")
    pytest.importorskip("pymunk")
    spec = RunSpec(env="stump-tracks", teacher="random", total_steps=1, test_set=None,
                   student_params={"hidden_sizes": [8], "buffer_size": 100, "random_steps": 10,
                                   "update_after": 10_000})
    train(spec, tmp_path / "w", progress=False)
    with pytest.raises(ValueError, match=r"walker: 'short' \(the run's: 'default'\)"):
        train(spec.replace(walker="short"), tmp_path / "w", resume=True, progress=False)
    with pytest.raises(ValueError, match="backend"):
        train(spec.replace(backend="pymunk"), tmp_path / "w", resume=True, progress=False)
    assert load_run(tmp_path / "w").spec == spec


# ---------------------------------------------------------------------- issue 14, item 3
def test_logs_are_fsynced_before_each_checkpoint(tmp_path, monkeypatch):
    synced: list[str] = []
    real_fsync = os.fsync

    def fsync(fd):
        synced.append(os.readlink(f"/proc/self/fd/{fd}"))
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    out = tmp_path / "r"
    assert main([*TOY, "--steps", "40", "--eval-every", "10", "--checkpoint-every", "10",
                 "--out", str(out)]) == 0
    names = [os.path.basename(p) for p in synced]
    # four checkpoints; before each, both logs reach the disk
    assert names.count("episodes.jsonl") >= 4 and names.count("evals.jsonl") >= 4
    first_ckpt = next(i for i, p in enumerate(synced) if "/checkpoints/" in p)
    assert {"episodes.jsonl", "evals.jsonl"} <= set(names[:first_ckpt])


def test_a_log_shorter_than_its_checkpoint_is_refused_never_padded(tmp_path, capsys):
    out = tmp_path / "r"
    args = [*TOY, "--eval-every", "10", "--checkpoint-every", "20", "--out", str(out)]
    assert main([*args, "--steps", "40"]) == 0
    log = out / "episodes.jsonl"
    data = log.read_bytes()
    log.write_bytes(data[: len(data) // 3])  # lost lines the checkpoint counted
    assert main([*args, "--steps", "60", "--resume"]) == 2
    err = capsys.readouterr().err
    assert "episodes.jsonl" in err and "checkpoint recorded" in err
    assert log.read_bytes() == data[: len(data) // 3] and b"\0" not in log.read_bytes()
    assert latest_checkpoint(out).name == "ckpt-000000000040"


# ---------------------------------------------------------------------- --config, --import
def test_config_file_with_flags_overriding(tmp_path):
    toml = tmp_path / "run.toml"
    toml.write_text('env = "toy"\nteacher = "random"\ntotal_steps = 60\neval_every = 30\n'
                    'seed = 2\n[student_params]\ncubes_per_dim = 5\n')
    assert main(["train", "--config", str(toml), "--seed", "7", "--out", str(tmp_path / "a"),
                 "--no-progress"]) == 0
    spec = load_run(tmp_path / "a").spec
    assert (spec.seed, spec.total_steps, spec.student_params) == (7, 60, {"cubes_per_dim": 5})
    js = tmp_path / "run.json"
    js.write_text(json.dumps({**spec.to_dict(), "teacher": "oracle"}))
    assert main(["train", "--config", str(js), "--out", str(tmp_path / "b"), "--no-progress"]) == 0
    assert load_run(tmp_path / "b").spec == spec.replace(teacher="oracle")
    js.write_text('{"total_steps": 5, "typo_field": 1}')
    assert main(["train", "--config", str(js), "--out", str(tmp_path / "c")]) == 2


def test_import_registers_a_teacher_for_tse_train(tmp_path):
    mod = tmp_path / "my_teachers.py"
    mod.write_text(
        "import baselines\n"
        "from baselines.random_teacher import RandomTeacher\n"
        "class Mine(RandomTeacher):\n"
        "    name = 'mine'\n"
        "baselines.register('mine', Mine, overwrite=True)\n"
    )
    out = tmp_path / "m"
    assert main(["train", "--env", "toy", "--no-progress", "--teacher", "mine", "--import", str(mod),
                 "--steps", "30", "--out", str(out)]) == 0
    assert load_run(out).config["teacher"]["class"] == "Mine"
    assert len(read_jsonl(out / "episodes.jsonl")) == 30


# ---------------------------------------------------------------------- the bench's runs
def test_bench_student_runs_use_the_builder_and_report_progress(tmp_path):
    import time

    from bench_helpers import toy_student_experiment

    from teacher_student_env.experiments import RunDir, run_experiment
    from teacher_student_env.experiments.bench import InFlight
    from teacher_student_env.run import component_seeds

    exp = toy_student_experiment(total_steps=4000, checkpoint_every=1000, teachers=("oracle",))
    spec = exp.expand(1.0)[0]
    assert run_experiment(exp, tmp_path, executor="inline", log=lambda m: None).ok
    rd = RunDir(tmp_path, spec)
    cfg = load_run(rd.train_dir).config
    # the same seeding rule and env presets as tse train; the experiment's kwargs on top
    assert cfg["seeds"] == component_seeds(spec.seed)
    assert cfg["teacher_params"] == {"return_bounds": [0.0, 1.0], "success_threshold": 0.5}
    progress = json.loads((rd.train_dir / "progress.json").read_text())
    assert progress["phase"] == "done" and progress["steps"] == 4000
    # a run in flight, as its progress file says: one line with steps, rate and time left
    (rd.train_dir / "progress.json").write_text(json.dumps(
        {"steps": 1500, "total_steps": 4000, "episodes": 1500, "steps_per_s": 250.0,
         "eta_s": 10.0, "phase": "training", "updated": time.time()}))
    rd.result_path.unlink()
    lines = InFlight([spec], tmp_path, print).lines()
    assert len(lines) == 1 and "1500/4000 steps (38%), 250 steps/s, 10s left" in lines[0]


def test_tqdm_bar_counts_the_steps_run(tmp_path):
    pytest.importorskip("tqdm")
    stream = io.StringIO()
    run = Run.from_objects(MeanTeacher(SPACE, seed=0), ScriptedStudent(seed=0), total_steps=20)
    train(run, tmp_path / "t", progress=False, callbacks=[Progress(stream=stream)])
    last = stream.getvalue().replace("\r", "\n").strip().splitlines()[-1]
    assert "21/21" in last and "episodes=3" in last  # 3 episodes of 7 steps, not 20/20


def test_bench_toy_runs_report_episodes(tmp_path):
    import time

    from bench_helpers import tiny_toy_experiment

    from teacher_student_env.experiments import RunDir, run_experiment
    from teacher_student_env.experiments.bench import InFlight

    exp = tiny_toy_experiment(episodes=400, teachers=("random",), seeds=1)
    spec = exp.expand(1.0)[0]
    assert run_experiment(exp, tmp_path, executor="inline", log=lambda m: None).ok
    rd = RunDir(tmp_path, spec)
    progress = json.loads((rd.path / "progress.json").read_text())
    assert (progress["phase"], progress["steps"], progress["unit"]) == ("done", 400, "episodes")
    assert InFlight([spec], tmp_path, print).lines() == []  # finished: not in flight
    (rd.path / "progress.json").write_text(json.dumps({**progress, "phase": "training",
                                                       "steps": 100, "updated": time.time()}))
    rd.result_path.unlink()
    (line,) = InFlight([spec], tmp_path, print).lines()
    assert "100/400 episodes (25%)" in line and "episodes/s" in line
