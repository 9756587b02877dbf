"""An impact while a simulation runs: its impulse, then the contact held after it (read from the
held-contact arrays the kernel fills), and at the end the :class:`~sim.trajectory.ImpactEvent`
it reports."""

from __future__ import annotations

import math

from . import contact as held_contact
from .impact import approach, unit_vector
from .trajectory import ContactImpulse, ContactPhase, Dent, ImpactEvent, ees_kmh, pdof_deg


class ImpactRecord:
    """An impact: its impulse (which stands for the crash pulse), then the contacts held after
    it until the next impact or the end of the run (read from :class:`sim.contact.Held`)."""

    def __init__(self, index: int, t: float, st: list, bodies, center, normal, e, source: str):
        self.index, self.time_s, self.source = index, t, source
        self.bodies = bodies
        self.center = (float(center[0]), float(center[1]))
        self.normal = unit_vector(normal)
        self.e = (float(e[0]), float(e[1]))
        self.state0 = (tuple(st[0]), tuple(st[1]))
        """Both cars' states at the touch, before the impulse."""
        self.angles0 = (st[0][2], st[1][2])
        # the body points at the centre, as lever arms from each CG at the start (ground frame)
        self.levers0 = tuple((self.center[0] - st[c][0], self.center[1] - st[c][1]) for c in range(2))
        self.pre = (self.state0[0][3:], self.state0[1][3:])
        self.post = self.pre
        self.part: ContactImpulse | None = None
        self.impulse = (0.0, 0.0)
        self.energy_j = 0.0
        self.rule = "restitution"
        self.phase: ContactPhase | None = None
        n = self.normal
        t = (n[1], -n[0])  # the contact frame's tangent (see sim.impact.frame)
        lv = self.levers0
        self.u_pre = (approach(self.pre[0], lv[0], self.pre[1], lv[1], t),
                      approach(self.pre[0], lv[0], self.pre[1], lv[1], n))

    def start(self, st: list, r, held: held_contact.Held) -> None:
        """Record the impact's impulse ``r`` (:class:`sim.impact.ImpulseResult`) and hand the impact
        to the held contacts that may follow it."""
        self.part = ContactImpulse(float(self.time_s), (self.center,), (r.impulse,), r.energy_dissipated_j, r.rule,
                                   ((st[0][0], st[0][1]), (st[1][0], st[1][1])))
        self.impulse, self.energy_j, self.rule = r.impulse, r.energy_dissipated_j, r.rule
        self.post = (r.post_a, r.post_b)
        H, imp = held_contact, held.imp
        imp[:] = 0.0
        imp[H.I_ACTIVE], imp[H.I_T0] = 1.0, self.time_s
        imp[H.I_UO:H.I_UO + 6] = (*r.post_a, *r.post_b)
        held.agg[:] = 0.0

    def finish(self, held: held_contact.Held, ids: tuple[str, str]) -> None:
        """Take in the contacts held since :meth:`start` (once, when the impact's contact phase
        ends: at the next impact or at the end of the run)."""
        H, g = held_contact, held.agg.tolist()
        held.imp[H.I_ACTIVE] = 0.0
        if g[H.G_N] == 0:
            return
        uo = held.imp[H.I_UO:H.I_UO + 6].tolist()
        e_n = self._restitution((tuple(uo[:3]), tuple(uo[3:])))[1]
        dv = g[H.G_DV:H.G_DV + 6]
        self.phase = ContactPhase(
            start_time_s=g[H.G_T0], end_time_s=g[H.G_T1], steps=int(g[H.G_N]), impulse=(g[H.G_PX], g[H.G_PY]),
            energy_dissipated_j=g[H.G_ENERGY],
            velocity_change={ids[0]: tuple(dv[:3]), ids[1]: tuple(dv[3:])}, centre_restitution_normal=e_n,
            centre_window_s=float(held.cfg[H.C_PULSE]))

    def _restitution(self, after) -> tuple[float, float]:
        # (e_t, e_n) at the centre's body points, where they were when the impact began
        n, lv = self.normal, self.levers0
        a_t = approach(after[0], lv[0], after[1], lv[1], (n[1], -n[0]))
        a_n = approach(after[0], lv[0], after[1], lv[1], n)
        u_t, u_n = self.u_pre
        return (-a_t / u_t if abs(u_t) > 1e-6 else math.nan, -a_n / u_n if abs(u_n) > 1e-9 else math.nan)

    def event(self, ids: tuple[str, str], crush_shares: tuple[float, float], basis: str,
              dents: dict[str, Dent] | None = None) -> ImpactEvent:
        """The finished impact; ``crush_shares`` split its dissipated energy between the cars;
        ``dents`` is where it dented them (:mod:`sim.dent`)."""
        pre = self.pre
        change = tuple(tuple(self.post[c][k] - pre[c][k] for k in range(3)) for c in range(2))
        e_t, e_n = self._restitution(self.post)
        total = self.impulse
        pdof = {ids[0]: pdof_deg(total, self.angles0[0]), ids[1]: pdof_deg((-total[0], -total[1]), self.angles0[1])}
        ees = ees_kmh(self.energy_j, (self.bodies[0].mass, self.bodies[1].mass), crush_shares)
        return ImpactEvent(
            index=self.index, time_s=float(self.time_s), center=self.center, normal=self.normal,
            restitution_normal=self.e[0], restitution_tangential=self.e[1], impulse=total,
            pre={ids[0]: pre[0], ids[1]: pre[1]}, post={ids[0]: self.post[0], ids[1]: self.post[1]},
            energy_dissipated_j=float(self.energy_j), source=self.source,
            impulses=(self.part,), velocity_change={ids[0]: change[0], ids[1]: change[1]},
            pdof_deg=pdof, ees_kmh={ids[0]: ees[0], ids[1]: ees[1]}, ees_basis=basis,
            achieved_restitution=(e_n, e_t), impulse_rule=self.rule, contact_phase=self.phase, dents=dents)
