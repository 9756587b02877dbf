"""The ``crashrecon`` command line: simulate, reconstruct, uncertainty, validate, render.

Bad input of any kind ends with one line on stderr naming the file or flag and the field, exit
status 2, and nothing written.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from pathlib import Path

from sim.scenario import Scenario, ScenarioError, load_scenario
from sim.world import CRUSH_MODES, WHEEL_PRESETS, SimConfig, SimulationError, World, initial_velocity, Motion

from . import report
from .outputs import OutputError, Outputs, check_paths

EXIT_BAD_INPUT = 2


class UsageError(ValueError):
    """A command-line value that cannot be used."""


def _per_car(values: list[str] | None, flag: str, scn: Scenario, conv) -> dict:
    out = {}
    for item in values or []:
        if "=" not in item:
            raise UsageError(f"{flag} {item!r}: expected ID=VALUE, e.g. {flag} {scn.ids[0]}=...")
        vid, val = item.split("=", 1)
        if vid not in scn.ids:
            raise UsageError(f"{flag} {item!r}: no vehicle {vid!r} in {scn.source} (vehicles: {', '.join(scn.ids)})")
        if vid in out:
            raise UsageError(f"{flag} {item!r}: vehicle {vid} given twice")
        try:
            out[vid] = conv(val)
        except ValueError as e:
            raise UsageError(f"{flag} {item!r}: {e}") from None
    return out


def parse_wheels(text: str) -> tuple[bool, bool, bool, bool]:
    """``locked|free|front|rear`` or four bits LF,RF,LR,RR such as ``1100``."""
    t = text.strip().lower()
    if t in WHEEL_PRESETS:
        return WHEEL_PRESETS[t]
    bits = t.replace(",", "")
    if len(bits) == 4 and set(bits) <= {"0", "1"}:
        return tuple(b == "1" for b in bits)  # type: ignore[return-value]
    raise ValueError(f"wheel state {text!r}: use locked, free, front, rear or four bits LF,RF,LR,RR like 1100")


def _number(lo: float, hi: float, unit: str = ""):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise ValueError(f"{text!r} is not a number") from None
        if v != v or v in (float("inf"), float("-inf")):
            raise ValueError(f"{text!r} is not finite")
        if not lo <= v <= hi:
            raise ValueError(f"must lie in [{lo:g}, {hi:g}]{' ' + unit if unit else ''}")
        return v
    return conv


SPEED_KMH = (0.0, 300.0)
YAW_RATE_RAD_S = (-10.0, 10.0)
HEADING_DEG = (-3600.0, 3600.0)
SIDESLIP_DEG = (-90.0, 90.0)
DT_S = (1e-4, 0.05)
PYMUNK_DT_S = 0.001
"""Default step of the pymunk engine (semi-implicit Euler wants a smaller one than Heun)."""
ENGINE_HELP = ("what moves the bodies: kernel (the compiled integrator, default) or pymunk (pymunk's own "
               "Space.step with the same tyre forces and impulses, dt 1 ms by default; a check, much slower)")


def _pair(text: str, flag: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        e_n, e_t = (float(p) for p in parts)
    except ValueError:
        raise UsageError(f"{flag} {text!r}: expected E_N,E_T such as 0.1,-0.5") from None
    if not 0.0 <= e_n <= 1.0 or not -1.0 <= e_t <= 1.0:
        raise UsageError(f"{flag} {text!r}: e_n must lie in [0, 1] and e_t in [-1, 1]")
    return e_n, e_t


def _check_outputs(args, inputs: tuple[str, ...] = (), max_duration_s: float | None = None) -> None:
    # every output setting is checked before any work, so a bad one leaves nothing written
    if getattr(args, "fps", None) is not None and not 1 <= args.fps <= 120:
        raise UsageError(f"--fps {args.fps}: must lie between 1 and 120")
    sf = getattr(args, "speed_factor", None)
    if sf is not None and not (math.isfinite(sf) and 0.05 <= sf <= 50):
        raise UsageError(f"--speed-factor {sf:g}: must lie between 0.05 and 50")
    for flag in ("gif", "mp4", "png"):
        path = getattr(args, flag, None)
        if path is not None and Path(path).suffix.lower() != f".{flag}":
            raise UsageError(f"--{flag} {path}: the file name must end in .{flag}")
    if max_duration_s is not None:
        _check_frames(args, max_duration_s)
    report_path = getattr(args, "report", None)
    if report_path is not None and Path(report_path).suffix.lower() not in (".html", ".htm"):
        raise UsageError(f"--report {report_path}: the file name must end in .html")
    flags = {f"--{f}": getattr(args, f, None) for f in ("json", "gif", "mp4", "png", "markdown", "report")}
    try:
        check_paths(flags, inputs)
    except OutputError as e:
        raise UsageError(str(e)) from None


def _check_frames(args, duration_s: float) -> None:
    """Refuse an animation longer than the frame cap, judged on the motion's real duration (known
    up front for a saved result, after the run for a simulation), before anything is written."""
    from render.animation import MAX_FRAMES, frame_count  # noqa: PLC0415

    animated = [f"--{f} {getattr(args, f)}" for f in ("gif", "mp4", "report") if getattr(args, f, None)]
    if not animated:
        return
    n = frame_count(duration_s, args.fps, args.speed_factor)
    if n > MAX_FRAMES:
        raise UsageError(f"{animated[0]}: {n} frames for the {duration_s:.2f} s of motion at --fps {args.fps} and "
                         f"--speed-factor {args.speed_factor:g}, more than {MAX_FRAMES}; lower --fps or --speed-factor")


def _warn(*sources) -> None:
    """Unusual values, one line each on stderr (they do not stop the command)."""
    for src in sources:
        for w in getattr(src, "warnings", ()):
            print(f"warning: {w}", file=sys.stderr)


def _measured(scn: Scenario) -> dict:
    return {v.id: v.rest for v in scn.vehicles if v.rest is not None}


def _write_media(args, out: Outputs, traj, scn: Scenario, speeds: dict[str, float], label: str) -> list[str]:
    """Animations and the plate, to staged paths; returns the lines to print once written."""
    if not (args.gif or args.mp4 or args.png):
        return []
    from render import write_plate  # noqa: PLC0415 - pygame only when asked

    measured = _measured(scn)
    progress = None if not args.quiet else False
    said = []
    for path in (args.gif, args.mp4):
        if path:
            title = f"{label}: " + ", ".join(f"{k} {v:.1f} km/h" for k, v in speeds.items())
            n = write_animation_safe(traj, out.stage(path), args, measured, title, progress)
            said.append(f"wrote {path} ({n} frames, {args.fps} fps, speed factor {args.speed_factor:g})")
    if args.png:
        write_plate(traj, out.stage(args.png), measured_rest=measured, title=label, speeds_kmh=speeds,
                    **_evidence(scn))
        said.append(f"wrote {args.png}")
    return said


def _evidence(scn: Scenario) -> dict:
    """What the pictures show of the second impact's evidence."""
    marks = {v.id: tuple(v.mark_point()) for v in scn.vehicles if v.mark_point() is not None}
    return {"marks": marks, "measured_second_impact": scn.measured_second_impact}


