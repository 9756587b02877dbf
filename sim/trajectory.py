"""What a simulation records: impact events and the sampled motion of both cars.

State layout, used by the kernel, the trajectory and every reader: per car
``[x, y, heading, vx, vy, yaw_rate]`` in the ground frame, SI units, heading in radians and
unwrapped (it counts turns).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .units import ms_to_kmh
from .vehicle import Pose

X, Y, TH, VX, VY, W = range(6)
"""Indices into a car's state vector."""

FORMAT_NAME = "crashrecon-trajectory"
FORMAT_VERSION = 1


@dataclass(frozen=True, eq=False)
class ImpactEvent:
    """One impact between the two cars, resolved by the impulse model.

    Vectors are in the ground frame. ``impulse`` acts on the first car; the second car receives
    its negative. Velocities are ``(vx, vy, yaw_rate)`` per car id.
    """

    index: int
    time_s: float
    center: tuple[float, float]
    normal: tuple[float, float]
    """Unit contact normal, pointing from the first car towards the second."""
    restitution_normal: float
    restitution_tangential: float
    impulse: tuple[float, float]
    """Impulse on the first car, N s."""
    pre: dict[str, tuple[float, float, float]]
    post: dict[str, tuple[float, float, float]]
    energy_dissipated_j: float
    """Kinetic energy lost; negative means the impulse created energy (flagged, never hidden)."""
    source: str = "pymunk"
    """How the contact was found: "scenario" (given), "overlap" (first impact) or "pymunk"."""
    contacts: int = 1
    """Impulses merged into this impact: while the bodies keep touching after an impulse (a
    sliding, oblique impact), each renewed penetration is resolved as part of the same impact."""
    end_time_s: float | None = None
    """Time of the last merged impulse (``None`` for a single impulse)."""

    @property
    def energy_gain(self) -> bool:
        """True when the impulse map created kinetic energy (an unphysical input)."""
        return bool(self.energy_dissipated_j < -1e-6)

    def delta_v(self, vid: str) -> tuple[float, float]:
        """Change of CG velocity of car ``vid``, m/s."""
        a, b = self.pre[vid], self.post[vid]
        return (b[0] - a[0], b[1] - a[1])

    def delta_v_kmh(self, vid: str) -> float:
        """Magnitude of the CG velocity change of car ``vid``, km/h."""
        dx, dy = self.delta_v(vid)
        return ms_to_kmh(math.hypot(dx, dy))

    def delta_omega(self, vid: str) -> float:
        """Change of yaw rate of car ``vid``, rad/s."""
        return self.post[vid][2] - self.pre[vid][2]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """The recorded motion of both cars from the first impact to rest.

    ``states[i, c]`` is car ``c``'s state at ``t[i]`` (see the module docstring).
    ``wheel_forces[i, c, w]`` is the ground-frame tyre force on wheel ``w`` (LF, RF, LR, RR), N;
    ``sliding[i, c, w]`` says whether that tyre slides (leaves a mark).
    ``outlines[c]`` is car ``c``'s deformed outline after the first impact, as convex pieces in
    its body frame; ``original_outlines[c]`` the undeformed rectangle.
    """

    ids: tuple[str, str]
    t: np.ndarray
    states: np.ndarray
    wheel_forces: np.ndarray
    sliding: np.ndarray
    impacts: tuple[ImpactEvent, ...]
    outlines: tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]
    original_outlines: tuple[np.ndarray, np.ndarray]
    wheel_positions: tuple[np.ndarray, np.ndarray]
    wheels_locked: tuple[tuple[bool, ...], tuple[bool, ...]]
    at_rest: tuple[bool, bool]
    dt_s: float
    notes: tuple[str, ...] = field(default=())

    @property
    def duration_s(self) -> float:
        """Time from the first impact to the last sample, s."""
        return float(self.t[-1])

    def rest_pose(self, c: int) -> Pose:
        """Car ``c``'s final pose (heading in degrees, unwrapped)."""
        s = self.states[-1, c]
        return Pose(float(s[X]), float(s[Y]), math.degrees(float(s[TH])))

    def state_at(self, time_s: float) -> np.ndarray:
        """Both cars' states at ``time_s``, linearly interpolated, shape (2, 6)."""
        i = int(np.searchsorted(self.t, time_s))
        if i <= 0:
            return self.states[0].copy()
        if i >= len(self.t):
            return self.states[-1].copy()
        t0, t1 = self.t[i - 1], self.t[i]
        f = 0.0 if t1 == t0 else (time_s - t0) / (t1 - t0)
        return self.states[i - 1] + f * (self.states[i] - self.states[i - 1])

    def speed_kmh(self, i: int, c: int) -> float:
        """Speed of car ``c``'s CG at sample ``i``, km/h."""
        s = self.states[i, c]
        return ms_to_kmh(math.hypot(s[VX], s[VY]))

    def impact(self, index: int) -> ImpactEvent | None:
        """The impact with the given 1-based index, or ``None``."""
        for e in self.impacts:
            if e.index == index:
                return e
        return None

    # ------------------------------------------------------------ serialisation

    def to_dict(self, every: int = 1) -> dict:
        """A JSON-ready dict; ``every`` keeps one sample in ``every`` (the last one always)."""
        idx = list(range(0, len(self.t), max(1, every)))
        if idx[-1] != len(self.t) - 1:
            idx.append(len(self.t) - 1)
        r6 = lambda a: np.round(a, 6).tolist()  # noqa: E731
        return {
            "format": FORMAT_NAME, "version": FORMAT_VERSION, "ids": list(self.ids),
            "dt_s": self.dt_s, "t": r6(self.t[idx]), "states": r6(self.states[idx]),
            "wheel_forces": np.round(self.wheel_forces[idx], 1).tolist(),
            "sliding": self.sliding[idx].astype(int).tolist(),
            "impacts": [impact_to_dict(e) for e in self.impacts],
            "outlines": [[r6(p) for p in pieces] for pieces in self.outlines],
            "original_outlines": [r6(o) for o in self.original_outlines],
            "wheel_positions": [r6(w) for w in self.wheel_positions],
            "wheels_locked": [list(w) for w in self.wheels_locked],
            "at_rest": list(self.at_rest), "notes": list(self.notes),
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Trajectory":
        """Rebuild a trajectory from :meth:`to_dict`; raise ``ValueError`` if it is not one."""
        if not isinstance(d, dict) or d.get("format") != FORMAT_NAME:
            raise ValueError("not a crashrecon trajectory")
        if d.get("version") != FORMAT_VERSION:
            raise ValueError(f"trajectory format version {d.get('version')!r}, this program reads {FORMAT_VERSION}")
        try:
            ids = tuple(d["ids"])
            t = np.asarray(d["t"], float)
            states = np.asarray(d["states"], float)
            wf = np.asarray(d["wheel_forces"], float)
            sl = np.asarray(d["sliding"], bool)
            if states.shape != (len(t), 2, 6) or wf.shape != (len(t), 2, 4, 2) or sl.shape != (len(t), 2, 4):
                raise ValueError("array shapes do not match")
            return cls(
                ids=ids, t=t, states=states, wheel_forces=wf, sliding=sl,
                impacts=tuple(impact_from_dict(e) for e in d["impacts"]),
                outlines=tuple(tuple(np.asarray(p, float) for p in pieces) for pieces in d["outlines"]),
                original_outlines=tuple(np.asarray(o, float) for o in d["original_outlines"]),
                wheel_positions=tuple(np.asarray(w, float) for w in d["wheel_positions"]),
                wheels_locked=tuple(tuple(bool(b) for b in w) for w in d["wheels_locked"]),
                at_rest=tuple(bool(b) for b in d["at_rest"]), dt_s=float(d["dt_s"]),
                notes=tuple(d.get("notes", ())),
            )
        except (KeyError, TypeError, IndexError) as e:
            raise ValueError(f"damaged trajectory: {type(e).__name__} {e}") from None


def impact_to_dict(e: ImpactEvent) -> dict:
    """JSON form of an impact (the ``--json`` contract plus the full vectors)."""
    return {
        "index": e.index, "time_s": round(e.time_s, 6), "center": [round(c, 4) for c in e.center],
        "normal": list(e.normal), "restitution_normal": e.restitution_normal,
        "restitution_tangential": e.restitution_tangential, "impulse_ns": list(e.impulse),
        "delta_v_kmh": {k: round(e.delta_v_kmh(k), 3) for k in e.pre},
        "delta_v_ms": {k: list(e.delta_v(k)) for k in e.pre},
        "delta_omega_rad_s": {k: e.delta_omega(k) for k in e.pre},
        "pre": {k: list(v) for k, v in e.pre.items()}, "post": {k: list(v) for k, v in e.post.items()},
        "energy_dissipated_j": round(e.energy_dissipated_j, 3), "energy_gain": e.energy_gain,
        "source": e.source, "contacts": e.contacts, "end_time_s": e.end_time_s,
    }


def impact_from_dict(d: dict) -> ImpactEvent:
    """Inverse of :func:`impact_to_dict`."""
    return ImpactEvent(
        index=int(d["index"]), time_s=float(d["time_s"]), center=tuple(d["center"]),
        normal=tuple(d["normal"]), restitution_normal=float(d["restitution_normal"]),
        restitution_tangential=float(d["restitution_tangential"]), impulse=tuple(d["impulse_ns"]),
        pre={k: tuple(v) for k, v in d["pre"].items()}, post={k: tuple(v) for k, v in d["post"].items()},
        energy_dissipated_j=float(d["energy_dissipated_j"]), source=d.get("source", "pymunk"),
        contacts=int(d.get("contacts", 1)), end_time_s=d.get("end_time_s"),
    )
