"""A fixed 256-colour palette for GIF frames and a fast RGB -> palette-index mapping.

The renderer draws with a handful of known colours, plus the anti-aliased edges of text. A
palette built from those colours (and blends of the text colours into the background) shows the
frames faithfully, is the same for every frame (so the GIF needs one global colour table and
frame-to-frame differences are cheap), and maps a frame with one table look-up per pixel instead
of a per-frame median-cut quantisation, which is what makes GIF encoding fast.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import style

BITS = 5
"""Bits per channel of the look-up table; 32 768 bins, each mapped to its nearest colour."""


def _exact_colours() -> list[style.Colour]:
    """Every colour the renderer draws without blending."""
    cols: list[style.Colour] = [
        style.BACKGROUND, style.GRID_COLOUR, style.AXIS_COLOUR, style.TEXT_COLOUR,
        style.TYRE_MARK_COLOUR, style.LOCKED_WHEEL_COLOUR, style.ROLLING_WHEEL_COLOUR,
        style.IMPACT_COLOUR, style.IMPACT_EDGE_COLOUR, (255, 255, 255), (0, 0, 0),
    ]
    for group in (style.CAR_COLOURS, style.CAR_EDGE_COLOURS, style.PATH_COLOURS,
                  style.TINT_COLOURS, style.MEASURED_COLOURS):
        cols.extend(group)
    seen: dict[style.Colour, None] = {}
    for c in cols:
        seen.setdefault(tuple(int(v) for v in c), None)  # type: ignore[arg-type]
    return list(seen)


def _blend(a: style.Colour, b: style.Colour, f: float) -> style.Colour:
    return tuple(int(round(x + f * (y - x))) for x, y in zip(a, b))  # type: ignore[return-value]


@dataclass(frozen=True, eq=False)
class Palette:
    """Up to 256 RGB colours and the table that maps any RGB pixel to one of them."""

    colours: np.ndarray
    """(256, 3) uint8; unused entries are black."""
    lut: np.ndarray
    """(2**(3*BITS),) uint8: palette index of each RGB bin."""

    def indices(self, frame: np.ndarray) -> np.ndarray:
        """Palette indices (H, W) uint8 of an (H, W, 3) uint8 RGB frame."""
        shift = 8 - BITS
        r = (frame[..., 0] >> shift).astype(np.uint16)
        g = (frame[..., 1] >> shift).astype(np.uint16)
        b = (frame[..., 2] >> shift).astype(np.uint16)
        code = (r << (2 * BITS)) | (g << BITS) | b
        return self.lut[code]

    def tobytes(self) -> bytes:
        """The palette as 768 bytes r, g, b, ... (the form a GIF colour table takes)."""
        return self.colours.astype(np.uint8).tobytes()


@lru_cache(maxsize=1)
def frame_palette() -> Palette:
    """The palette for frames drawn with :mod:`render.style` colours (built once, cached)."""
    exact = _exact_colours()
    cols = list(exact)
    # Anti-aliased text fades from its colour into the background.
    for fg in (style.TEXT_COLOUR, *style.CAR_EDGE_COLOURS, style.IMPACT_EDGE_COLOUR):
        for k in range(1, 12):
            cols.append(_blend(fg, style.BACKGROUND, k / 12))
    cols.extend((v, v, v) for v in range(0, 256, 8))
    # A coarse cube catches anything else (a blend over a car, a star, a tyre mark).
    levels = (0, 64, 128, 192, 255)
    cols.extend((r, g, b) for r in levels for g in levels for b in levels)
    uniq = list(dict.fromkeys(cols))[:256]
    pal = np.zeros((256, 3), np.uint8)
    pal[:len(uniq)] = np.asarray(uniq, np.uint8)
    n = len(uniq)

    half = 1 << (7 - BITS)  # centre of a bin
    ax = (np.arange(1 << BITS, dtype=np.int32) << (8 - BITS)) + half
    centres = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), axis=-1).reshape(-1, 3)
    # Squared distances as |c|^2 - 2 c.p + |p|^2: one matrix product instead of a 3-D array.
    c = centres.astype(np.float32)
    p = pal[:n].astype(np.float32)
    d = (c * c).sum(axis=1)[:, None] - 2.0 * (c @ p.T) + (p * p).sum(axis=1)[None, :]
    lut = d.argmin(axis=1).astype(np.uint8)
    # The colours drawn without blending must come back exactly: give each its own bin.
    shift = 8 - BITS
    for i, c in enumerate(exact):
        lut[((c[0] >> shift) << (2 * BITS)) | ((c[1] >> shift) << BITS) | (c[2] >> shift)] = i
    return Palette(colours=pal, lut=lut)
