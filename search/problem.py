"""One search problem: the unknowns of a forward search, their bounds and priors, and one
forward simulation and score per point.

Unknowns: each car's pre-impact speed along its heading; optionally each car's direction of
travel off its heading and pre-impact yaw rate, its impact pose and where its bumpers lie (with
the scenario's priors), the inferred cars' brake factors, the first impact's centre along its
plane, and the restitution of either impact where the scenario gives a range. The objective is
the evidence's misfit plus the priors' penalty (a MAP point).
"""

from __future__ import annotations

import dataclasses
import hashlib
import pickle

import numpy as np

from sim.first_impact import SimulationError
from sim.priors import brake_prior_penalty
from sim.trajectory import Trajectory
from sim.vehicle import WHEEL_NAMES, lock_bits, wheel_state
from sim.world import Motion, World, initial_velocity

from .common import SearchOptions
from .evidence import NO_COLLISION, Fit, evaluate
from .marks_first import miss_penalty

POSE_BOUND_SD = 4.0
"""Impact-pose offsets are searched within this many prior sds."""
WORLD_CACHE_SIZE = 256
NO_WORLD_FIT = Fit(2.0 * NO_COLLISION, (1e3,) * 6, None, False, False)
"""The score of a point whose moved impact poses cannot collide (no simulation)."""
SIDESLIP_BOUNDS_DEG = (-30.0, 30.0)
YAW_BOUNDS_RAD_S = (-3.0, 3.0)


MIN_OVERHANG_M = 0.3
"""A bumper lies at least this far beyond its axle."""


