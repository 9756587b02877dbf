"""One self-contained HTML page to hand over: the scenario and its assumptions, the trajectory
plate and the animation (embedded), the speeds with their intervals and verdict, the impacts,
the rest poses against the measured ones, and the notes. No external links: it reads offline and
prints. Built from the result document (the ``--json`` contract), so page and JSON agree.

Every number a reader (or a test) may want to check carries ``data-key`` naming where it comes
from in the JSON, e.g. ``vehicles.A.pre_impact_speed_kmh``.
"""

from __future__ import annotations

import base64
import html

from sim.vehicle import lock_bits

from .report import num_text

STYLE = """
body { font-family: sans-serif; margin: 2em; color: #222; max-width: 60em; }
h1 { font-size: 1.4em; } h2 { font-size: 1.1em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.6em 0; } td, th { border: 1px solid #bbb; padding: 0.2em 0.6em; }
th { background: #eee; text-align: left; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
.verdict { font-weight: bold; } .out { color: #b00; font-weight: bold; } img { max-width: 100%; }
@media print { body { margin: 0.5em; } img { page-break-inside: avoid; } }
"""


def _e(v) -> str:
    return html.escape(str(v))


def _num(v, digits: int = 1, key: str | None = None) -> str:
    text = num_text(v, digits)
    attr = f' data-key="{_e(key)}"' if key else ""
    return f'<td class="num"{attr}>{text}</td>'


def _image(data: bytes | None, mime: str, alt: str) -> str:
    if not data:
        return ""
    return f'<p><img alt="{_e(alt)}" src="data:{mime};base64,{base64.b64encode(data).decode()}"></p>'


def _row(cells: list[str]) -> str:
    return "<tr>" + "".join(cells) + "</tr>"


def _head(title: str) -> list[str]:
    return [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{_e(title)}</title>",
            f"<style>{STYLE}</style></head><body>", f"<h1>{_e(title)}</h1>"]


def _result_body(doc: dict, plate_png: bytes | None, animation_gif: bytes | None) -> list[str]:
    out = [_speeds(doc), _impacts(doc), _rest(doc), "<h2>Pictures</h2>",
           _image(plate_png, "image/png", "trajectory plate"), _image(animation_gif, "image/gif", "animation"),
           _assumptions(doc)]
    notes = doc.get("notes") or []
    if notes:
        out.append("<h2>Notes</h2><ul>" + "".join(f"<li>{_e(n)}</li>" for n in notes) + "</ul>")
    return out


def build(doc: dict, plate_png: bytes | None = None, animation_gif: bytes | None = None) -> str:
    """The page for a result document (simulation or reconstruction)."""
    name = doc.get("scenario", "")
    method = doc.get("method")
    title = f"{name}: {method} reconstruction" if method else f"{name}: forward simulation"
    out = _head(title) + [f"<p>Scenario file: {_e(doc.get('scenario_file', '-'))}</p>"]
    if method:
        out.append(f'<p class="verdict" data-key="verdict">{_e(doc.get("verdict", "-"))}</p>')
    out += _result_body(doc, plate_png, animation_gif)
    out.append("</body></html>")
    return "\n".join(x for x in out if x)


