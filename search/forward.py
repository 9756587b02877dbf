"""The forward search: Nelder-Mead on the pre-impact unknowns until the simulated rest poses
match the measured ones.

Unknowns: each car's pre-impact speed along its heading; optionally each car's sideslip (the
direction of travel off the heading) and pre-impact yaw rate; the restitution of either impact
where the scenario gives a range. Lock states the scenario leaves unknown are searched over a
discrete set: every combination is screened with the speeds alone, the best few get the full
search. The measured speeds in a scenario are never read here.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time

import numpy as np
from scipy.optimize import minimize

from sim.first_impact import SimulationError
from sim.priors import brake_prior_penalty
from sim.vehicle import WHEEL_NAMES, lock_bits, wheel_state
from sim.scenario import Scenario
from sim.trajectory import Trajectory
from sim.world import Motion, World, initial_velocity

from .common import SearchError, SearchOptions, check_can_start, optimizer_record, verdict_notes  # noqa: F401 (re-exported)
from .estimate import momentum_start
from .evidence import NO_COLLISION, Fit, evaluate, motion_warnings
from .global_stage import global_search
from .locks import WHEEL_CANDIDATES, per_wheel_mixtures, wheel_options
from .result import Reconstruction, WheelTrial, fitting_trials, verdict_of

SPEED_BOUNDS_KMH = (0.5, 200.0)
POSE_BOUND_SD = 4.0
"""Impact-pose offsets are searched within this many prior sds."""
WORLD_CACHE_SIZE = 256
NO_WORLD_FIT = Fit(2.0 * NO_COLLISION, (1e3,) * 6, None, False, False)
"""The score of a point whose moved impact poses cannot collide (no simulation)."""
SIDESLIP_BOUNDS_DEG = (-30.0, 30.0)
YAW_BOUNDS_RAD_S = (-3.0, 3.0)


class Problem:
    """The unknowns of one search, their bounds, and one forward simulation per point."""

    def __init__(self, world: World, wheels, opts: SearchOptions, fit_restitution: bool | None = None,
                 brake_cars: tuple[bool, bool] = (False, False)):
        self.world, self.wheels, self.opts = world, wheels, opts
        scn = world.scenario
        self.scenario = scn
        names, lo, hi = [], [], []
        for v in scn.vehicles:
            names.append(f"speed_kmh.{v.id}")
            lo.append(SPEED_BOUNDS_KMH[0])
            hi.append(SPEED_BOUNDS_KMH[1])
        if opts.fit_sideslip:
            for v in scn.vehicles:
                names.append(f"sideslip_deg.{v.id}")
                lo.append(SIDESLIP_BOUNDS_DEG[0])
                hi.append(SIDESLIP_BOUNDS_DEG[1])
        if opts.fit_yaw_rate:
            for v in scn.vehicles:
                names.append(f"yaw_rate_rad_s.{v.id}")
                lo.append(YAW_BOUNDS_RAD_S[0])
                hi.append(YAW_BOUNDS_RAD_S[1])
        pri = scn.priors
        if opts.fit_poses:
            for v in scn.vehicles:
                for kind, sd in (("pose_dx_m", pri.pose_sd_m), ("pose_dy_m", pri.pose_sd_m),
                                 ("pose_dheading_deg", pri.pose_heading_sd_deg)):
                    names.append(f"{kind}.{v.id}")
                    lo.append(-POSE_BOUND_SD * sd)
                    hi.append(POSE_BOUND_SD * sd)
        for c, v in enumerate(scn.vehicles):
            if brake_cars[c]:
                for w in WHEEL_NAMES:
                    names.append(f"brake.{v.id}.{w}")
                    lo.append(0.0)
                    hi.append(1.0)
        if opts.fit_impact_centre:
            names.append("centre_m.first")
            lo.append(world.first.plane_extent_m[0])
            hi.append(world.first.plane_extent_m[1])
        fit_e = opts.fit_restitution if fit_restitution is None else fit_restitution
        self.e_fixed = {}
        specs = {"first": scn.impact, "second": scn.second_impact}
        for label, spec in specs.items():
            for comp, attr in (("n", "restitution_normal"), ("t", "restitution_tangential")):
                r = None if spec is None else getattr(spec, attr)
                key = f"e_{comp}.{label}"
                if r is not None and r.is_range and fit_e:
                    names.append(key)
                    lo.append(r.lo)
                    hi.append(r.hi)
                else:
                    self.e_fixed[key] = None if r is None else r.value
        self.names = tuple(names)
        self.bounds = list(zip(lo, hi))
        sds = {"sideslip_deg": pri.travel_sd_deg, "pose_dx_m": pri.pose_sd_m, "pose_dy_m": pri.pose_sd_m,
               "pose_dheading_deg": pri.pose_heading_sd_deg}
        self.prior_sd = np.array([sds.get(n.split(".", 1)[0], np.inf) for n in self.names])
        """Each unknown's prior sd (infinite: no prior; speeds and restitution are uniform in
        their bounds)."""
        self._pose_idx = [i for i, n in enumerate(self.names) if n.startswith("pose_")]
        self._brake_idx = [i for i, n in enumerate(self.names) if n.startswith("brake.")]
        self.best: tuple[float, np.ndarray, Fit] | None = None
        """The best point any stage evaluated: ``(objective, x, fit)``."""
        self._worlds: dict[bytes, World | None] = {}
        self.evaluations = 0
        self.runs: list = []
        """Every scipy optimiser result of this problem, in order."""

    def midpoint_restitution(self) -> dict[str, float]:
        """The restitution values used where they are not fitted."""
        out = {}
        for label, spec in (("first", self.scenario.impact), ("second", self.scenario.second_impact)):
            if spec is not None:
                out[f"e_n.{label}"] = spec.restitution_normal.value
                out[f"e_t.{label}"] = spec.restitution_tangential.value
        return out

    def x0(self, speeds_kmh: dict[str, float]) -> np.ndarray:
        """A start point: the given speeds, zero sideslip and yaw, restitution midpoints."""
        mid = self.midpoint_restitution()
        out = []
        for n in self.names:
            kind, key = n.split(".", 1)
            if kind == "speed_kmh":
                out.append(speeds_kmh[key])
            elif kind == "brake":
                vid, w = key.split(".")
                out.append(float(self.wheels[self.scenario.ids.index(vid)][WHEEL_NAMES.index(w)]))
            elif kind in ("sideslip_deg", "yaw_rate_rad_s", "centre_m") or kind.startswith("pose_"):
                out.append(0.0)
            else:
                out.append(mid[n])
        return np.array(out)

    def steps(self, x: np.ndarray) -> np.ndarray:
        """Initial simplex edge per unknown."""
        out = []
        for n, xi, (lo, hi) in zip(self.names, x, self.bounds):
            kind = n.split(".", 1)[0]
            out.append({"speed_kmh": max(3.0, 0.15 * abs(xi)), "sideslip_deg": 5.0,
                        "yaw_rate_rad_s": 0.3, "centre_m": 0.1}.get(kind, 0.25 * (hi - lo)))
            if kind.startswith("pose_"):
                out[-1] = 0.125 * (hi - lo)  # one prior sd
            elif kind == "brake":
                out[-1] = -0.3 if xi > 0.5 else 0.3  # into the box from a locked or a rolling wheel
        return np.array(out)

    def decode(self, x: np.ndarray) -> tuple[dict[str, Motion], tuple[float, float], tuple[float, float]]:
        """Point -> pre-impact motions and the two restitution pairs."""
        vals = dict(zip(self.names, (float(v) for v in x)))
        motions = {}
        for v in self.scenario.vehicles:
            slip = vals.get(f"sideslip_deg.{v.id}", 0.0)
            # the direction of travel is taken off the car's heading at the impact, moved or not
            turn = vals.get(f"pose_dheading_deg.{v.id}")
            explicit = f"sideslip_deg.{v.id}" in vals or turn is not None
            motions[v.id] = Motion(vals[f"speed_kmh.{v.id}"],
                                   v.impact.heading_deg + (turn or 0.0) + slip if explicit else None,
                                   vals.get(f"yaw_rate_rad_s.{v.id}", 0.0))

        def e(label):
            n = vals.get(f"e_n.{label}", self.e_fixed.get(f"e_n.{label}"))
            t = vals.get(f"e_t.{label}", self.e_fixed.get(f"e_t.{label}"))
            return None if n is None else (n, t)

        return motions, e("first"), e("second")

    def pose_offsets(self, x: np.ndarray) -> dict[str, tuple[float, float, float]]:
        """Each car's impact-pose offset (dx m, dy m, dheading deg) at point ``x`` (empty when
        the poses are not unknowns)."""
        if not self._pose_idx:
            return {}
        vals = dict(zip(self.names, (float(v) for v in x)))
        return {v.id: (vals[f"pose_dx_m.{v.id}"], vals[f"pose_dy_m.{v.id}"], vals[f"pose_dheading_deg.{v.id}"])
                for v in self.scenario.vehicles}

    def world_at(self, x: np.ndarray) -> World | None:
        """The world of point ``x``: the search's own, or one built at the moved impact poses
        (``None`` where those poses cannot collide, e.g. they no longer touch)."""
        if not self._pose_idx:
            return self.world
        key = np.round(x[self._pose_idx], 6).tobytes()
        if key not in self._worlds:
            if len(self._worlds) >= WORLD_CACHE_SIZE:
                self._worlds.pop(next(iter(self._worlds)))
            try:
                self._worlds[key] = World(self.scenario.moved_impact_poses(self.pose_offsets(x)), self.world.config)
            except SimulationError:
                self._worlds[key] = None
        return self._worlds[key]

    def centre(self, x: np.ndarray, world: World | None = None) -> tuple[float, float] | None:
        """The first impact's centre at point ``x`` when it is an unknown, else ``None``."""
        if "centre_m.first" not in self.names:
            return None
        return (world or self.world).first.centre_at(float(x[self.names.index("centre_m.first")]))

    def wheels_at(self, x: np.ndarray):
        """Both cars' wheel states at point ``x``: the problem's, with fitted brake factors."""
        if not self._brake_idx:
            return self.wheels
        vals = dict(zip(self.names, (float(v) for v in x)))
        out = []
        for c, v in enumerate(self.scenario.vehicles):
            out.append(tuple(wheel_state(min(max(vals[f"brake.{v.id}.{w}"], 0.0), 1.0))
                             if f"brake.{v.id}.{w}" in vals else self.wheels[c][i] for i, w in enumerate(WHEEL_NAMES)))
        return tuple(out)

    def prior_penalty(self, x: np.ndarray) -> float:
        """The priors' share of the objective: the squared distance of each unknown with a
        normal prior from its mean (the scenario's value, zero offset), in standard deviations,
        and each fitted brake factor's ``-2 log`` prior density relative to a locked or rolling
        wheel's."""
        x = np.asarray(x, float)
        pen = float(np.sum((x / self.prior_sd) ** 2))
        return pen + sum(brake_prior_penalty(min(max(float(x[i]), 0.0), 1.0)) for i in self._brake_idx)

    def simulate(self, x: np.ndarray) -> Trajectory | None:
        """One forward simulation at point ``x`` (``None`` where its impact poses cannot collide)."""
        world = self.world_at(x)
        if world is None:
            return None
        motions, e1, e2 = self.decode(x)
        vel = tuple(initial_velocity(v, motions[v.id]) for v in world.scenario.vehicles)
        return world.run(vel, self.wheels_at(x), e1, e2, first_centre=self.centre(x, world))

    def fit(self, x: np.ndarray) -> tuple[Fit, Trajectory | None]:
        """Simulate and score, the priors' penalty included (counts one evaluation)."""
        self.evaluations += 1
        tr = self.simulate(x)
        if tr is None:
            return NO_WORLD_FIT, None
        fit = evaluate(self.world_at(x).scenario, tr)
        pen = self.prior_penalty(x)
        if pen > 0.0 and fit.collision:
            fit = dataclasses.replace(fit, objective=fit.objective + pen, prior_penalty=pen)
        if self.best is None or fit.objective < self.best[0]:
            self.best = (fit.objective, np.array(x, float), fit)
        return fit, tr

    def clip(self, x: np.ndarray) -> np.ndarray:
        """Project onto the bounds."""
        return np.array([min(max(xi, lo), hi) for xi, (lo, hi) in zip(x, self.bounds)])


