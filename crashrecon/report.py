"""Results as text tables and as JSON (the ``--json`` contract), shared by every command."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from sim.compare import RestError, rest_errors
from sim.scenario import Scenario
from sim.trajectory import Trajectory, impact_to_dict
from sim.vehicle import WHEEL_NAMES, Pose

RESULT_FORMAT = "crashrecon-result"
RESULT_VERSION = 1


def pose_dict(p: Pose | None) -> dict | None:
    """``{"x", "y", "heading_deg"}`` or ``None``."""
    return None if p is None else {"x": round(p.x, 4), "y": round(p.y, 4), "heading_deg": round(p.heading_deg, 3)}


def error_dict(e: RestError | None) -> dict | None:
    """A rest error with its inside-tolerance flags."""
    if e is None:
        return None
    return {"x": round(e.x, 4), "y": round(e.y, 4), "heading_deg": round(e.heading_deg, 3),
            "inside_tolerance": {"x": e.inside[0], "y": e.inside[1], "heading_deg": e.inside[2]}}


def wheels_text(w: tuple[bool, ...]) -> str:
    """Lock states as 'LF RF LR RR' bits with a name where one fits."""
    names = {(True,) * 4: "all locked", (False,) * 4: "all free", (True, True, False, False): "front locked",
             (False, False, True, True): "rear locked"}
    bits = "".join("1" if b else "0" for b in w)
    return f"{bits} ({names[tuple(w)]})" if tuple(w) in names else bits


def simulation_dict(scn: Scenario, traj: Trajectory, speeds_kmh: dict[str, float],
                    assumptions: dict, trajectory_every: int = 1) -> dict:
    """The JSON document of one forward simulation."""
    errs = rest_errors(traj, scn)
    vehicles = {}
    for c, v in enumerate(scn.vehicles):
        vehicles[v.id] = {
            "pre_impact_speed_kmh": round(speeds_kmh[v.id], 4),
            "wheels_locked": list(traj.wheels_locked[c]),
            "rest": pose_dict(traj.rest_pose(c)), "at_rest": traj.at_rest[c],
            "measured_rest": pose_dict(v.rest), "rest_error": error_dict(errs[v.id]),
        }
        if v.measured_speed_kmh is not None:
            vehicles[v.id]["measured_speed_kmh"] = v.measured_speed_kmh
    return {
        "format": RESULT_FORMAT, "version": RESULT_VERSION, "scenario": scn.name,
        "scenario_file": scn.source, "impacts": [impact_to_dict(e) for e in traj.impacts],
        "vehicles": vehicles, "assumptions": assumptions, "notes": list(traj.notes),
        "trajectory": traj.to_dict(every=trajectory_every),
    }


def format_impacts(scn: Scenario, traj: Trajectory) -> list[str]:
    """One line per impact: time, centre, delta-V, energy, restitution."""
    lines = []
    a, b = scn.ids
    if not traj.impacts:
        lines.append("no impact resolved")
    for e in traj.impacts:
        span = f"-{e.end_time_s:.3f}" if e.end_time_s is not None else ""
        merged = f", {e.contacts} impulses" if e.contacts > 1 else ""
        gain = "  ENERGY GAIN: restitution pair unphysical here" if e.energy_gain else ""
        lines.append(f"impact {e.index}  t={e.time_s:.3f}{span} s  centre ({e.center[0]:.2f}, {e.center[1]:.2f}) m  "
                     f"dV {a} {e.delta_v_kmh(a):.1f} km/h, {b} {e.delta_v_kmh(b):.1f} km/h  "
                     f"energy {e.energy_dissipated_j / 1000:.1f} kJ  "
                     f"(e_n {e.restitution_normal:.2f}, e_t {e.restitution_tangential:.2f}{merged}){gain}")
    return lines


def format_rest_table(scn: Scenario, traj: Trajectory) -> list[str]:
    """Simulated against measured rest poses, with errors marked against the tolerance."""
    tol = scn.tolerance
    errs = rest_errors(traj, scn)
    lines = [f"{'car':<4}{'simulated rest (x, y, heading)':<34}{'measured':<28}error "
             f"(tolerance {tol.x:g} m, {tol.y:g} m, {tol.heading_deg:g} deg)"]
    for c, v in enumerate(scn.vehicles):
        p = traj.rest_pose(c)
        sim = f"{p.x:7.2f} {p.y:7.2f} {p.heading_deg:8.1f}"
        moving = "" if traj.at_rest[c] else "  (still moving)"
        e = errs[v.id]
        if e is None:
            lines.append(f"{v.id:<4}{sim:<34}{'-':<28}-{moving}")
            continue
        m = v.rest
        mark = lambda ok: "ok" if ok else "OUT"  # noqa: E731
        err = (f"{e.x:+.2f} {mark(e.inside[0])}, {e.y:+.2f} {mark(e.inside[1])}, "
               f"{e.heading_deg:+.1f} {mark(e.inside[2])}")
        lines.append(f"{v.id:<4}{sim:<34}{m.x:7.2f} {m.y:7.2f} {m.heading_deg:8.1f}     {err}{moving}")
    return lines


def write_json(path: str | Path, obj: dict) -> None:
    """Write JSON atomically: a temporary file in the same folder, renamed when complete."""
    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", dir=str(p.parent or "."))
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(obj, f, indent=1)
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


WHEEL_ORDER = " ".join(WHEEL_NAMES)
