"""``crashrecon simulate``: forward simulation from given pre-impact speeds."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

from sim.models import name_of
from sim.scenario import Scenario, load_scenario
from sim.world import CRUSH_MODES, Motion, SimConfig, World, initial_velocity

from .. import report
from ..outputs import Outputs, printable
from .common import (CRUSH_HELP, DT_S, ENGINE_HELP, HEADING_DEG, PYMUNK_DT_S, SPEED_KMH, YAW_RATE_RAD_S,
                     UsageError, add_model_flag, animation_over_cap, capped_exit, check_outputs, model_settings,
                     number, pair, parse_wheels, per_car, refuse_energy_gain, warn)
from .from_result import read_result_inputs
from .same_scenario import check_same_scenario
from .media import add_media_flags, evidence, measured, write_media, write_report


def add_parser(sub) -> argparse.ArgumentParser:
    """The ``simulate`` subcommand, added to ``sub``."""
    p = sub.add_parser("simulate", allow_abbrev=False, help="forward simulation from given pre-impact speeds")
    p.add_argument("scenario", help="scenario file (TOML, format v1.2)")
    p.add_argument("--from", dest="from_result", metavar="RESULT.json",
                   help="start from everything a reconstruction result of this scenario fitted (speeds, wheels, "
                        "direction of travel, yaw rate, restitution, impact centre, step, crush); the other flags "
                        "override single values; refused when the scenario file changed since the result was made")
    p.add_argument("--allow-changed-scenario", action="store_true",
                   help="with --from: run the result even though the scenario file changed since (said in the output)")
    p.add_argument("--speed", action="append", metavar="ID=KMH",
                   help="pre-impact speed of a car, km/h (every car, unless --from gives them)")
    p.add_argument("--wheels", action="append", metavar="ID=STATE",
                   help="lock state: locked|free|front|rear or bits LF,RF,LR,RR like 1100 (needed where the scenario says unknown)")
    p.add_argument("--heading-of-travel", action="append", metavar="ID=DEG",
                   help="direction of the pre-impact velocity, degrees (default: the car's heading)")
    p.add_argument("--yaw-rate", action="append", metavar="ID=RAD_S", help="pre-impact yaw rate, rad/s")
    p.add_argument("--restitution", metavar="E_N,E_T", help="first impact's restitution (default: the scenario's, midpoint of a range)")
    p.add_argument("--second-restitution", metavar="E_N,E_T", help="restitution of later impacts")
    p.add_argument("--crush", choices=CRUSH_MODES, help=CRUSH_HELP + " (default split, or the --from result's)")
    add_model_flag(p)
    p.add_argument("--dt", type=float, help=f"time step, s (default {SimConfig().dt_s}; {PYMUNK_DT_S} with --engine pymunk)")
    p.add_argument("--engine", choices=("kernel", "pymunk"), default="kernel", help=ENGINE_HELP)
    p.add_argument("--json", metavar="OUT", help="write the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    add_media_flags(p)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Forward simulation from given pre-impact speeds."""
    scn = load_scenario(args.scenario)
    check_outputs(args, (args.scenario,) + ((args.from_result,) if args.from_result else ()))
    if args.allow_changed_scenario and not args.from_result:
        raise UsageError("--allow-changed-scenario: only with --from RESULT.json")
    base = read_result_inputs(args.from_result, scn) if args.from_result else None
    changed = None if base is None else check_same_scenario(args.from_result, base, scn, args.allow_changed_scenario)
    if base is not None:
        scn = scn.moved_impact_poses(base.pose_offsets).with_body_ends(base.body_ends)
    speeds = per_car(args.speed, "--speed", scn, number(*SPEED_KMH, "km/h"))
    wheels = per_car(args.wheels, "--wheels", scn, parse_wheels)
    headings = per_car(args.heading_of_travel, "--heading-of-travel", scn, number(*HEADING_DEG, "deg"))
    yaw = per_car(args.yaw_rate, "--yaw-rate", scn, number(*YAW_RATE_RAD_S, "rad/s"))
    e1 = pair(args.restitution, "--restitution") if args.restitution else None
    e2 = pair(args.second_restitution, "--second-restitution") if args.second_restitution else None
    given = Given(speeds, wheels, headings, yaw, e1, e2)
    if base is not None:
        speeds = {**base.speeds_kmh, **speeds}
        wheels = {**base.wheels, **wheels}
        headings = {**base.headings_deg, **headings}
        yaw = {**base.yaw_rates_rad_s, **yaw}
        e1 = e1 or base.restitution
        e2 = e2 or base.second_restitution
    missing = [v for v in scn.ids if v not in speeds]
    if missing:
        raise UsageError(f"--speed: give every car's pre-impact speed in km/h (missing: {', '.join(missing)})")
    world = World(scn, _config(args, base))
    warn(scn, world.first)
    locks = world.wheel_states(wheels)
    vel = tuple(initial_velocity(v, Motion(speeds[v.id], headings.get(v.id), yaw.get(v.id, 0.0)))
                for v in scn.vehicles)
    centre = None if base is None else base.first_centre
    traj = world.run(vel, locks, e1, e2, first_centre=centre, first_normal=None if base is None else base.first_normal)
    refuse_energy_gain(traj, f"{args.scenario} at --dt {world.config.dt_s:g}")
    capped = animation_over_cap(args, traj.duration_s)
    assumptions = simulation_assumptions(scn, world, locks, wheels, e1, e2, headings, yaw)
    if base is not None:
        assumptions["from_result"] = from_result_sources(args.from_result, base, given, scn)
        src = f"result {args.from_result}"
        for vid, w in assumptions["wheels_locked"].items():
            if vid not in given.wheels:
                w["source"] = src
        if given.e1 is None:
            assumptions["first_impact"]["restitution"]["source"] = src
        if given.e2 is None:
            assumptions["later_impacts"]["restitution"]["source"] = src
    if changed:
        assumptions["from_result"]["scenario_check"] = changed.removeprefix("warning: ")
        print(changed)
    _print_run(scn, traj, assumptions)
    with Outputs() as out:
        said = [f"wrote {printable(args.json)}"] if args.json else []
        doc = report.simulation_dict(scn, traj, speeds, assumptions) if (args.json or args.report) else None
        if args.json:
            report.write_json(out.stage(args.json), doc)
        said += write_media(args, out, traj, scn, speeds, f"{scn.name} (simulation)")
        said += write_report(args, out, doc, traj, measured(scn), f"{scn.name} (simulation)", speeds,
                             evidence(scn))
    for line in said:
        print(line)
    return capped_exit("simulate", capped)


