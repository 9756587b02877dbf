"""Monte Carlo uncertainty of a forward reconstruction over the inputs that vary.

The study is plain functions on picklable values, so that any executor can run the samples:
:func:`plan_study` turns a nominal reconstruction into a :class:`StudyPlan`, :func:`run_sample`
reconstructs one sample from the plan and its index alone (the sample's inputs are drawn from
its own seed), and :func:`summarize` turns the samples into percentiles and sensitivities.

Each sample starts where the nominal answer is, for every lock-state combination that fitted
there (an ambiguous case keeps all its modes). The first steps are Gauss-Newton steps on the
rest and mark residuals with the Jacobian taken once at the nominal answer; when those do not
bring the rest poses inside the tolerance, a short Nelder-Mead goes on from the best point.
The measured speeds are never read here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares, minimize
from scipy.stats import spearmanr

from sim.inputs import Distribution, draw, varied_inputs, with_values
from sim.scenario import Scenario
from sim.world import SimulationError, World

from .common import SearchOptions
from .forward import Problem
from .locks import wheel_bits  # noqa: F401 (re-exported)
from .result import Reconstruction, fitting_trials

FORMAT = "crashrecon-uncertainty"
VERSION = 2
"""Version 2: a document says its ``method`` ("posterior" or "inputs")."""
JACOBIAN_STEPS = {"speed_kmh": 0.5, "sideslip_deg": 0.5, "yaw_rate_rad_s": 0.02, "centre_m": 0.02,
                  "centre_across_m": 0.02, "plane_deg": 0.5}
"""Central-difference steps of the nominal Jacobian by kind of unknown (restitution: 0.02)."""


@dataclass(frozen=True)
class SampleOptions:
    """How hard each sample searches; every value is reported with the study."""

    gauss_newton_evaluations: int = 10
    """Simulations of the Gauss-Newton steps from the nominal answer."""
    polish_evaluations: int = 12
    """Simulations of the Nelder-Mead that follows when those steps leave the fit outside."""
    max_starts: int = 4
    """Lock-state combinations (modes) a sample starts from, best first."""


@dataclass(frozen=True)
class Start:
    """One mode of the nominal answer: lock states, the unknowns' values and their Jacobian."""

    wheels: tuple[tuple[bool, ...], tuple[bool, ...]]
    names: tuple[str, ...]
    x: tuple[float, ...]
    jacobian: tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class StudyPlan:
    """Everything a sample needs: small, picklable, the same on every worker."""

    scenario: Scenario
    inputs: tuple[Distribution, ...]
    starts: tuple[Start, ...]
    seed: int
    options: SearchOptions = field(default_factory=SearchOptions)
    sample: SampleOptions = SampleOptions()


@dataclass(frozen=True)
class ModeFit:
    """The best fit one start (lock-state combination) found in one sample."""

    wheels: str
    """Lock states as bits per car (``"0001 1111"``)."""
    speeds_kmh: tuple[float, float]
    objective: float
    inside: bool
    """The rest poses fit inside the tolerance (and the cars collide)."""


@dataclass(frozen=True)
class SampleResult:
    """One sample: the inputs it drew and what its search found from every start."""

    index: int
    values: dict[str, float]
    evaluations: int
    modes: tuple[ModeFit, ...] = ()
    """Every start's best fit, in the plan's order (none when the sample could not be simulated)."""
    error: str | None = None
    """Why the sample could not be simulated (e.g. its impact poses no longer touch)."""

    @property
    def fitting_modes(self) -> tuple[ModeFit, ...]:
        """The modes that fit inside the tolerance: an ambiguous case keeps every one of them."""
        return tuple(m for m in self.modes if m.inside)

    @property
    def best(self) -> ModeFit | None:
        """The best mode: inside the tolerance first, then the smaller objective."""
        return min(self.modes, key=lambda m: (not m.inside, m.objective), default=None)

    @property
    def inside(self) -> bool:
        """Some mode fits inside the tolerance."""
        return bool(self.fitting_modes)

    @property
    def speeds_kmh(self) -> tuple[float, float]:
        """The best mode's speeds (NaN when the sample could not be simulated)."""
        return self.best.speeds_kmh if self.modes else (math.nan, math.nan)

    @property
    def objective(self) -> float:
        """The best mode's objective (infinite when the sample could not be simulated)."""
        return self.best.objective if self.modes else math.inf

    @property
    def wheels(self) -> str:
        """The best mode's lock states."""
        return self.best.wheels if self.modes else ""