def build_uncertainty(doc: dict, chart_png: bytes | None, nominal_doc: dict, plate_png: bytes | None = None,
                      animation_gif: bytes | None = None) -> str:
    """The page for an uncertainty study: its ranges, inputs and sensitivities, the chart, then the
    nominal reconstruction it started from (``nominal_doc``, a reconstruction document)."""
    eng = doc["engine"]
    out = _head(f"{doc['scenario']}: uncertainty") + [
        f"<p>Scenario file: {_e(doc.get('scenario_file', '-'))}</p>",
        f'<p><span data-key="samples">{doc["samples"]}</span> samples, seed <span data-key="seed">{doc["seed"]}</span>, '
        f'<span data-key="converged_samples">{doc["converged_samples"]}</span> fit inside the tolerance; '
        f"{eng['workers']} workers ({_e(eng['kind'])}: {_e(eng['scheduler'])}), {doc['wall_time_s']:.1f} s.</p>",
        "<h2>Speed ranges</h2><table><tr><th>car</th><th>median km/h</th><th>5 % km/h</th><th>95 % km/h</th>"
        "<th>mean km/h</th><th>sd km/h</th><th>share of samples that fit</th><th>nominal km/h</th>"
        "<th>measured km/h (scoring only)</th></tr>"]
    for vid, v in doc["vehicles"].items():
        sp = v["speed_kmh"]
        cells = [f"<td>{_e(vid)}</td>"] + [_num(sp[k], 1, f"vehicles.{vid}.speed_kmh.{k}")
                                           for k in ("median", "p05", "p95", "mean", "sd")]
        cells += [_num(v["fit_share"], 2, f"vehicles.{vid}.fit_share"),
                  _num(v["nominal_speed_kmh"], 1, f"vehicles.{vid}.nominal_speed_kmh"),
                  _num(v.get("measured_speed_kmh"), 1, f"vehicles.{vid}.measured_speed_kmh")]
        out.append(_row(cells))
    out.append("</table>")
    out.append("<h2>Inputs that vary</h2><table><tr><th>input</th><th>distribution</th><th>from</th></tr>")
    for d in doc["inputs"]:
        dist = (f"uniform [{d['lo']:.6g}, {d['hi']:.6g}]" if d["kind"] == "uniform"
                else f"normal mean {d['mean']:.6g}, sd {d['sd']:.4g}")
        out.append(_row([f"<td>{_e(d['name'])}</td>", f"<td>{_e(dist)}</td>", f"<td>{_e(d['origin'])}</td>"]))
    out.append("</table>")
    out.append("<h2>What drives each speed</h2><p>Spearman rank correlation of each input with the car's speed, "
               "over the samples that fit, strongest first.</p>")
    for vid, rows in doc["sensitivity"].items():
        out.append(f"<table><tr><th>input</th><th>rank correlation with {_e(vid)}</th></tr>")
        for k, r in enumerate(rows):
            out.append(_row([f"<td>{_e(r['input'])}</td>", _num(r["rank_correlation"], 2, f"sensitivity.{vid}.{k}.rank_correlation")]))
        out.append("</table>")
    out.append(_image(chart_png, "image/png", "speed histograms and sensitivities"))
    if doc.get("modes"):
        out.append("<p>Lock states that fit, per start: " + ", ".join(
            f"{_e(m['wheels'])} in {m['samples']} samples" for m in doc["modes"]) + ".</p>")
    notes = doc.get("notes") or []
    if notes:
        out.append("<h2>What the ranges mean</h2><ul>" + "".join(f"<li>{_e(n)}</li>" for n in notes) + "</ul>")
    out.append(f"<h2>Nominal reconstruction ({_e(nominal_doc.get('verdict', '-'))})</h2>")
    out += _result_body(nominal_doc, plate_png, animation_gif)
    out.append("</body></html>")
    return "\n".join(x for x in out if x)


def _speeds(doc: dict) -> str:
    rows = ["<h2>Speeds</h2><table><tr><th>car</th><th>pre-impact speed km/h</th><th>interval inside the "
            "tolerance km/h</th><th>measured km/h (scoring only)</th><th>wheels LF RF LR RR</th></tr>"]
    for vid, v in doc.get("vehicles", {}).items():
        iv = v.get("speed_interval_kmh")
        ivs = "-" if not iv else f"{iv[0]:.1f} - {iv[1]:.1f}"
        bits = lock_bits(v.get("wheels_locked", []))
        src = " (inferred)" if v.get("wheels_inferred") else ""
        rows.append(_row([f"<td>{_e(vid)}</td>", _num(v.get("pre_impact_speed_kmh"), 1, f"vehicles.{vid}.pre_impact_speed_kmh"),
                          f'<td data-key="vehicles.{_e(vid)}.speed_interval_kmh">{_e(ivs)}</td>',
                          _num(v.get("measured_speed_kmh"), 1, f"vehicles.{vid}.measured_speed_kmh"),
                          f"<td>{bits}{src}</td>"]))
    return "\n".join(rows) + "</table>"


