"""The posterior of a reconstruction's unknowns given the evidence, by nested sampling.

Model (every symbol printed with a result):
- unknowns x: both speeds and the collision's own unknowns of :class:`search.problem.Problem`
  (restitution inside the scenario's ranges; with the options, directions of travel, impact-pose
  offsets, the first impact's centre, brake factors); priors from :mod:`search.prior_model`;
- lock states: each combination m of locked and rolling wheels is a discrete mode with equal
  prior mass; the modes sampled are the best ones of a forward reconstruction's screening;
- likelihood: ``log L(x, m) = -1/2 sum_i (e_i / tol_i)^2 - 1/2 sum_k (d_k / tol_mark)^2``, with
  e_i the rest-pose errors (x, y, heading of each car) and d_k each marked car's distance along
  its outline from its mark to where the simulated second impact strikes it (half the outline
  when there is none); ``log L = -inf`` for a motion in which the cars do not strike each other or
  an impulse creates energy;
- ``p(m | data) = Z_m / sum Z``, with Z_m each mode's evidence from its own nested sampling run.

Everything a likelihood call needs is in a small picklable :class:`PosteriorPlan`; the calls run
through any ``pool`` with a ``map`` (the Dask engine, or :class:`SerialPool`). The sampler's own
random numbers stay in this process and the batch size is fixed, so the samples do not depend on
where or on how many workers the likelihood runs.
"""

from __future__ import annotations

import hashlib
import logging
import math
import pickle
import warnings
from dataclasses import dataclass, field

import numpy as np

from sim.first_impact import SimulationError
from sim.inputs import varied_inputs, with_values
from sim.scenario import Scenario
from sim.world import World

from .common import SearchOptions
from .evidence import MISSING_SECOND_IMPACT
from .prior_model import PriorSpec, PriorTransform, input_spec, log_prior, prior_specs
from .problem import Problem

MISFIT_SCALE = "misfit_scale"
INPUT_PREFIX = "input."
MISFIT_SCALE_BOUNDS = (0.1, 30.0)
"""The scaled likelihood's prior range of ``s``: log-uniform (scale-free), from errors a tenth of
the tolerances to 30 times them. Not bounded below by 1: with s >= 1 a model that is right
over-covers (44 of 44 true speeds inside the 90 % intervals in 22 synthetic cases)."""
MIN_LIVE_PER_UNKNOWN = 2
"""Nested sampling uses at least this many live points per unknown, plus one."""
LOCKED_BRAKE = 0.9
"""A wheel counts as locked when its brake factor is at least this (the prior's locked peak)."""


@dataclass(frozen=True)
class SamplerOptions:
    """How the posterior is sampled; every value is reported with the result."""

    sampler: str = "dynesty"
    """"dynesty" (nested sampling, every mode's evidence) or "emcee" (ensemble MCMC, one mode)."""
    live_points: int = 60
    """Nested sampling: live points per mode."""
    dlogz: float = 0.5
    """Nested sampling stops when the remaining evidence is below this (log units)."""
    max_calls: int = 50000
    """Likelihood calls per mode at most."""
    method: str = "rwalk"
    """dynesty's way of drawing a new point inside the likelihood contour."""
    batch: int = 32
    """Points proposed, and likelihoods evaluated, at once (fixed: the answer must not depend on
    the number of workers)."""
    walkers: int = 0
    """emcee: walkers (0: twice the unknowns plus two)."""
    steps: int = 400
    """emcee: steps per walker, at most ``max_calls`` over the walkers (the first half is
    discarded as burn-in)."""
    max_modes: int = 3
    """Lock-state combinations sampled, best first."""
    with_inputs: bool = False
    """Make the assumed inputs that vary (friction, masses, ...: their distributions, format
    v1.1) unknowns too; the measured rest poses' spread is the likelihood's already."""
    likelihood: str = "scaled"
    """"scaled" (default): each error normal with sd ``s`` times its tolerance, the scale ``s`` an
    unknown (log-uniform on ``MISFIT_SCALE_BOUNDS``), so that a model that cannot reach the
    evidence widens its intervals instead of narrowing them; "normal": sd the tolerance itself.
    Chosen by simulation-based calibration before any test speed was compared: both give
    coverage_90 0.863 on 40 synthetic cases (benchmarks/calibration.py, seed 1)."""