def _page_pictures(args, traj, measured, title: str, speeds, evidence: dict) -> tuple[bytes, bytes]:
    """The plate (PNG) and the animation (GIF) a report page embeds, drawn for the page."""
    import tempfile  # noqa: PLC0415

    from render import write_plate  # noqa: PLC0415

    with tempfile.TemporaryDirectory() as tmp:
        plate, gif = Path(tmp) / "plate.png", Path(tmp) / "anim.gif"
        write_plate(traj, plate, measured_rest=measured, title=title, speeds_kmh=speeds, **evidence)
        write_animation_safe(traj, gif, args, measured, title, progress=False)
        return plate.read_bytes(), gif.read_bytes()


def _write_report(args, out: Outputs, doc: dict, traj, measured, title: str, speeds, evidence: dict) -> list[str]:
    """The self-contained HTML page, with the plate (the same evidence as ``--png``) and the
    animation embedded."""
    if not getattr(args, "report", None):
        return []
    from . import html_report  # noqa: PLC0415

    plate, gif = _page_pictures(args, traj, measured, title, speeds, evidence)
    report.write_text(out.stage(args.report), html_report.build(report.finite(doc), plate, gif))
    return [f"wrote {args.report}"]


def cmd_simulate(args) -> int:
    """Forward simulation from given pre-impact speeds."""
    scn = load_scenario(args.scenario)
    _check_outputs(args, (args.scenario,))
    speeds = _per_car(args.speed, "--speed", scn, _number(*SPEED_KMH, "km/h"))
    missing = [v for v in scn.ids if v not in speeds]
    if missing:
        raise UsageError(f"--speed: give every car's pre-impact speed in km/h (missing: {', '.join(missing)})")
    wheels = _per_car(args.wheels, "--wheels", scn, parse_wheels)
    headings = _per_car(args.heading_of_travel, "--heading-of-travel", scn, _number(*HEADING_DEG, "deg"))
    yaw = _per_car(args.yaw_rate, "--yaw-rate", scn, _number(*YAW_RATE_RAD_S, "rad/s"))
    if args.dt is not None and not (math.isfinite(args.dt) and DT_S[0] <= args.dt <= DT_S[1]):
        raise UsageError(f"--dt {args.dt:g}: must lie in [{DT_S[0]:g}, {DT_S[1]:g}] s")
    default_dt = SimConfig().dt_s if args.engine == "kernel" else PYMUNK_DT_S
    cfg = SimConfig(dt_s=default_dt if args.dt is None else args.dt, crush=args.crush, engine=args.engine)
    world = World(scn, cfg)
    _warn(scn, world.first)
    locks = world.wheel_states(wheels)
    e1 = _pair(args.restitution, "--restitution") if args.restitution else None
    e2 = _pair(args.second_restitution, "--second-restitution") if args.second_restitution else None
    vel = tuple(initial_velocity(v, Motion(speeds[v.id], headings.get(v.id), yaw.get(v.id, 0.0)))
                for v in scn.vehicles)
    traj = world.run(vel, locks, e1, e2)
    _check_frames(args, traj.duration_s)
    assumptions = simulation_assumptions(scn, world, locks, wheels, e1, e2, headings, yaw)
    print(f"{scn.name}: forward simulation, {scn.source}")
    for line in assumption_lines(assumptions):
        print(f"  {line}")
    for line in report.format_impacts(scn, traj):
        print(line)
    for line in report.format_rest_table(scn, traj):
        print(line)
    for n in traj.notes:
        print(f"note: {n}")
    with Outputs() as out:
        said = [f"wrote {args.json}"] if args.json else []
        doc = report.simulation_dict(scn, traj, speeds, assumptions) if (args.json or args.report) else None
        if args.json:
            report.write_json(out.stage(args.json), doc)
        said += _write_media(args, out, traj, scn, speeds, f"{scn.name} (simulation)")
        said += _write_report(args, out, doc, traj, _measured(scn), f"{scn.name} (simulation)", speeds,
                              _evidence(scn))
    for line in said:
        print(line)
    return 0


