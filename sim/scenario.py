"""Scenario files, format v1: TOML in SI units, headings in degrees CCW from +X.

Every key is checked: a missing field, a wrong type, an impossible value or an unknown key raises
:class:`ScenarioError` with a one-line message that names the file and the field.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .vehicle import Mark, Pose, Vehicle

DEFAULT_RESTITUTION_NORMAL = 0.1
DEFAULT_RESTITUTION_TANGENTIAL = 0.0
DEFAULT_ROLLING_RESISTANCE = 0.015
DEFAULT_TOLERANCE = (0.25, 0.25, 5.0)


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the field."""


@dataclass(frozen=True)
class Restitution:
    """A restitution coefficient known exactly (``lo == hi``) or only inside ``[lo, hi]``."""

    lo: float
    hi: float

    @property
    def value(self) -> float:
        """The value used when nothing fits it: the midpoint of the range."""
        return 0.5 * (self.lo + self.hi)

    @property
    def is_range(self) -> bool:
        """True when the coefficient is unknown inside bounds."""
        return self.hi > self.lo


@dataclass(frozen=True)
class ImpactSpec:
    """What the scenario says about one impact."""

    restitution_normal: Restitution
    restitution_tangential: Restitution
    point: tuple[float, float] | None = None
    """Impact centre, m; ``None``: the centroid of the overlap of the two bodies."""
    plane_angle_deg: float | None = None
    """Direction of the contact surface; ``None``: along the edge of the struck car."""


@dataclass(frozen=True)
class Road:
    """Tyre-road friction and rolling resistance (both dimensionless)."""

    friction: float
    rolling_resistance: float = DEFAULT_ROLLING_RESISTANCE


@dataclass(frozen=True)
class Tolerance:
    """How close a simulated rest pose must come to the measured one."""

    x: float = DEFAULT_TOLERANCE[0]
    y: float = DEFAULT_TOLERANCE[1]
    heading_deg: float = DEFAULT_TOLERANCE[2]
    heading_unwrapped: bool = False
    """True when tyre marks show the spin, so the turn count of a rest heading is evidence."""


@dataclass(frozen=True)
class Scenario:
    """A collision as found at the scene: two cars, the road, the impacts, the tolerance."""

    name: str
    road: Road
    impact: ImpactSpec
    vehicles: tuple[Vehicle, Vehicle]
    tolerance: Tolerance = Tolerance()
    second_impact: ImpactSpec | None = None
    """Present when the cars are known to have struck each other a second time."""
    measured_second_impact: tuple[float, float] | None = None
    source: str = "<memory>"
    """Where the scenario came from (for messages)."""

    def vehicle(self, vid: str) -> Vehicle:
        """The vehicle with id ``vid``."""
        for v in self.vehicles:
            if v.id == vid:
                return v
        raise KeyError(vid)

    def restitution(self, which: str = "first") -> tuple[float, float]:
        """``(e_n, e_t)`` used for the first impact (``"first"``) or later ones (``"second"``)
        when they are not fitted: a range's midpoint, the defaults where the file says nothing."""
        spec = self.impact if which == "first" else self.second_impact
        if spec is None:
            return (DEFAULT_RESTITUTION_NORMAL, DEFAULT_RESTITUTION_TANGENTIAL)
        return (spec.restitution_normal.value, spec.restitution_tangential.value)

    @property
    def ids(self) -> tuple[str, str]:
        """The two vehicle ids, in file order."""
        return (self.vehicles[0].id, self.vehicles[1].id)


# ---------------------------------------------------------------- reading