@dataclass(frozen=True)
class PosteriorPlan:
    """Everything a likelihood call needs: small, picklable, the same on every worker."""

    scenario: Scenario
    options: SearchOptions
    modes: tuple
    """Both cars' wheel states per mode."""
    brake_cars: tuple[bool, bool]
    names: tuple[str, ...]
    specs: tuple[PriorSpec, ...]
    starts: tuple[tuple[float, ...], ...]
    """A point of each mode the forward search found good (where MCMC walkers start)."""
    seed: int
    sampler: SamplerOptions = SamplerOptions()
    key: str = ""
    """A digest of the rest, so that a worker builds each mode's problem once."""

    @property
    def scaled(self) -> bool:
        """The likelihood's scale is an unknown (the last one)."""
        return bool(self.names) and self.names[-1] == MISFIT_SCALE

    @property
    def inputs(self) -> tuple[str, ...]:
        """The assumed inputs that are unknowns (names as in :func:`sim.inputs.varied_inputs`)."""
        return tuple(n[len(INPUT_PREFIX):] for n in self.names if n.startswith(INPUT_PREFIX))

    @property
    def problem_names(self) -> tuple[str, ...]:
        """The unknowns of the forward problem (all but the assumed inputs and the scale)."""
        return tuple(n for n in self.names if n != MISFIT_SCALE and not n.startswith(INPUT_PREFIX))


_PROBLEMS: dict[tuple[str, int], Problem] = {}


def _problem(plan: PosteriorPlan, mode: int) -> Problem:
    k = (plan.key, mode)
    if k not in _PROBLEMS:
        if len(_PROBLEMS) > 16:
            _PROBLEMS.clear()
        world = World(plan.scenario, plan.options.config)
        p = Problem(world, plan.modes[mode], plan.options, brake_cars=plan.brake_cars)
        if p.names != plan.problem_names:
            raise ValueError(f"unknowns {p.names} differ from the plan's {plan.names}")
        _PROBLEMS[k] = p
    return _PROBLEMS[k]


def chi_square(scn: Scenario, fit) -> float:
    """The sum of squared errors in tolerance units of a scored simulation (infinite for no
    collision): ``-2 log L`` of the normal likelihood."""
    if not fit.collision:
        return math.inf
    chi2 = sum(r * r for r in fit.residuals) + sum(r * r for r in fit.mark_residuals)
    if scn.second_impact is not None and not fit.mark_residuals and not fit.second_impact:
        chi2 += MISSING_SECOND_IMPACT
    return chi2


def scaled_log_likelihood(chi2: float, n: int, scale: float) -> float:
    """``log L`` of ``n`` normal errors with sd ``scale`` times their tolerances whose squared
    sum in tolerance units is ``chi2``."""
    return -0.5 * chi2 / (scale * scale) - n * math.log(scale)


class Likelihood:
    """``x -> (log L, blob)`` in one mode; the blob is ``[inside, chi2]`` (``inside``: the rest
    poses fit inside the tolerance and the marks are struck). Picklable."""

    def __init__(self, plan: PosteriorPlan, mode: int):
        self.plan, self.mode = plan, mode

    def __call__(self, x) -> tuple[float, np.ndarray]:
        plan = self.plan
        x = np.asarray(x, float)
        k = len(plan.problem_names)
        if plan.inputs:
            # the scenario at these inputs: its own world (no cache: every point differs)
            scn = with_values(plan.scenario, dict(zip(plan.inputs, (float(v) for v in x[k:k + len(plan.inputs)]))))
            try:
                p = Problem(World(scn, plan.options.config), plan.modes[self.mode], plan.options,
                            brake_cars=plan.brake_cars)
            except SimulationError:
                return -math.inf, np.array([0.0, math.inf])
        else:
            p = _problem(plan, self.mode)
        fit, tr = p.fit(x[:k])
        chi2 = chi_square(self.plan.scenario, fit)
        if tr is not None and any(e.energy_gained_j > 0.0 for e in tr.impacts):
            chi2 = math.inf
        if not math.isfinite(chi2):
            logl = -math.inf
        elif plan.scaled:
            logl = scaled_log_likelihood(chi2, len(fit.residuals) + len(fit.mark_residuals), float(x[-1]))
        else:
            logl = -0.5 * chi2
        return logl, np.array([float(fit.inside), chi2])


