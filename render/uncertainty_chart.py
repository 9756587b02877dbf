"""The picture of an uncertainty study: each car's speed histogram over the samples that fit
(5-95 % band, median, the nominal answer, and the measured speed when the scenario has one, for
scoring only), and a tornado chart of each input's rank correlation with that car's speed.

Drawn with matplotlib (Agg, off-screen): axes, ticks and bars are what it is made for.
"""

from __future__ import annotations

from pathlib import Path

TOP_INPUTS = 8
"""Inputs shown in each tornado chart, strongest first."""


def write_uncertainty_chart(doc: dict, path: str | Path) -> None:
    """Write the study document's histograms and tornado charts as a PNG."""
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig = chart_figure(doc)
    try:
        fig.savefig(path, format="png", dpi=100)
    finally:
        plt.close(fig)


def chart_figure(doc: dict):
    """The study's chart as a matplotlib figure (Agg, off-screen); the caller closes it."""
    import matplotlib  # noqa: PLC0415 - only when a chart is asked for

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    ids = list(doc["vehicles"])
    fig, axes = plt.subplots(2, len(ids), figsize=(5.2 * len(ids), 8.2), squeeze=False)
    # every lock-state combination that fits in a sample counts (an ambiguous case keeps its modes)
    fits = [m for s in doc.get("sample_results", []) for m in s["modes"] if m["inside"]]
    for c, vid in enumerate(ids):
        v = doc["vehicles"][vid]
        sp = v["speed_kmh"]
        ax = axes[0][c]
        speeds = [s["speeds_kmh"][c] for s in fits]
        if speeds:
            ax.hist(speeds, bins=min(40, max(8, len(speeds) // 10)), color="#7a9cc6", edgecolor="white", zorder=2)
            ax.axvspan(sp["p05"], sp["p95"], color="#f2d16b", alpha=0.45, label="5-95 %", zorder=1)
            ax.axvline(sp["median"], color="#1f3d7a", lw=2, label=f"median {sp['median']:.1f}", zorder=3)
        else:
            ax.text(0.5, 0.5, "no sample fits", ha="center", va="center", transform=ax.transAxes)
        ax.axvline(v["nominal_speed_kmh"], color="#444", ls=":", lw=1.5, label=f"nominal {v['nominal_speed_kmh']:.1f}")
        if v.get("measured_speed_kmh") is not None:
            ax.axvline(v["measured_speed_kmh"], color="#c0392b", ls="--", lw=1.5,
                       label=f"measured {v['measured_speed_kmh']:.1f} (scoring only)")
        # a sample where two lock-state combinations fit counts twice: the bars can add up to more
        # than the samples that fit, so the axis says what it counts
        ax.set_title(f"{vid}: speed, {doc['converged_samples']} of {doc['samples']} samples fit "
                     f"({len(speeds)} fits)", fontsize=11)
        ax.set_xlabel("pre-impact speed, km/h")
        ax.set_ylabel("fits (one per sample and\nlock-state combination that fits)", fontsize=9)
        # below the axes, where it covers neither the bars nor the lines
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, framealpha=0.85)
        tx = axes[1][c]
        rows = doc["sensitivity"].get(vid, [])[:TOP_INPUTS][::-1]
        if rows:
            vals = [r["rank_correlation"] for r in rows]
            tx.barh([r["input"] for r in rows], vals, color=["#c0392b" if x < 0 else "#2e86c1" for x in vals])
            tx.axvline(0.0, color="#333", lw=0.8)
            tx.set_xlim(-1.0, 1.0)
        else:
            tx.text(0.5, 0.5, "too few samples fit", ha="center", va="center", transform=tx.transAxes)
        tx.set_title(f"{vid}: what drives the speed")
        tx.set_xlabel("rank correlation with the speed (Spearman)")
        tx.tick_params(axis="y", labelsize=8)
    fig.suptitle(f"{doc['scenario']}: uncertainty, {doc['samples']} samples, seed {doc['seed']}")
    fig.tight_layout()
    return fig
