"""The two-car world: pymunk holds the (crushed) bodies and finds new impacts' contacts; the
compiled kernel (:mod:`sim.kernel`) integrates the motion under tyre forces and holds the
contacts between impacts (:mod:`sim.contact`); the impulse model (:mod:`sim.impact`) resolves
every impact in place of pymunk's own collision response.

One forward simulation runs in phases: the first impulse at t = 0 from the impact poses, with
the first impact's overlap taken once as permanent crush, split between the cars
(:mod:`sim.first_impact`); then the run-out to rest, in which the kernel returns only at a new
impact:

* while the bodies have not parted since the last impact, every step in which they touch holds
  their contact (no approach, no rebound, friction between the bodies); a fast contact away from
  the impact zones is a new impact (a strike);
* once they have parted, a renewed touch is a new impact: its first touch is located (bisection
  of the step), pymunk gives the contact points and normal.

Each impact is recorded (:mod:`sim.impact_record`): its figures (delta-V, PDOF, EES, achieved
restitution) are its impulse's, which stands for the crash pulse; the contact held after it,
until the next impact or rest, is its contact phase, with figures of its own.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pymunk

from . import contact as held_contact
from . import dent
from . import geometry as geo
from .first_impact import CRUSH_MODES, FirstImpact, SimulationError, first_impact_geometry  # noqa: F401 (re-exported)
from .impact import Body2D, approach, solve_forward, unit_vector
from .impact_record import ImpactRecord
from .pymunk_engine import PymunkEngine, check_engine
from .kernel import (CT_HOLD, CT_TOUCHING, CT_WIDEST, EV_CONTACT, EV_STRIKE, CarParams, Dynamics, Recording, Shapes, advance_to_touch,
                     piece_depths)
from .scenario import Scenario
from .trajectory import ENERGY_RISE_TOL_J, Dent, Trajectory  # noqa: F401 (re-exported)
from .units import kmh_to_ms
from .vehicle import CORNERING_STIFFNESS_PER_N, WHEEL_PRESETS, Vehicle, wheel_state  # noqa: F401 (re-exported)

MAX_VERTS = 8


@dataclass(frozen=True)
class SimConfig:
    """Numerical settings; the defaults are the ones the benchmark checks against a 5x finer step."""

    dt_s: float = 0.004
    contact_time_tol_s: float = 1e-6
    """The step in which the bodies interpenetrate again is bisected until the first touch is
    known within this time."""
    coast: bool = True
    """Finish a car that runs straight under constant deceleration in closed form once nothing
    can reach it (exact for the tyre model; off only to check exactly that)."""
    max_time_s: float = 30.0
    v_stop_ms: float = 0.01
    w_stop_rad_s: float = 0.01
    v_eps_ms: float = 1e-3
    contact_threshold_m: float = 1e-3
    """Depth at which bodies that have parted start a new impact."""
    part_gap_m: float = 0.02
    """Bodies count as parted once a gap this wide has opened; a contact before that belongs to
    the impact still going on instead of starting a new one."""
    pulse_s: float = 0.1
    """Duration of the crash pulse the impulse model stands for (car-to-car pulses last about
    80-150 ms): a contact inside it keeps the impact's restitution at its centre."""
    contact_friction: float = 0.5
    """Coulomb friction between the car bodies (sheet metal on sheet metal, crushed: about
    0.3-0.7): it bounds every impulse's tangential part, at impacts and in held contacts."""
    first_impact_friction: float | None = None
    """The bound on the first impulse's tangential part, where the crush is deep and the crushed
    structures interlock rather than slide (``math.inf``: up to sticking, the tangential target
    alone decides); ``None``: ``contact_friction``, as at every other impact."""
    contact_frequency_hz: float = 20.0
    """Natural frequency of the held contact (:mod:`sim.contact`): its stiffness is the pair's
    effective mass times (2 pi f)^2, so it stops an approach within about 1/(2 pi f) = 8 ms and
    holds a push of a car's whole tyre friction at 2-5 mm. Well above the motion's own
    frequencies, well below 1/dt."""
    contact_damping_ratio: float = 1.0
    """Critical damping: the held contact adds no rebound."""
    contact_substeps: int = 2
    """Heun steps per step while the bodies touch: at 4 ms the contact's 20 Hz would otherwise
    cost about 5 cm of a rest position against a fine step. The least: a longer step is cut
    into more (see :attr:`held_substeps`)."""
    contact_catch_ms: float = 1.0
    """A contact point approaching faster than this is first caught by an impulse (no rebound,
    friction within the cone): the spring alone would let a fast contact sink centimetres."""
    impact_zone_m: float = 0.3
    """A fast contact while the bodies touch belongs to an impact when it lies within this of the
    impact's zone on both cars (the first impact's crush, a later impact's centre); elsewhere
    on either car other body points strike: a new impact."""
    contact_margin_m: float = 0.01
    """The contact forces are evaluated once the bodies come this close (they act only where
    the bodies interpenetrate)."""
    max_impacts: int = 6
    hold_contacts: bool = True
    """Hold the bodies' contacts until they part (the model). False is a what-if, not a model:
    after an impact the bodies pass through each other until a gap has opened, as
    impulse-momentum programs treat the crash pulse, so that the impulse alone makes the
    exchange; bodies then interpenetrate, and ``benchmarks/gap_at_test_speeds.py --pass-through``
    measures what the held contacts cost the fit."""
    pass_zones: bool = False
    """After an impulse the bodies pass through each other inside the impact zones (the first
    impact's crush, within ``impact_zone_m`` of a later impact's centre): the impulse stands for
    the whole crash pulse there, as in impulse-momentum programs. Contacts elsewhere are held,
    or strike as new impacts, as with the default. Off: every contact is held."""
    drivetrain_drag: bool = True
    """Apply each car's drivetrain drag (``Vehicle.drivetrain_drag_g``, a car left in gear). False
    is a what-if that rolls every car freely, to measure what the term does."""
    free_steer: bool = False
    """Let front wheels that the scenario says steer freely do so (``Vehicle.steer_lock_deg``).
    Off by default: over the real staged tests the evidence favours front wheels held straight
    (a crushed front end jams them; docs/crash-model.md), so ``steering = "free"`` acts only in a
    model that turns it on (``--model held+steer``)."""
    engine: str = "kernel"
    """What integrates the motion: "kernel" (the compiled Heun integrator) or "pymunk" (pymunk's
    own Space.step with the same tyre forces; a check of the kernel, much slower; use dt 1 ms)."""
    crush: str = "split"
    """How the first impact's overlap becomes crush: "split" between the cars (default) or
    "full" (cut out of both; counts the crush twice, for comparison)."""
    dents: bool = True
    """Rebuild where each later impact dented the cars (:mod:`sim.dent`), so that a mark is
    matched against the dent's centre. False is a what-if: marks are matched against the point
    where the bodies first touched."""

    @property
    def held_substeps(self) -> int:
        """Heun steps per step while the bodies touch: ``contact_substeps``, or more where the
        step is long, so that each lasts at most :data:`CONTACT_STEP_RAD` over the contact's
        angular frequency. The explicit step of the stiff contact spring creates energy beyond
        about 1.6 of that (``benchmarks/energy_over_dt.py``), and at 2 the run blows up."""
        omega = 2.0 * math.pi * self.contact_frequency_hz
        return max(self.contact_substeps, math.ceil(self.dt_s * omega / CONTACT_STEP_RAD - 1e-9))


