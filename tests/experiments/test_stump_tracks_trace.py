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
    assert [q["successes"] for q in qs] == [0, 2]  # 230 counts; the eval-only 999 does not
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
