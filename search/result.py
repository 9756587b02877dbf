"""The one result type of every reconstruction method."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sim.scenario import Scenario
from sim.trajectory import Trajectory
from sim.world import Motion

from .evidence import Fit


@dataclass(frozen=True)
class WheelTrial:
    """How well one combination of lock states fitted (smaller objective is better)."""

    wheels: tuple[tuple[bool, ...], tuple[bool, ...]]
    objective: float
    inside: bool
    stage: str
    """"screen" (speeds only, restitution at midpoints) or "full" (every unknown fitted)."""
    speeds_kmh: tuple[float, float] = (math.nan, math.nan)
    """The best speeds found with these lock states."""


@dataclass(frozen=True, eq=False)
class Reconstruction:
    """Everything a caller needs from a reconstruction, whichever method made it."""

    scenario: Scenario
    method: str
    motions: dict[str, Motion]
    """Reconstructed pre-impact motion per car: speed, direction of travel, yaw rate."""
    restitution: tuple[float, float]
    second_restitution: tuple[float, float]
    wheels: tuple[tuple[bool, ...], tuple[bool, ...]]
    wheels_inferred: tuple[bool, bool]
    trajectory: Trajectory
    """The forward simulation of the reconstructed motion (what the rest errors come from)."""
    fit: Fit
    converged: bool
    """True when every rest coordinate of the forward check lies inside the tolerance."""
    evaluations: int
    wall_time_s: float
    speed_intervals_kmh: dict[str, tuple[float, float] | None]
    """Per car, the speeds over which the fit stays inside the tolerance when only that speed
    moves; ``None`` when the optimum is outside it; absent when the method does not compute it."""
    wheel_trials: tuple[WheelTrial, ...] = ()
    unknowns: tuple[str, ...] = ()
    assumptions: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    stages: dict = field(default_factory=dict)
    """Method-specific intermediate results (the staged method's steps)."""

    @property
    def speeds_kmh(self) -> dict[str, float]:
        """Reconstructed pre-impact speed per car, km/h."""
        return {k: m.speed_kmh for k, m in self.motions.items()}