def nelder_mead(problem: Problem, x0: np.ndarray, budget: int, tick=None) -> tuple[np.ndarray, Fit]:
    """Bounded Nelder-Mead with restarts from the best point while the fit is outside the tolerance.

    Deterministic: the same inputs give the same answer.
    """
    best_x, best = problem.clip(x0), None
    cache: dict[bytes, Fit] = {}

    def f(x):
        key = np.round(x, 9).tobytes()
        if key not in cache:
            cache[key] = problem.fit(x)[0]
            if tick:
                tick()
        return cache[key].objective

    used0 = problem.evaluations
    scale = 1.0
    for attempt in range(4):
        left = budget - (problem.evaluations - used0)
        if left <= len(problem.names) + 2:
            break
        x = best_x
        simplex = [x] + [problem.clip(x + np.eye(len(x))[i] * problem.steps(x)[i] * scale * (1 if attempt % 2 == 0 else -1))
                         for i in range(len(x))]
        r = minimize(f, x, method="Nelder-Mead", bounds=problem.bounds,
                     options={"maxfev": left, "xatol": 0.02, "fatol": 1e-4, "initial_simplex": np.array(simplex),
                              "adaptive": len(x) > 3})
        problem.runs.append(r)
        cand = problem.clip(r.x)
        fc = cache.get(np.round(cand, 9).tobytes()) or problem.fit(cand)[0]
        if best is None or fc.objective < best.objective - 1e-12:
            improved = best is None or fc.objective < 0.999 * best.objective
            best_x, best = cand, fc
        else:
            improved = False
        if best.inside and not improved:
            break
        scale *= 0.5 if best.inside else 1.0
    return best_x, best


