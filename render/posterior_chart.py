"""The picture of a posterior study: each car's speed histogram over the posterior draws (5-95 %
band, median, the nominal answer, and the measured speed when the scenario has one, for scoring
only), stacked by lock-state mode when there are several; below it a corner plot of the speeds
and the unknowns that move with them most.

Drawn with matplotlib (Agg, off-screen). The corner plot is plain matplotlib: a grid of scatter
panels and histograms is a few lines, not worth a dependency.
"""

from __future__ import annotations

import io

import numpy as np

OTHER_UNKNOWNS = 4
"""Unknowns besides the speeds in the corner plot, those moving most with a speed first."""

SINGLE_COLOUR = "#7a9cc6"
MODE_COLOURS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3", "#8c8c8c")
"""One colour per lock-state mode, the same in the histograms and the corner plot."""


def posterior_chart_png(doc: dict) -> bytes:
    """The posterior document's speed histograms and corner plot as PNG bytes."""
    import matplotlib  # noqa: PLC0415 - only when a chart is asked for

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig = posterior_figure(doc)
    try:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100)
    finally:
        plt.close(fig)
    return buf.getvalue()


def posterior_figure(doc: dict):
    """The chart as one matplotlib figure (Agg, off-screen): the histograms above, the corner plot
    below, as two subfigures; the caller closes it."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    ids = list(doc["vehicles"])
    names, values, modes = _draws(doc)
    # without draws a corner plot is a grid of empty panels: the histograms say "no draws" alone
    corner = _corner_names(doc, names) if len(values) else []
    k = len(corner)
    width = max(5.6 * len(ids), 1.95 * k + 1.0, 8.0)
    hist_h, corner_h = 4.6, (1.85 * k + 1.0 if k else 0.0)
    fig = plt.figure(figsize=(width, hist_h + corner_h + 0.5), layout="constrained")
    sampler = (doc.get("sampler") or {}).get("name", "posterior")
    fig.suptitle(f"{doc.get('scenario', '')}: posterior by {sampler}, {len(values)} draws, seed {doc.get('seed', '-')}")
    if k:
        top, bottom = fig.subfigures(2, 1, height_ratios=[hist_h, corner_h])
    else:
        top, bottom = fig, None
    _speed_histograms(top, doc, ids, names, values, modes)
    if bottom is not None:
        _corner(bottom, doc, corner, names, values, modes)
    return fig


def _draws(doc: dict) -> tuple[list[str], np.ndarray, np.ndarray]:
    """The draws as ``(names, values[n, k], mode index per draw)``; a missing value (JSON null) is NaN."""
    d = doc.get("draws") or {}
    names = list(d.get("names") or [])
    values = np.array(d.get("values") or [], dtype=float).reshape(-1, len(names))
    modes = np.array(d.get("mode") or [0] * len(values), dtype=int)
    if len(modes) != len(values):  # a document without per-draw modes reads as one mode
        modes = np.zeros(len(values), dtype=int)
    return names, values, modes


def _corner_names(doc: dict, names: list[str]) -> list[str]:
    """The speeds, then up to :data:`OTHER_UNKNOWNS` others by their largest |correlation| with
    any car's speed (the unknowns that keep a speed interval wide)."""
    speeds = [f"speed_kmh.{vid}" for vid in doc["vehicles"] if f"speed_kmh.{vid}" in names]
    strength: dict[str, float] = {}
    for v in doc["vehicles"].values():
        for c in v.get("correlations") or []:
            r = c.get("correlation")
            if r is not None:
                strength[c["unknown"]] = max(strength.get(c["unknown"], 0.0), abs(r))
    # an unknown the correlations leave out (it does not vary) ranks last, not out
    others = sorted((n for n in names if n not in speeds), key=lambda n: -strength.get(n, -1.0))
    return speeds + others[:OTHER_UNKNOWNS]


def _label(name: str) -> str:
    if name.startswith("speed_kmh."):
        return f"{name.split('.', 1)[1]} speed, km/h"
    return name


def _edges(x: np.ndarray, bins: int) -> np.ndarray:
    """Bin edges over ``x``, widened around a constant column so it still shows as one bar."""
    x = x[np.isfinite(x)]
    if not len(x):
        return np.linspace(0.0, 1.0, bins + 1)
    lo, hi = float(x.min()), float(x.max())
    if hi - lo <= 1e-9 * max(1.0, abs(lo)):
        half = 0.05 * max(1.0, abs(lo))
        lo, hi = lo - half, hi + half
    return np.linspace(lo, hi, bins + 1)


