"""The two-car world: pymunk holds the (crushed) bodies and finds their contacts; the compiled
kernel (:mod:`sim.kernel`) integrates the motion under tyre forces; the impulse model
(:mod:`sim.impact`) resolves every impact in place of pymunk's own collision response.

Sequence of one forward simulation: first impulse at t = 0 from the impact pose; the first
impact's overlap is cut out of both outlines as permanent crush; run-out; whenever the bodies
interpenetrate again the first touch is located with a step of dt/20, pymunk's arbiter gives the
contact points and normal, and, if the contact points are closing, a new impulse is applied;
run-out until both cars rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pymunk

from . import geometry as geo
from .impact import Body2D, ImpulseResult, solve_forward
from .kernel import EV_CONTACT, EV_REST, advance
from .scenario import DEFAULT_RESTITUTION_NORMAL, DEFAULT_RESTITUTION_TANGENTIAL, Scenario
from .trajectory import ImpactEvent, Trajectory
from .units import kmh_to_ms
from .vehicle import CORNERING_STIFFNESS_PER_N, Vehicle

MAX_VERTS = 8


class SimulationError(ValueError):
    """The scenario cannot be simulated as given (e.g. the impact poses do not touch)."""


@dataclass(frozen=True)
class SimConfig:
    """Numerical settings; the defaults are the ones the benchmark checks against a 5x finer step."""

    dt_s: float = 0.004
    fine_divisions: int = 20
    """The first touch of a later impact is located with a step of dt / fine_divisions, then
    bisected to ``contact_time_tol_s``."""
    contact_time_tol_s: float = 1e-6
    coast: bool = True
    """Finish a car that runs straight under constant deceleration in closed form once nothing
    can reach it (exact for the tyre model; off only to check exactly that)."""
    max_time_s: float = 30.0
    v_stop_ms: float = 0.01
    w_stop_rad_s: float = 0.01
    v_eps_ms: float = 1e-3
    contact_threshold_m: float = 1e-3
    rearm_margin_m: float = 0.02
    part_gap_m: float = 0.02
    """Bodies count as parted once a gap this wide has opened; a contact before that continues
    the previous impact instead of starting a new one."""
    max_impacts: int = 6
    crush: str = "full"
    """How the first impact's overlap becomes crush: "full" or "shared" (see first_impact_geometry)."""


@dataclass(frozen=True)
class Motion:
    """A car's velocity just before the first impact.

    ``speed_kmh`` along ``heading_of_travel_deg`` (default: the car's heading at impact), plus a
    yaw rate in rad/s (CCW positive).
    """

    speed_kmh: float
    heading_of_travel_deg: float | None = None
    yaw_rate_rad_s: float = 0.0


@dataclass(frozen=True)
class FirstImpact:
    """Geometry of the first impact, fixed by the impact poses."""

    center: tuple[float, float]
    normal: tuple[float, float]
    plane_angle_deg: float
    overlap_area_m2: float
    struck: str | None
    """Id of the car whose side or end was entered (None when the plane was given)."""
    center_source: str
    plane_source: str


WHEEL_PRESETS = {
    "locked": (True, True, True, True), "free": (False, False, False, False),
    "front": (True, True, False, False), "rear": (False, False, True, True),
}
"""Named lock states: all locked, all rolling, front axle locked, rear axle locked."""


def parse_wheels(text: str) -> tuple[bool, bool, bool, bool]:
    """``locked|free|front|rear`` or four bits LF,RF,LR,RR such as ``1100``."""
    t = text.strip().lower()
    if t in WHEEL_PRESETS:
        return WHEEL_PRESETS[t]
    bits = t.replace(",", "")
    if len(bits) == 4 and set(bits) <= {"0", "1"}:
        return tuple(b == "1" for b in bits)  # type: ignore[return-value]
    raise ValueError(f"wheel state {text!r}: use locked, free, front, rear or four bits LF,RF,LR,RR like 1100")