def body_end_bounds(v, sd_m: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Bounds of how far car ``v``'s front and rear bumpers may lie beyond the file's: within
    ``POSE_BOUND_SD`` prior sds, beyond the axles by ``MIN_OVERHANG_M``, and never so far in that
    a side mark would fall off its side (the mark says the side reaches there)."""
    lo_f = max(-POSE_BOUND_SD * sd_m, v.cg_to_front_axle + MIN_OVERHANG_M - v.front_x)
    lo_r = max(-POSE_BOUND_SD * sd_m, v.rear_x + v.cg_to_rear_axle + MIN_OVERHANG_M)
    m = v.second_impact_mark
    if m is not None and m.side in ("left", "right"):
        lo_f = max(lo_f, m.offset - v.front_x)
        lo_r = max(lo_r, v.rear_x - m.offset)
    hi = POSE_BOUND_SD * sd_m
    return (min(lo_f, hi), hi), (min(lo_r, hi), hi)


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
            lo.append(scn.priors.speed_min_kmh)
            hi.append(scn.priors.speed_max_kmh)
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
        if opts.fit_body:
            for v in scn.vehicles:
                for name, (a, b) in zip(("body_front_m", "body_rear_m"), body_end_bounds(v, pri.body_end_sd_m)):
                    names.append(f"{name}.{v.id}")
                    lo.append(a)
                    hi.append(b)
        for c, v in enumerate(scn.vehicles):
            if brake_cars[c]:
                for w in WHEEL_NAMES:
                    names.append(f"brake.{v.id}.{w}")
                    lo.append(0.0)
                    hi.append(1.0)
        if opts.fit_impact_centre:
            # a box round the overlap; points of the box outside the overlap are no collision
            for name, (a, b) in (("centre_m.first", world.first.plane_extent_m),
                                 ("centre_across_m.first", world.first.normal_extent_m)):
                names.append(name)
                lo.append(a)
                hi.append(b)
        if opts.fit_impact_plane:
            names.append("plane_deg.first")
            lo.append(-POSE_BOUND_SD * pri.plane_sd_deg)
            hi.append(POSE_BOUND_SD * pri.plane_sd_deg)
        self._fit_restitution, self._brake_cars = fit_restitution, tuple(brake_cars)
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
               "pose_dheading_deg": pri.pose_heading_sd_deg, "plane_deg": pri.plane_sd_deg,
               "body_front_m": pri.body_end_sd_m, "body_rear_m": pri.body_end_sd_m}
        self.prior_sd = np.array([sds.get(n.split(".", 1)[0], np.inf) for n in self.names])
        """Each unknown's prior sd (infinite: no prior; speeds and restitution are uniform in
        their bounds)."""
        self._pose_idx = [i for i, n in enumerate(self.names) if n.startswith("pose_")]
        self._world_idx = [i for i, n in enumerate(self.names) if n.startswith(("pose_", "body_"))]
        """The unknowns that change the world itself (its impact poses, its bodies)."""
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
            elif kind in ("sideslip_deg", "yaw_rate_rad_s", "centre_m", "centre_across_m", "plane_deg") or \
                    kind.startswith(("pose_", "body_")):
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
                        "yaw_rate_rad_s": 0.3, "centre_m": 0.1, "centre_across_m": 0.05,
                        "plane_deg": 5.0}.get(kind, 0.25 * (hi - lo)))
            if kind.startswith("pose_"):
                out[-1] = 0.125 * (hi - lo)  # one prior sd
            elif kind.startswith("body_"):
                out[-1] = self.scenario.priors.body_end_sd_m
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

    def body_ends(self, x: np.ndarray) -> dict[str, tuple[float, float]]:
        """How far each car's front and rear bumpers lie beyond the file's at point ``x`` (m; empty
        when the body ends are not unknowns)."""
        vals = dict(zip(self.names, (float(v) for v in x)))
        return {v.id: (vals[f"body_front_m.{v.id}"], vals[f"body_rear_m.{v.id}"])
                for v in self.scenario.vehicles if f"body_front_m.{v.id}" in vals}

    def world_at(self, x: np.ndarray) -> World | None:
        """The world of point ``x``: the search's own, or one built at the moved impact poses and
        body ends (``None`` where those poses cannot collide, e.g. they no longer touch)."""
        if not self._world_idx:
            return self.world
        key = np.round(x[self._world_idx], 6).tobytes()
        if key not in self._worlds:
            if len(self._worlds) >= WORLD_CACHE_SIZE:
                self._worlds.pop(next(iter(self._worlds)))
            scn = self.scenario.moved_impact_poses(self.pose_offsets(x)).with_body_ends(self.body_ends(x))
            try:
                self._worlds[key] = World(scn, self.world.config)
            except SimulationError:
                self._worlds[key] = None
        return self._worlds[key]

    def centre(self, x: np.ndarray, world: World | None = None) -> tuple[float, float] | None:
        """The first impact's centre at point ``x`` when it is an unknown, else ``None``."""
        if "centre_m.first" not in self.names:
            return None
        return (world or self.world).first.centre_at(float(x[self.names.index("centre_m.first")]),
                                                     float(x[self.names.index("centre_across_m.first")]))

    def normal(self, x: np.ndarray, world: World | None = None) -> tuple[float, float] | None:
        """The first impulse's direction at point ``x`` when it is an unknown, else ``None``."""
        if "plane_deg.first" not in self.names:
            return None
        return (world or self.world).first.normal_turned(float(x[self.names.index("plane_deg.first")]))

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

    def simulate(self, x: np.ndarray, world: World | None = None) -> Trajectory | None:
        """One forward simulation at point ``x`` (``None`` where its impact poses cannot collide
        or its impulse centre lies outside their overlap);
        ``world`` is :meth:`world_at` of ``x`` when the caller has it already."""
        world = world or self.world_at(x)
        if world is None:
            return None
        centre = self.centre(x, world)
        if centre is not None and not world.first.in_overlap(centre):
            return None  # the impulse acts where the bodies meet, or nowhere
        motions, e1, e2 = self.decode(x)
        vel = tuple(initial_velocity(v, motions[v.id]) for v in world.scenario.vehicles)
        return world.run(vel, self.wheels_at(x), e1, e2, first_centre=centre, first_normal=self.normal(x, world))

    def fit(self, x: np.ndarray) -> tuple[Fit, Trajectory | None]:
        """Simulate and score, the priors' penalty included (counts one evaluation)."""
        self.evaluations += 1
        world = self.world_at(x)
        tr = None if world is None else self.simulate(x, world)
        if tr is None:
            return NO_WORLD_FIT, None
        fit = evaluate(world.scenario, tr)
        pen = self.prior_penalty(x)
        if pen > 0.0 and fit.collision:
            fit = dataclasses.replace(fit, objective=fit.objective + pen, prior_penalty=pen)
        miss = miss_penalty(fit) if self.opts.marks_first and fit.collision else 0.0
        if miss > 0.0:
            fit = dataclasses.replace(fit, objective=fit.objective + miss, miss_penalty=miss)
        self._keep_best(x, fit)
        return fit, tr

    def record(self, x: np.ndarray, fit: Fit) -> None:
        """Count a point scored elsewhere (e.g. on a worker, by :class:`RemoteFit`)."""
        self.evaluations += 1
        self._keep_best(x, fit)

    def best_of(self, x: np.ndarray, fit: Fit) -> tuple[np.ndarray, Fit]:
        """``(x, fit)``, or the best point this problem evaluated where it fits better: an answer
        is never worse than a point its search evaluated (a grid, a screening, a global stage)."""
        if self.best is not None and self.best[0] < fit.objective:
            return self.best[1].copy(), self.best[2]
        return x, fit

    def _keep_best(self, x: np.ndarray, fit: Fit) -> None:
        if self.best is None or fit.objective < self.best[0]:
            self.best = (fit.objective, np.array(x, float), fit)

    def remote(self) -> "RemoteFit":
        """This problem as a picklable ``x -> Fit`` for a pool's workers."""
        return RemoteFit(self.scenario, self.wheels, self.opts, self._fit_restitution, self._brake_cars)

    def clip(self, x: np.ndarray) -> np.ndarray:
        """Project onto the bounds."""
        return np.array([min(max(xi, lo), hi) for xi, (lo, hi) in zip(x, self.bounds)])


