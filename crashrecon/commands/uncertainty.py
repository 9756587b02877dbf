"""``crashrecon uncertainty``: Monte Carlo over the inputs that vary, on a Dask cluster."""

from __future__ import annotations

import argparse
from pathlib import Path

from sim.world import CRUSH_MODES, SimConfig, World

from .. import report
from ..outputs import Outputs
from .common import (CRUSH_HELP, UsageError, check_sampling, dask_engine, parse_wheels, per_car, progress,
                     scenario_for_search, warn)
from .media import evidence, measured, page_pictures


def add_parser(sub) -> argparse.ArgumentParser:
    """The ``uncertainty`` subcommand, added to ``sub``."""
    p = sub.add_parser("uncertainty", allow_abbrev=False,
                       help="Monte Carlo over the uncertain inputs: speed ranges and what drives them (Dask)")
    p.add_argument("scenario", help="scenario file (TOML, format v1.2: inputs may be distributions)")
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
    # the page embeds an animation of the nominal run, drawn at the defaults of the media flags
    p.set_defaults(func=run, fps=25, speed_factor=1.0)
    return p


def run(args) -> int:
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
    opts = SearchOptions(config=SimConfig(crush=args.crush))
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
    for line in study.format_study(doc):
        print(line)
    for n in doc["notes"]:
        print(f"note: {n}")
    _write(args, doc, result)
    return 0


def _write(args, doc: dict, result) -> None:
    """The study's files, then the lines that say so."""
    with Outputs() as out:
        said = []
        if args.json:
            report.write_json(out.stage(args.json), doc)
            said.append(f"wrote {args.json}")
        if args.png or args.report:
            chart = study_chart(doc, out.stage(args.png) if args.png else None)
        if args.png:
            said.append(f"wrote {args.png}")
        if args.report:
            said += _write_study_report(args, out, doc, result, chart)
    for line in said:
        print(line)


def _write_study_report(args, out: Outputs, doc: dict, result, chart: bytes) -> list[str]:
    """The study's page: ranges, inputs, sensitivities and ``chart``, then the nominal
    reconstruction with its plate and animation."""
    from .. import html_report  # noqa: PLC0415

    r = result.nominal
    title = f"{r.scenario.name} (nominal forward reconstruction, {r.verdict.replace('_', ' ')})"
    plate, gif = page_pictures(args, r.trajectory, measured(r.scenario), title, r.speeds_kmh, evidence(r.scenario))
    page = html_report.build_uncertainty(report.finite(doc), chart, report.finite(report.reconstruction_dict(r)),
                                         plate, gif)
    report.write_text(out.stage(args.report), page)
    return [f"wrote {args.report}"]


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