def first_impact_geometry(scn: Scenario, crush: str = "full") -> tuple[FirstImpact, list[list[np.ndarray]]]:
    """Impact centre and plane, and each car's outline with the crush cut out (body frame).

    ``crush="full"``: each car loses all of the overlap (the part of it that lay inside the
    other), which leaves a gap as deep as the overlap between them. ``"shared"``: the overlap is
    split along the impact plane through the impact centre and each car loses the part on the
    other car's side, so the crushed bodies meet along that line.
    """
    va, vb = scn.vehicles
    wa = geo.to_world(va.outline(), va.impact.x, va.impact.y, va.impact.heading_rad)
    wb = geo.to_world(vb.outline(), vb.impact.x, vb.impact.y, vb.impact.heading_rad)
    ov = geo.intersect_convex(wa, wb)
    ov_area = geo.area(ov) if len(ov) >= 3 else 0.0
    spec = scn.impact
    if ov_area < 1e-4 and spec.point is None:
        raise SimulationError(f"{scn.source}: vehicle impact poses do not touch (overlap {ov_area:.4f} m^2); "
                              "move the impact poses together or give impact.point")
    if spec.point is not None:
        center, c_src = np.array(spec.point, float), "scenario"
    else:
        center, c_src = geo.centroid(ov), "overlap centroid"
    struck = None
    if spec.plane_angle_deg is not None:
        ang = math.radians(spec.plane_angle_deg)
        n = np.array([-math.sin(ang), math.cos(ang)])
        if n @ (np.array([vb.impact.x - va.impact.x, vb.impact.y - va.impact.y])) < 0:
            n = -n
        p_src = "scenario"
    else:
        struck, n = _entered_edge(va, wa, vb, wb)
        p_src = f"edge of {struck} entered by the other car"
    plane = math.degrees(math.atan2(n[0], -n[1]))
    pieces = []
    tangent = np.array([n[1], -n[0]])
    for c, (v, mine, other) in enumerate(((va, wa, wb), (vb, wb, wa))):
        if ov_area < 1e-4:
            parts = [mine]
        elif crush == "shared":
            # the normal points from A to B: A loses the overlap beyond the plane, B the part before it
            lost = geo.clip_halfplane(ov, center, tangent if c == 0 else -tangent, keep_left=True)
            parts = geo.subtract_convex(mine, lost) if len(lost) >= 3 and geo.area(lost) > 1e-6 else [mine]
        else:
            parts = geo.subtract_convex(mine, other)
        pieces.append([geo.to_body(p, v.impact.x, v.impact.y, v.impact.heading_rad) for p in parts])
    fi = FirstImpact((float(center[0]), float(center[1])), (float(n[0]), float(n[1])), plane,
                     ov_area, struck, c_src, p_src)
    return fi, pieces


def _entered_edge(va: Vehicle, wa: np.ndarray, vb: Vehicle, wb: np.ndarray):
    # outline edges: 0 left side, 1 rear, 2 right side, 3 front. The struck car is the one whose
    # side is entered by the other's end; end-to-end or side-to-side, the longer contact wins.
    best = []
    for poly, other in ((wa, wb), (wb, wa)):
        lens = [geo.edge_inside_length(poly, i, other) for i in range(4)]
        i = int(np.argmax(lens))
        best.append((i, lens[i]))
    side = [i % 2 == 0 for i, _ in best]
    if side[0] != side[1]:
        k = 0 if side[0] else 1
    else:
        k = 0 if best[0][1] > best[1][1] else 1
    poly, i = (wa, wb)[k], best[k][0]
    e = poly[(i + 1) % 4] - poly[i]
    outward = np.array([e[1], -e[0]]) / np.linalg.norm(e)  # CCW polygon: right of the edge
    n = outward if k == 0 else -outward
    return (va.id, vb.id)[k], n


def initial_velocity(v: Vehicle, m: Motion) -> tuple[float, float, float]:
    """Ground-frame (vx, vy, yaw_rate) of a car just before the first impact."""
    hd = v.impact.heading_deg if m.heading_of_travel_deg is None else m.heading_of_travel_deg
    sp = kmh_to_ms(m.speed_kmh)
    return (sp * math.cos(math.radians(hd)), sp * math.sin(math.radians(hd)), m.yaw_rate_rad_s)