def _progress(args, desc: str, unit: str = "sim"):
    from tqdm import tqdm  # noqa: PLC0415

    # tqdm's disable=None switches the bar off by itself when stderr is not a terminal
    return tqdm(total=0, desc=desc, unit=unit, file=sys.stderr, disable=True if args.quiet else None,
                leave=False, dynamic_ncols=True)


def _scenario_for_search(args) -> Scenario:
    """The scenario of a command that searches, its outputs checked and its evidence enough to start."""
    from search import SearchError, check_can_start  # noqa: PLC0415

    scn = load_scenario(args.scenario)
    _check_outputs(args, (args.scenario,))
    try:
        check_can_start(scn)
    except SearchError as e:
        raise UsageError(str(e)) from None
    return scn


def cmd_reconstruct(args) -> int:
    """Find the pre-impact speeds from the evidence."""
    from search import SearchOptions, reconstruct  # noqa: PLC0415

    scn = _scenario_for_search(args)
    wheels = _per_car(args.wheels, "--wheels", scn, parse_wheels)
    if args.max_evaluations is not None and args.max_evaluations < 10:
        raise UsageError(f"--max-evaluations {args.max_evaluations}: must be at least 10")
    engine_cfg = {} if args.engine == "kernel" else {"engine": "pymunk", "dt_s": PYMUNK_DT_S}
    sideslip = _per_car(args.sideslip, "--sideslip", scn, _number(*SIDESLIP_DEG, "deg"))
    if sideslip and args.method != "momentum":
        raise UsageError("--sideslip gives the momentum method its pre-impact directions of travel; use it with "
                         "--method momentum (the forward search fits them with --fit-sideslip)")
    opts = SearchOptions(fit_sideslip=args.fit_sideslip, fit_yaw_rate=args.fit_yaw_rate,
                         sideslip_deg=tuple(sideslip.items()),
                         fit_restitution=not args.fixed_restitution, config=SimConfig(crush=args.crush, **engine_cfg),
                         fit_impact_centre=args.fit_impact_centre, start=args.start,
                         **({"max_evaluations": args.max_evaluations} if args.max_evaluations else {}))
    _warn(scn, World(scn, opts.config).first)  # the impact poses must touch before anything starts
    with _progress(args, f"{scn.name} {args.method}") as bar:
        r = reconstruct(scn, args.method, opts, wheels, progress=bar)
    _check_frames(args, r.trajectory.duration_s)
    for line in report.format_reconstruction(r):
        print(line)
    with Outputs() as out:
        said = [f"wrote {args.json}"] if args.json else []
        doc = report.reconstruction_dict(r) if (args.json or args.report) else None
        if args.json:
            report.write_json(out.stage(args.json), doc)
        label = f"{scn.name} ({r.method} reconstruction, {r.verdict.replace('_', ' ')})"
        said += _write_media(args, out, r.trajectory, scn, r.speeds_kmh, label)
        said += _write_report(args, out, doc, r.trajectory, _measured(scn), label, r.speeds_kmh, _evidence(scn))
    for line in said:
        print(line)
    return 0


