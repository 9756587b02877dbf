"""Validation against staged tests: our speeds and second-impact centres beside the measured
ones and the paper's, as a table like the paper's Table 2."""

from __future__ import annotations

import math
import statistics

from sim.scenario import Scenario

PAPER_TABLE2 = {
    # seed paper, Table 2: reconstructed speeds V_S (km/h) and second-impact centres (m)
    "JARI T1": ({"A": 41.0, "B": 44.0}, (-4.06, 2.30)),
    "JARI T2": ({"A": 68.0, "B": 37.0}, (-1.71, 2.84)),
    "JARI T3": ({"A": 47.0, "B": 21.0}, (2.04, 1.69)),
    "JARI T4": ({"A": 47.0, "B": 49.0}, (1.12, -0.15)),
    "JARI T5": ({"A": 40.0, "B": 44.0}, (0.93, 0.46)),
}


def paper_entry(name: str):
    """The paper's numbers for a scenario name (a variant such as 'JARI T2 (...)' maps to T2)."""
    for key, val in PAPER_TABLE2.items():
        if name == key or name.startswith(key + " "):
            return val
    return None


def has_measurements(scn: Scenario) -> bool:
    """True when at least one car has a measured speed."""
    return any(v.measured_speed_kmh is not None for v in scn.vehicles)


def rows_for(r) -> list[dict]:
    """Validation rows of one reconstruction (one row per car with a measured speed)."""
    scn = r.scenario
    paper = paper_entry(scn.name)
    k = r.trajectory.impact(2)
    k_err = None
    if k is not None and scn.measured_second_impact is not None:
        k_err = math.dist(k.center, scn.measured_second_impact)
    paper_k_err = None
    if paper is not None and scn.measured_second_impact is not None:
        paper_k_err = math.dist(paper[1], scn.measured_second_impact)
    rows = []
    for v in scn.vehicles:
        if v.measured_speed_kmh is None:
            continue
        ours = r.speeds_kmh[v.id]
        err = ours - v.measured_speed_kmh
        ps = None if paper is None else paper[0].get(v.id)
        rows.append({
            "scenario": scn.name, "vehicle": v.id, "method": r.method,
            "measured_speed_kmh": v.measured_speed_kmh, "reconstructed_speed_kmh": round(ours, 2),
            "paper_speed_kmh": ps, "abs_error_kmh": round(abs(err), 2),
            "rel_error_pct": round(100 * abs(err) / v.measured_speed_kmh, 2) if v.measured_speed_kmh else None,
            "paper_abs_error_kmh": None if ps is None else round(abs(ps - v.measured_speed_kmh), 2),
            "converged": r.converged, "verdict": r.verdict, "second_impact_error_m": None if k_err is None else round(k_err, 3),
            "paper_second_impact_error_m": None if paper_k_err is None else round(paper_k_err, 3),
            "speed_interval_kmh": r.speed_intervals_kmh.get(v.id),
            "wheels_locked": list(r.wheels[scn.ids.index(v.id)]),
            "wall_time_s": round(r.wall_time_s, 2),
        })
    return rows


def summary(rows: list[dict]) -> dict:
    """Mean and worst absolute speed error, count within 10 %, second-impact centre errors."""
    if not rows:
        return {"mean_abs_error_kmh": None, "max_abs_error_kmh": None, "within_10_pct": 0, "count": 0}
    errs = [r["abs_error_kmh"] for r in rows]
    k = [e for e in {(r["scenario"], r["second_impact_error_m"]) for r in rows} if e[1] is not None]
    return {
        "mean_abs_error_kmh": round(statistics.fmean(errs), 2), "max_abs_error_kmh": round(max(errs), 2),
        "within_10_pct": sum(r["rel_error_pct"] is not None and r["rel_error_pct"] <= 10 for r in rows),
        "count": len(rows), "converged_scenarios": len({r["scenario"] for r in rows if r["converged"]}),
        "scenarios": len({r["scenario"] for r in rows}),
        "second_impact_error_m": [min(e for _, e in k), max(e for _, e in k)] if k else None,
    }


def _f(v, fmt="{:.1f}"):
    return "-" if v is None else fmt.format(v)


def markdown(rows: list[dict], summaries: dict[str, dict]) -> str:
    """The table as markdown, one block per method, with summary rows."""
    out = []
    for method, s in summaries.items():
        out.append(f"### Method: {method}\n")
        out.append("| scenario | car | test km/h | ours km/h | paper km/h | abs err | rel err % | paper abs err "
                   "| 2nd impact err m | paper 2nd err m | verdict |")
        out.append("|---|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            if r["method"] != method:
                continue
            out.append(f"| {r['scenario']} | {r['vehicle']} | {_f(r['measured_speed_kmh'])} | "
                       f"{_f(r['reconstructed_speed_kmh'])} | {_f(r['paper_speed_kmh'], '{:.0f}')} | "
                       f"{_f(r['abs_error_kmh'])} | {_f(r['rel_error_pct'])} | {_f(r['paper_abs_error_kmh'])} | "
                       f"{_f(r['second_impact_error_m'], '{:.2f}')} | {_f(r['paper_second_impact_error_m'], '{:.2f}')} | "
                       f"{r.get('verdict', 'converged' if r['converged'] else 'not_converged')} |")
        k = s.get("second_impact_error_m")
        out.append(f"\nmean absolute error {_f(s['mean_abs_error_kmh'])} km/h, worst {_f(s['max_abs_error_kmh'])} km/h, "
                   f"{s['within_10_pct']} of {s['count']} within 10 %, "
                   f"{s.get('converged_scenarios', 0)} of {s.get('scenarios', 0)} scenarios converged; "
                   f"second-impact centre error {'-' if not k else f'{k[0]:.2f}-{k[1]:.2f} m'}\n")
    return "\n".join(out)
