"""benchmarks/stump_tracks_trace.py: the per-quarter reading of a Stump Tracks run's tasks."""

from __future__ import annotations

import json

import pytest

from benchmarks.stump_tracks_trace import main, quarters


def _episodes():
    # 8 training episodes: low stumps failing, then tall ones with two successes; and an
    # evaluation-only episode (a tall task with a success) that trains nothing
    eps = [{"task": [0.2, 1.0], "return": -110.0}] * 4
    eps += [{"task": [2.5, 5.0], "return": r} for r in (-50.0, 230.0, 300.0, 10.0)]
    eps.insert(3, {"task": [3.0, 6.0], "return": 999.0, "eval_only": True})
    return eps


def test_quarters_read_training_episodes_in_order():
    qs = quarters(_episodes(), parts=2)
    assert [q["height"] for q in qs] == [0.2, 2.5] and [q["spacing"] for q in qs] == [1.0, 5.0]
    assert [q["successes"] for q in qs] == [0, 1]  # above 230 (not 230 itself); not the eval-only 999
    assert qs[1]["return"] == pytest.approx(120.0)
    with pytest.raises(ValueError, match="no training episodes"):
        quarters([{"task": [0, 0], "return": 0.0, "eval_only": True}])


def test_the_command_prints_each_seed_and_refuses_an_unknown_teacher(tmp_path, capsys):
    run = tmp_path / "runs" / "default" / "t" / "seed_0"
    (run / "train").mkdir(parents=True)
    (run / "train" / "episodes.jsonl").write_text("\n".join(json.dumps(e) for e in _episodes()))
    (run / "result.json").write_text(json.dumps({"payload": {"final": 12.0}}))
    main([str(tmp_path), "--teacher", "t"])
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("seed_0:"))
    assert line.count("|") == 4 and line.endswith("final 12 %")
    with pytest.raises(SystemExit, match="no runs of 'u'"):
        main([str(tmp_path), "--teacher", "u"])


def _study(root, teachers, scale=1.0):
    root.mkdir(parents=True)
    (root / "experiment.json").write_text(json.dumps(
        {"name": "stump_tracks_ppo", "scale": scale, "teachers": teachers, "n_runs": len(teachers),
         "source": str(root / "stump_tracks_ppo.json")}))
    for t in teachers:
        run = root / "runs" / "default" / t / "seed_0"
        (run / "train").mkdir(parents=True)
        (run / "result.json").write_text("{}")
        (run / "train" / "evals.jsonl").write_text(json.dumps({"step": 0, "returns": [240.0, 0.0]}))


def test_the_table_adds_a_teacher_run_later_in_the_same_conditions_only(tmp_path):
    from benchmarks.stump_tracks_table import merged_curves

    _study(tmp_path / "study", ["random", "alp-gmm"])
    _study(tmp_path / "mine", ["mine"])  # another worktree, teacher list and run count
    got = merged_curves([tmp_path / "study", tmp_path / "mine"], "default")
    assert sorted(got) == ["alp-gmm", "mine", "random"] and got["mine"] == [[(0, 120.0, 50.0)]]
    _study(tmp_path / "other", ["other"], scale=0.5)
    with pytest.raises(SystemExit, match="other conditions"):
        merged_curves([tmp_path / "study", tmp_path / "other"], "default")
    with pytest.raises(SystemExit, match="'alp-gmm' is in more than one"):
        merged_curves([tmp_path / "study", tmp_path / "study"], "default")