GRID_FACTORS = (0.55, 0.75, 1.0, 1.3, 1.7)
CLOSING_START_MS = 2.0
"""Closing speed of the contact points given to a start point that had none, m/s."""


def closing_start(problem: Problem, x: np.ndarray) -> np.ndarray:
    """``x`` with its speeds moved, if need be, so that the cars close at the first impact.

    A start on the side where they do not close would leave the search where the rest poses
    are reached with no collision at all. The closing speed is linear in the two speeds (along
    the directions of travel, at the first impact's normal), so the smallest move is exact.
    """
    motions, _, _ = problem.decode(x)
    n = np.asarray(problem.world.first.normal)
    comp = []
    for v in problem.scenario.vehicles:
        hd = np.radians(motions[v.id].travel_deg(v))
        comp.append(float(np.array([np.cos(hd), np.sin(hd)]) @ n))
    # closing = s_A * comp_A - s_B * comp_B (m/s); the yaw rates are ignored here
    g = np.array([comp[0], -comp[1]])
    closing = (x[0] * g[0] + x[1] * g[1]) / 3.6
    if closing >= CLOSING_START_MS or g @ g < 1e-12:
        return x
    y = x.copy()
    y[:2] = x[:2] + g * (CLOSING_START_MS - closing) * 3.6 / (g @ g)
    return problem.clip(y)


