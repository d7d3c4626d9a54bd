"""The demo: its pictures (Stump Tracks across the task space, the walkers), a toy-space
curriculum that moves, the benchmark slice, and docs that describe exactly what it runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from teacher_student_env.alp import NearestNeighbourALP
from teacher_student_env.experiments import demo
from teacher_student_env.experiments.toy_curriculum import curriculum_figure, record_curriculum

ROOT = Path(__file__).resolve().parents[2]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_curriculum_snapshots_follow_the_student():
    rec = record_curriculum("alp-gmm", seed=0, at=(300, 900), window=250, curve_every=300)
    s300, s900 = rec["snapshots"]
    assert [s["episode"] for s in rec["snapshots"]] == [300, 900]
    assert s300["tasks"].shape == (250, 2) and s900["alp"].shape == (250,)
    assert rec["curve"]["episode"] == [0, 300, 600, 900]
    assert rec["curve"]["percent_unlocked"][-1] == s900["percent_unlocked"]
    # the cube grids are the student's: unlocked cubes make up percent_unlocked
    assert 100.0 * s900["unlocked"].mean() == pytest.approx(s900["percent_unlocked"])
    assert s900["unlocked"][0, 0] and not (s900["mastered"] & ~s900["unlocked"]).any()
    assert s900["teacher"]["means"] is not None  # ALP-GMM has fitted after its bootstrap
    # ALP is the nearest-neighbour ALP of the whole history, replayed the same way
    again = record_curriculum("alp-gmm", seed=0, at=(900,), window=900)["snapshots"][0]
    alp = NearestNeighbourALP(2).add_many(again["tasks"], _returns_of(again))
    assert np.allclose(np.asarray(alp)[-250:], s900["alp"])


def _returns_of(snap):
    """The toy returns of a replayed history (same seed: same tasks, same returns)."""
    from teacher_student_env.toy import ToyStudent

    return ToyStudent(2, 10, seed=0).run_episodes(snap["tasks"])


def test_curriculum_figure_draws_gaussians_for_alp_gmm_only():
    pytest.importorskip("matplotlib")
    from matplotlib.patches import Ellipse

    recs = [record_curriculum(t, seed=1, at=(300, 600)) for t in ("alp-gmm", "random")]
    fig = curriculum_figure(recs)
    axes = [ax for ax in fig.axes if ax.get_visible() and ax.get_label() != "<colorbar>"]
    alp_row = [ax for ax in axes if ax.get_title().startswith("alp-gmm")]
    random_row = [ax for ax in axes if ax.get_title().startswith("random")]
    assert len(alp_row) == len(random_row) == 2
    assert all(any(isinstance(p, Ellipse) for p in ax.patches) for ax in alp_row)
    assert not any(isinstance(p, Ellipse) for ax in random_row for p in ax.patches)
    assert alp_row[0].get_xlabel() == "x0"


def test_stump_tracks_grid_spans_the_task_space():
    pytest.importorskip("pygame")
    pytest.importorskip("PIL")
    from teacher_student_env.envs.walkers.gallery import stump_tracks_grid, walkers_image

    img = np.asarray(stump_tracks_grid((0.0, 3.0), (0.5, 6.0), width=300, height=200))
    cell_h = (img.shape[0] - 4) // 2
    assert img.shape[1] == 2 * 300 + 4
    cells = [img[r * (cell_h + 4): r * (cell_h + 4) + cell_h, c * 304: c * 304 + 300]
             for r in range(2) for c in range(2)]
    # taller stumps cover more of the sky: compare the sky-coloured pixels above the ground
    sky = [int(np.all(cell[40:-40] == cell[45, 290], axis=-1).sum()) for cell in cells]
    assert sky[2] < sky[0] and sky[3] < sky[1]  # height 3 vs height 0, both spacings
    assert sky[2] < sky[3]  # tall stumps close together cover more than far apart
    assert walkers_image().size[0] > 300


def test_run_demo_small(tmp_path, monkeypatch, capsys):
    pytest.importorskip("matplotlib")
    monkeypatch.setattr(demo, "CURRICULUM", (("alp-gmm", "random"), (300, 600)))
    monkeypatch.setattr(demo, "TOY_SLICE", (("reference",), 0.01, 2))
    result = demo.run_demo(tmp_path, workers=1)
    text = capsys.readouterr().out
    names = {p.name for p in result["files"]}
    assert {"toy_curriculum.png"} <= names
    for p in result["files"]:
        assert p.read_bytes()[:8] == PNG_MAGIC
    assert "== 1. the tasks" in text and "== 2. a curriculum" in text and "== 3. the benchmark" in text
    # the demo explains its own result: ALP-GMM third, and where to see its strength
    assert "ALP-GMM third" in text and "irrelevant-10" in text
    assert result["toy"]["n_runs"] == 8  # 4 teachers x 2 seeds
    assert (tmp_path / "toy" / "toy_space.png").read_bytes()[:8] == PNG_MAGIC


def test_docs_describe_the_demo_it_runs():
    """README and docs/toy_space.md name exactly the demo's parts and settings."""
    configs, scale, seeds = demo.TOY_SLICE
    bench = f"tse bench toy_space --scale {scale} --seeds {seeds} --configs {','.join(configs)}"
    teachers, at = demo.CURRICULUM
    assert teachers == ("alp-gmm", "random")  # what the docs name
    episodes = ", ".join(f"{a:,}" for a in at[:-1]) + f" and {at[-1]:,}"
    for doc in ("README.md", "docs/toy_space.md"):
        text = " ".join((ROOT / doc).read_text().split())
        assert bench in text, doc
        assert f"{at[-1]:,} episodes" in text and episodes in text, doc
        assert "stump_tracks_grid.png" in text and "toy_curriculum.png" in text, doc
        assert "benchmarks.demo" not in text, doc
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert "ALP-GMM comes third" in readme and "Toy-space Appendix A grid" in readme
    assert bench in " ".join(demo.__doc__.split())