CONTACT_STEP_RAD = 0.5
"""Longest sub-step of a held contact, in radians of its natural oscillation (omega h): 4 ms at
the default 20 Hz, a third of where the explicit step first creates energy."""

def kinetic_energy_j(states: np.ndarray, bodies) -> np.ndarray:
    """The pair's kinetic energy at each sample of ``states`` (shape (n, 2, 6)), J."""
    s = np.asarray(states)
    half = np.array([[0.5 * b.mass, 0.5 * b.mass, 0.5 * b.inertia] for b in bodies])
    return np.einsum("ncj,cj->n", s[:, :, 3:6] ** 2, half)


def energy_rise_j(energy_j: np.ndarray) -> np.ndarray:
    """At each sample, how far the energy stands above its lowest until then, J: a passive
    system's only ever falls, so any rise is energy the integration created."""
    e = np.asarray(energy_j, dtype=np.float64)
    return e - np.minimum.accumulate(e) if len(e) else e


@dataclass(frozen=True)
class Motion:
    """A car's velocity just before the first impact.

    ``speed_kmh`` along ``heading_of_travel_deg`` (default: the car's heading at impact), plus a
    yaw rate in rad/s (CCW positive).
    """

    speed_kmh: float
    heading_of_travel_deg: float | None = None
    yaw_rate_rad_s: float = 0.0

    def travel_deg(self, v: Vehicle) -> float:
        """Direction of travel: the given one, else the car's heading at impact, degrees."""
        return v.impact.heading_deg if self.heading_of_travel_deg is None else self.heading_of_travel_deg