def grid_start(problem: Problem, x0: np.ndarray, tick=None, keep: int = 1) -> list[np.ndarray]:
    """The best points of a coarse grid of both speeds around ``x0`` (other unknowns as in x0).

    The misfit is rough (impacts come and go), so a look at the whole neighbourhood before the
    simplex starts avoids settling in the nearest local basin.
    """
    scored = []
    for fa, fb in itertools.product(GRID_FACTORS, GRID_FACTORS):
        x = x0.copy()
        x[0], x[1] = x0[0] * fa, x0[1] * fb
        x = problem.clip(x)
        scored.append((problem.fit(x)[0].objective, fa, fb, x))
        if tick:
            tick()
    scored.sort(key=lambda s: s[:3])
    if scored[0][0] >= NO_COLLISION:
        return [closing_start(problem, x0)]
    return [s[3] for s in scored[:keep]]


def speed_interval(problem: Problem, x: np.ndarray, i: int, step_kmh: float = 0.5,
                   resolution_kmh: float = 0.05, reach_kmh: float = 30.0) -> tuple[float, float] | None:
    """Range of unknown ``i`` (a speed) over which the fit stays inside the tolerance.

    Only that speed moves; everything else stays at the optimum. ``None`` when the optimum itself
    is outside the tolerance.
    """
    def inside(v):
        y = x.copy()
        y[i] = v
        return problem.fit(y)[0].inside

    if not inside(x[i]):
        return None
    lo_b, hi_b = problem.bounds[i]
    ends = []
    for sign in (-1.0, 1.0):
        good = x[i]
        v = x[i]
        bad = None
        while abs(v - x[i]) < reach_kmh:
            v = min(max(v + sign * step_kmh, lo_b), hi_b)
            if inside(v):
                good = v
                if v in (lo_b, hi_b):
                    break
            else:
                bad = v
                break
        if bad is not None:
            while abs(bad - good) > resolution_kmh:
                mid = 0.5 * (good + bad)
                if inside(mid):
                    good = mid
                else:
                    bad = mid
        ends.append(good)
    return (float(ends[0]), float(ends[1]))