def _config(args, base=None) -> SimConfig:
    """The simulation settings of the flags (then of a ``--from`` result, then the defaults); the
    step is checked here, before the world is built."""
    if args.dt is not None and not (math.isfinite(args.dt) and DT_S[0] <= args.dt <= DT_S[1]):
        raise UsageError(f"--dt {args.dt:g}: must lie in [{DT_S[0]:g}, {DT_S[1]:g}] s")
    default_dt = SimConfig().dt_s if args.engine == "kernel" else PYMUNK_DT_S
    if base is not None and base.dt_s is not None and args.engine == "kernel":
        default_dt = base.dt_s
    crush = args.crush or (base.crush if base is not None and base.crush else "split")
    return model_settings(args, None if base is None else base.model, dt_s=default_dt if args.dt is None else args.dt,
                          crush=crush, engine=args.engine)


@dataclass(frozen=True)
class Given:
    """What the command line itself gave (before a ``--from`` result fills the rest)."""

    speeds: dict
    wheels: dict
    headings: dict
    yaw: dict
    e1: tuple | None
    e2: tuple | None


def from_result_sources(path: str, base, given: Given, scn: Scenario) -> dict:
    """Which values came from the result and which the command line overrode."""
    over = [f"--speed {k}" for k in given.speeds] + [f"--wheels {k}" for k in given.wheels] + \
        [f"--heading-of-travel {k}" for k in given.headings] + [f"--yaw-rate {k}" for k in given.yaw] + \
        (["--restitution"] if given.e1 else []) + (["--second-restitution"] if given.e2 else [])
    return {"file": path, "method": base.method, "overridden": over,
            "speeds_kmh": {v.id: round(base.speeds_kmh[v.id], 3) for v in scn.vehicles},
            "impact_pose_offsets": {k: list(v) for k, v in base.pose_offsets.items()},
            "body_ends_m": {k: list(v) for k, v in base.body_ends.items()},
            "first_centre": None if base.first_centre is None else list(base.first_centre),
            "first_normal": None if base.first_normal is None else list(base.first_normal)}


def _print_run(scn: Scenario, traj, assumptions: dict) -> None:
    """The run on stdout: what it assumed, its impacts and where the cars came to rest."""
    print(f"{scn.name}: forward simulation, {scn.source}")
    for line in assumption_lines(assumptions):
        print(f"  {line}")
    for line in report.format_impacts(scn, traj):
        print(line)
    for line in report.format_rest_table(scn, traj):
        print(line)
    for n in traj.notes:
        print(f"note: {n}")