class World:
    """A scenario made ready for many forward simulations.

    The first impact's geometry, the crushed outlines, the pymunk space and the kernel's arrays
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
        self._car = np.array([[v.mass, v.yaw_inertia, v.cg_height or 0.0, v.wheelbase, v.track]
                              for v in scenario.vehicles])
        self._wpos = np.array([v.wheel_positions() for v in scenario.vehicles])
        self._fz0 = np.array([v.static_wheel_loads() for v in scenario.vehicles])
        self._calpha = CORNERING_STIFFNESS_PER_N * self._fz0
        n_p = max(len(p) for p in pieces)
        self._pieces = np.zeros((2, n_p, MAX_VERTS, 2))
        self._npieces = np.array([len(p) for p in pieces], dtype=np.int64)
        self._nverts = np.zeros((2, n_p), dtype=np.int64)
        for c, plist in enumerate(pieces):
            for k, poly in enumerate(plist):
                self._pieces[c, k, :len(poly)] = poly
                self._nverts[c, k] = len(poly)
        self._radius = np.array([max(np.hypot(*pt) for poly in p for pt in poly) for p in pieces])
        self._build_space(pieces)

    # ---------------------------------------------------------------- pymunk shell

    def _build_space(self, pieces: list[list[np.ndarray]]) -> None:
        self.space = pymunk.Space()
        self._pm_bodies = []
        for c, (v, plist) in enumerate(zip(self.scenario.vehicles, pieces)):
            body = pymunk.Body(v.mass, v.yaw_inertia)
            shapes = []
            for poly in plist:
                s = pymunk.Poly(body, [tuple(p) for p in poly])
                s.collision_type = c + 1
                shapes.append(s)
            self.space.add(body, *shapes)
            self._pm_bodies.append(body)
        self._contacts: list = []
        self.space.on_collision(1, 2, pre_solve=self._on_contact)

    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data) -> None:
        # pymunk's response is switched off: the impulse model resolves the impact instead
        arbiter.process_collision = False
        flip = arbiter.shapes[0].collision_type != 1
        n = arbiter.normal
        for p in arbiter.contact_point_set.points:
            mid = ((p.point_a.x + p.point_b.x) / 2, (p.point_a.y + p.point_b.y) / 2)
            self._contacts.append((p.distance, mid, (-n.x, -n.y) if flip else (n.x, n.y)))

    def contacts_at(self, state: np.ndarray) -> list[tuple[float, tuple, tuple]]:
        """pymunk's contact points at a state: ``(distance, point, normal A->B)`` per point."""
        for c, body in enumerate(self._pm_bodies):
            body.position = (float(state[c, 0]), float(state[c, 1]))
            body.angle = float(state[c, 2])
            body.velocity = (0.0, 0.0)
            body.angular_velocity = 0.0
        self._contacts = []
        self.space.step(1e-9)
        return self._contacts

    # ---------------------------------------------------------------- simulation

    def wheel_states(self, wheels: dict[str, tuple[bool, ...]] | None) -> tuple[tuple[bool, ...], ...]:
        """Lock states per car: given ones override the scenario's; unknown ones are an error."""
        out = []
        for c, v in enumerate(self.scenario.vehicles):
            w = (wheels or {}).get(v.id, v.wheels_locked)
            if w is None:
                raise SimulationError(f'{self.scenario.source}: vehicle[{c}] ({v.id}).wheels_locked: "unknown"; '
                                      f"give it, e.g. --wheels {v.id}=locked (locked, free, front, rear or bits like 1100)")
            out.append(tuple(bool(b) for b in w))
        return tuple(out)

    def run(self, velocities: tuple[tuple[float, float, float], tuple[float, float, float]],
            wheels: tuple[tuple[bool, ...], tuple[bool, ...]],
            restitution: tuple[float, float] | None = None,
            second_restitution: tuple[float, float] | None = None,
            record: bool = True, detect: bool = True) -> Trajectory:
        """Simulate from the first impact to rest.

        ``velocities`` are each car's ground-frame ``(vx, vy, yaw_rate)`` before the first impact;
        ``restitution`` and ``second_restitution`` are ``(e_n, e_t)`` for the first and the later
        impacts (default: the scenario's values, midpoints of ranges). ``detect=False`` lets the
        bodies pass through each other after the first impact (for the second-impact estimate).
        """
        cfg, scn = self.config, self.scenario
        e1 = restitution or (scn.impact.restitution_normal.value, scn.impact.restitution_tangential.value)
        notes = []
        if second_restitution is None:
            if scn.second_impact is not None:
                second_restitution = (scn.second_impact.restitution_normal.value,
                                      scn.second_impact.restitution_tangential.value)
            else:
                second_restitution = (DEFAULT_RESTITUTION_NORMAL, DEFAULT_RESTITUTION_TANGENTIAL)
        state = np.zeros((2, 6))
        for c, v in enumerate(scn.vehicles):
            state[c, :3] = (v.impact.x, v.impact.y, v.impact.heading_rad)
        impacts = []
        first = self._impulse(1, 0.0, state, velocities, self.first.center, self.first.normal, e1,
                              "scenario" if self.first.center_source == "scenario" else "overlap")
        if first is None:
            notes.append("the cars' contact points are not closing at the first impact: no impulse applied")
            for c in range(2):
                state[c, 3:] = velocities[c]
        else:
            impacts.append(first[0])
            state[0, 3:], state[1, 3:] = first[1].post_a, first[1].post_b
        return self._integrate(state, wheels, impacts, second_restitution, notes, record, detect,
                               0.0, cfg.max_time_s, cfg.dt_s)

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

    def _integrate(self, state, wheels, impacts, second_restitution, notes, record, detect, t0, t_end, dt):
        cfg, scn = self.config, self.scenario
        # a run to a set time must stop there, so only runs to rest may finish in closed form
        coast = cfg.coast and t_end >= t0 + cfg.max_time_s
        ids = scn.ids
        start = state.copy()
        n_max = int(round((t_end - t0) / dt))
        cap = n_max + 4 * cfg.fine_divisions * cfg.max_impacts + 8 if record else 1
        # only the filled part [:idx] is ever read, so the buffers need no zeroing
        out_t = np.empty(cap)
        out_s = np.empty((cap, 2, 6))
        out_f = np.empty((cap, 2, 4, 2))
        out_sl = np.empty((cap, 2, 4), dtype=np.bool_)
        locked = np.array(wheels, dtype=np.bool_)
        rest = np.zeros(2, dtype=np.bool_)
        acc = np.zeros((2, 2))
        prev, prev_rest, prev_acc = np.zeros((2, 6)), np.zeros(2, dtype=np.bool_), np.zeros((2, 2))
        contact = np.array([1.0, 0.0, cfg.contact_threshold_m, cfg.rearm_margin_m, 0.0])
        mu, fr = scn.road.friction, scn.road.rolling_resistance
        t, idx = t0, 0
        arrays = (self._car, self._wpos, self._fz0, locked, self._calpha, mu, fr, cfg.v_eps_ms,
                  cfg.v_stop_ms, cfg.w_stop_rad_s, self._pieces, self._npieces, self._nverts, self._radius)
        while True:
            steps_left = n_max - int(round((t - t0) / dt))
            if steps_left <= 0:
                break
            can_detect = detect and len(impacts) < cfg.max_impacts
            ev, t, idx, _ = advance(state, t, dt, steps_left, rest, acc, *arrays, can_detect, coast, contact,
                                    prev, prev_rest, prev_acc, out_t, out_s, out_f, out_sl, idx)
            if ev != EV_CONTACT:
                break
            # locate the first touch finely, from the state before the penetrating step
            state[:], rest[:], acc[:] = prev, prev_rest, prev_acc
            t = t - dt
            idx = max(0, idx - 1) if record else 0
            fine = dt / cfg.fine_divisions
            ev2, t, idx, _ = advance(state, t, fine, 2 * cfg.fine_divisions, rest, acc, *arrays, True, False,
                                     contact, prev, prev_rest, prev_acc, out_t, out_s, out_f, out_sl, idx)
            if ev2 == EV_REST:
                break
            if ev2 != EV_CONTACT:
                continue
            t = self._pin_first_touch(state, rest, acc, prev, prev_rest, prev_acc, t - fine, fine, arrays, contact)
            pts = self.contacts_at(state)
            if not pts:
                contact[0], contact[1] = 0.0, contact[2]
                notes.append(f"t={t:.3f} s: bodies overlap but pymunk reports no contact; ignored")
                continue
            dmin, _, normal = min(pts, key=lambda p: p[0])
            center = tuple(np.mean([p[1] for p in pts], axis=0))
            vel = (tuple(state[0, 3:]), tuple(state[1, 3:]))
            continues = bool(impacts) and contact[4] <= cfg.part_gap_m
            if continues:
                last = impacts[-1]
                e = (last.restitution_normal, last.restitution_tangential)
            else:
                e = second_restitution
            hit = self._impulse(len(impacts) + 1, t, state, vel, center, normal, e, "pymunk")
            contact[0], contact[1] = 0.0, -dmin
            if hit is None:
                continue
            if continues:
                impacts[-1] = _merge(impacts[-1], hit[0])
            else:
                impacts.append(hit[0])
                contact[4] = 0.0
            state[0, 3:], state[1, 3:] = hit[1].post_a, hit[1].post_b
            rest[:] = False
        if not record:
            out_t, out_s = np.array([t0, t]), np.array([start, state.copy()])
            out_f, out_sl = np.zeros((2, 2, 4, 2)), np.zeros((2, 2, 4), dtype=np.bool_)
            idx = 2
        elif idx == 0 or out_t[idx - 1] < t:
            if idx < cap:
                out_t[idx], out_s[idx] = t, state
                idx += 1
        at_rest = (bool(rest[0]), bool(rest[1]))
        for c in range(2):
            if not at_rest[c] and t_end >= t0 + cfg.max_time_s:  # a run to a set time may end moving
                notes.append(f"vehicle {ids[c]} still moving at the time limit {t_end:g} s")
        return Trajectory(
            ids=ids, t=out_t[:idx].copy(), states=out_s[:idx].copy(), wheel_forces=out_f[:idx].copy(),
            sliding=out_sl[:idx].copy(), impacts=tuple(impacts),
            outlines=tuple(tuple(p) for p in self.pieces),
            original_outlines=tuple(v.outline() for v in scn.vehicles),
            wheel_positions=tuple(v.wheel_positions() for v in scn.vehicles),
            wheels_locked=tuple(tuple(w) for w in wheels), at_rest=at_rest, dt_s=dt, notes=tuple(notes),
        )

    def _pin_first_touch(self, state, rest, acc, prev, prev_rest, prev_acc, t_prev, h_max, arrays, contact) -> float:
        """Bisect the penetrating substep so the first touch lies within ``contact_time_tol_s``.

        The step size then no longer decides when (and so where) an impact happens. ``state``,
        ``rest`` and ``acc`` end at the touch; returns its time.
        """
        tol = self.config.contact_time_tol_s
        base = (prev.copy(), prev_rest.copy(), prev_acc.copy())
        scratch = (np.empty((2, 6)), np.empty(2, dtype=np.bool_), np.empty((2, 2)), np.empty(1),
                   np.empty((1, 2, 6)), np.empty((1, 2, 4, 2)), np.empty((1, 2, 4), dtype=np.bool_))

        def probe(h):
            s, r, a = base[0].copy(), base[1].copy(), base[2].copy()
            ev, *_ = advance(s, t_prev, h, 1, r, a, *arrays, True, False, contact.copy(), *scratch, 0)
            return ev == EV_CONTACT, s, r, a

        lo, hi = 0.0, h_max
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            if probe(mid)[0]:
                hi = mid
            else:
                lo = mid
        if hi < h_max:
            _, s, r, a = probe(hi)
            state[:], rest[:], acc[:] = s, r, a
        return t_prev + hi

    def _impulse(self, index, t, state, vel, center, normal, e, source):
        a = Body2D(self.bodies[0].mass, self.bodies[0].inertia, (float(state[0, 0]), float(state[0, 1])))
        b = Body2D(self.bodies[1].mass, self.bodies[1].inertia, (float(state[1, 0]), float(state[1, 1])))
        r: ImpulseResult = solve_forward(a, vel[0], b, vel[1], center, normal, e[0], e[1])
        if r.u_pre[1] >= 0.0:
            return None  # contact points not closing: a touch, not an impact
        ids = self.scenario.ids
        ev = ImpactEvent(index=index, time_s=float(t), center=(float(center[0]), float(center[1])),
                         normal=(float(normal[0]), float(normal[1])), restitution_normal=e[0],
                         restitution_tangential=e[1], impulse=r.impulse,
                         pre={ids[0]: r.pre_a, ids[1]: r.pre_b}, post={ids[0]: r.post_a, ids[1]: r.post_b},
                         energy_dissipated_j=r.energy_dissipated_j, source=source)
        return ev, r


def _merge(first: ImpactEvent, more: ImpactEvent) -> ImpactEvent:
    """One impact made of two impulses: the first's pre-state, the second's post-state."""
    return replace(first, impulse=(first.impulse[0] + more.impulse[0], first.impulse[1] + more.impulse[1]),
                   post=more.post, energy_dissipated_j=first.energy_dissipated_j + more.energy_dissipated_j,
                   contacts=first.contacts + 1, end_time_s=more.time_s)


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