class _LockSearch:
    """Searches of one scenario over lock-state combinations, counting every simulation."""

    def __init__(self, world: World, opts: SearchOptions, tick):
        self.world, self.opts, self.tick = world, opts, tick
        self.evaluations = 0
        self.trials: list[WheelTrial] = []
        self.results: dict = {}
        self.optimizer_runs: list[dict] = []

    def _trial(self, p: Problem, combo, x, fit: Fit, stage: str) -> WheelTrial:
        motions, _, _ = p.decode(x)
        t = WheelTrial(combo, fit.objective, fit.inside, stage, (float(x[0]), float(x[1])),
                       not motion_warnings((p.world_at(x) or p.world).scenario, motions, "forward"),
                       tuple(zip(p.names, map(float, x))))
        self.trials.append(t)
        return t

    def screen(self, combos) -> list[tuple[float, tuple, np.ndarray]]:
        """Every unknown, a small budget; sorted best first. (Restitution is fitted here too: held
        at the middle of its range, the screening can drop the combination that balances
        momentum only with a sticking or a sliding contact.)"""
        out = []
        for combo in combos:
            p = Problem(self.world, combo, self.opts)
            start = grid_start(p, p.x0(momentum_start(p.scenario, combo, self.world.first.normal)), self.tick)[0]
            x, fit = nelder_mead(p, start, self.opts.screen_evaluations, self.tick)
            self.evaluations += p.evaluations
            self.optimizer_runs += [optimizer_record("screen", r, combo) for r in p.runs]
            self._trial(p, combo, x, fit, "screen")
            out.append((fit.objective, combo, x))
        out.sort(key=lambda s: s[0])
        return out

    def full(self, combo, x_screen, given: dict[str, float] | None = None) -> tuple[Problem, np.ndarray, Fit]:
        """Every unknown, the full budget, from the screening's point (or the ``given`` start
        values by name) when it fits better than the grid's best."""
        p = Problem(self.world, combo, self.opts)
        x0 = p.x0(momentum_start(p.scenario, combo, self.world.first.normal))
        start = grid_start(p, x0, self.tick)[0]
        if x_screen is not None or given:
            x1 = x0.copy()
            if x_screen is not None:
                n = min(len(x_screen), len(x1))
                x1[:n] = x_screen[:n]
            for name, val in (given or {}).items():
                if name in p.names:
                    x1[p.names.index(name)] = val
            x1 = p.clip(x1)
            if p.fit(x1)[0].objective <= p.fit(start)[0].objective:
                start = x1
        if self.opts.global_method != "none":
            xg, fg = global_search(p, start, self.opts.global_evaluations, self.opts.global_method,
                                   self.opts.seed, self.tick)
            if fg is not None and fg.objective < p.fit(start)[0].objective:
                start = xg
        x, fit = nelder_mead(p, start, self.opts.max_evaluations, self.tick)
        if p.best is not None and p.best[0] < fit.objective:
            # never worse than a point the search evaluated (grid, screening or global stage)
            x, fit = p.best[1].copy(), p.best[2]
        self.evaluations += p.evaluations
        self.optimizer_runs += [optimizer_record("full", r, combo) for r in p.runs]
        self._trial(p, combo, x, fit, "full")
        self.results[combo] = (p, x, fit)
        return p, x, fit

    def brakes(self, combo, x_from, names_from, inferred) -> tuple[Problem, np.ndarray, Fit]:
        """The inferred cars' brake factors as unknowns too (with their prior), from the best
        point of lock states ``combo`` (``x_from`` over ``names_from``)."""
        p = Problem(self.world, combo, self.opts, brake_cars=inferred)
        vals = dict(zip(names_from, x_from))
        start = p.x0({v.id: vals[f"speed_kmh.{v.id}"] for v in p.scenario.vehicles})
        start = np.array([vals.get(n, s) for n, s in zip(p.names, start)])
        x, fit = nelder_mead(p, start, self.opts.max_evaluations, self.tick)
        if p.best is not None and p.best[0] < fit.objective:
            x, fit = p.best[1].copy(), p.best[2]
        self.evaluations += p.evaluations
        self.optimizer_runs += [optimizer_record("brake factors", r, combo) for r in p.runs]
        wheels = p.wheels_at(x)
        self._trial(p, wheels, x, fit, "brakes")
        self.results[wheels] = (p, x, fit)
        return p, x, fit