def initial_velocity(v: Vehicle, m: Motion) -> tuple[float, float, float]:
    """Ground-frame (vx, vy, yaw_rate) of a car just before the first impact."""
    hd = math.radians(m.travel_deg(v))
    sp = kmh_to_ms(m.speed_kmh)
    return (sp * math.cos(hd), sp * math.sin(hd), m.yaw_rate_rad_s)


def kernel_params(vehicles, locked, friction: float, rolling_resistance: float,
                  config: SimConfig = SimConfig()) -> CarParams:
    """The kernel's car parameters for two vehicles, their lock states ``locked[c][w]`` and the
    road; the lock-state array may be refilled in place between runs."""
    fz0 = np.array([v.static_wheel_loads() for v in vehicles])
    return CarParams(
        car=np.array([[v.mass, v.yaw_inertia, v.cg_height or 0.0, v.wheelbase, v.track] for v in vehicles]),
        wpos=np.array([v.wheel_positions() for v in vehicles]), fz0=fz0,
        brake=np.array(locked, dtype=np.float64), calpha=CORNERING_STIFFNESS_PER_N * fz0,
        steer=np.array([math.radians(v.steer_lock_deg) if config.free_steer else 0.0 for v in vehicles]),
        mu=float(friction),
        f_roll=np.array([(v if config.drivetrain_drag else dataclasses.replace(v, drivetrain_drag_g=0.0))
                         .rolling_resistances(rolling_resistance) for v in vehicles]),
        v_eps=config.v_eps_ms,
        v_stop=config.v_stop_ms, w_stop=config.w_stop_rad_s)


def kernel_shapes(pieces: list[list[np.ndarray]]) -> Shapes:
    """The kernel's view of both cars' convex pieces (body frame), padded to one array."""
    n_p = max(len(p) for p in pieces)
    arr = np.zeros((2, n_p, MAX_VERTS, 2))
    nverts = np.zeros((2, n_p), dtype=np.int64)
    outer = np.zeros((2, n_p, MAX_VERTS), dtype=np.bool_)
    for c, plist in enumerate(pieces):
        for k, poly in enumerate(plist):
            arr[c, k, :len(poly)] = poly
            nverts[c, k] = len(poly)
            for i in range(len(poly)):
                others = [other for j, other in enumerate(plist) if j != k]
                outer[c, k, i] = not geo.edge_covered(poly[i], poly[(i + 1) % len(poly)], others)
    return Shapes(pieces=arr, npieces=np.array([len(p) for p in pieces], dtype=np.int64), nverts=nverts,
                  radius=np.array([max(np.hypot(*pt) for poly in p for pt in poly) for p in pieces]), outer=outer)


def _frozen(a) -> np.ndarray:
    """A read-only copy of ``a``: one array shared by many trajectories must not be changed by one."""
    out = np.array(a, dtype=np.float64)
    out.flags.writeable = False
    return out


def new_dynamics(state: np.ndarray | None = None) -> Dynamics:
    """A kernel state (zeros where ``state`` is not given), nobody at rest."""
    return Dynamics(np.zeros((2, 6)) if state is None else state, np.zeros(2, dtype=np.bool_), np.zeros((2, 2)))


def new_recording(capacity: int) -> Recording:
    """Sample buffers for ``capacity`` samples (only the filled part is ever read)."""
    return Recording(np.empty(capacity), np.empty((capacity, 2, 6)), np.empty((capacity, 2, 4, 2)),
                     np.empty((capacity, 2, 4), dtype=np.bool_))


class _Run:
    """The arrays of one simulation the kernel works on (state, rest flags, detector, held
    contacts, recording)."""

    def __init__(self, state: np.ndarray, cfg: SimConfig, rec: Recording, held: held_contact.Held):
        self.dyn = new_dynamics(state)
        self.prev = new_dynamics()
        # see sim.kernel.advance: threshold, part gap, widest gap since the last impact, skip gap,
        # touching, hold
        self.contact = np.array([cfg.contact_threshold_m, cfg.part_gap_m, 0.0, cfg.part_gap_m, 0.0,
                                 float(cfg.hold_contacts)])
        self.held = held
        held.imp[:] = 0.0
        held.agg[:] = 0.0
        held.nspots[0] = 0
        self.rec = rec
        self.idx = 0
        self.t = 0.0
        self.after_first = False
        """True when the run starts just after the first impact, which the run does not contain."""

    @property
    def state(self) -> np.ndarray:
        return self.dyn.state

    def touching(self) -> None:
        """From now on the bodies count as touching, not parted: their contacts are held (unless
        ``SimConfig.hold_contacts`` is off: then they pass through each other until parted)."""
        self.contact[CT_WIDEST] = 0.0
        self.contact[CT_TOUCHING] = self.contact[CT_HOLD]