def residual_vector(fit, opts: SearchOptions) -> np.ndarray:
    """The residuals behind the objective: rest errors in tolerance units, then each marked
    car's along-the-body mark error in units of the mark tolerance."""
    return np.array(list(fit.residuals) + list(fit.mark_residuals))


def nominal_x(r: Reconstruction, names: tuple[str, ...], speeds: tuple[float, float] | None = None) -> np.ndarray:
    """The unknowns' values of a reconstruction (with other ``speeds`` when given)."""
    ids = r.scenario.ids
    out = []
    for n in names:
        kind, key = n.split(".", 1)
        if kind == "speed_kmh":
            out.append(speeds[ids.index(key)] if speeds is not None else r.motions[key].speed_kmh)
        elif kind == "sideslip_deg":
            v = r.scenario.vehicle(key)
            out.append(r.motions[key].travel_deg(v) - v.impact.heading_deg)
        elif kind == "yaw_rate_rad_s":
            out.append(r.motions[key].yaw_rate_rad_s)
        elif kind in ("e_n", "e_t"):
            pair = r.restitution if key == "first" else r.second_restitution
            out.append(pair[0] if kind == "e_n" else pair[1])
        else:
            raise ValueError(f"an uncertainty study cannot start from a fitted {n}")
    return np.array(out, dtype=float)


def jacobian_steps(names: tuple[str, ...]) -> np.ndarray:
    """The difference step of each unknown, by its kind."""
    return np.array([JACOBIAN_STEPS.get(n.split(".", 1)[0], 0.02) for n in names])


def jacobian(problem: Problem, x: np.ndarray) -> np.ndarray:
    """Central differences of the residual vector at ``x`` (2 simulations per unknown). The
    vector's length is fixed by the scenario (the marks term is there whenever marks are)."""
    lo, hi = np.array(problem.bounds).T
    cols = []
    for k, h in enumerate(jacobian_steps(problem.names)):
        up, down = x.copy(), x.copy()
        up[k], down[k] = min(x[k] + h, hi[k]), max(x[k] - h, lo[k])
        ru = residual_vector(problem.fit(up)[0], problem.opts)
        rd = residual_vector(problem.fit(down)[0], problem.opts)
        cols.append((ru - rd) / max(up[k] - down[k], 1e-12))
    return np.array(cols).T


def plan_study(nominal: Reconstruction, seed: int, options: SearchOptions,
               sample: SampleOptions = SampleOptions()) -> StudyPlan:
    """The plan of a study around a forward reconstruction: the inputs that vary and one start
    per lock-state combination that fitted (the answer's own when none did)."""
    scn = nominal.scenario
    world = World(scn, options.config)
    modes = [nominal.wheels]
    for t in sorted(fitting_trials(nominal.wheel_trials), key=lambda t: t.objective):
        if t.plausible and t.wheels not in modes:
            modes.append(t.wheels)
    # another mode starts from its own best point (every unknown), else from the answer's
    # values with its own speeds
    own = {t.wheels: t for t in fitting_trials(nominal.wheel_trials)}
    starts = []
    for combo in modes[:sample.max_starts]:
        p = Problem(world, combo, options)
        values = {} if combo == nominal.wheels else dict(own[combo].unknowns)
        if set(values) == set(p.names):
            x = np.array([values[n] for n in p.names])
        else:
            x = nominal_x(nominal, p.names, None if combo == nominal.wheels else own[combo].speeds_kmh)
        x = p.clip(x)
        starts.append(Start(combo, p.names, tuple(map(float, x)), tuple(map(tuple, jacobian(p, x)))))
    return StudyPlan(scn, varied_inputs(scn), tuple(starts), seed, options, sample)


