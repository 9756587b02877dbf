"""The prior of every unknown of a search, as a distribution a sampler can draw from.

A nested sampler needs each prior as a map from the unit interval (its quantile function); an
MCMC sampler needs its log density. Both come from the same :class:`PriorSpec`:
- speeds, restitution, the impact centre and pre-impact yaw rate: uniform over the search's bounds;
- direction of travel and impact-pose offsets: normal around the scenario's value with the
  scenario's sd (:class:`sim.priors.Priors`), truncated at the search's bounds;
- brake factors: the mixture of :func:`sim.priors.brake_prior_density` on [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.special import ndtr, ndtri

from sim.priors import brake_prior_density

NORMAL_KINDS = ("sideslip_deg", "pose_dx_m", "pose_dy_m", "pose_dheading_deg", "plane_deg")
BRAKE_GRID = 4001
"""Points of the brake prior's tabulated distribution function on [0, 1]."""


@dataclass(frozen=True)
class PriorSpec:
    """One unknown's prior: ``"uniform"`` on [lo, hi], ``"loguniform"`` on [lo, hi] (lo > 0),
    ``"normal"`` (``mean``, ``sd``) truncated to [lo, hi], or ``"brake"`` (the brake-factor
    mixture on [0, 1])."""

    name: str
    kind: str
    lo: float
    hi: float
    sd: float = math.inf
    mean: float = 0.0
    """The normal prior's mean (the scenario's value of an assumed input; 0 for an offset)."""

    def transform(self, u: float) -> float:
        """The value at quantile ``u`` in [0, 1]."""
        if self.kind == "uniform":
            return self.lo + u * (self.hi - self.lo)
        if self.kind == "loguniform":
            return float(self.lo * (self.hi / self.lo) ** u)
        if self.kind == "normal":
            a, b = ndtr((self.lo - self.mean) / self.sd), ndtr((self.hi - self.mean) / self.sd)
            return float(min(max(self.mean + self.sd * ndtri(a + u * (b - a)), self.lo), self.hi))
        grid, cdf = _brake_table()
        return float(np.interp(u, cdf, grid))

    def log_density(self, x: float) -> float:
        """Log prior density at ``x`` (``-inf`` outside the bounds)."""
        if not self.lo <= x <= self.hi:
            return -math.inf
        if self.kind == "uniform":
            return -math.log(self.hi - self.lo)
        if self.kind == "loguniform":
            return -math.log(x * math.log(self.hi / self.lo))
        if self.kind == "normal":
            mass = ndtr((self.hi - self.mean) / self.sd) - ndtr((self.lo - self.mean) / self.sd)
            return -0.5 * ((x - self.mean) / self.sd) ** 2 - math.log(self.sd * math.sqrt(2 * math.pi) * mass)
        return math.log(brake_prior_density(x) / _brake_mass())

    def text(self) -> str:
        """One phrase, e.g. ``speed_kmh.A uniform 0.5..200``."""
        if self.kind == "uniform":
            return f"{self.name} uniform {self.lo:g}..{self.hi:g}"
        if self.kind == "loguniform":
            return f"{self.name} log-uniform {self.lo:g}..{self.hi:g}"
        if self.kind == "normal":
            around = f"mean {self.mean:g} " if self.mean else ""
            return f"{self.name} normal {around}sd {self.sd:g} in {self.lo:g}..{self.hi:g}"
        return f"{self.name} brake mixture (locked / rolling / dragging)"

    def as_json(self) -> dict:
        """Plain values for a result file."""
        return {"name": self.name, "kind": self.kind, "lo": self.lo, "hi": self.hi,
                "sd": self.sd if math.isfinite(self.sd) else None, "mean": self.mean, "text": self.text()}


@lru_cache(maxsize=1)
def _brake_table() -> tuple[np.ndarray, np.ndarray]:
    # the mixture's peaks are narrow: a fine grid and the trapezoid rule are exact enough for a
    # quantile function (the sampler needs monotone, not analytic)
    grid = np.linspace(0.0, 1.0, BRAKE_GRID)
    dens = np.array([brake_prior_density(float(b)) for b in grid])
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(grid))])
    return grid, cdf / cdf[-1]


@lru_cache(maxsize=1)
def _brake_mass() -> float:
    grid = np.linspace(0.0, 1.0, BRAKE_GRID)
    dens = np.array([brake_prior_density(float(b)) for b in grid])
    return float(np.trapezoid(dens, grid))


def prior_specs(names: tuple[str, ...], bounds, prior_sd) -> tuple[PriorSpec, ...]:
    """Each unknown's prior from a search problem's names, bounds and prior sds."""
    out = []
    for n, (lo, hi), sd in zip(names, bounds, prior_sd):
        kind = n.split(".", 1)[0]
        if kind == "brake":
            out.append(PriorSpec(n, "brake", 0.0, 1.0))
        elif kind in NORMAL_KINDS and math.isfinite(sd):
            out.append(PriorSpec(n, "normal", float(lo), float(hi), float(sd)))
        else:
            out.append(PriorSpec(n, "uniform", float(lo), float(hi)))
    return tuple(out)


class PriorTransform:
    """The unit cube -> the unknowns (a picklable callable for a nested sampler)."""

    def __init__(self, specs: tuple[PriorSpec, ...]):
        self.specs = specs

    def __call__(self, u: np.ndarray) -> np.ndarray:
        return np.array([s.transform(float(ui)) for s, ui in zip(self.specs, u)])


def log_prior(specs: tuple[PriorSpec, ...], x: np.ndarray) -> float:
    """The joint log prior density (the unknowns are independent a priori)."""
    total = 0.0
    for s, xi in zip(specs, x):
        total += s.log_density(float(xi))
        if total == -math.inf:
            return total
    return total


def input_spec(d) -> PriorSpec:
    """The prior of an assumed input from its distribution (:class:`sim.inputs.Distribution`)."""
    if d.kind == "uniform":
        return PriorSpec(f"input.{d.name}", "uniform", float(d.a), float(d.b))
    return PriorSpec(f"input.{d.name}", "normal", float(d.lo), float(d.hi), float(d.b), float(d.a))
