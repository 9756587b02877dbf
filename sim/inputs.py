"""Inputs that vary in an uncertainty study (scenario format v1.1).

A scenario file may give some numbers as distributions instead of values: ``[lo, hi]`` or
``{ lo = .., hi = .. }`` (uniform), ``{ mean = .., sd = .. }`` (normal, cut at the field's
physical range). A reconstruction uses the nominal value (midpoint, mean); an uncertainty study
draws one value per sample. What a file leaves exact gets the defaults of its ``[uncertainty]``
table (:class:`UncertaintyDefaults`), which have built-in values.

Restitution is the exception kept from v1: ``[lo, hi]`` there is a range the search fits, in a
reconstruction and in every sample alike. A drawn restitution is written as a table.

Input names: ``road.friction``, ``<id>.mass``, ``<id>.yaw_radius_of_gyration``,
``<id>.cg_to_front_axle``, ``<id>.impact.x`` / ``.y`` / ``.heading``, ``<id>.rest.x`` / ... and
``impact.restitution_normal`` / ``second_impact.restitution_tangential`` / ...
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the scenario module builds these; only the type is needed here
    from .scenario import Scenario

VEHICLE_FIELDS = ("mass", "yaw_radius_of_gyration", "cg_to_front_axle")
POSE_FIELDS = {"x": "x", "y": "y", "heading": "heading_deg"}
RESTITUTION_FIELDS = ("restitution_normal", "restitution_tangential")
MAX_REDRAWS = 1000
"""A normal cut at the physical range is drawn again while outside it, at most this often."""


@dataclass(frozen=True)
class Distribution:
    """How one input varies: uniform on ``[a, b]`` or normal with mean ``a`` and sd ``b``, cut
    at the physical range ``[lo, hi]``."""

    name: str
    kind: str
    """``"uniform"`` or ``"normal"``."""
    a: float
    b: float
    lo: float = -math.inf
    hi: float = math.inf
    origin: str = "file"
    """``"file"`` (written in the scenario) or ``"default"`` (from the uncertainty defaults)."""

    @property
    def nominal(self) -> float:
        """The value a reconstruction uses: the midpoint or the mean."""
        return 0.5 * (self.a + self.b) if self.kind == "uniform" else self.a

    def draw(self, rng: np.random.Generator) -> float:
        """One value."""
        if self.kind == "uniform":
            return float(rng.uniform(self.a, self.b))
        for _ in range(MAX_REDRAWS):
            v = float(rng.normal(self.a, self.b))
            if self.lo <= v <= self.hi:
                return v
        return min(max(self.a, self.lo), self.hi)

    def describe(self) -> str:
        """One phrase, e.g. ``uniform [0.60, 0.70]`` or ``normal mean 1073 sd 32.19``."""
        if self.kind == "uniform":
            return f"uniform [{self.a:.6g}, {self.b:.6g}]"
        cut = [] if math.isinf(self.lo) else [f">= {self.lo:g}"]
        cut += [] if math.isinf(self.hi) else [f"<= {self.hi:g}"]
        return f"normal mean {self.a:.6g} sd {self.b:.4g}" + (f" (cut {', '.join(cut)})" if cut else "")

    def as_json(self) -> dict:
        """The distribution as written to a result file."""
        out = {"name": self.name, "kind": self.kind, "origin": self.origin}
        if self.kind == "uniform":
            out.update(lo=self.a, hi=self.b)
        else:
            out.update(mean=self.a, sd=self.b, cut=[None if math.isinf(self.lo) else self.lo,
                                                    None if math.isinf(self.hi) else self.hi])
        return out


@dataclass(frozen=True)
class UncertaintyDefaults:
    """How the inputs a file leaves exact vary in an uncertainty study ([uncertainty] table).
    Zero leaves that kind of input exact."""

    friction: float = 0.05
    """Half-width of a uniform spread of the road friction (absolute)."""
    mass_percent: float = 3.0
    """Half-width of a uniform spread of each mass, % of the value."""
    rest_sd_tolerance: float = 0.5
    """Sd of each measured rest coordinate, as a share of its tolerance (normal)."""
    impact_position_sd_m: float = 0.0
    """Sd of the impact poses' x and y, m (normal)."""
    impact_heading_sd_deg: float = 0.0
    """Sd of the impact headings, deg (normal)."""
    yaw_radius_of_gyration_percent: float = 0.0
    """Half-width of a uniform spread of each yaw radius of gyration, %."""
    cg_to_front_axle_percent: float = 0.0
    """Half-width of a uniform spread of each CG-to-front-axle distance, %."""

    def describe(self) -> str:
        """One line with every default."""
        return (f"friction +/- {self.friction:g}, masses +/- {self.mass_percent:g} %, rest poses sd "
                f"{self.rest_sd_tolerance:g} x tolerance, impact positions sd {self.impact_position_sd_m:g} m, "
                f"impact headings sd {self.impact_heading_sd_deg:g} deg, yaw radii +/- "
                f"{self.yaw_radius_of_gyration_percent:g} %, CG positions +/- {self.cg_to_front_axle_percent:g} %")