def _search(problem: Problem, start: Start, opts: SampleOptions) -> tuple[float, np.ndarray, object]:
    """The best (objective, x, fit) from one start."""
    seen: list[tuple[float, np.ndarray, object]] = []
    lo, hi = np.array(problem.bounds).T

    def fit_at(x):
        x = problem.clip(x)
        fit = problem.fit(x)[0]
        seen.append((fit.objective, x, fit))
        return fit

    x0 = np.array(start.x)
    jac = np.array(start.jacobian)
    if opts.gauss_newton_evaluations > 0 and jac.size and np.any(jac):
        inner = np.clip(x0, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
        least_squares(lambda x: residual_vector(fit_at(x), problem.opts), inner, jac=lambda x: jac,
                      bounds=(lo, hi), x_scale=jacobian_steps(problem.names),
                      max_nfev=opts.gauss_newton_evaluations, method="trf")
    else:
        fit_at(x0)
    best = min(seen, key=lambda s: s[0])
    if not best[2].inside and opts.polish_evaluations > 0:
        x = best[1]
        steps = problem.steps(x) * 0.2
        simplex = [x] + [problem.clip(x + np.eye(len(x))[k] * steps[k]) for k in range(len(x))]
        minimize(lambda y: fit_at(y).objective, x, method="Nelder-Mead", bounds=problem.bounds,
                 options={"maxfev": opts.polish_evaluations, "initial_simplex": np.array(simplex),
                          "xatol": 0.05, "fatol": 1e-3, "adaptive": len(x) > 3})
        best = min(seen, key=lambda s: s[0])
    return best


def run_sample(plan: StudyPlan, index: int) -> SampleResult:
    """Draw sample ``index``'s inputs from its own seed and reconstruct it from every start."""
    values = draw(plan.inputs, plan.seed, index)
    scn = with_values(plan.scenario, values)
    try:
        world = World(scn, plan.options.config)
    except SimulationError as e:
        return SampleResult(index, values, 0, error=str(e))
    modes, evaluations = [], 0
    for start in plan.starts:
        p = Problem(world, start.wheels, plan.options)
        if p.names != start.names:
            raise ValueError(f"sample {index}: unknowns {p.names} differ from the plan's {start.names}")
        obj, x, fit = _search(p, start, plan.sample)
        evaluations += p.evaluations
        modes.append(ModeFit(wheel_bits(start.wheels), (float(x[0]), float(x[1])), float(obj), bool(fit.inside)))
    return SampleResult(index, values, evaluations, tuple(modes))


def percentiles(speeds: np.ndarray) -> dict[str, float | None]:
    """median, p05, p95, mean and sd of one car's speeds (``None`` without samples)."""
    if len(speeds) == 0:
        return {k: None for k in ("median", "p05", "p95", "mean", "sd")}
    return {"median": float(np.median(speeds)), "p05": float(np.percentile(speeds, 5)),
            "p95": float(np.percentile(speeds, 95)), "mean": float(np.mean(speeds)),
            "sd": float(np.std(speeds, ddof=1)) if len(speeds) > 1 else 0.0}


MIN_SAMPLES_FOR_SENSITIVITY = 5


def summarize(plan: StudyPlan, samples: list[SampleResult]) -> dict:
    """Per car the speed percentiles over every fit inside the tolerance (each sample counts
    once per lock-state combination that fits in it, so an ambiguous case keeps all its modes),
    and per input its rank correlation with each car's speed, strongest first. Samples in which
    nothing fits are counted and kept apart."""
    samples = sorted(samples, key=lambda s: s.index)
    fits = [(s, m) for s in samples for m in s.fitting_modes]
    converged = sum(1 for s in samples if s.fitting_modes)
    ids = plan.scenario.ids
    vehicles, sensitivity = {}, {}
    for c, vid in enumerate(ids):
        speeds = np.array([m.speeds_kmh[c] for _, m in fits])
        vehicles[vid] = {"speed_kmh": percentiles(speeds), "fit_share": converged / len(samples) if samples else 0.0}
        rows = []
        if len(fits) >= MIN_SAMPLES_FOR_SENSITIVITY:
            for d in plan.inputs:
                vals = np.array([s.values[d.name] for s, _ in fits])
                if np.ptp(vals) == 0.0 or np.ptp(speeds) == 0.0:
                    continue
                rho = float(spearmanr(vals, speeds).statistic)
                if math.isfinite(rho):
                    rows.append({"input": d.name, "rank_correlation": rho})
        rows.sort(key=lambda r: (-abs(r["rank_correlation"]), r["input"]))
        sensitivity[vid] = rows
    modes = []
    for st in plan.starts:
        bits = wheel_bits(st.wheels)
        mine = [m for _, m in fits if m.wheels == bits]
        modes.append({"wheels": bits, "samples": len(mine),
                      "speed_kmh": {vid: percentiles(np.array([m.speeds_kmh[c] for m in mine]))
                                    for c, vid in enumerate(ids)}})
    return {
        "samples": len(samples), "converged_samples": converged, "fits": len(fits),
        "failed_samples": sum(1 for s in samples if s.error), "vehicles": vehicles, "sensitivity": sensitivity,
        "modes": modes,
        "evaluations_per_sample": float(np.mean([s.evaluations for s in samples])) if samples else 0.0,
    }