class LogPosterior:
    """``x -> (log prior + log L, blob)`` in one mode, for MCMC. Picklable."""

    def __init__(self, plan: PosteriorPlan, mode: int):
        self.like = Likelihood(plan, mode)

    def __call__(self, x) -> tuple[float, np.ndarray]:
        lp = log_prior(self.like.plan.specs, np.asarray(x, float))
        if lp == -math.inf:
            return -math.inf, np.array([0.0, math.inf])
        logl, blob = self.like(x)
        return lp + logl, blob


class SerialPool:
    """A pool that maps in this process (the sampler sees the same batches as on a cluster)."""

    size = 1

    @staticmethod
    def map(fn, items):
        return list(map(fn, items))


def plan_posterior(reconstruction, options: SearchOptions, seed: int,
                   sampler: SamplerOptions = SamplerOptions()) -> PosteriorPlan:
    """The plan around a forward reconstruction: its best lock-state combinations (the answer's
    first) as modes, each with its best point found."""
    scn = reconstruction.scenario
    world = World(scn, options.config)
    brake_cars = (False, False)
    if options.fit_brakes:
        brake_cars = tuple(bool(i) for i in reconstruction.wheels_inferred)
    trials = sorted((t for t in reconstruction.wheel_trials if t.plausible), key=lambda t: t.objective)
    modes = [reconstruction.wheels]
    starts = {reconstruction.wheels: dict(reconstruction.fitted_values)}
    if not any(brake_cars):
        for t in trials:
            if t.wheels not in modes and len(modes) < sampler.max_modes:
                modes.append(t.wheels)
                starts[t.wheels] = dict(t.unknowns)
    p = Problem(world, modes[0], options, brake_cars=brake_cars)
    names, specs = p.names, prior_specs(p.names, p.bounds, p.prior_sd)
    inputs = ()
    if sampler.with_inputs:
        # the rest poses' spread is the likelihood's; impact poses are unknowns of their own with --fit-poses
        inputs = tuple(d for d in varied_inputs(scn) if ".rest." not in d.name
                       and not (options.fit_poses and ".impact." in d.name))
        names += tuple(INPUT_PREFIX + d.name for d in inputs)
        specs += tuple(input_spec(d) for d in inputs)
    if sampler.likelihood == "scaled":
        names += (MISFIT_SCALE,)
        specs += (PriorSpec(MISFIT_SCALE, "loguniform", *MISFIT_SCALE_BOUNDS),)
    elif sampler.likelihood != "normal":
        raise ValueError(f"likelihood {sampler.likelihood!r}: expected normal or scaled")
    start_x = []
    for m in modes:
        vals = starts.get(m, {})
        x = p.x0({v.id: reconstruction.speeds_kmh[v.id] for v in scn.vehicles})
        for k, n in enumerate(p.names):
            if n in vals:
                x[k] = vals[n]
        x = tuple(float(v) for v in p.clip(x)) + tuple(float(d.nominal) for d in inputs)
        if sampler.likelihood == "scaled":
            # the forward answer's own misfit per error, as a start
            n = 6 + sum(v.second_impact_mark is not None for v in scn.vehicles)
            x += (min(max(math.sqrt(max(reconstruction.fit.objective, 0.0) / n), MISFIT_SCALE_BOUNDS[0] * 1.01),
                      MISFIT_SCALE_BOUNDS[1] * 0.99),)
        start_x.append(x)
    plan = PosteriorPlan(scn, options, tuple(modes), brake_cars, names, specs, tuple(start_x), seed, sampler)
    key = hashlib.sha256(pickle.dumps(plan)).hexdigest()[:16]
    return PosteriorPlan(scn, options, tuple(modes), brake_cars, names, specs, tuple(start_x), seed, sampler, key)