def simulation_assumptions(scn: Scenario, world: World, locks, wheels_given, e1, e2, headings, yaw) -> dict:
    """Every input the run used that the evidence did not fix, with where it came from."""
    from sim.vehicle import CORNERING_STIFFNESS_PER_N  # noqa: PLC0415

    def rest(spec, given, label):
        if given is not None:
            return {"e_n": given[0], "e_t": given[1], "source": "command line"}
        e_n, e_t = scn.restitution("first" if label == "impact" else "second")
        if spec is None:
            return {"e_n": e_n, "e_t": e_t, "source": f"default (scenario has no [{label}])"}
        src = []
        for name, r in (("e_n", spec.restitution_normal), ("e_t", spec.restitution_tangential)):
            src.append(f"{name} midpoint of [{r.lo:g}, {r.hi:g}]" if r.is_range else f"{name} from scenario")
        return {"e_n": e_n, "e_t": e_t, "source": ", ".join(src)}

    fi = world.first
    return {
        "dt_s": world.config.dt_s, "contact_substeps": world.config.held_substeps,
        "contact_time_tol_s": world.config.contact_time_tol_s,
        "engine": world.config.engine,
        "crush": world.config.crush, "model": name_of(world.config),
        "friction": scn.road.friction, "rolling_resistance": scn.road.rolling_resistance,
        "cornering_stiffness_per_n_per_rad": CORNERING_STIFFNESS_PER_N,
        "first_impact": {"center": list(fi.center), "center_source": fi.center_source,
                         "plane_angle_deg": round(fi.plane_angle_deg, 3), "plane_source": fi.plane_source,
                         "overlap_area_m2": round(fi.overlap_area_m2, 4),
                         "crush_lost_m2": {v.id: round(x, 4) for v, x in zip(scn.vehicles, fi.crush_lost_m2)},
                         "crush_stiffness": {v.id: v.crush_stiffness for v in scn.vehicles},
                         "restitution": rest(scn.impact, e1, "impact")},
        "later_impacts": {"restitution": rest(scn.second_impact, e2, "second_impact")},
        "wheels_locked": {v.id: {"LF_RF_LR_RR": list(locks[c]),
                                 "source": "command line" if v.id in (wheels_given or {}) else "scenario"}
                          for c, v in enumerate(scn.vehicles)},
        "pre_impact_velocity": {v.id: {"heading_of_travel_deg": headings.get(v.id, v.impact.heading_deg),
                                       "yaw_rate_rad_s": yaw.get(v.id, 0.0)} for v in scn.vehicles},
    }


def assumption_lines(a: dict) -> list[str]:
    """The assumptions dict as short lines for the terminal."""
    fi = a["first_impact"]
    r1, r2 = fi["restitution"], a["later_impacts"]["restitution"]
    lines = [
        f"engine {a['engine']}, model {a.get('model', 'held')}, step {a['dt_s'] * 1000:g} ms ({a.get('contact_substeps', 2)} parts while the bodies "
        f"touch; first touch of later contacts bisected to "
        f"{a['contact_time_tol_s'] * 1e6:g} us); "
        f"mu {a['friction']:g}, rolling resistance {a['rolling_resistance']:g}, "
        f"cornering stiffness {a['cornering_stiffness_per_n_per_rad']:g}/rad x load",
        f"first impact: centre {report.point_text(fi['center'])} m from {fi['center_source']}, "
        f"plane {fi['plane_angle_deg']:.1f} deg from {fi['plane_source']}, overlap {fi['overlap_area_m2']:.2f} m^2 "
        f"taken as crush ({a['crush']}: " + ", ".join(f"{k} loses {x:.2f} m^2" for k, x in fi["crush_lost_m2"].items()) + ")",
        f"restitution first impact e_n {r1['e_n']:.3g}, e_t {r1['e_t']:.3g} ({r1['source']}); "
        f"later impacts e_n {r2['e_n']:.3g}, e_t {r2['e_t']:.3g} ({r2['source']})",
    ]
    for vid, w in a["wheels_locked"].items():
        lines.append(f"wheels {vid} (LF RF LR RR): {report.wheels_text(tuple(w['LF_RF_LR_RR']))}, {w['source']}")
    fr = a.get("from_result")
    if fr is not None:
        sp = ", ".join(f"{k} {x:.1f}" for k, x in fr["speeds_kmh"].items())
        lines.append(f"from {fr['file']} ({fr['method']} result, speeds {sp} km/h): every fitted value"
                     + (f" except {', '.join(fr['overridden'])} (command line)" if fr["overridden"] else "")
                     + ("" if fr["first_centre"] is None else
                        f"; first impact centre {report.point_text(fr['first_centre'])} m (fitted)")
                     + ("" if fr.get("first_normal") is None else
                        f"; first impulse along ({fr['first_normal'][0]:+.4f}, {fr['first_normal'][1]:+.4f}) (fitted)")
                     + "".join(f"; {k}'s impact pose moved by ({d[0]:+.3f} m, {d[1]:+.3f} m, {d[2]:+.2f} deg) (fitted)"
                               for k, d in fr.get("impact_pose_offsets", {}).items())
                     + "".join(f"; {k}'s bumpers moved out by {d[0]:+.3f} m (front) and {d[1]:+.3f} m (rear) (fitted)"
                               for k, d in fr.get("body_ends_m", {}).items()))
    return lines
