"""A sampled posterior in numbers: per car the speed's percentiles and each wheel's chance of
being locked, every other unknown's percentiles, each mode's evidence, what the speeds correlate
with, and equal-weight draws for pictures (the ``posterior`` part of a
``crashrecon-uncertainty`` version 2 document)."""

from __future__ import annotations

import numpy as np

from sim.vehicle import WHEEL_NAMES

from .posterior import LOCKED_BRAKE, Posterior, percentiles
from .uncertainty import wheel_bits

DRAWS = 1000
"""Equal-weight draws written with a posterior (for corner plots and re-use)."""
LIKELIHOOD_TEXT = ("normal in each rest coordinate with sd its tolerance; each marked car's distance along its "
                   "outline from the mark to the simulated second impact, normal with sd the mark tolerance (half "
                   "the outline when there is none); zero for a motion without a collision or with an impulse "
                   "that creates energy")

SCALED_TEXT = ("; s, the errors' common scale in tolerances, is an unknown (log-uniform 0.1-30): a model that cannot "
               "reach the evidence widens its intervals")


def wheel_states(post: Posterior, xs: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Brake factor of every wheel per pooled sample: (n, 2, 4)."""
    plan = post.plan
    out = np.empty((len(xs), 2, 4))
    for k, m in enumerate(post.modes):
        out[idx == k] = np.array(m.wheels, float)
    for c, v in enumerate(plan.scenario.vehicles):
        for i, w in enumerate(WHEEL_NAMES):
            n = f"brake.{v.id}.{w}"
            if n in plan.names:
                out[:, c, i] = xs[:, plan.names.index(n)]
    return out


def correlations(names, xs: np.ndarray, ws: np.ndarray, target: int) -> list[dict]:
    """Weighted Pearson correlation of unknown ``target`` with every other one, strongest first."""
    mean = ws @ xs
    d = xs - mean
    var = ws @ (d * d)
    rows = []
    for k, n in enumerate(names):
        if k == target or var[k] <= 0.0 or var[target] <= 0.0:
            continue
        r = float(ws @ (d[:, k] * d[:, target]) / np.sqrt(var[k] * var[target]))
        rows.append({"unknown": n, "correlation": r})
    rows.sort(key=lambda r: (-abs(r["correlation"]), r["unknown"]))
    return rows


def _unit(x) -> float:
    return min(max(float(x), 0.0), 1.0)


def summarize_posterior(post: Posterior) -> dict:
    """The posterior's numbers (JSON-ready)."""
    plan = post.plan
    scn = plan.scenario
    xs, ws, idx = post.pooled()
    names = plan.names
    wheels = wheel_states(post, xs, idx)
    vehicles = {}
    for c, v in enumerate(scn.vehicles):
        k = names.index(f"speed_kmh.{v.id}")
        vehicles[v.id] = {
            "speed_kmh": percentiles(xs[:, k], ws),
            # weighted means of numbers in [0, 1], clipped: the weights sum to 1 only to rounding
            "wheels": {w: {"brake_mean": _unit(ws @ wheels[:, c, i]),
                           "p_locked": _unit(ws @ (wheels[:, c, i] >= LOCKED_BRAKE))} for i, w in enumerate(WHEEL_NAMES)},
            "correlations": correlations(names, xs, ws, k),
        }
    probs = post.mode_probabilities
    modes = []
    for p, m in zip(probs, post.modes):
        modes.append({"wheels": wheel_bits(m.wheels), "probability": float(p), "log_evidence": m.log_evidence,
                      "log_evidence_error": m.log_evidence_error, "likelihood_calls": m.likelihood_calls,
                      "ess": m.ess, "best_chi2": float(np.min(m.chi2)),
                      "fit_share": float(m.weights @ m.inside), "diagnostics": m.diagnostics,
                      "speed_kmh": {v.id: percentiles(m.samples[:, names.index(f"speed_kmh.{v.id}")], m.weights)
                                    for v in scn.vehicles}})
    rng = np.random.default_rng(plan.seed)
    pick = rng.choice(len(ws), size=DRAWS, p=ws)
    so = plan.sampler
    return {
        "vehicles": vehicles,
        "unknowns": {n: percentiles(xs[:, k], ws) for k, n in enumerate(names) if not n.startswith("speed_kmh.")},
        "modes": modes,
        "priors": [s.as_json() for s in plan.specs],
        "collision_priors": scn.priors.as_json(),
        "likelihood": LIKELIHOOD_TEXT if not plan.scaled else LIKELIHOOD_TEXT.replace(
            "with sd its tolerance", "with sd s x its tolerance").replace(
            "with sd the mark tolerance", "with sd s x the mark tolerance") + SCALED_TEXT,
        "likelihood_kind": "scaled" if plan.scaled else "normal",
        "fit_share": float(sum(p * (m.weights @ m.inside) for p, m in zip(probs, post.modes))),
        "sampler": {"name": so.sampler, "live_points": so.live_points, "dlogz": so.dlogz, "max_calls": so.max_calls,
                    "method": so.method, "batch": so.batch, "walkers": so.walkers, "steps": so.steps,
                    "max_modes": so.max_modes, "seed": plan.seed},
        "diagnostics": {"likelihood_calls": int(sum(m.likelihood_calls for m in post.modes)),
                        # one mode: its own estimate (MCMC's equal weights would count every draw)
                        "ess": post.modes[0].ess if len(post.modes) == 1 else float(1.0 / np.sum(ws ** 2)),
                        "modes_sampled": len(post.modes),
                        "brake_factors": any(plan.brake_cars)},
        "draws": {"names": list(names), "values": xs[pick].tolist(), "mode": [int(i) for i in idx[pick]]},
    }


def posterior_notes(summary: dict, modes_offered: int, wheels_inferred: bool = True) -> list[str]:
    """What the posterior's numbers mean, in words."""
    out = []
    share = summary["fit_share"]
    if share == 0.0:
        out.append("no posterior sample brings the rest poses inside the tolerance with the marks struck: the model "
                   "does not reach this evidence, and the intervals say where it comes closest, not where the truth is")
    elif share < 0.5:
        out.append(f"only {share:.0%} of the posterior mass fits inside the tolerance")
    for vid, v in summary["vehicles"].items():
        top = v["correlations"][:1]
        if top and abs(top[0]["correlation"]) >= 0.5:
            out.append(f"{vid}'s speed moves with {top[0]['unknown']} (correlation {top[0]['correlation']:+.2f}): "
                       "that unknown keeps the interval wide")
    if summary["diagnostics"]["modes_sampled"] < modes_offered:
        out.append("the ensemble sampler gives no evidence to weigh lock states with: only the first combination "
                   "was sampled")
    if wheels_inferred and not summary["diagnostics"].get("brake_factors"):
        out.append("lock-state combinations other than those sampled are taken to have negligible posterior mass "
                   "(they fitted worse in the forward screening)")
    raised = {m["diagnostics"].get("live_points") for m in summary["modes"]} - {None, summary["sampler"]["live_points"]}
    if raised and summary["sampler"]["name"] == "dynesty":
        out.append(f"{max(raised)} live points were used instead of {summary['sampler']['live_points']}: nested "
                   "sampling needs more than two per unknown")
    short = [m["wheels"] for m in summary["modes"] if m["diagnostics"].get("stopped_at_call_limit")]
    if short:
        out.append(f"the sampling of {', '.join(short)} stopped at its call limit before the evidence converged "
                   "(raise --max-calls): its intervals may be too narrow")
    low = [m["wheels"] for m in summary["modes"] if m["ess"] < 50]
    if low:
        out.append(f"few effective samples (< 50) in {', '.join(low)}: percentiles there are rough")
    return out