def reconstruct_forward(scn: Scenario, opts: SearchOptions = SearchOptions(),
                        wheels: dict[str, tuple[bool, ...]] | None = None, progress=None) -> Reconstruction:
    """Forward Nelder-Mead reconstruction (the main method)."""
    check_can_start(scn)
    t0 = time.perf_counter()
    world = World(scn, opts.config)
    combos, inferred = wheel_options(scn, wheels)
    tick = progress.update if progress is not None else None
    grid = len(GRID_FACTORS) ** 2 + (opts.global_evaluations if opts.global_method != "none" else 0)
    screen_cost = opts.screen_evaluations + len(GRID_FACTORS) ** 2
    if progress is not None:
        progress.total = (len(combos) * screen_cost if len(combos) > 1 else 0) + \
            min(len(combos), opts.screen_keep) * (opts.max_evaluations + grid + 2)
    search = _LockSearch(world, opts, tick)
    notes = []
    started = _start_from_momentum(scn, opts, wheels, search, notes) if opts.start == "momentum" else False
    if not started:
        if len(combos) > 1:
            finalists = [(c, x) for _, c, x in search.screen(combos)[:opts.screen_keep]]
        else:
            finalists = [(combos[0], None)]
        for combo, x_screen in finalists:
            search.full(combo, x_screen)
    if any(inferred) and not fitting_trials(search.trials):
        # no axle-level combination fits: try the per-wheel mixtures around the best one
        best_combo = min(search.results.items(), key=lambda kv: kv[1][2].objective)[0]
        mixtures = per_wheel_mixtures(best_combo, inferred)
        if progress is not None:
            progress.total += len(mixtures) * screen_cost + 2 * (opts.max_evaluations + grid + 2)
            progress.refresh()
        for _, combo, x in search.screen(mixtures)[:2]:
            search.full(combo, x)
        notes.append(f"no axle-level lock states fit; {len(mixtures)} per-wheel mixtures were screened "
                     "(one car at a time, the other at its best state)")
    if opts.fit_brakes and any(inferred) and not fitting_trials(search.trials):
        # nothing fits with wheels locked or rolling: let the inferred cars' wheels drag
        best_combo, (bp, bx, _) = min(search.results.items(), key=lambda kv: kv[1][2].objective)
        if progress is not None:
            progress.total += opts.max_evaluations
            progress.refresh()
        search.brakes(best_combo, bx, bp.names, inferred)
        notes.append(f"no locked/rolling wheel states fit; brake factors in [0, 1] were fitted from the best "
                     f"({' '.join(lock_bits(w) for w in best_combo)}), with a prior that favours locked and rolling "
                     "wheels")
    # the answer: the best fitting combination with a plausible motion, else the best of all
    ranked = sorted(search.results.items(), key=lambda kv: kv[1][2].objective)
    plausible = {t.wheels for t in search.trials if t.stage == "full" and t.inside and t.plausible}
    combo, (p, x, fit) = next(((c, r) for c, r in ranked if c in plausible), ranked[0])
    verdict = verdict_of(search.trials)
    counted = sum(q.evaluations for q, _, _ in search.results.values())
    intervals = _intervals(search, scn, p, x, verdict)
    evaluations = search.evaluations + sum(q.evaluations for q, _, _ in search.results.values()) - counted
    fit, traj = p.fit(x)
    motions, e1, e2 = p.decode(x)
    notes = list(traj.notes) + motion_warnings((p.world_at(x) or p.world).scenario, motions, "forward") + notes
    centre = p.centre(x, p.world_at(x))
    notes += moved_notes(p, x)
    if centre is not None:
        moved = math.dist(centre, p.world_at(x).first.center)
        at_centroid = x.copy()
        at_centroid[p.names.index("centre_m.first")] = 0.0
        before = p.fit(at_centroid)[0].objective
        notes.append(f"fitted impact centre ({centre[0]:.2f}, {centre[1]:.2f}) m, {moved:.2f} m along the impact "
                     f"plane from the overlap centroid; objective {fit.objective:.2f} there against {before:.2f} "
                     "with the same motion at the centroid")
    if scn.second_impact is not None and not fit.second_impact:
        notes.append("the scenario reports a second impact but the best simulation has none")
    notes += verdict_notes(scn, verdict, search.trials, fit)
    return Reconstruction(
        scenario=scn, method="forward", motions=motions, restitution=e1 or scn.restitution("first"),
        second_restitution=e2 or scn.restitution("second"), wheels=p.wheels_at(x), wheels_inferred=inferred,
        trajectory=traj, fit=fit, verdict=verdict, evaluations=evaluations + 1,
        wall_time_s=time.perf_counter() - t0, speed_intervals_kmh=intervals, wheel_trials=tuple(search.trials),
        unknowns=p.names, assumptions=search_assumptions(opts, p), notes=tuple(notes),
        optimizer_runs=tuple(search.optimizer_runs),
        fitted_values=tuple((n, float(v)) for n, v in zip(p.names, x)),
    )


