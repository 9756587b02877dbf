"""Colours and sizes shared by the animation and the plate.

Fills are drawn without anti-aliasing, so a car's body pixels carry exactly its colour from
:data:`CAR_COLOURS`; nothing else in a picture uses those exact values (text and paths use
darker or lighter shades), which keeps the pictures checkable pixel by pixel.
"""

from __future__ import annotations

Colour = tuple[int, int, int]

CAR_COLOURS: tuple[Colour, Colour] = ((31, 97, 230), (222, 45, 38))
"""Body fill of car 0 (a clear blue) and car 1 (a clear red)."""

CAR_EDGE_COLOURS: tuple[Colour, Colour] = ((12, 42, 128), (128, 18, 14))
"""Darker shades: body edges, labels, measured rest outlines."""

PATH_COLOURS: tuple[Colour, Colour] = ((125, 160, 240), (240, 140, 130))
"""Lighter shades: CG paths."""

THIN_COLOURS: tuple[Colour, Colour] = ((150, 178, 238), (238, 162, 154))
"""Light shades: the plate's outlines every 100 ms after the impact, which the bold impact and
rest poses and the evidence must stand out from."""

TINT_COLOURS: tuple[Colour, Colour] = ((206, 220, 250), (250, 212, 208))
"""Very light shades: the fill of bold poses on the plate."""

MEASURED_COLOURS: tuple[Colour, Colour] = CAR_EDGE_COLOURS
"""Dashes of the measured rest outlines."""

BACKGROUND: Colour = (247, 247, 243)
GRID_COLOUR: Colour = (228, 228, 222)
AXIS_COLOUR: Colour = (200, 200, 192)
TEXT_COLOUR: Colour = (25, 25, 25)
TYRE_MARK_COLOUR: Colour = (72, 72, 72)
"""Dark grey: marks of sliding tyres."""
LOCKED_WHEEL_COLOUR: Colour = (20, 20, 20)
"""Fill of a locked wheel; a rolling wheel is white with an edge of this colour."""
ROLLING_WHEEL_COLOUR: Colour = (255, 255, 255)
IMPACT_COLOUR: Colour = (255, 204, 0)
"""Yellow fill of the impact-centre stars."""
IMPACT_EDGE_COLOUR: Colour = (110, 80, 0)

TYRE_LENGTH_M = 0.62
"""Drawn tyre footprint length, m (typical 15-inch wheel)."""
TYRE_WIDTH_M = 0.20
"""Drawn tyre width, m; also the width of a tyre mark."""

DASH_PX = 10
GAP_PX = 6