MAX_SAMPLES = 100_000


def _check_sampling(samples: int, seed: int, flag: str, lo: int) -> None:
    """The study's size and seed, refused before any work (a bad seed would otherwise fail on
    every worker, after the reconstructions)."""
    if not lo <= samples <= MAX_SAMPLES:
        off = " (off)" if lo == 0 else ""
        raise UsageError(f"{flag} {samples}: must lie between {lo}{off} and {MAX_SAMPLES} samples")
    if seed < 0:
        raise UsageError(f"--seed {seed}: must be 0 or more")


def _engine(args):
    """The engine the flags ask for (not started yet)."""
    from .engine import Engine  # noqa: PLC0415

    if getattr(args, "workers", None) is not None and not 1 <= args.workers <= 256:
        raise UsageError(f"--workers {args.workers}: must lie between 1 and 256")
    scheduler = getattr(args, "scheduler", None)
    if scheduler is not None and "://" not in scheduler:
        raise UsageError(f"--scheduler {scheduler}: expected an address such as tcp://host:8786")
    return Engine(workers=getattr(args, "workers", None), scheduler=scheduler)


def cmd_uncertainty(args) -> int:
    """Monte Carlo over the inputs that vary: speed ranges and what drives them."""
    from search import SearchOptions  # noqa: PLC0415
    from sim.inputs import varied_inputs  # noqa: PLC0415

    from . import study  # noqa: PLC0415

    scn = _scenario_for_search(args)
    _check_sampling(args.samples, args.seed, "--samples", lo=1)
    wheels = _per_car(args.wheels, "--wheels", scn, parse_wheels)
    inputs = varied_inputs(scn)
    if not inputs:
        raise UsageError(f"{args.scenario}: nothing varies: the file gives no distribution and its [uncertainty] "
                         "table sets every default to 0")
    opts = SearchOptions(config=SimConfig(crush=args.crush))
    _warn(scn, World(scn, opts.config).first)
    engine = _engine(args)
    print(f"{scn.name}: uncertainty, {scn.source}; {args.samples} samples, seed {args.seed}")
    for line in study.input_lines(scn, inputs):
        print(f"  {line}")
    with engine:
        print(f"  engine: Dask, {engine.info.describe()}", flush=True)
        with _progress(args, f"{scn.name} nominal") as bar, _progress(args, f"{scn.name} samples", "sample") as sbar:
            result = study.run_study(scn, engine, args.samples, args.seed, wheels, opts,
                                     nominal_progress=bar, sample_progress=sbar)
    doc = study.study_dict(result)
    for line in study.format_study(doc):
        print(line)
    for n in doc["notes"]:
        print(f"note: {n}")
    with Outputs() as out:
        said = []
        if args.json:
            report.write_json(out.stage(args.json), doc)
            said.append(f"wrote {args.json}")
        if args.png or args.report:
            chart = _study_chart(doc, out.stage(args.png) if args.png else None)
        if args.png:
            said.append(f"wrote {args.png}")
        if args.report:
            said += _write_study_report(args, out, doc, result, chart)
    for line in said:
        print(line)
    return 0


def _write_study_report(args, out: Outputs, doc: dict, result, chart: bytes) -> list[str]:
    """The study's page: ranges, inputs, sensitivities and ``chart``, then the nominal
    reconstruction with its plate and animation."""
    from . import html_report  # noqa: PLC0415

    r = result.nominal
    title = f"{r.scenario.name} (nominal forward reconstruction, {r.verdict.replace('_', ' ')})"
    plate, gif = _page_pictures(args, r.trajectory, _measured(r.scenario), title, r.speeds_kmh, _evidence(r.scenario))
    page = html_report.build_uncertainty(report.finite(doc), chart, report.finite(report.reconstruction_dict(r)),
                                         plate, gif)
    report.write_text(out.stage(args.report), page)
    return [f"wrote {args.report}"]


