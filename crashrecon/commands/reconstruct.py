"""``crashrecon reconstruct``: the pre-impact speeds that reproduce the evidence."""

from __future__ import annotations

import argparse
import contextlib

from sim.world import CRUSH_MODES, SimConfig, World

from .. import report, speed_intervals
from ..outputs import Outputs, printable
from .common import (CRUSH_HELP, ENGINE_HELP, PYMUNK_DT_S, SIDESLIP_DEG, UsageError, add_model_flag, add_unknown_flags,
                     animation_over_cap, capped_exit, dask_engine, model_settings, number, parse_wheels, per_car,
                     progress, refuse_energy_gain, scenario_for_search, unknown_options, warn, with_analysis)
from .media import add_media_flags, evidence, measured, write_media, write_report


DESCRIPTION = """Find the pre-impact speeds that reproduce the evidence (rest poses, second-impact marks) and
print each with its 90 % interval and the verdict.

Most runs need only the scenario and an output:
  crashrecon reconstruct case.toml --json result.json --report result.html

The collision's unknowns (--fit-...) can also be set in the scenario file's [analysis] table and their
priors in [priors], so that a case carries its own analysis settings."""


def add_parser(sub) -> argparse.ArgumentParser:
    """The ``reconstruct`` subcommand, added to ``sub``."""
    p = sub.add_parser("reconstruct", allow_abbrev=False, help="find the pre-impact speeds that reproduce the rest poses",
                       description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", help="scenario file (TOML, format v1.2) with rest poses")
    out = p.add_argument_group("outputs")
    out.add_argument("--json", metavar="OUT", help="write the result as JSON")
    add_media_flags(out)
    out.add_argument("--no-interval", action="store_true",
                     help="skip the 90 %% interval of each speed (a Laplace approximation of the posterior at the "
                          "answer, a few dozen simulations; see search/laplace.py)")
    out.add_argument("--quiet", action="store_true", help="no progress bar")
    ev = p.add_argument_group("evidence and unknowns")
    ev.add_argument("--wheels", action="append", metavar="ID=STATE",
                    help="lock state of a car (overrides the scenario; unknown ones are inferred)")
    search = p.add_argument_group("search")
    search.add_argument("--method", choices=("forward", "staged", "momentum"), default="forward",
                        help="forward Nelder-Mead search (default), the paper's staged method, or the momentum method "
                             "(run-out inversion and conservation of momentum)")
    add_unknown_flags(ev, search)
    ev.add_argument("--fit-yaw-rate", action="store_true",
                    help="also fit each car's pre-impact yaw rate (or [analysis] fit_yaw_rate = true)")
    ev.add_argument("--fixed-restitution", action="store_true",
                    help="use the midpoints of restitution ranges instead of fitting them")
    ev.add_argument("--sideslip", action="append", metavar="ID=DEG",
                    help="momentum method: a car's pre-impact direction of travel off its heading, deg CCW "
                         "(e.g. from pre-impact tyre marks; default 0)")
    search.add_argument("--start", choices=("estimate", "momentum"), default="estimate",
                        help="forward search start: estimate (momentum with run-out distances, grid, lock-state "
                             "screening; default) or momentum (the momentum method's speeds, lock states and centre)")
    search.add_argument("--global", dest="global_method", choices=("none", "cma", "de"), default="none",
                        help="a global stage before each full local search: cma (CMA-ES) or de (differential "
                             "evolution) over every unknown inside its bounds (default none)")
    search.add_argument("--global-evaluations", type=int, metavar="N", default=600,
                        help="simulations of the global stage per lock-state combination (default 600)")
    search.add_argument("--max-evaluations", type=int, metavar="N",
                        help="simulations per full search of one lock-state combination (default 1200)")
    eng = p.add_argument_group("engine")
    eng.add_argument("--engine", choices=("kernel", "pymunk"), default="kernel", help=ENGINE_HELP)
    eng.add_argument("--crush", choices=CRUSH_MODES, default="split", help=CRUSH_HELP)
    add_model_flag(eng)
    g = eng.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="K",
                   help="search the lock-state combinations side by side (or, with --global, score the global "
                        "stage's generations) on a local Dask cluster of K workers; the same answer")
    g.add_argument("--scheduler", metavar="ADDRESS", help="... on an existing Dask cluster (tcp://host:8786)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Find the pre-impact speeds from the evidence."""
    from search import reconstruct  # noqa: PLC0415

    scn = scenario_for_search(args)
    wheels = per_car(args.wheels, "--wheels", scn, parse_wheels)
    opts = _options(args, scn)
    warn(scn, World(scn, opts.config).first)  # the impact poses must touch before anything starts
    engine = dask_engine(args) if (args.workers is not None or args.scheduler is not None) else None
    with engine or contextlib.nullcontext():
        # a line as the work starts (the search may take minutes): whoever waits on the command
        # knows from it that the work, and the handling of Ctrl-C and SIGTERM, have begun
        if engine is not None:
            what = "global stage" if args.global_method != "none" else "lock-state searches"
            print(f"{scn.name}: {what} on Dask, {engine.info.describe()}", flush=True)
        else:
            print(f"{scn.name}: {args.method} reconstruction in this process", flush=True)
        with progress(args, f"{scn.name} {args.method}") as bar:
            r = reconstruct(scn, args.method, opts, wheels, progress=bar,
                            pool=None if engine is None else engine.pool())
    refuse_energy_gain(r.trajectory, f"{args.scenario}: the best answer")
    capped = animation_over_cap(args, r.trajectory.duration_s)
    intervals = None if args.no_interval else speed_intervals.for_result(r, opts)
    for line in report.format_reconstruction(r, intervals):
        print(line)
    with Outputs() as out:
        said = [f"wrote {printable(args.json)}"] if args.json else []
        doc = report.reconstruction_dict(r, intervals=intervals) if (args.json or args.report) else None
        if args.json:
            report.write_json(out.stage(args.json), doc)
        label = f"{scn.name} ({r.method} reconstruction, {r.verdict.replace('_', ' ')})"
        said += write_media(args, out, r.trajectory, scn, r.speeds_kmh, label)
        said += write_report(args, out, doc, r.trajectory, measured(scn), label, r.speeds_kmh, evidence(scn))
    for line in said:
        print(line)
    return capped_exit("reconstruct", capped)


def _options(args, scn):
    """The search's options from the flags, refused where they do not go together."""
    from search import SearchOptions  # noqa: PLC0415

    if args.max_evaluations is not None and args.max_evaluations < 10:
        raise UsageError(f"--max-evaluations {args.max_evaluations}: must be at least 10")
    engine_cfg = {} if args.engine == "kernel" else {"engine": "pymunk", "dt_s": PYMUNK_DT_S}
    sideslip = per_car(args.sideslip, "--sideslip", scn, number(*SIDESLIP_DEG, "deg"))
    if args.global_method != "none" and args.method != "forward":
        raise UsageError("--global: only the forward search has a global stage")
    if (args.workers is not None or args.scheduler is not None) and args.method != "forward":
        raise UsageError(f"{'--workers' if args.workers is not None else '--scheduler'}: only with the forward "
                         f"method (--method {args.method} runs in this process)")
    if not 10 <= args.global_evaluations <= 100000:
        raise UsageError(f"--global-evaluations {args.global_evaluations}: must lie between 10 and 100000")
    for flag, on in (("--marks-rescue", args.marks_rescue), ("--mixture-rounds", args.mixture_rounds)):
        if on and args.method != "forward":
            raise UsageError(f"{flag}: only the forward search has it (--method {args.method})")
    if args.fit_brakes and args.method != "forward":
        raise UsageError("--fit-brakes: only the forward search fits brake factors")
    if args.fit_poses and args.method != "forward":
        raise UsageError("--fit-poses: only the forward search fits the impact poses")
    if args.fit_body and args.method != "forward":
        raise UsageError("--fit-body: only the forward search fits the body ends")
    if args.fit_impact_plane and args.method != "forward":
        raise UsageError("--fit-impact-plane: only the forward search fits the impact plane")
    if sideslip and args.method != "momentum":
        raise UsageError("--sideslip gives the momentum method its pre-impact directions of travel; use it with "
                         "--method momentum (the forward search fits them with --fit-sideslip)")
    unknowns = with_analysis({"fit_yaw_rate": args.fit_yaw_rate, **unknown_options(args)}, scn, args.method)
    return SearchOptions(sideslip_deg=tuple(sideslip.items()),
                         fit_restitution=not args.fixed_restitution, config=model_settings(args, crush=args.crush, **engine_cfg),
                         start=args.start, **unknowns,
                         global_method=args.global_method, global_evaluations=args.global_evaluations,
                         **({"max_evaluations": args.max_evaluations} if args.max_evaluations else {}))