def _bins(n: int) -> int:
    return min(40, max(8, n // 25))


def _mode_groups(doc: dict, modes: np.ndarray) -> list[tuple[int, str, str]]:
    """``(mode index, colour, legend label)`` for each mode some draw comes from."""
    listed = doc.get("modes") or []
    out = []
    for m in sorted(set(modes.tolist())):
        info = listed[m] if 0 <= m < len(listed) else {}
        p = info.get("probability")
        label = f"{info.get('wheels', f'mode {m}')}" + ("" if p is None else f"  P {p:.2f}")
        out.append((m, MODE_COLOURS[m % len(MODE_COLOURS)], label))
    return out


def _speed_histograms(fig, doc: dict, ids: list[str], names: list[str], values: np.ndarray, modes: np.ndarray) -> None:
    axes = fig.subplots(1, len(ids), squeeze=False)[0]
    groups = _mode_groups(doc, modes)
    for ax, vid in zip(axes, ids):
        v = doc["vehicles"][vid]
        sp = v.get("speed_kmh") or {}
        col = f"speed_kmh.{vid}"
        x = values[:, names.index(col)] if col in names else np.empty(0)
        ok = np.isfinite(x)
        if ok.any():
            edges = _edges(x, _bins(int(ok.sum())))
            if len(groups) > 1:
                ax.hist([x[ok & (modes == m)] for m, _, _ in groups], bins=edges, stacked=True,
                        color=[c for _, c, _ in groups], label=[lab for _, _, lab in groups],
                        edgecolor="white", linewidth=0.5, zorder=2)
            else:
                ax.hist(x[ok], bins=edges, color=SINGLE_COLOUR, edgecolor="white", zorder=2)
        else:
            ax.text(0.5, 0.5, "no draws", ha="center", va="center", transform=ax.transAxes, zorder=5,
                    bbox=dict(boxstyle="round", fc="white", ec="#999"))
        if sp.get("p05") is not None and sp.get("p95") is not None:
            ax.axvspan(sp["p05"], sp["p95"], color="#f2d16b", alpha=0.45, label="5-95 %", zorder=1)
        if sp.get("median") is not None:
            ax.axvline(sp["median"], color="#1f3d7a", lw=2, label=f"median {sp['median']:.1f}", zorder=3)
        if v.get("nominal_speed_kmh") is not None:
            ax.axvline(v["nominal_speed_kmh"], color="#444", ls=":", lw=1.5,
                       label=f"nominal {v['nominal_speed_kmh']:.1f}", zorder=3)
        if v.get("measured_speed_kmh") is not None:
            ax.axvline(v["measured_speed_kmh"], color="#c0392b", ls="--", lw=1.5,
                       label=f"measured {v['measured_speed_kmh']:.1f} (scoring only)", zorder=3)
        ax.set_title(f"{vid}: speed over {int(ok.sum())} posterior draws", fontsize=11)
        ax.set_xlabel("pre-impact speed, km/h")
        ax.set_ylabel("draws")
        title = f"lock state LF RF LR RR ({' '.join(ids)})" if len(groups) > 1 else None
        # below the axes, where it covers neither the bars nor the lines
        ax.legend(fontsize=8, title=title, title_fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.18),
                  ncol=2, framealpha=0.85)


def _limits(x: np.ndarray) -> tuple[float, float]:
    e = _edges(x, 1)
    pad = 0.03 * (e[1] - e[0])
    return float(e[0] - pad), float(e[1] + pad)


def _corner(fig, doc: dict, corner: list[str], names: list[str], values: np.ndarray, modes: np.ndarray) -> None:
    k = len(corner)
    axes = fig.subplots(k, k, squeeze=False)
    fig.suptitle("the speeds and the unknowns that move with them most (each dot one posterior draw)", fontsize=10)
    cols = {n: values[:, names.index(n)] for n in corner}
    lims = {n: _limits(cols[n]) for n in corner}
    groups = _mode_groups(doc, modes)
    several = len(groups) > 1
    colour = np.array([MODE_COLOURS[m % len(MODE_COLOURS)] for m in modes]) if several else SINGLE_COLOUR
    for i, yn in enumerate(corner):
        for j, xn in enumerate(corner):
            ax = axes[i][j]
            if j > i:
                ax.set_axis_off()
                continue
            x = cols[xn]
            if i == j:
                ok = np.isfinite(x)
                ax.hist(x[ok], bins=_edges(x, _bins(int(ok.sum()))), color=SINGLE_COLOUR, histtype="stepfilled",
                        edgecolor="#1f3d7a", linewidth=0.8)
                if ok.any():
                    for q, style in ((5, ":"), (50, "-"), (95, ":")):
                        ax.axvline(np.percentile(x[ok], q), color="#1f3d7a", ls=style, lw=1.0)
                ax.set_yticks([])
            else:
                y = cols[yn]
                ax.scatter(x, y, s=5, c=colour, alpha=0.5, linewidths=0, rasterized=True)
                ax.set_ylim(lims[yn])
                r = _pearson(x, y)
                if r is not None:
                    ax.text(0.03, 0.95, f"r {r:+.2f}", transform=ax.transAxes, ha="left", va="top", fontsize=7,
                            bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.7))
            ax.set_xlim(lims[xn])
            ax.tick_params(labelsize=7)
            # tick labels only on the outer edge, where each names its whole column or row
            if i == k - 1:
                ax.set_xlabel(_label(xn), fontsize=8)
                ax.tick_params(axis="x", labelrotation=45)
            else:
                ax.set_xticklabels([])
            if j == 0 and i > 0:
                ax.set_ylabel(_label(yn), fontsize=8)
            elif i != j:
                ax.set_yticklabels([])
    if several and k > 1:
        from matplotlib.patches import Patch  # noqa: PLC0415

        ids = " ".join(doc["vehicles"])
        axes[0][k - 1].legend(handles=[Patch(color=c, label=lab) for _, c, lab in groups], loc="upper right",
                              fontsize=8, title=f"lock state LF RF LR RR ({ids})", title_fontsize=8)


def _pearson(x: np.ndarray, y: np.ndarray) -> float | None:
    """Correlation of two columns over the draws where both are known; none for a constant one."""
    ok = np.isfinite(x) & np.isfinite(y)
    # a constant column's deviations from its mean are rounding noise, not a correlation
    if ok.sum() < 3 or np.ptp(x[ok]) == 0.0 or np.ptp(y[ok]) == 0.0:
        return None
    a, b = x[ok] - x[ok].mean(), y[ok] - y[ok].mean()
    den = float(np.sqrt((a @ a) * (b @ b)))
    return None if den <= 0.0 else float(a @ b) / den
