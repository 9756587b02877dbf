"""Priors of the collision's own unknowns: how far the search may move what the scene's evidence
fixes only roughly (how the cars stood at the first impact, the direction they travelled).

Each is a normal distribution centred on the scenario's value; the search adds its squared
distance in standard deviations to the misfit (a MAP point), so a large move must buy a much
better fit. Format v1.2 lets a scenario override them in ``[priors]``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Priors:
    """Standard deviations of the collision's unknowns around the scenario's values."""

    travel_sd_deg: float = 3.0
    """Direction of travel off the car's heading at the impact, deg."""
    pose_sd_m: float = 0.1
    """Impact pose position (x and y), m."""
    pose_heading_sd_deg: float = 2.0
    """Impact pose heading, deg."""
    source: str = "default"
    """"default", or the scenario file's ``[priors]``."""

    def as_json(self) -> dict:
        """Plain values for a result file."""
        return asdict(self)

    def text(self) -> str:
        """One line for the terminal."""
        return (f"priors ({self.source}): direction of travel off the heading sd {self.travel_sd_deg:g} deg; "
                f"impact poses sd {self.pose_sd_m:g} m, {self.pose_heading_sd_deg:g} deg")


PRIOR_KEYS = {"travel_sd_deg": (0.01, 45.0), "pose_sd_m": (0.001, 2.0), "pose_heading_sd_deg": (0.01, 45.0)}
"""The ``[priors]`` keys and their accepted ranges."""
