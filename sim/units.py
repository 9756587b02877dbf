"""Units and angle conventions, in one place.

Ground frame: X, Y in metres, heading counter-clockwise from +X. Body frame: x forward, y to the
left. Files and reports use degrees and km/h; everything inside the simulator is SI with radians.
"""

from __future__ import annotations

import math

G = 9.80665
"""Standard gravity, m/s^2."""

KMH_PER_MS = 3.6


def kmh_to_ms(speed_kmh: float) -> float:
    """Convert km/h to m/s."""
    return speed_kmh / KMH_PER_MS


def ms_to_kmh(speed_ms: float) -> float:
    """Convert m/s to km/h."""
    return speed_ms * KMH_PER_MS


def wrap_pi(angle_rad: float) -> float:
    """Wrap an angle into (-pi, pi]."""
    a = math.fmod(angle_rad + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def wrap_180(angle_deg: float) -> float:
    """Wrap an angle in degrees into (-180, 180]."""
    return math.degrees(wrap_pi(math.radians(angle_deg)))


def heading_error_deg(simulated_deg: float, measured_deg: float, unwrapped: bool = False) -> float:
    """Signed heading error, simulated minus measured.

    A rest pose shows the heading modulo 360 degrees, so by default the error is wrapped into
    (-180, 180]; with ``unwrapped`` the turn count is part of the evidence and is compared too.
    """
    d = simulated_deg - measured_deg
    return d if unwrapped else wrap_180(d)