_BUILT: dict[bytes, object] = {}


class WorkerBuilt:
    """A picklable call whose expensive part (a world, a problem) a worker process builds once
    from ``args`` and keeps, keyed by their content, for every later call with equal ``args``."""

    def __init__(self, *args):
        self.args = args
        self.key = type(self).__name__.encode() + hashlib.sha256(pickle.dumps(args)).digest()

    def build(self):
        """The expensive part, from ``self.args``."""
        raise NotImplementedError

    def built(self):
        """:meth:`build`'s result, built in this process at most once per key."""
        if self.key not in _BUILT:
            if len(_BUILT) > 16:
                _BUILT.clear()
            _BUILT[self.key] = self.build()
        return _BUILT[self.key]


class RemoteFit(WorkerBuilt):
    """A search problem as a picklable ``x -> Fit``: a worker builds the problem once (its world
    included) and scores every point sent to it, exactly as the problem itself would."""

    def __init__(self, scenario, wheels, opts: SearchOptions, fit_restitution, brake_cars):
        super().__init__(scenario, wheels, opts, fit_restitution, brake_cars)

    def build(self) -> Problem:
        scn, wheels, opts, fit_e, brake_cars = self.args
        return Problem(World(scn, opts.config), wheels, opts, fit_e, brake_cars)

    def __call__(self, x) -> Fit:
        return self.built().fit(np.asarray(x, float))[0]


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
        if f"body_front_m.{v.id}" in vals:
            df, dr = vals[f"body_front_m.{v.id}"], vals[f"body_rear_m.{v.id}"]
            out.append(f"vehicle {v.id}: front bumper {df:+.2f} m, rear bumper {dr:+.2f} m beyond the file's "
                       f"({abs(df) / sd[f'body_front_m.{v.id}']:.1f}, {abs(dr) / sd[f'body_rear_m.{v.id}']:.1f} sd): "
                       f"{v.length + df + dr:.2f} m long, bumper {v.front_x + df:+.2f} m ahead of the CG")
        if f"brake.{v.id}.LF" in vals:
            b = p.wheels_at(x)[p.scenario.ids.index(v.id)]
            out.append(f"vehicle {v.id}: brake factors fitted, LF RF LR RR {lock_bits(b)} "
                       "(1 locked, 0 rolling, between: dragging)")
    pen = p.prior_penalty(x)
    if out:
        out.append(f"the priors add {pen:.2f} to the objective")
    return out
