"""``crashrecon uncertainty``: the posterior of the unknowns (default), or Monte Carlo over the
inputs that vary; either on a Dask cluster."""

from __future__ import annotations

import argparse
from pathlib import Path

from sim.world import CRUSH_MODES, SimConfig, World

from search.posterior import SamplerOptions

from .. import report
from ..outputs import Outputs, printable
from .common import (CRUSH_HELP, UsageError, add_model_flag, check_sampling, dask_engine, group_help, model_settings,
                     parse_wheels, per_car, progress, scenario_for_search, warn, with_analysis)
from .media import evidence, measured, page_pictures


def add_parser(sub) -> argparse.ArgumentParser:
    """The ``uncertainty`` subcommand, added to ``sub``."""
    p = sub.add_parser("uncertainty", allow_abbrev=False,
                       help="speeds as a posterior (nested sampling), or Monte Carlo over the uncertain inputs (Dask)",
                       description="The posterior of the speeds and the collision's unknowns given the evidence "
                                   "(nested sampling, minutes), or Monte Carlo over the inputs that vary.\n\n"
                                   "Most runs need only the scenario and an output:\n"
                                   "  crashrecon uncertainty case.toml --json posterior.json --report posterior.html"
                                   "\n\nThe unknowns (--fit-...) can also be set in the scenario's [analysis] "
                                   "table and their priors in [priors].",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", help="scenario file (TOML, format v1.2: inputs may be distributions)")
    p.add_argument("--method", choices=("posterior", "inputs"), default="posterior",
                   help="posterior: sample the unknowns given the evidence (default); inputs: draw the assumed "
                        "inputs and re-fit each draw")
    p.add_argument("--samples", type=int, default=None, help="--method inputs: number of samples (default 200)")
    p.add_argument("--sampler", choices=("dynesty", "emcee"), default="dynesty",
                   help="--method posterior: nested sampling (default; weighs lock states by their evidence) or "
                        "ensemble MCMC (one lock-state combination)")
    p.add_argument("--live-points", type=int, default=None, metavar="N",
                   help=f"nested sampling: live points per lock-state combination (default {SamplerOptions.live_points})")
    p.add_argument("--max-calls", type=int, default=None, metavar="N",
                   help=f"likelihood calls per lock-state combination at most (default {SamplerOptions.max_calls})")
    p.add_argument("--modes", type=int, default=None, metavar="K",
                   help=f"lock-state combinations sampled, best first (default {SamplerOptions.max_modes})")
    p.add_argument("--likelihood", choices=("normal", "scaled"), default=None,
                   help="--method posterior: each error normal with sd s x its tolerance, s an unknown "
                        "(scaled), or with sd the tolerance (normal); default "
                        f"{SamplerOptions.likelihood}")
    p.add_argument("--with-inputs", action="store_true",
                   help="--method posterior: the assumed inputs that vary (friction, masses, ...; their distributions "
                        "as priors) are unknowns too")
    p.add_argument("--fit-sideslip", action="store_true", help="--method posterior: directions of travel are unknowns")
    p.add_argument("--fit-poses", action="store_true", help="--method posterior: impact poses are unknowns")
    p.add_argument("--fit-body", action="store_true",
                   help="--method posterior: where each car's front and rear bumpers lie is an unknown")
    p.add_argument("--fit-impact-centre", action="store_true",
                   help="--method posterior: the first impulse's centre is an unknown, uniform inside the overlap")
    p.add_argument("--fit-impact-plane", action="store_true",
                   help="--method posterior: the first impulse's direction off the plane's normal is an unknown")
    p.add_argument("--fit-brakes", action="store_true",
                   help="--method posterior: the inferred cars' brake factors are unknowns (one mode)")
    p.add_argument("--marks-first", action="store_true",
                   help="--method posterior: the nominal reconstruction that finds the modes lets the second-impact "
                        "marks lead its search (see reconstruct --marks-first); the likelihood is unchanged")
    p.add_argument("--seed", type=int, default=1, help="seed of the draws; each sample has its own (default 1)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="K",
                   help="worker processes of the local Dask cluster (default: one per core)")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing Dask cluster, e.g. tcp://host:8786 (dask scheduler / dask worker)")
    p.add_argument("--wheels", action="append", metavar="ID=STATE",
                   help="lock state of a car (overrides the scenario; unknown ones are inferred by the nominal run)")
    p.add_argument("--crush", choices=CRUSH_MODES, default="split", help=CRUSH_HELP)
    add_model_flag(p)
    p.add_argument("--json", metavar="OUT", help="write the study as JSON (format crashrecon-uncertainty)")
    p.add_argument("--png", metavar="OUT.png", help="write the speed histograms and the tornado charts")
    p.add_argument("--report", metavar="OUT.html",
                   help="write one self-contained HTML page: ranges, sensitivities, the nominal reconstruction")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    group_help(p, {"outputs": ("json", "png", "report", "quiet"),
                   "evidence and unknowns": ("wheels", "with_inputs", "fit_sideslip", "fit_poses", "fit_body",
                                             "fit_impact_centre", "fit_impact_plane", "fit_brakes"),
                   "search": ("samples", "sampler", "live_points", "max_calls", "modes", "likelihood", "marks_first",
                              "seed"),
                   "engine": ("crush", "model", "workers", "scheduler")})
    # the page embeds an animation of the nominal run, drawn at the defaults of the media flags
    p.set_defaults(func=run, fps=25, speed_factor=1.0)
    return p


POSTERIOR_ONLY = ("sampler", "live_points", "max_calls", "modes", "likelihood", "with_inputs", "fit_sideslip",
                  "fit_poses", "fit_body", "fit_impact_centre", "fit_impact_plane", "fit_brakes", "marks_first")
LIMITS = {"live_points": (10, 2000), "max_calls": (100, 10_000_000), "modes": (1, 16)}


def run(args) -> int:
    """The posterior, or Monte Carlo over the inputs that vary."""
    if args.method == "posterior":
        return run_posterior(args)
    given = [f"--{k.replace('_', '-')}" for k in POSTERIOR_ONLY
             if getattr(args, k) not in (None, False) and not (k == "sampler" and args.sampler == "dynesty")]
    if given:
        raise UsageError(f"{', '.join(given)}: only with --method posterior")
    if args.samples is None:
        args.samples = 200
    return run_inputs(args)


def sampler_options(args) -> SamplerOptions:
    """The sampler the flags ask for, each value checked."""
    kw = {"sampler": args.sampler, "with_inputs": args.with_inputs}
    if args.likelihood is not None:
        kw["likelihood"] = args.likelihood
    for k, (lo, hi) in LIMITS.items():
        v = getattr(args, k)
        if v is not None:
            if not lo <= v <= hi:
                raise UsageError(f"--{k.replace('_', '-')} {v}: must lie between {lo} and {hi}")
            kw["max_modes" if k == "modes" else k] = v
    return SamplerOptions(**kw)


def run_posterior(args) -> int:
    """The posterior of the speeds and the collision's unknowns given the evidence."""
    from search import SearchOptions  # noqa: PLC0415

    from .. import posterior_study  # noqa: PLC0415

    scn = scenario_for_search(args)
    if args.samples is not None:
        raise UsageError(f"--samples {args.samples}: only with --method inputs (the posterior's sampler decides "
                         "how many points it needs; see --live-points and --max-calls)")
    check_sampling(1, args.seed, "--seed", lo=1)
    wheels = per_car(args.wheels, "--wheels", scn, parse_wheels)
    so = sampler_options(args)
    unknowns = {k: getattr(args, k) for k in ("fit_sideslip", "fit_poses", "fit_body", "fit_brakes",
                                              "fit_impact_centre", "fit_impact_plane")}
    opts = SearchOptions(config=model_settings(args, crush=args.crush), marks_first=args.marks_first,
                         **with_analysis(unknowns, scn))
    warn(scn, World(scn, opts.config).first)
    engine = dask_engine(args)
    print(f"{scn.name}: posterior, {scn.source}; sampler {so.sampler}, seed {args.seed}")
    print(f"  {scn.priors.text()}")
    with engine:
        print(f"  engine: Dask, {engine.info.describe()}", flush=True)
        with progress(args, f"{scn.name} nominal") as bar, progress(args, f"{scn.name} posterior", "call") as cbar:
            result = posterior_study.run_posterior_study(scn, engine, args.seed, wheels, opts, so,
                                                         nominal_progress=bar, call_progress=cbar)
    doc = posterior_study.posterior_dict(result)
    return _finish(args, doc, result, posterior_study.format_posterior(doc), posterior_chart, "build_posterior")


def posterior_chart(doc: dict, path: Path | None) -> bytes:
    """The posterior's chart (speed histograms and corner plot) as PNG bytes, written to
    ``path`` as well when given."""
    from render.posterior_chart import posterior_chart_png  # noqa: PLC0415

    png = posterior_chart_png(doc)
    if path is not None:
        Path(path).write_bytes(png)
    return png


def run_inputs(args) -> int:
    """Monte Carlo over the inputs that vary: speed ranges and what drives them."""
    from sim.inputs import varied_inputs  # noqa: PLC0415
    from search import SearchOptions  # noqa: PLC0415

    from .. import study  # noqa: PLC0415

    scn = scenario_for_search(args)
    check_sampling(args.samples, args.seed, "--samples", lo=1)
    wheels = per_car(args.wheels, "--wheels", scn, parse_wheels)
    inputs = varied_inputs(scn)
    if not inputs:
        raise UsageError(f"{args.scenario}: nothing varies: the file gives no distribution and its [uncertainty] "
                         "table sets every default to 0")
    opts = SearchOptions(config=model_settings(args, crush=args.crush))
    warn(scn, World(scn, opts.config).first)
    engine = dask_engine(args)
    print(f"{scn.name}: uncertainty, {scn.source}; {args.samples} samples, seed {args.seed}")
    for line in study.input_lines(scn, inputs):
        print(f"  {line}")
    with engine:
        print(f"  engine: Dask, {engine.info.describe()}", flush=True)
        with progress(args, f"{scn.name} nominal") as bar, progress(args, f"{scn.name} samples", "sample") as sbar:
            result = study.run_study(scn, engine, args.samples, args.seed, wheels, opts,
                                     nominal_progress=bar, sample_progress=sbar)
    doc = study.study_dict(result)
    return _finish(args, doc, result, study.format_study(doc), study_chart, "build_uncertainty")


def _finish(args, doc: dict, result, lines: list[str], chart_fn, page_builder: str) -> int:
    """Print a result's lines and notes, write its files (JSON, chart, page), then say so."""
    from .. import html_report  # noqa: PLC0415

    for line in lines:
        print(line)
    for n in doc["notes"]:
        print(f"note: {n}")
    with Outputs() as out:
        said = []
        if args.json:
            report.write_json(out.stage(args.json), doc)
            said.append(f"wrote {printable(args.json)}")
        if args.png or args.report:
            chart = chart_fn(doc, out.stage(args.png) if args.png else None)
        if args.png:
            said.append(f"wrote {printable(args.png)}")
        if args.report:
            # the page ends with the nominal reconstruction, its plate and animation
            r = result.nominal
            title = f"{r.scenario.name} (nominal forward reconstruction, {r.verdict.replace('_', ' ')})"
            plate, gif = page_pictures(args, r.trajectory, measured(r.scenario), title, r.speeds_kmh,
                                       evidence(r.scenario))
            page = getattr(html_report, page_builder)(report.finite(doc), chart,
                                                      report.finite(report.reconstruction_dict(r)), plate, gif)
            report.write_text(out.stage(args.report), page)
            said.append(f"wrote {printable(args.report)}")
    for line in said:
        print(line)
    return 0


def study_chart(doc: dict, path: Path | None) -> bytes:
    """The study's chart as PNG bytes, written to ``path`` as well when given."""
    import tempfile  # noqa: PLC0415

    from render.uncertainty_chart import write_uncertainty_chart  # noqa: PLC0415

    if path is not None:
        write_uncertainty_chart(doc, path)
        return Path(path).read_bytes()
    with tempfile.TemporaryDirectory() as tmp:
        write_uncertainty_chart(doc, Path(tmp) / "chart.png")
        return (Path(tmp) / "chart.png").read_bytes()
