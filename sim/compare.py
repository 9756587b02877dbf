"""Simulated rest poses against the measured ones, inside or outside the tolerance."""

from __future__ import annotations

from dataclasses import dataclass

from .scenario import Scenario
from .trajectory import Trajectory
from .units import heading_error_deg
from .vehicle import Pose


@dataclass(frozen=True)
class RestError:
    """Simulated minus measured rest pose of one car, and whether each part is inside tolerance."""

    x: float
    y: float
    heading_deg: float
    inside: tuple[bool, bool, bool]

    @property
    def all_inside(self) -> bool:
        """True when x, y and heading are all inside the tolerance."""
        return all(self.inside)


def rest_error(sim: Pose, measured: Pose, scenario: Scenario) -> RestError:
    """Error of a simulated rest pose against a measured one under the scenario's tolerance."""
    tol = scenario.tolerance
    dx, dy = sim.x - measured.x, sim.y - measured.y
    dh = heading_error_deg(sim.heading_deg, measured.heading_deg, tol.heading_unwrapped)
    return RestError(dx, dy, dh, (abs(dx) <= tol.x, abs(dy) <= tol.y, abs(dh) <= tol.heading_deg))


def rest_errors(traj: Trajectory, scenario: Scenario) -> dict[str, RestError | None]:
    """Per car id the rest error, or ``None`` where the scenario has no measured rest pose."""
    out = {}
    for c, v in enumerate(scenario.vehicles):
        out[v.id] = None if v.rest is None else rest_error(traj.rest_pose(c), v.rest, scenario)
    return out