def _study_chart(doc: dict, path: Path | None) -> bytes:
    """The study's chart as PNG bytes, written to ``path`` as well when given."""
    import tempfile  # noqa: PLC0415

    from render.uncertainty_chart import write_uncertainty_chart  # noqa: PLC0415

    if path is not None:
        write_uncertainty_chart(doc, path)
        return Path(path).read_bytes()
    with tempfile.TemporaryDirectory() as tmp:
        write_uncertainty_chart(doc, Path(tmp) / "chart.png")
        return (Path(tmp) / "chart.png").read_bytes()


def cmd_validate(args) -> int:
    """Reconstruct every scenario with measured speeds and tabulate the errors; with
    ``--uncertainty N``, also whether each study's 5-95 % range holds the test speed."""
    import contextlib  # noqa: PLC0415

    from search import METHODS, SearchError, SearchOptions, check_can_start, reconstruct  # noqa: PLC0415

    from . import validate  # noqa: PLC0415

    _check_sampling(args.uncertainty, args.seed, "--uncertainty", lo=0)
    scenarios = [load_scenario(p) for p in args.scenarios]
    for scn in scenarios:
        try:
            check_can_start(scn)
        except SearchError as e:
            raise UsageError(str(e)) from None
        _warn(scn, World(scn).first)
    _check_outputs(args, tuple(args.scenarios))
    usable = [s for s in scenarios if validate.has_measurements(s)]
    skipped = [s.source for s in scenarios if not validate.has_measurements(s)]
    methods = list(METHODS) if args.method in ("both", "all") else [args.method]
    opts = SearchOptions(config=SimConfig(crush=args.crush))
    engine = _engine(args) if (args.workers or args.scheduler or args.uncertainty) else None
    results: dict = {}

    def said(r) -> None:
        print(f"{r.scenario.name} [{r.method}]: " + ", ".join(f"{k} {v:.1f} km/h" for k, v in r.speeds_kmh.items())
              + f", {r.verdict}, {r.wall_time_s:.1f} s", flush=True)

    coverage = []
    with engine or contextlib.nullcontext():
        if engine is not None:
            print(f"engine: Dask, {engine.info.describe()}", flush=True)
            jobs = [(scn, m) for m in methods for scn in usable]
            with _progress(args, "reconstructions", "run") as bar:
                bar.total = len(jobs)
                done = engine.map(validate.reconstruct_task, opts, jobs, on_result=lambda r: (bar.update(1), said(r)))
            results = {(r.scenario.source, r.method): r for r in done}
        else:
            for method in methods:
                for scn in usable:
                    with _progress(args, f"{scn.name} {method}") as bar:
                        results[(scn.source, method)] = r = reconstruct(scn, method, opts, progress=bar)
                    said(r)
        if args.uncertainty:
            coverage = _coverage(args, engine, usable, results, opts)
    rows = [row for method in methods for scn in usable for row in validate.rows_for(results[(scn.source, method)])]
    summaries = {m: validate.summary([r for r in rows if r["method"] == m]) for m in methods}
    md = validate.markdown(rows, summaries)
    doc = {"rows": rows, "summary": summaries[methods[0]], "summary_by_method": summaries,
           "skipped": skipped}
    if args.uncertainty:
        cov_summary = validate.coverage_summary(coverage)
        md += "\n" + validate.coverage_markdown(coverage, cov_summary)
        doc["uncertainty"] = {"samples": args.uncertainty, "seed": args.seed, "rows": coverage, "summary": cov_summary}
    print()
    print(md)
    for s in skipped:
        print(f"skipped {s}: no measured speeds")
    with Outputs() as out:
        report.write_json(out.stage(args.json), doc)
        report.write_text(out.stage(args.markdown), md + "\n")
    print(f"wrote {args.json} and {args.markdown}")
    return 0


def _coverage(args, engine, usable, results: dict, opts) -> list[dict]:
    """An uncertainty study per scenario around its forward reconstruction, and whether each
    study's 5-95 % range holds the test speeds (a row per car)."""
    from . import study, validate  # noqa: PLC0415

    coverage = []
    for scn in usable:
        nominal = results.get((scn.source, "forward"))
        with _progress(args, f"{scn.name} nominal") as bar, _progress(args, f"{scn.name} samples", "sample") as sbar:
            st = study.run_study(scn, engine, args.uncertainty, args.seed, options=opts, nominal=nominal,
                                 nominal_progress=bar, sample_progress=sbar)
        doc = study.study_dict(st)
        coverage += validate.coverage_rows(doc)
        print(f"{scn.name} [uncertainty]: " + ", ".join(
            f"{vid} {study.span_text(v['speed_kmh'])}" for vid, v in doc["vehicles"].items()) +
            f", {doc['converged_samples']} of {doc['samples']} samples fit, {st.wall_time_s:.1f} s", flush=True)
    return coverage