def moved_notes(p: Problem, x: np.ndarray) -> list[str]:
    """How far each unknown with a prior moved from its prior mean, in its units and in sds."""
    vals = dict(zip(p.names, (float(v) for v in x)))
    sd = dict(zip(p.names, p.prior_sd))
    out = []
    for v in p.scenario.vehicles:
        k = f"sideslip_deg.{v.id}"
        if k in vals:
            out.append(f"vehicle {v.id}: direction of travel {vals[k]:+.1f} deg off the heading ({abs(vals[k]) / sd[k]:.1f} sd)")
        if f"pose_dx_m.{v.id}" in vals:
            d = [vals[f"{kind}.{v.id}"] for kind in ("pose_dx_m", "pose_dy_m", "pose_dheading_deg")]
            s = [abs(d[i]) / sd[f"{kind}.{v.id}"] for i, kind in enumerate(("pose_dx_m", "pose_dy_m", "pose_dheading_deg"))]
            out.append(f"vehicle {v.id}: impact pose moved by ({d[0]:+.2f} m, {d[1]:+.2f} m, {d[2]:+.1f} deg), "
                       f"({s[0]:.1f}, {s[1]:.1f}, {s[2]:.1f}) sd")
        if f"brake.{v.id}.LF" in vals:
            b = p.wheels_at(x)[p.scenario.ids.index(v.id)]
            out.append(f"vehicle {v.id}: brake factors fitted, LF RF LR RR {lock_bits(b)} "
                       "(1 locked, 0 rolling, between: dragging)")
    pen = p.prior_penalty(x)
    if out:
        out.append(f"the priors add {pen:.2f} to the objective")
    return out