@dataclass(frozen=True, eq=False)
class ModePosterior:
    """One lock-state combination's weighted samples and diagnostics."""

    wheels: tuple
    samples: np.ndarray
    """(n, unknowns)."""
    weights: np.ndarray
    """Normalised importance weights of the samples."""
    inside: np.ndarray
    """Per sample: the rest poses fit inside the tolerance and the marks are struck."""
    chi2: np.ndarray
    likelihood_calls: int
    log_evidence: float | None
    """log Z of the mode (nested sampling), ``None`` for MCMC."""
    log_evidence_error: float | None
    diagnostics: dict = field(default_factory=dict)

    @property
    def ess(self) -> float:
        """Kish effective sample size of the weights (MCMC: an autocorrelation estimate, when the
        chain was long enough)."""
        if "ess" in self.diagnostics:
            return float(self.diagnostics["ess"])
        return float(1.0 / np.sum(self.weights ** 2))


def _dynesty_mode(plan: PosteriorPlan, mode: int, pool, on_calls=None) -> ModePosterior:
    import dynesty  # noqa: PLC0415

    so = plan.sampler
    rng = np.random.default_rng([plan.seed, mode])
    ndim = len(plan.names)
    nlive = max(so.live_points, MIN_LIVE_PER_UNKNOWN * ndim + 1)  # fewer cannot span the unknowns' space
    sampler = dynesty.NestedSampler(Likelihood(plan, mode), PriorTransform(plan.specs), ndim, nlive=nlive,
                                    bound="multi", sample=so.method, rstate=rng, pool=pool, queue_size=so.batch,
                                    use_pool={"prior_transform": False}, blob=True)
    seen = [0]

    def report(results, niter, ncall, **kw):
        if on_calls is not None:
            on_calls(ncall - seen[0])
        seen[0] = ncall

    with warnings.catch_warnings():
        # stopping at the call limit is reported with the result, not as a Python warning
        warnings.simplefilter("ignore", UserWarning)
        sampler.run_nested(dlogz=so.dlogz, maxcall=so.max_calls, print_progress=on_calls is not None,
                           print_func=report)
    r = sampler.results
    logwt = np.asarray(r.logwt)
    w = np.exp(logwt - logwt.max())
    w /= w.sum()
    blob = np.asarray(r.blob, float).reshape(len(w), 2)
    return ModePosterior(plan.modes[mode], np.asarray(r.samples), w, blob[:, 0] > 0.5, blob[:, 1], int(np.sum(r.ncall)),
                         float(r.logz[-1]), float(r.logzerr[-1]),
                         {"iterations": int(r.niter), "efficiency_pct": float(r.eff), "live_points": nlive,
                          "stopped_at_call_limit": bool(np.sum(r.ncall) >= so.max_calls)})