def _impacts(doc: dict) -> str:
    impacts = doc.get("impacts", [])
    if not impacts:
        return "<h2>Impacts</h2><p>No impact resolved.</p>"
    ids = list(doc.get("vehicles", {}))
    head = "".join(f"<th>dV {i} km/h</th><th>PDOF {i} deg</th><th>EES {i} km/h</th>" for i in ids)
    rows = ["<h2>Impacts</h2><table><tr><th>impact</th><th>time s</th><th>centre x, y m</th>" + head +
            "<th>energy dissipated kJ</th><th>achieved e_n</th></tr>"]
    for k, e in enumerate(impacts):
        cells = [f"<td>{e['index']}</td>", _num(e.get("time_s"), 3, f"impacts.{k}.time_s"),
                 f'<td data-key="impacts.{k}.center">{num_text(e["center"][0], 2)}, {num_text(e["center"][1], 2)}</td>']
        for i in ids:
            cells += [_num(e["delta_v_kmh"].get(i), 1, f"impacts.{k}.delta_v_kmh.{i}"),
                      _num((e.get("pdof_deg") or {}).get(i), 0, f"impacts.{k}.pdof_deg.{i}"),
                      _num((e.get("ees_kmh") or {}).get(i), 1, f"impacts.{k}.ees_kmh.{i}")]
        ach = (e.get("achieved_restitution") or {}).get("normal")
        cells += [_num(e["energy_dissipated_j"] / 1000.0, 1, f"impacts.{k}.energy_dissipated_kj"),
                  _num(ach, 2, f"impacts.{k}.achieved_restitution.normal")]
        rows.append(_row(cells))
    basis = impacts[0].get("ees_basis")
    note = f"<p>EES: the dissipated energy split by {_e(basis)}.</p>" if basis else ""
    return "\n".join(rows) + "</table>" + note


def _rest(doc: dict) -> str:
    rows = ["<h2>Rest poses</h2><table><tr><th>car</th><th>simulated x, y m, heading deg</th>"
            "<th>measured</th><th>error x m</th><th>error y m</th><th>error heading deg</th></tr>"]
    for vid, v in doc.get("vehicles", {}).items():
        s, m, err = v.get("rest"), v.get("measured_rest"), v.get("rest_error")
        sim = "-" if not s else f"{num_text(s['x'], 2)}, {num_text(s['y'], 2)}, {num_text(s['heading_deg'], 1)}"
        meas = "-" if not m else f"{num_text(m['x'], 2)}, {num_text(m['y'], 2)}, {num_text(m['heading_deg'], 1)}"
        cells = [f"<td>{_e(vid)}</td>", f"<td>{sim}</td>", f"<td>{meas}</td>"]
        for k, d in (("x", 2), ("y", 2), ("heading_deg", 1)):
            val = None if not err else err[k]
            cell = _num(val, d, f"vehicles.{vid}.rest_error.{k}")
            if err and not err["inside_tolerance"][k]:
                cell = cell.replace('class="num"', 'class="num out"')
            cells.append(cell)
        rows.append(_row(cells))
    tol = doc.get("tolerance")
    cap = "" if not tol else (f'<p data-key="tolerance">Tolerance: {tol["x"]:g} m, {tol["y"]:g} m, '
                              f'{tol["heading_deg"]:g} deg; errors outside it are marked in red.</p>')
    return "\n".join(rows) + "</table>" + cap


def _assumptions(doc: dict) -> str:
    a = doc.get("assumptions") or {}
    items = []
    for key in ("dt_s", "crush", "engine", "friction", "rolling_resistance"):
        if key in a:
            items.append(f"<li>{_e(key)}: {_e(a[key])}</li>")
    fi = a.get("first_impact")
    if isinstance(fi, dict):
        items.append(f"<li>first impact: centre {_e(fi.get('center'))} from {_e(fi.get('center_source'))}, plane "
                     f"{_e(fi.get('plane_angle_deg'))} deg from {_e(fi.get('plane_source'))}, overlap "
                     f"{_e(fi.get('overlap_area_m2'))} m^2</li>")
    r = a.get("restitution")
    if r:
        items.append(f"<li>restitution: {_e(r)}</li>")
    for key in ("unknowns", "bounds", "fixed_restitution", "wheel_candidates", "start", "fit_impact_centre",
                "pre_impact_velocity", "lock_states"):
        if key in a:
            items.append(f"<li>{_e(key)}: {_e(a[key])}</li>")
    return "<h2>Assumptions</h2><ul>" + "".join(items) + "</ul>" if items else ""
