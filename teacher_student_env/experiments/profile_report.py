"""Teacher skill profiles (``tse bench skill_profiles``): the table and the radar charts.

Each config of the experiment is one student profile; for each teacher and profile the table
gives the median over seeds of the final metric (``percent_mastered``) and its ratio to the
Random teacher's median on the same profile (TeachMyAgent's presentation: Random is 1).
A ratio needs Random's median above 0: both medians are floored at ``RATIO_FLOOR``
(percentage points) before dividing, so a profile where Random masters nothing still gives a
finite number, and Random's own ratio is always 1.

:func:`plot_profile_radars` draws one polar chart per teacher (matplotlib), one axis per
profile, the radius the ratio to Random (a dashed circle marks Random's 1), as TeachMyAgent's
Figure 3 does.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .analysis import ResultSet, final_values

__all__ = ["MAX_RATIO", "RATIO_FLOOR", "plot_profile_radars", "profile_ratios", "profile_table"]

#: Random's median is floored here (percentage points) before dividing by it.
RATIO_FLOOR = 1.0


def profile_ratios(rs: ResultSet, reference: str = "random") -> dict[str, dict[str, dict[str, float]]]:
    """``{teacher: {profile: {"median", "ratio", "n"}}}`` over the configs (profiles) of
    ``rs``; ``ratio`` is NaN when ``reference`` has no run on that profile."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for t in rs.teachers:
        row: dict[str, dict[str, float]] = {}
        for cid in rs.config_ids:
            v = final_values(rs, cid, t)
            if v.size == 0:
                continue
            ref = final_values(rs, cid, reference)
            med = float(np.median(v))
            ratio = (max(med, RATIO_FLOOR) / max(float(np.median(ref)), RATIO_FLOOR)
                     if ref.size else math.nan)
            row[cid] = {"median": med, "ratio": ratio, "n": float(v.size)}
        out[t] = row
    return out


def profile_table(rs: ResultSet, reference: str = "random") -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Two row lists: medians (teacher x profile) and ratios to ``reference``."""
    ratios = profile_ratios(rs, reference)
    med_rows, ratio_rows = [], []
    for t, row in ratios.items():
        med_rows.append({"teacher": t, **{c: v["median"] for c, v in row.items()}})
        ratio_rows.append({"teacher": t, **{c: v["ratio"] for c, v in row.items()}})
    return med_rows, ratio_rows


#: Ratios above this are drawn at the rim, labelled with their value (none of the studies so
#: far: the radius is logarithmic, so a ratio of 13 fits beside ratios near 1).
MAX_RATIO = 64.0


def _radius(ratio: np.ndarray | float) -> np.ndarray:
    """The radar's radius of a ratio: ``log2(1 + ratio)`` (0 -> 0, Random's 1 -> 1, 3 -> 2,
    7 -> 3, 15 -> 4), so that one teacher's large ratio neither leaves the chart nor squashes
    the differences near 1."""
    return np.log2(1.0 + np.asarray(ratio, dtype=np.float64))


def plot_profile_radars(rs: ResultSet, path: str | Path, reference: str = "random",
                        max_ratio: float = MAX_RATIO) -> Path:
    """One radar chart per teacher: the ratio of its median to ``reference``'s on every
    profile, on a logarithmic radius (:func:`_radius`; the rings are labelled with ratios);
    the charts share the scale, up to the largest ratio; ratios above ``max_ratio`` are drawn
    on the rim and labelled with their value."""
    from .figures import _colour, _grid, _plt, _save

    plt = _plt()
    ratios = profile_ratios(rs, reference)
    profiles = rs.config_ids
    teachers = [t for t in rs.teachers if t != reference] or list(rs.teachers)
    values = {t: np.array([ratios[t].get(c, {}).get("ratio", math.nan) for c in profiles])
              for t in teachers}
    finite = [v[np.isfinite(v)] for v in values.values()]
    top = min(float(max_ratio), max([2.0, *[float(v.max()) for v in finite if v.size]]))
    rmax = float(_radius(top)) * 1.08
    rings = [r for r in (1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0) if _radius(r) < rmax]
    rows, cols = _grid(len(teachers), 4)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.8 * rows),
                             subplot_kw={"projection": "polar"}, squeeze=False)
    angles = np.linspace(0, 2 * np.pi, len(profiles), endpoint=False)
    closed = np.concatenate([angles, angles[:1]])
    for i, t in enumerate(teachers):
        ax = axes[i // cols][i % cols]
        raw = values[t]
        v = np.minimum(_radius(np.clip(np.nan_to_num(raw, nan=0.0), 0, None)), _radius(top))
        colour = _colour(t, i, teachers)
        ax.plot(closed, np.concatenate([v, v[:1]]), color=colour, lw=1.8)
        ax.fill(closed, np.concatenate([v, v[:1]]), color=colour, alpha=0.25)
        ax.plot(np.linspace(0, 2 * np.pi, 200), np.ones(200), "k--", lw=0.8)  # Random = 1
        for a, r in zip(angles, raw):
            if np.isfinite(r) and r > top:
                ax.annotate(f"{r:.0f}", (a, _radius(top)), fontsize=7, color=colour,
                            ha="center", annotation_clip=False)
        ax.set_xticks(angles)
        ax.set_xticklabels(profiles, fontsize=7)
        ax.set_ylim(0, rmax)
        ax.set_yticks(_radius(rings))
        ax.set_yticklabels([f"{r:g}" for r in rings])
        ax.tick_params(axis="y", labelsize=6)
        ax.set_title(t, fontsize=10, pad=12)
    for j in range(len(teachers), rows * cols):
        axes[j // cols][j % cols].set_visible(False)
    fig.suptitle(f"median final {rs.metric} / {reference}'s (dashed: {reference} = 1; "
                 f"rings: ratios, on a log2(1 + ratio) radius)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path, plt)