def _emcee_mode(plan: PosteriorPlan, mode: int, pool, on_calls=None) -> ModePosterior:
    import emcee  # noqa: PLC0415

    so = plan.sampler
    ndim = len(plan.names)
    nw = so.walkers or 2 * ndim + 2
    nw += nw % 2
    steps = max(2, min(so.steps, so.max_calls // nw))
    rng = np.random.default_rng([plan.seed, mode])
    p = _problem(plan, mode)
    x0 = np.array(plan.starts[mode])
    lo, hi = np.array([(s.lo, s.hi) for s in plan.specs]).T
    scale = 0.1 * np.abs(p.steps(x0[:len(plan.problem_names)]))
    scale = np.append(scale, [0.1 * (s.sd if s.kind == "normal" else s.hi - s.lo)
                              for s in plan.specs[len(plan.problem_names):len(plan.problem_names) + len(plan.inputs)]])
    if plan.scaled:
        scale = np.append(scale, 0.1 * x0[-1])
    init = np.clip(x0 + scale * rng.standard_normal((nw, ndim)), lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
    sampler = emcee.EnsembleSampler(nw, ndim, LogPosterior(plan, mode), pool=pool)
    sampler.random_state = np.random.RandomState(int(rng.integers(2 ** 31))).get_state()
    for _ in sampler.sample(init, iterations=steps):
        if on_calls is not None:
            on_calls(nw)
    burn = steps // 2
    chain = sampler.get_chain(discard=burn, flat=True)
    blobs = np.asarray(sampler.get_blobs(discard=burn, flat=True), float).reshape(len(chain), 2)
    diag = {"walkers": nw, "steps": steps, "acceptance": float(np.mean(sampler.acceptance_fraction))}
    logging.getLogger("emcee").setLevel(logging.ERROR)  # a short chain is reported below, not logged
    try:
        tau = sampler.get_autocorr_time(discard=burn, quiet=True)
        diag["autocorr_steps"] = float(np.max(tau))
        diag["ess"] = float(len(chain) / np.max(tau))
    except Exception:  # noqa: BLE001 - emcee refuses an estimate on short chains; say so instead
        diag["autocorr_steps"] = None
    w = np.full(len(chain), 1.0 / len(chain))
    return ModePosterior(plan.modes[mode], chain, w, blobs[:, 0] > 0.5, blobs[:, 1], nw * steps, None, None, diag)


def sample_mode(plan: PosteriorPlan, mode: int, pool=None, on_calls=None) -> ModePosterior:
    """Sample mode ``mode`` of the plan with its sampler; ``on_calls(n)`` hears of each batch."""
    pool = pool or SerialPool()
    if plan.sampler.sampler == "dynesty":
        return _dynesty_mode(plan, mode, pool, on_calls)
    if plan.sampler.sampler == "emcee":
        return _emcee_mode(plan, mode, pool, on_calls)
    raise ValueError(f"sampler {plan.sampler.sampler!r}: expected dynesty or emcee")


@dataclass(frozen=True, eq=False)
class Posterior:
    """Every mode's samples and the modes' probabilities."""

    plan: PosteriorPlan
    modes: tuple[ModePosterior, ...]

    @property
    def mode_probabilities(self) -> np.ndarray:
        """p(m | data) from the evidences (one mode: 1; MCMC with several modes: not defined)."""
        if len(self.modes) == 1:
            return np.ones(1)
        lz = np.array([m.log_evidence for m in self.modes], float)
        w = np.exp(lz - lz.max())
        return w / w.sum()

    def pooled(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All modes' samples, their weights (mode probability x weight in the mode) and the
        index of the mode each came from."""
        probs = self.mode_probabilities
        xs = np.concatenate([m.samples for m in self.modes])
        ws = np.concatenate([p * m.weights for p, m in zip(probs, self.modes)])
        idx = np.concatenate([np.full(len(m.weights), k) for k, m in enumerate(self.modes)])
        return xs, ws / ws.sum(), idx


def sampled_modes(plan: PosteriorPlan) -> range:
    """The modes a plan's sampler samples (MCMC: the first only; it gives no evidence to weigh
    modes with)."""
    return range(len(plan.modes)) if plan.sampler.sampler == "dynesty" else range(1)


def sample_mode_task(plan: PosteriorPlan, mode: int) -> ModePosterior:
    """One mode sampled where it runs (a task of an engine's ``map``)."""
    return sample_mode(plan, mode)


def run_posterior(plan: PosteriorPlan, pool=None, on_calls=None, mode_map=None, on_mode=None) -> Posterior:
    """Sample every mode of the plan. With ``mode_map`` (an engine's ``map(fn, shared, items,
    on_result)``) and several modes, each mode runs whole as one task; otherwise the modes run
    in turn with their likelihood calls on ``pool``. The samples are the same either way."""
    modes = sampled_modes(plan)
    if mode_map is not None and len(modes) > 1:
        return Posterior(plan, tuple(mode_map(sample_mode_task, plan, list(modes), on_result=on_mode)))
    out = []
    for m in modes:
        out.append(sample_mode(plan, m, pool, on_calls))
        if on_mode is not None:
            on_mode(out[-1])
    return Posterior(plan, tuple(out))


def weighted_quantile(x: np.ndarray, w: np.ndarray, q: float) -> float:
    """The ``q`` quantile of values ``x`` with weights ``w``."""
    order = np.argsort(x)
    c = np.cumsum(w[order])
    c = (c - 0.5 * w[order]) / c[-1]
    return float(np.interp(q, c, x[order]))


def percentiles(x: np.ndarray, w: np.ndarray) -> dict[str, float]:
    """median, p05, p95, mean and sd of weighted values."""
    mean = float(np.sum(w * x))
    return {"median": weighted_quantile(x, w, 0.5), "p05": weighted_quantile(x, w, 0.05),
            "p95": weighted_quantile(x, w, 0.95), "mean": mean, "sd": float(np.sqrt(np.sum(w * (x - mean) ** 2)))}