class _Reader:
    """Walks a parsed TOML table, checking types and ranges and naming the field on failure."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, field: str, msg: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {field}: {msg}")

    def keys(self, table: dict, allowed: set[str], where: str) -> None:
        for k in table:
            if k not in allowed:
                name = f"{where}.{k}" if where else k
                raise self.fail(name, f"unknown key (allowed: {', '.join(sorted(allowed))})")

    def table(self, parent: dict, key: str, where: str, required: bool = True) -> dict | None:
        name = f"{where}.{key}" if where else key
        if key not in parent:
            if required:
                raise self.fail(name, "missing")
            return None
        val = parent[key]
        if not isinstance(val, dict):
            raise self.fail(name, f"must be a table, got {type(val).__name__}")
        return val

    def number(self, parent: dict, key: str, where: str, default: Any = ..., lo: float | None = None,
               hi: float | None = None, lo_open: bool = False, hi_open: bool = False) -> Any:
        name = f"{where}.{key}" if where else key
        if key not in parent:
            if default is ...:
                raise self.fail(name, "missing")
            return default
        return self.check_number(parent[key], name, lo, hi, lo_open, hi_open)

    def check_number(self, val: Any, name: str, lo: float | None, hi: float | None,
                     lo_open: bool = False, hi_open: bool = False) -> float:
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            raise self.fail(name, f"must be a number, got {type(val).__name__} {val!r}")
        val = float(val)
        if not math.isfinite(val):
            raise self.fail(name, f"must be finite, got {val}")
        if lo is not None and (val < lo or (lo_open and val == lo)):
            raise self.fail(name, f"must be {'>' if lo_open else '>='} {lo:g}, got {val:g}")
        if hi is not None and (val > hi or (hi_open and val == hi)):
            raise self.fail(name, f"must be {'<' if hi_open else '<='} {hi:g}, got {val:g}")
        return val

    def string(self, parent: dict, key: str, where: str, default: Any = ...) -> Any:
        name = f"{where}.{key}" if where else key
        if key not in parent:
            if default is ...:
                raise self.fail(name, "missing")
            return default
        val = parent[key]
        if not isinstance(val, str) or not val.strip():
            raise self.fail(name, f"must be a non-empty string, got {val!r}")
        return val

    def boolean(self, parent: dict, key: str, where: str, default: bool) -> bool:
        name = f"{where}.{key}" if where else key
        val = parent.get(key, default)
        if not isinstance(val, bool):
            raise self.fail(name, f"must be true or false, got {val!r}")
        return val

    def point(self, parent: dict, key: str, where: str) -> tuple[float, float] | None:
        name = f"{where}.{key}" if where else key
        if key not in parent:
            return None
        val = parent[key]
        if not isinstance(val, list) or len(val) != 2:
            raise self.fail(name, f"must be [x, y], got {val!r}")
        return (self.check_number(val[0], name, None, None), self.check_number(val[1], name, None, None))

    def restitution(self, parent: dict, key: str, where: str, default: float, lo: float,
                    hi: float) -> Restitution:
        name = f"{where}.{key}"
        if key not in parent:
            return Restitution(default, default)
        val = parent[key]
        if isinstance(val, list):
            if len(val) != 2:
                raise self.fail(name, f"a range must be [lo, hi], got {val!r}")
            a = self.check_number(val[0], name, lo, hi)
            b = self.check_number(val[1], name, lo, hi)
            if b < a:
                raise self.fail(name, f"range [lo, hi] has lo > hi: {val!r}")
            return Restitution(a, b)
        v = self.check_number(val, name, lo, hi)
        return Restitution(v, v)

    def pose(self, parent: dict, key: str, where: str, required: bool) -> Pose | None:
        t = self.table(parent, key, where, required)
        if t is None:
            return None
        w = f"{where}.{key}"
        self.keys(t, {"x", "y", "heading"}, w)
        return Pose(self.number(t, "x", w), self.number(t, "y", w), self.number(t, "heading", w))

    def impact(self, parent: dict, key: str, allow_geometry: bool) -> ImpactSpec | None:
        t = self.table(parent, key, "", required=key == "impact")
        if t is None:
            return None
        allowed = {"restitution_normal", "restitution_tangential"}
        if allow_geometry:
            allowed |= {"point", "plane_angle"}
        self.keys(t, allowed, key)
        return ImpactSpec(
            restitution_normal=self.restitution(t, "restitution_normal", key,
                                                DEFAULT_RESTITUTION_NORMAL, 0.0, 1.0),
            restitution_tangential=self.restitution(t, "restitution_tangential", key,
                                                    DEFAULT_RESTITUTION_TANGENTIAL, -1.0, 1.0),
            point=self.point(t, "point", key) if allow_geometry else None,
            plane_angle_deg=self.number(t, "plane_angle", key, None) if allow_geometry else None,
        )

    def vehicle(self, t: Any, i: int) -> Vehicle:
        w = f"vehicle[{i}]"
        if not isinstance(t, dict):
            raise self.fail(w, "must be a table")
        self.keys(t, {"id", "mass", "yaw_radius_of_gyration", "cg_to_front_axle", "wheelbase",
                      "track", "length", "width", "front_overhang", "cg_height", "wheels_locked",
                      "impact", "rest", "second_impact_mark", "measured_speed_kmh", "crush_stiffness"}, w)
        vid = self.string(t, "id", w)
        w = f"vehicle[{i}] ({vid})"
        pos = dict(lo=0.0, lo_open=True)
        mass = self.number(t, "mass", w, **pos)
        lf = self.number(t, "cg_to_front_axle", w, **pos)
        wb = self.number(t, "wheelbase", w, **pos)
        if wb <= lf:
            raise self.fail(f"{w}.wheelbase", f"must be longer than cg_to_front_axle ({lf:g}), got {wb:g}")
        length = self.number(t, "length", w, **pos)
        fo = self.number(t, "front_overhang", w, lo=0.0)
        if fo + wb > length:
            raise self.fail(f"{w}.length", f"must cover front_overhang + wheelbase ({fo + wb:g}), got {length:g}")
        track = self.number(t, "track", w, **pos)
        width = self.number(t, "width", w, **pos)
        if track > width:
            raise self.fail(f"{w}.track", f"must not exceed width ({width:g}), got {track:g}")
        locked = t.get("wheels_locked", ...)
        if locked is ...:
            raise self.fail(f"{w}.wheels_locked", 'missing (four booleans LF, RF, LR, RR, or "unknown")')
        if locked == "unknown":
            locks = None
        elif isinstance(locked, list) and len(locked) == 4 and all(isinstance(b, bool) for b in locked):
            locks = tuple(locked)
        else:
            raise self.fail(f"{w}.wheels_locked", f'must be four booleans LF, RF, LR, RR or "unknown", got {locked!r}')
        mark = None
        mt = self.table(t, "second_impact_mark", w, required=False)
        if mt is not None:
            mw = f"{w}.second_impact_mark"
            self.keys(mt, {"side", "offset"}, mw)
            side = self.string(mt, "side", mw)
            if side not in ("left", "right", "front", "rear"):
                raise self.fail(f"{mw}.side", f"must be left, right, front or rear, got {side!r}")
            mark = Mark(side, self.number(mt, "offset", mw))
        return Vehicle(
            id=vid, mass=mass,
            yaw_radius_of_gyration=self.number(t, "yaw_radius_of_gyration", w, **pos),
            cg_to_front_axle=lf, wheelbase=wb, track=track, length=length, width=width,
            front_overhang=fo, wheels_locked=locks,
            cg_height=self.number(t, "cg_height", w, None, **pos),
            impact=self.pose(t, "impact", w, required=True),
            rest=self.pose(t, "rest", w, required=False),
            second_impact_mark=mark,
            measured_speed_kmh=self.number(t, "measured_speed_kmh", w, None, lo=0.0),
            crush_stiffness=self.number(t, "crush_stiffness", w, 1.0, lo=0.01, hi=100.0),
        )


def parse_scenario(data: dict, source: str = "<memory>") -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML document, checking every field."""
    r = _Reader(source)
    r.keys(data, {"name", "road", "impact", "second_impact", "tolerance", "vehicle", "measured"}, "")
    name = r.string(data, "name", "")
    road_t = r.table(data, "road", "")
    r.keys(road_t, {"friction", "rolling_resistance"}, "road")
    road = Road(
        friction=r.number(road_t, "friction", "road", lo=0.0, hi=1.5, lo_open=True),
        rolling_resistance=r.number(road_t, "rolling_resistance", "road",
                                    DEFAULT_ROLLING_RESISTANCE, lo=0.0, hi=0.2),
    )
    tol_t = r.table(data, "tolerance", "", required=False) or {}
    r.keys(tol_t, {"x", "y", "heading", "heading_unwrapped"}, "tolerance")
    pos = dict(lo=0.0, lo_open=True)
    tol = Tolerance(
        x=r.number(tol_t, "x", "tolerance", DEFAULT_TOLERANCE[0], **pos),
        y=r.number(tol_t, "y", "tolerance", DEFAULT_TOLERANCE[1], **pos),
        heading_deg=r.number(tol_t, "heading", "tolerance", DEFAULT_TOLERANCE[2], **pos),
        heading_unwrapped=r.boolean(tol_t, "heading_unwrapped", "tolerance", False),
    )
    vlist = data.get("vehicle")
    if vlist is None:
        raise r.fail("vehicle", "missing: two [[vehicle]] tables are needed")
    if not isinstance(vlist, list) or len(vlist) != 2:
        n = len(vlist) if isinstance(vlist, list) else "not a list of"
        raise r.fail("vehicle", f"exactly two [[vehicle]] tables are needed, got {n}")
    vehicles = (r.vehicle(vlist[0], 0), r.vehicle(vlist[1], 1))
    if vehicles[0].id == vehicles[1].id:
        raise r.fail("vehicle[1].id", f"duplicates vehicle[0].id {vehicles[0].id!r}")
    meas_t = r.table(data, "measured", "", required=False) or {}
    r.keys(meas_t, {"second_impact"}, "measured")
    k = None
    kt = r.table(meas_t, "second_impact", "measured", required=False)
    if kt is not None:
        r.keys(kt, {"x", "y"}, "measured.second_impact")
        k = (r.number(kt, "x", "measured.second_impact"), r.number(kt, "y", "measured.second_impact"))
    return Scenario(
        name=name, road=road, impact=r.impact(data, "impact", True), vehicles=vehicles,
        tolerance=tol, second_impact=r.impact(data, "second_impact", False),
        measured_second_impact=k, source=source,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read and check a scenario file; raise :class:`ScenarioError` on any problem."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{p}: file not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{p}: cannot read: {e}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{p}: malformed TOML: {e}") from None
    return parse_scenario(data, str(p))