def _start_from_momentum(scn: Scenario, opts: SearchOptions, wheels, search: _LockSearch, notes: list) -> bool:
    """Full searches of the momentum method's best lock-state combinations, from its speeds,
    restitution and impact centre. False when none of them fits (the usual screening follows)."""
    from .momentum import reconstruct_momentum  # noqa: PLC0415 - the momentum method checks with this module's world

    mom = reconstruct_momentum(scn, opts, wheels)
    search.evaluations += mom.evaluations
    search.optimizer_runs += list(mom.optimizer_runs)
    m = mom.stages["momentum"]
    k0, n = search.world.first.center, search.world.first.normal
    offset = (m["centre"][0] - k0[0]) * n[1] - (m["centre"][1] - k0[1]) * n[0]
    given = {"centre_m.first": offset, "e_n.first": mom.restitution[0], "e_t.first": mom.restitution[1]}
    for t in sorted(mom.wheel_trials, key=lambda t: t.objective)[:opts.screen_keep]:
        search.full(t.wheels, np.array(t.speeds_kmh), given)
    notes.append(f"started from the momentum method ({mom.evaluations} simulations): its {min(len(mom.wheel_trials), opts.screen_keep)} "
                 "best lock-state combinations, speeds, restitution and impact centre")
    if fitting_trials(search.trials):
        return True
    notes.append("none of the momentum method's combinations fits in the forward search: the lock states are screened as usual")
    return False


def _intervals(search: _LockSearch, scn: Scenario, p: Problem, x: np.ndarray, verdict: str) -> dict:
    """Per car, the speeds inside the tolerance: around the answer, and, when several lock-state
    combinations fit, over all of them (each one's interval, or its speeds where it was only
    screened)."""
    out = {v.id: speed_interval(p, x, c) for c, v in enumerate(scn.vehicles)}
    if verdict != "ambiguous":
        return out
    for t in fitting_trials(search.trials):
        if not t.plausible or t.wheels == p.wheels:
            continue
        if t.wheels in search.results:
            q, y, _ = search.results[t.wheels]
            spans = [speed_interval(q, y, c) for c in range(2)]
        else:
            spans = [(s, s) for s in t.speeds_kmh]
        for c, v in enumerate(scn.vehicles):
            if spans[c] is None:
                continue
            lo, hi = out[v.id] or spans[c]
            out[v.id] = (min(lo, spans[c][0]), max(hi, spans[c][1]))
    return out


def search_assumptions(opts: SearchOptions, p: Problem) -> dict:
    """The search settings as reported with a result."""
    return {
        "unknowns": list(p.names), "bounds": {n: list(b) for n, b in zip(p.names, p.bounds)},
        "fixed_restitution": {k: v for k, v in p.e_fixed.items() if v is not None},
        "max_evaluations_per_combination": opts.max_evaluations,
        "screen_evaluations_per_combination": opts.screen_evaluations, "screen_keep": opts.screen_keep,
        "mark_tolerance_m": p.scenario.tolerance.mark_m, "dt_s": opts.config.dt_s, "crush": opts.config.crush,
        "start": opts.start, "fit_impact_centre": opts.fit_impact_centre, "fit_poses": opts.fit_poses,
        "fit_brakes": opts.fit_brakes,
        "global_stage": {"method": opts.global_method, "evaluations": opts.global_evaluations, "seed": opts.seed},
        "priors": p.scenario.priors.as_json(),
        "wheel_candidates": list(WHEEL_CANDIDATES),
    }