def cmd_render(args) -> int:
    """Draw a saved result again."""
    from render import parse_result, read_json  # noqa: PLC0415
    from search.uncertainty import FORMAT as STUDY_FORMAT  # noqa: PLC0415

    if not (args.gif or args.mp4 or args.png or args.report):
        raise UsageError("give at least one of --gif, --mp4, --png, --report")
    _check_outputs(args, (args.result,))
    doc = read_json(args.result)
    if isinstance(doc, dict) and doc.get("format") == STUDY_FORMAT:
        return _render_study(args, doc)
    data = parse_result(doc, str(Path(args.result)))
    _check_outputs(args, (args.result,), data.trajectory.duration_s)
    measured = {k: v for k, v in data.measured_rest.items() if v is not None}
    progress = None if not args.quiet else False
    title = _title_with_verdict(data.title, doc.get("verdict"))
    said = []
    with Outputs() as out:
        for path in (args.gif, args.mp4):
            if path:
                n = write_animation_safe(data.trajectory, out.stage(path), args, measured, title, progress)
                said.append(f"wrote {path} ({n} frames, {args.fps} fps, speed factor {args.speed_factor:g})")
        if args.png:
            from render import write_plate  # noqa: PLC0415
            write_plate(data.trajectory, out.stage(args.png), measured_rest=measured, title=title,
                        speeds_kmh=data.speeds_kmh, marks=data.marks,
                        measured_second_impact=data.measured_second_impact)
            said.append(f"wrote {args.png}")
        if args.report:
            said += _write_report(args, out, doc, data.trajectory, measured, title, data.speeds_kmh,
                                  {"marks": data.marks, "measured_second_impact": data.measured_second_impact})
    for line in said:
        print(line)
    return 0


def _title_with_verdict(title: str, verdict) -> str:
    """A reconstruction's picture title says its verdict: a plate of a search that found no fit
    must not look like one of a fit."""
    if not (isinstance(verdict, str) and verdict and title.endswith(" reconstruction)")):
        return title
    return f"{title[:-1]}, {verdict.replace('_', ' ')})"


def _render_study(args, doc: dict) -> int:
    """An uncertainty study's chart drawn again (it holds no trajectory to animate)."""
    from render.uncertainty_chart import write_uncertainty_chart  # noqa: PLC0415

    if args.gif or args.mp4 or args.report:
        raise UsageError(f"{args.result}: an uncertainty study has no trajectory to animate or report; "
                         "use --png for its chart (uncertainty --report writes the page)")
    vehicles = doc.get("vehicles")
    if not isinstance(vehicles, dict) or len(vehicles) != 2:
        raise UsageError(f"{args.result}: damaged result file: vehicles must hold the two cars of the study")
    try:
        with Outputs() as out:
            write_uncertainty_chart(doc, out.stage(args.png))
    except KeyError as e:
        raise UsageError(f"{args.result}: damaged result file: not a complete uncertainty study (missing {e})") from None
    except (TypeError, IndexError, ValueError, AttributeError, OverflowError) as e:
        # a value of the wrong kind where the chart reads a number, a list or a table
        raise UsageError(f"{args.result}: damaged result file: {' '.join(str(e).split())[:160]}") from None
    print(f"wrote {args.png}")
    return 0


def write_animation_safe(traj, path, args, measured, title, progress) -> int:
    """An animation with the command line's frame rate and speed factor."""
    from render import write_animation  # noqa: PLC0415

    return write_animation(traj, path, fps=args.fps, speed_factor=args.speed_factor, measured_rest=measured,
                           title=title, progress=progress)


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
        "dt_s": world.config.dt_s, "contact_time_tol_s": world.config.contact_time_tol_s,
        "engine": world.config.engine,
        "crush": world.config.crush,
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
        f"engine {a['engine']}, step {a['dt_s'] * 1000:g} ms (first touch of later contacts bisected to "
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
    return lines


CRUSH_HELP = ("how the first impact's overlap becomes crush: split (default: taken once, shared between the "
              "cars along the impact plane in inverse proportion to their crush_stiffness) or full (cut out of "
              "both cars, which counts it twice; for comparison)")