def physical_range(kind: str) -> tuple[float, float]:
    """Where a drawn value of this kind stays physical (masses and lengths positive, friction
    above zero, restitution in its coefficient range)."""
    return {"friction": (0.05, 1.5), "mass": (1.0, math.inf), "length": (0.01, math.inf),
            "restitution_normal": (0.0, 1.0), "restitution_tangential": (-1.0, 1.0)}.get(kind, (-math.inf, math.inf))


def varied_inputs(scn: Scenario) -> tuple[Distribution, ...]:
    """Every input that varies in a study of ``scn``: the file's distributions, then the
    defaults for what it leaves exact. Names in a fixed order (that order is the draw order)."""
    given = {d.name: d for d in scn.distributions}
    d = scn.uncertainty
    out = []

    def add(name, value, spread, kind, relative=False, normal=False):
        if name in given:
            out.append(given[name])
            return
        width = abs(value) * spread / 100.0 if relative else spread
        if width <= 0.0:
            return
        lo, hi = physical_range(kind)
        if normal:
            out.append(Distribution(name, "normal", value, width, lo, hi, "default"))
        else:
            out.append(Distribution(name, "uniform", max(value - width, lo), min(value + width, hi), lo, hi, "default"))

    add("road.friction", scn.road.friction, d.friction, "friction")
    tol = scn.tolerance
    for v in scn.vehicles:
        add(f"{v.id}.mass", v.mass, d.mass_percent, "mass", relative=True)
        add(f"{v.id}.yaw_radius_of_gyration", v.yaw_radius_of_gyration, d.yaw_radius_of_gyration_percent, "length", True)
        add(f"{v.id}.cg_to_front_axle", v.cg_to_front_axle, d.cg_to_front_axle_percent, "length", True)
        for key, attr in POSE_FIELDS.items():
            sd = d.impact_heading_sd_deg if key == "heading" else d.impact_position_sd_m
            add(f"{v.id}.impact.{key}", getattr(v.impact, attr), sd, "position", normal=True)
        if v.rest is not None:
            for key, attr, t in (("x", "x", tol.x), ("y", "y", tol.y), ("heading", "heading_deg", tol.heading_deg)):
                add(f"{v.id}.rest.{key}", getattr(v.rest, attr), d.rest_sd_tolerance * t, "position", normal=True)
    for label in ("impact", "second_impact"):
        for f in RESTITUTION_FIELDS:
            if f"{label}.{f}" in given:
                out.append(given[f"{label}.{f}"])
    return tuple(out)


def with_values(scn: Scenario, values: dict[str, float]) -> Scenario:
    """``scn`` with the named inputs set to ``values`` (names as in :func:`varied_inputs`)."""
    from .scenario import Restitution  # noqa: PLC0415 - the scenario module imports this one

    road = scn.road
    if "road.friction" in values:
        road = dataclasses.replace(road, friction=values["road.friction"])
    vehicles = []
    for v in scn.vehicles:
        changes = {f: values[f"{v.id}.{f}"] for f in VEHICLE_FIELDS if f"{v.id}.{f}" in values}
        for pose in ("impact", "rest"):
            p = getattr(v, pose)
            moved = {attr: values[f"{v.id}.{pose}.{key}"] for key, attr in POSE_FIELDS.items()
                     if f"{v.id}.{pose}.{key}" in values}
            if moved and p is not None:
                changes[pose] = dataclasses.replace(p, **moved)
        vehicles.append(dataclasses.replace(v, **changes) if changes else v)
    specs = {}
    for label in ("impact", "second_impact"):
        spec = getattr(scn, label)
        drawn = {f: Restitution(values[f"{label}.{f}"], values[f"{label}.{f}"]) for f in RESTITUTION_FIELDS
                 if f"{label}.{f}" in values}
        if drawn and spec is not None:
            specs[label] = dataclasses.replace(spec, **drawn)
    return dataclasses.replace(scn, road=road, vehicles=tuple(vehicles), **specs)


def draw(inputs: tuple[Distribution, ...], seed: int, index: int) -> dict[str, float]:
    """The values of sample ``index``: its own generator, seeded from ``(seed, index)``, so a
    sample draws the same values wherever and in whatever order it runs."""
    rng = np.random.default_rng([seed, index])
    return {d.name: d.draw(rng) for d in inputs}