class World:
    """A scenario made ready for many forward simulations.

    The first impact's geometry, the crushed outlines, the pymunk bodies and the kernel's arrays
    are built once; :meth:`run` then costs only the integration.
    """

    def __init__(self, scenario: Scenario, config: SimConfig = SimConfig()):
        self.scenario = scenario
        self.config = config
        self.first, pieces = first_impact_geometry(scenario, config.crush)
        self.pieces = pieces
        va, vb = scenario.vehicles
        self.bodies = (Body2D(va.mass, va.yaw_inertia, (va.impact.x, va.impact.y)),
                       Body2D(vb.mass, vb.yaw_inertia, (vb.impact.x, vb.impact.y)))
        self._params = kernel_params(scenario.vehicles, [[False] * 4] * 2, scenario.road.friction,
                                     scenario.road.rolling_resistance, config)
        self._shapes = kernel_shapes(pieces)
        self._rec: Recording | None = None
        check_engine(config.engine)
        self._engine = PymunkEngine(self._params) if config.engine == "pymunk" else None
        self._no_recording = new_recording(1)
        n_p = self._shapes.pieces.shape[1]
        self._depths = np.zeros((n_p, n_p))
        self._held = held_contact.new_held(config.contact_friction, config.contact_frequency_hz,
                                           config.contact_damping_ratio, config.contact_margin_m, config.pulse_s,
                                           config.held_substeps, config.contact_catch_ms,
                                           zone_m=config.impact_zone_m, pass_zones=config.pass_zones)
        self._set_first_zone()
        self._build_bodies(pieces)
        # what every trajectory carries unchanged, built once and shared read-only
        self._outlines = tuple(tuple(_frozen(p) for p in plist) for plist in pieces)
        self._original_outlines = tuple(_frozen(v.outline()) for v in scenario.vehicles)
        self._wheel_positions = tuple(_frozen(v.wheel_positions()) for v in scenario.vehicles)

    def _set_first_zone(self) -> None:
        # the first impact's crush, in each car's body frame: a fast contact there belongs to it
        # (poses at first contact have none: their impact centre stands for it)
        ov = np.array(self.first.overlap if len(self.first.overlap) >= 3 else [self.first.center])
        ov = ov[:held_contact.MAX_ZONE]
        for c, v in enumerate(self.scenario.vehicles):
            zone = geo.to_body(ov, v.impact.x, v.impact.y, v.impact.heading_rad) if len(ov) else ov
            self._held.zones[c, :len(zone)] = zone
            self._held.nzones[c] = len(zone)

    def _recording(self, n_max: int) -> Recording:
        # a step, or a contact's partial step, records one sample: at most two per step. The
        # buffers are kept between runs (each trajectory copies what it filled)
        need = 2 * n_max + 16
        if self._rec is None or len(self._rec.t) < need:
            self._rec = new_recording(need)
        return self._rec

    # ---------------------------------------------------------------- pymunk shell

    def _build_bodies(self, pieces: list[list[np.ndarray]]) -> None:
        # pymunk's collision response is never used: it only describes contacts, which the
        # impulse model then resolves
        self._pm_bodies, self._pm_shapes = [], []
        for v, plist in zip(self.scenario.vehicles, pieces):
            body = pymunk.Body(v.mass, v.yaw_inertia)
            self._pm_bodies.append(body)
            self._pm_shapes.append([pymunk.Poly(body, [tuple(p) for p in poly]) for poly in plist])

    def _contacts(self, st: list) -> list[tuple[float, tuple, tuple]]:
        """pymunk's contact points at state ``st`` (rows as lists), whose pieces' depths are in
        ``self._depths``: ``(distance, point, normal A->B)`` per point."""
        depth = self._depths
        sh = self._shapes
        # pymunk's shapes_collide fails on a pair without contact points: ask only about the
        # pairs the separating-axis test finds interpenetrating (and place only their shapes)
        pairs = [(i, j) for i, row in enumerate(depth.tolist()[:sh.npieces[0]])
                 for j, d in enumerate(row[:sh.npieces[1]]) if d > 0.0]
        shapes = self._pm_shapes
        for c, body in enumerate(self._pm_bodies):
            body.position = (st[c][0], st[c][1])
            body.angle = st[c][2]
            for k in {p[c] for p in pairs}:
                shapes[c][k].cache_bb()
        out = []
        for i, j in pairs:
            try:
                cps = shapes[0][i].shapes_collide(shapes[1][j])
            except AssertionError:
                # pymunk finds no contact point where the separating-axis test sees a sliver of
                # overlap (a grazing touch; fuzz case seed 1 / 984): no contact from this pair
                continue
            n = (cps.normal.x, cps.normal.y)
            for p in cps.points:
                mid = ((p.point_a.x + p.point_b.x) / 2, (p.point_a.y + p.point_b.y) / 2)
                out.append((p.distance, mid, n))
        return out

    # ---------------------------------------------------------------- simulation

    def wheel_states(self, wheels: dict[str, tuple[bool, ...]] | None) -> tuple[tuple[bool, ...], ...]:
        """Lock states per car: given ones override the scenario's; unknown ones are an error."""
        out = []
        for c, v in enumerate(self.scenario.vehicles):
            w = (wheels or {}).get(v.id, v.wheels_locked)
            if w is None:
                raise SimulationError(f'{self.scenario.source}: vehicle[{c}] ({v.id}).wheels_locked: "unknown"; '
                                      f"give it, e.g. --wheels {v.id}=locked (locked, free, front, rear or bits like 1100)")
            out.append(tuple(wheel_state(b) for b in w))
        return tuple(out)

    def run(self, velocities: tuple[tuple[float, float, float], tuple[float, float, float]],
            wheels: tuple[tuple[bool, ...], tuple[bool, ...]],
            restitution: tuple[float, float] | None = None,
            second_restitution: tuple[float, float] | None = None,
            record: bool = True, detect: bool = True, first_centre: tuple[float, float] | None = None,
            first_normal: tuple[float, float] | None = None) -> Trajectory:
        """Simulate from the first impact to rest.

        ``velocities`` are each car's ground-frame ``(vx, vy, yaw_rate)`` before the first impact;
        ``restitution`` and ``second_restitution`` are ``(e_n, e_t)`` for the first and the later
        impacts (default: the scenario's values, midpoints of ranges). ``detect=False`` lets the
        bodies pass through each other after the first impact (for the second-impact estimate).
        ``first_centre`` moves the point where the first impulse acts (default: the centre of
        :attr:`first`) and ``first_normal`` turns the direction it acts along (default: the
        impact plane's normal, from car A towards car B); the crush moves with neither (it is
        split by area along the scenario's plane).
        """
        cfg, scn = self.config, self.scenario
        e1 = restitution or scn.restitution("first")
        e2 = second_restitution or scn.restitution("second")
        notes = []
        state = np.zeros((2, 6))
        for c, v in enumerate(scn.vehicles):
            state[c, :3] = (v.impact.x, v.impact.y, v.impact.heading_rad)
            state[c, 3:] = velocities[c]
        centre = self.first.center if first_centre is None else first_centre
        normal = self.first.normal if first_normal is None else first_normal
        closing = -self._approach(state, centre, normal)
        source = "scenario" if self.first.center_source == "scenario" else "overlap"
        fitted = first_centre is not None or first_normal is not None
        first = (1, 0.0, state.tolist(), centre, normal, e1, "fitted" if fitted else source)
        return self._integrate(state, wheels, first, e2, notes, record, detect, 0.0, cfg.max_time_s, cfg.dt_s,
                               closing)

    def run_after_first_impact(self, velocities, wheels, second_restitution: tuple[float, float] | None = None,
                               record: bool = True) -> Trajectory:
        """From the impact poses, with the cars' velocities just after the first impact, to rest,
        contacts on: before the bodies have parted a contact is stopped without rebound (the
        first impact's own impulses are not part of this run); after, it is a new impact (the
        second is numbered 2). For run-out inversions that must see a second impact on the way."""
        cfg, scn = self.config, self.scenario
        state = np.zeros((2, 6))
        for c, v in enumerate(scn.vehicles):
            state[c, :3] = (v.impact.x, v.impact.y, v.impact.heading_rad)
            state[c, 3:] = velocities[c]
        e2 = second_restitution or scn.restitution("second")
        return self._integrate(state, wheels, [], e2, [], record, True, 0.0, cfg.max_time_s, cfg.dt_s,
                               after_first=True)

    def run_out(self, poses: np.ndarray, velocities, wheels, t0: float = 0.0,
                until_s: float | None = None, record: bool = True) -> Trajectory:
        """Run-out with no impacts from given poses ``[[x, y, heading_rad], ...]`` and velocities.

        The bodies pass through each other. With ``until_s`` the run stops exactly at that time
        (the step is shortened slightly to land on it); otherwise at rest or the time limit.
        """
        state = np.zeros((2, 6))
        state[:, :3] = poses
        state[:, 3:] = velocities
        cfg = self.config
        t_end = t0 + cfg.max_time_s if until_s is None else until_s
        dt = cfg.dt_s
        if until_s is not None:
            n = max(1, int(math.ceil((until_s - t0) / dt - 1e-9)))
            dt = (until_s - t0) / n
        return self._integrate(state, wheels, [], None, [], record, False, t0, t_end, dt)

    def _advance(self, run: _Run, dt: float, steps: int, detect: bool, coast: bool) -> int:
        """Advance to the next event, holding contacts on the way. At a new impact, go back to the
        state before the penetrating step and bisect that step until the first touch is known
        within ``contact_time_tol_s``; the pieces' depths there are then in ``self._depths``."""
        tol = self.config.contact_time_tol_s
        if self._engine is None:
            ev, run.t, run.idx, _ = advance_to_touch(run.dyn, run.t, dt, steps, self._params, self._shapes, detect,
                                                     coast, run.contact, run.prev, run.rec, run.idx, tol, self._depths,
                                                     run.held)
            return ev
        eng, sh = self._engine, self._shapes
        ev, run.t, run.idx, _ = eng.advance(run.dyn, run.t, dt, steps, self._params, sh, detect, coast, run.contact,
                                            run.prev, run.rec, run.idx, run.held)
        if ev == EV_CONTACT:
            run.t = eng.first_touch(run.dyn, run.prev, run.t - dt, dt, tol, self._params, sh, run.contact)
            piece_depths(run.state, sh.pieces, sh.npieces, sh.nverts, self._depths)
        return ev

    def _integrate(self, state, wheels, first, second_restitution, notes, record, detect, t0, t_end, dt,
                   closing: float = math.nan, after_first: bool = False) -> Trajectory:
        """Run to rest (or ``t_end``); ``first`` is ``[]`` or the first impact's arguments of
        :meth:`_new_impact`, made here once the run's arrays exist."""
        cfg = self.config
        # a run to a set time must stop there, so only runs to rest may finish in closed form
        coast = cfg.coast and t_end >= t0 + cfg.max_time_s
        start = state.copy()
        n_max = int(round((t_end - t0) / dt))
        run = _Run(state, cfg, self._recording(n_max) if record else self._no_recording, self._held)
        run.t = t0
        run.after_first = after_first
        if after_first:
            run.touching()  # the run starts at the impact poses, where the crushed bodies meet
        self._params.brake[:] = np.array(wheels, dtype=np.float64)
        impacts: list[ImpactRecord] = []
        if first:
            hit = self._new_impact(run, *first)
            if hit is None:
                notes.append("the cars' contact points are not closing at the first impact: no impulse applied, "
                             "so this motion is no collision")
            else:
                impacts.append(hit)
        while True:
            steps_left = n_max - int(round((run.t - t0) / dt))
            if steps_left <= 0:
                break
            can_detect = detect and len(impacts) < cfg.max_impacts
            ev = self._advance(run, dt, steps_left, can_detect, coast)
            if ev == EV_CONTACT:
                self._resolve_contact(run, impacts, second_restitution, notes)
            elif ev == EV_STRIKE:
                self._resolve_strike(run, impacts, second_restitution)
            else:
                break
        if impacts:
            impacts[-1].finish(run.held, self.scenario.ids)
        if run.held.agg[held_contact.G_N] > 0 and not impacts:
            notes.append(f"contacts held for {int(run.held.agg[held_contact.G_N])} steps before the bodies parted")
        return self._trajectory(run, start, wheels, impacts, notes, record, t0, t_end, dt, closing)

    def _resolve_contact(self, run: _Run, impacts: list[ImpactRecord], second_restitution, notes: list[str]) -> None:
        """The bodies, parted since the last impact, interpenetrate again: a new impact."""
        st = run.state.tolist()  # plain floats for the impulse model
        pts = self._contacts(st)
        if not pts:
            run.touching()
            notes.append(f"t={run.t:.3f} s: bodies overlap but pymunk reports no contact; held as a contact")
            return
        _, _, normal = min(pts, key=lambda p: p[0])
        center = (sum(p[1][0] for p in pts) / len(pts), sum(p[1][1] for p in pts) / len(pts))
        index = len(impacts) + 1 + int(run.after_first)
        previous = impacts[-1] if impacts else None
        hit = self._new_impact(run, index, run.t, st, center, normal, second_restitution, "pymunk", previous)
        if hit is None:
            run.touching()  # contact points not closing: a touch, held, not an impact
            return
        impacts.append(hit)

    def _resolve_strike(self, run: _Run, impacts: list[ImpactRecord], second_restitution) -> None:
        """While the bodies touch, other body points strike each other fast: a new impact at the
        point the held contact found (pymunk's contacts would mix it with the touching ones)."""
        st = run.state.tolist()
        x, y, nx, ny = run.held.strike[:4].tolist()
        index = len(impacts) + 1 + int(run.after_first)
        hit = self._new_impact(run, index, run.t, st, (x, y), (nx, ny), second_restitution, "strike",
                               impacts[-1] if impacts else None)
        if hit is None:  # cannot be: the strike was found closing; a guard against a loop
            raise SimulationError(f"t={run.t:.4f} s: a strike whose contact points are not closing")
        impacts.append(hit)

    def _new_impact(self, run: _Run, index, t, st, center, normal, e, source, previous=None) -> ImpactRecord | None:
        """Resolve an impact by the impulse model and hand it to the held contacts; ``None`` when
        the contact points are not closing (no impulse). ``previous`` (the impact going on) is
        finished first."""
        a, b = self._bodies_at(st)
        va, vb = st[0][3:], st[1][3:]
        cfg = self.config
        mu_c = cfg.first_impact_friction if index == 1 and cfg.first_impact_friction is not None \
            else cfg.contact_friction
        r = solve_forward(a, va, b, vb, center, normal, e[0], e[1], mu_c)
        if r.u_pre[1] >= 0.0:
            return None
        if previous is not None:
            previous.finish(run.held, self.scenario.ids)
        imp = ImpactRecord(index, t, st, self.bodies, center, normal, e, source)
        imp.start(st, r, run.held)
        if index > 1:
            self._add_spot(run.held, st, center)
        run.state[0, 3:], run.state[1, 3:] = r.post_a, r.post_b
        run.dyn.rest[:] = False
        run.touching()
        return imp

    @staticmethod
    def _add_spot(held: held_contact.Held, st: list, center) -> None:
        # a later impact's centre joins the impact zones, in both cars' body frames
        k = int(held.nspots[0])
        if k >= held_contact.MAX_SPOTS:
            return
        for c in range(2):
            held.spots[c, k] = geo.point_to_body(center[0], center[1], st[c][0], st[c][1], st[c][2])
        held.nspots[0] = k + 1

    def _crush_shares(self, index: int) -> tuple[tuple[float, float], str]:
        """How an impact's dissipated energy is split between the cars, and why."""
        lost = self.first.crush_lost_m2
        if index == 1 and sum(lost) > 0.0:
            return (lost[0] / sum(lost), lost[1] / sum(lost)), "the first impact's crush areas of the two cars"
        ka, kb = (v.crush_stiffness for v in self.scenario.vehicles)
        return (kb / (ka + kb), ka / (ka + kb)), "the crush stiffnesses (no crush geometry after the first impact)"

    def _dents(self, rec: ImpactRecord, impacts: list[ImpactRecord]) -> dict[str, Dent] | None:
        """Where a later impact dented each car: only in a run that holds the first impact, whose
        crush (the overlap at the impact poses) and impulse give the energy a crushed area takes."""
        if not self.config.dents or rec.index < 2 or impacts[0].index != 1:
            return None
        e1, crushed = impacts[0].energy_j, self.first.overlap_area_m2
        if crushed <= 0.0 or e1 <= 0.0 or rec.energy_j <= 0.0:
            return None
        cars, area, pulse = dent.dents(self._shapes, rec.state0, rec.post, rec.e[0], rec.center,
                                       dent.crushed_area_m2(crushed, e1, rec.energy_j), self.scenario.vehicles)
        return {vid: Dent(*car, area, pulse) for vid, car in zip(self.scenario.ids, cars)}

    def _energy_rises(self, events: tuple, t: np.ndarray, states: np.ndarray) -> tuple:
        """The impacts, each with the largest rise of the pair's kinetic energy above its lowest
        so far, from the impact until the next one (its held contact, the tyres), at every sample."""
        if not events:
            return events
        rise = energy_rise_j(kinetic_energy_j(states, self.bodies))
        ends = [e.time_s for e in events[1:]] + [math.inf]
        out = []
        for e, end in zip(events, ends):
            # the samples from the impact until the next one (t is sorted: a slice, not a mask)
            i0 = int(np.searchsorted(t, e.time_s, side="left"))
            i1 = int(np.searchsorted(t, end, side="left")) if end > e.time_s else len(t)
            top = float(rise[i0:i1].max()) if i1 > i0 else 0.0
            out.append(dataclasses.replace(e, kinetic_energy_rise_j=top) if top > 0.0 else e)
        return tuple(out)

    def _bodies_at(self, st) -> tuple[Body2D, Body2D]:
        return tuple(Body2D(b.mass, b.inertia, (st[c][0], st[c][1])) for c, b in enumerate(self.bodies))

    def _approach(self, state, center, normal) -> float:
        """Normal relative velocity of the contact points at ``center`` (negative: closing)."""
        levers = [(center[0] - state[c, 0], center[1] - state[c, 1]) for c in range(2)]
        return approach(tuple(state[0, 3:]), levers[0], tuple(state[1, 3:]), levers[1], unit_vector(normal))

    def _trajectory(self, run: _Run, start, wheels, impacts, notes, record, t0, t_end, dt, closing) -> Trajectory:
        cfg, scn = self.config, self.scenario
        if not record:
            out_t, out_s = np.array([t0, run.t]), np.array([start, run.state.copy()])
            out_f, out_sl = np.zeros((2, 2, 4, 2)), np.zeros((2, 2, 4), dtype=np.bool_)
            idx = 2
        else:
            (out_t, out_s, out_f, out_sl), idx = run.rec, run.idx
            if (idx == 0 or out_t[idx - 1] < run.t) and idx < len(out_t):
                out_t[idx], out_s[idx] = run.t, run.state
                idx += 1
        at_rest = (bool(run.dyn.rest[0]), bool(run.dyn.rest[1]))
        for c in range(2):
            if not at_rest[c] and t_end >= t0 + cfg.max_time_s:  # a run to a set time may end moving
                notes.append(f"vehicle {scn.ids[c]} still moving at the time limit {t_end:g} s")
        t_out, s_out = out_t[:idx].copy(), out_s[:idx].copy()
        events = tuple(i.event(scn.ids, *self._crush_shares(i.index), dents=self._dents(i, impacts)) for i in impacts)
        return Trajectory(
            ids=scn.ids, t=t_out, states=s_out, wheel_forces=out_f[:idx].copy(),
            sliding=out_sl[:idx].copy(), impacts=self._energy_rises(events, t_out, s_out),
            outlines=self._outlines, original_outlines=self._original_outlines,
            wheel_positions=self._wheel_positions,
            wheels_locked=tuple(tuple(w) for w in wheels), at_rest=at_rest, dt_s=dt, notes=tuple(notes),
            first_closing_speed_ms=closing,
        )


def simulate(scenario: Scenario, speeds_kmh: dict[str, float], wheels: dict[str, tuple[bool, ...]] | None = None,
             headings_of_travel_deg: dict[str, float] | None = None, yaw_rates_rad_s: dict[str, float] | None = None,
             restitution: tuple[float, float] | None = None, second_restitution: tuple[float, float] | None = None,
             config: SimConfig = SimConfig()) -> Trajectory:
    """One forward simulation of a scenario from the cars' pre-impact speeds (the simple entry point)."""
    world = World(scenario, config)
    vel = tuple(initial_velocity(v, Motion(speeds_kmh[v.id], (headings_of_travel_deg or {}).get(v.id),
                                           (yaw_rates_rad_s or {}).get(v.id, 0.0)))
                for v in scenario.vehicles)
    return world.run(vel, world.wheel_states(wheels), restitution, second_restitution)