def _add_media_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--report", metavar="OUT.html",
                   help="write one self-contained HTML page (plate and animation embedded) to hand over")
    p.add_argument("--gif", metavar="PATH", help="write an animation (GIF)")
    p.add_argument("--mp4", metavar="PATH", help="write an animation (MP4, needs imageio-ffmpeg)")
    p.add_argument("--png", metavar="PATH", help="write a trajectory plate (PNG)")
    p.add_argument("--fps", type=int, default=25, help="animation frames per second (default 25)")
    p.add_argument("--speed-factor", type=float, default=1.0,
                   help="slow-motion factor: 2 plays at half speed (default 1, real time)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with all subcommands."""
    ap = argparse.ArgumentParser(prog="crashrecon", description="Reconstruct two-car collisions with a second impact.",
                                 allow_abbrev=False)
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("simulate", allow_abbrev=False, help="forward simulation from given pre-impact speeds")
    p.add_argument("scenario", help="scenario file (TOML, format v1.1)")
    p.add_argument("--speed", action="append", metavar="ID=KMH", help="pre-impact speed of a car, km/h (every car)")
    p.add_argument("--wheels", action="append", metavar="ID=STATE",
                   help="lock state: locked|free|front|rear or bits LF,RF,LR,RR like 1100 (needed where the scenario says unknown)")
    p.add_argument("--heading-of-travel", action="append", metavar="ID=DEG",
                   help="direction of the pre-impact velocity, degrees (default: the car's heading)")
    p.add_argument("--yaw-rate", action="append", metavar="ID=RAD_S", help="pre-impact yaw rate, rad/s")
    p.add_argument("--restitution", metavar="E_N,E_T", help="first impact's restitution (default: the scenario's, midpoint of a range)")
    p.add_argument("--second-restitution", metavar="E_N,E_T", help="restitution of later impacts")
    p.add_argument("--crush", choices=CRUSH_MODES, default="split", help=CRUSH_HELP)
    p.add_argument("--dt", type=float, help=f"time step, s (default {SimConfig().dt_s}; {PYMUNK_DT_S} with --engine pymunk)")
    p.add_argument("--engine", choices=("kernel", "pymunk"), default="kernel", help=ENGINE_HELP)
    p.add_argument("--json", metavar="OUT", help="write the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    _add_media_flags(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("reconstruct", allow_abbrev=False, help="find the pre-impact speeds that reproduce the rest poses")
    p.add_argument("scenario", help="scenario file (TOML, format v1.1) with rest poses")
    p.add_argument("--method", choices=("forward", "staged", "momentum"), default="forward",
                   help="forward Nelder-Mead search (default), the paper's staged method, or the momentum method "
                        "(run-out inversion and conservation of momentum)")
    p.add_argument("--wheels", action="append", metavar="ID=STATE",
                   help="lock state of a car (overrides the scenario; unknown ones are inferred)")
    p.add_argument("--fit-sideslip", action="store_true", help="also fit each car's direction of travel")
    p.add_argument("--fit-yaw-rate", action="store_true", help="also fit each car's pre-impact yaw rate")
    p.add_argument("--sideslip", action="append", metavar="ID=DEG",
                   help="momentum method: a car's pre-impact direction of travel off its heading, deg CCW "
                        "(e.g. from pre-impact tyre marks; default 0)")
    p.add_argument("--engine", choices=("kernel", "pymunk"), default="kernel", help=ENGINE_HELP)
    p.add_argument("--fit-impact-centre", action="store_true",
                   help="also fit where along the impact plane (inside the overlap) the first impulse acts")
    p.add_argument("--start", choices=("estimate", "momentum"), default="estimate",
                   help="forward search start: estimate (momentum with run-out distances, grid, lock-state "
                        "screening; default) or momentum (the momentum method's speeds, lock states and centre)")
    p.add_argument("--fixed-restitution", action="store_true",
                   help="use the midpoints of restitution ranges instead of fitting them")
    p.add_argument("--crush", choices=CRUSH_MODES, default="split", help=CRUSH_HELP)
    p.add_argument("--max-evaluations", type=int, metavar="N",
                   help="simulations per full search of one lock-state combination (default 1200)")
    p.add_argument("--json", metavar="OUT", help="write the result as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_media_flags(p)
    p.set_defaults(func=cmd_reconstruct)

    p = sub.add_parser("uncertainty", allow_abbrev=False,
                       help="Monte Carlo over the uncertain inputs: speed ranges and what drives them (Dask)")
    p.add_argument("scenario", help="scenario file (TOML, format v1.1: inputs may be distributions)")
    p.add_argument("--samples", type=int, default=200, help="number of samples (default 200)")
    p.add_argument("--seed", type=int, default=1, help="seed of the draws; each sample has its own (default 1)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="K",
                   help="worker processes of the local Dask cluster (default: one per core)")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing Dask cluster, e.g. tcp://host:8786 (dask scheduler / dask worker)")
    p.add_argument("--wheels", action="append", metavar="ID=STATE",
                   help="lock state of a car (overrides the scenario; unknown ones are inferred by the nominal run)")
    p.add_argument("--crush", choices=CRUSH_MODES, default="split", help=CRUSH_HELP)
    p.add_argument("--json", metavar="OUT", help="write the study as JSON (format crashrecon-uncertainty)")
    p.add_argument("--png", metavar="OUT.png", help="write the speed histograms and the tornado charts")
    p.add_argument("--report", metavar="OUT.html",
                   help="write one self-contained HTML page: ranges, sensitivities, the nominal reconstruction")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_uncertainty, fps=25, speed_factor=1.0)

    p = sub.add_parser("validate", allow_abbrev=False, help="reconstruct staged tests and compare with the measured speeds")
    p.add_argument("scenarios", nargs="+", help="scenario files with measured speeds")
    p.add_argument("--method", choices=("forward", "staged", "momentum", "all"), default="all",
                   help="which method to score (default all three)")
    p.add_argument("--crush", choices=CRUSH_MODES, default="split", help=CRUSH_HELP)
    p.add_argument("--json", metavar="OUT", default="validation.json", help="JSON table (default validation.json)")
    p.add_argument("--markdown", metavar="OUT", default="validation.md", help="markdown table (default validation.md)")
    p.add_argument("--uncertainty", type=int, default=0, metavar="N",
                   help="also run an uncertainty study of N samples per scenario (forward method) and say whether "
                        "its 5-95 %% range holds each test speed (default 0: off)")
    p.add_argument("--seed", type=int, default=1, help="seed of the uncertainty studies (default 1)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="K",
                   help="run the reconstructions and studies on a local Dask cluster of K workers")
    g.add_argument("--scheduler", metavar="ADDRESS", help="run them on an existing Dask cluster (tcp://host:8786)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("render", allow_abbrev=False, help="draw a saved simulation or reconstruction result")
    p.add_argument("result", help="result JSON written by simulate, reconstruct or uncertainty --json "
                                  "(a study's chart only: --png)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_media_flags(p)
    p.set_defaults(func=cmd_render)
    return ap


class _Terminated(BaseException):
    """SIGTERM, raised where the program is so that staged outputs are removed on the way out."""


def _on_sigterm(signum, frame) -> None:
    raise _Terminated()


class _QuietStdout:
    """stdout that goes quiet once its reader has gone (``| head -1``): the command carries on
    and writes its files, it just prints no more."""

    def __init__(self, stream):
        self._stream, self._closed = stream, False

    def write(self, text: str) -> int:
        if not self._closed:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._close()
        return len(text)

    def flush(self) -> None:
        if not self._closed:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._close()

    def _close(self) -> None:
        self._closed = True
        # Python would otherwise report the broken pipe again when it flushes at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, self._stream.fileno())

    def __getattr__(self, name):
        return getattr(self._stream, name)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    args = build_parser().parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    stdout = sys.stdout
    if not isinstance(stdout, _QuietStdout) and hasattr(stdout, "fileno"):
        try:
            stdout.fileno()
            sys.stdout = _QuietStdout(stdout)
        except (OSError, ValueError):
            pass
    try:
        return _run(args)
    except KeyboardInterrupt:
        print(f"crashrecon {args.command}: interrupted; nothing written", file=sys.stderr)
        return 130
    except _Terminated:
        print(f"crashrecon {args.command}: terminated; nothing written", file=sys.stderr)
        return 143
    finally:
        signal.signal(signal.SIGTERM, previous)
        if isinstance(sys.stdout, _QuietStdout):
            sys.stdout.flush()
            sys.stdout = stdout


def _run(args) -> int:
    try:
        return args.func(args)
    except (ScenarioError, SimulationError, UsageError, OutputError) as e:
        print(f"crashrecon {args.command}: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as e:  # the one-line promise holds for anything the checks missed, too
        from render import RenderError  # noqa: PLC0415

        from .engine import EngineError  # noqa: PLC0415 - a cluster that cannot start or be reached
        if isinstance(e, (RenderError, EngineError)):
            print(f"crashrecon {args.command}: error: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
        raise


if __name__ == "__main__":
    sys.exit(main())
