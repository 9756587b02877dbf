"""Drawing primitives on pygame surfaces: fonts, dashes, stars, scale bar, north arrow.

Nothing here knows about trajectories; coordinates are pixels unless a :class:`~render.view.View`
is passed.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from functools import lru_cache

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import numpy as np  # noqa: E402
import pygame  # noqa: E402

from .style import (  # noqa: E402
    DASH_PX, GAP_PX, IMPACT_COLOUR, IMPACT_EDGE_COLOUR, LOCKED_WHEEL_COLOUR, ROLLING_WHEEL_COLOUR,
    TEXT_COLOUR, TYRE_LENGTH_M, TYRE_WIDTH_M, Colour,
)
from .view import View  # noqa: E402

Point = tuple[float, float]


@lru_cache(maxsize=None)
def font(size_px: int, bold: bool = False) -> pygame.font.Font:
    """pygame's bundled font at ``size_px``; cached, because building a font is slow."""
    if not pygame.font.get_init():
        pygame.font.init()
    f = pygame.font.Font(None, size_px)
    f.set_bold(bold)
    return f


def text(surface: pygame.Surface, s: str, pos: Point, size_px: int = 20,
         colour: Colour = TEXT_COLOUR, anchor: str = "topleft", bold: bool = False,
         background: Colour | None = None, antialias: bool = True) -> pygame.Rect:
    """Draw ``s`` with its ``anchor`` (a pygame.Rect attribute name) at ``pos``; return its box.

    ``background`` fills a slightly padded box behind the text, so that it reads over lines.
    ``antialias=False`` keeps to the text colour exactly (over a car's colour, blended edge
    pixels would be taken for the car's own by a fixed palette).
    """
    img = font(size_px, bold).render(s, antialias, colour)
    rect = img.get_rect(**{anchor: (round(pos[0]), round(pos[1]))})
    if background is not None:
        pygame.draw.rect(surface, background, rect.inflate(4, 2))
    surface.blit(img, rect)
    return rect


def dashed_polyline(surface: pygame.Surface, colour: Colour, points: np.ndarray, *,
                    closed: bool = True, width: int = 2, dash_px: float = DASH_PX,
                    gap_px: float = GAP_PX) -> None:
    """A dashed line through ``points`` (k, 2) px; the dash pattern runs on across corners."""
    for a, b in dash_segments(points, closed=closed, dash_px=dash_px, gap_px=gap_px):
        pygame.draw.line(surface, colour, a, b, width)


def dash_segments(points: np.ndarray, *, closed: bool = True, dash_px: float = DASH_PX,
                  gap_px: float = GAP_PX) -> list[tuple[Point, Point]]:
    """The dashes of a dashed line through ``points`` (k, 2) px, as (start, end) pairs."""
    pts = np.asarray(points, float)
    if closed:
        pts = np.vstack([pts, pts[:1]])
    period = dash_px + gap_px
    out: list[tuple[Point, Point]] = []
    phase = 0.0  # distance already travelled along the pattern
    for p, q in zip(pts[:-1], pts[1:]):
        d = q - p
        length = float(math.hypot(d[0], d[1]))
        if length == 0.0:
            continue
        u = d / length
        s = 0.0
        while s < length:
            in_period = phase % period
            if in_period < dash_px:
                step = min(dash_px - in_period, length - s)
                a, b = p + u * s, p + u * (s + step)
                out.append(((float(a[0]), float(a[1])), (float(b[0]), float(b[1]))))
            else:
                step = min(period - in_period, length - s)
            s += step
            phase += step
    return out


def thick_polyline(surface: pygame.Surface, colour: Colour, points: Sequence[Point] | np.ndarray,
                   width_px: int) -> None:
    """An open polyline ``width_px`` wide, each segment a true rectangle.

    pygame's own wide lines thicken along a pixel axis, so their width shrinks with the angle
    and a curve drawn from short segments comes out stepped; tyre marks are such curves.
    """
    pts = np.asarray(points, float).reshape(-1, 2)
    if len(pts) < 2:
        return
    if width_px <= 2:
        pygame.draw.lines(surface, colour, False, pts.tolist(), max(1, width_px))
        return
    d = np.diff(pts, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    keep = length > 1e-9
    if not np.any(keep):
        return
    a, b, d, length = pts[:-1][keep], pts[1:][keep], d[keep], length[keep]
    nrm = np.column_stack((-d[:, 1], d[:, 0])) / length[:, None] * (width_px / 2.0)
    quads = np.stack((a + nrm, b + nrm, b - nrm, a - nrm), axis=1).tolist()
    for q in quads:
        pygame.draw.polygon(surface, colour, q)


def star(surface: pygame.Surface, centre: Point, radius_px: float = 9.0,
         fill: Colour = IMPACT_COLOUR, edge: Colour = IMPACT_EDGE_COLOUR) -> None:
    """A five-pointed star centred at ``centre``: the mark of an impact centre."""
    cx, cy = centre
    pts = []
    for k in range(10):
        r = radius_px if k % 2 == 0 else 0.42 * radius_px
        a = -math.pi / 2 + k * math.pi / 5
        pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    pygame.draw.polygon(surface, fill, pts)
    pygame.draw.polygon(surface, edge, pts, 1)


def nice_length(target: float) -> float:
    """The round number (1, 2 or 5 times a power of ten) nearest below ``target``."""
    if target <= 0 or not math.isfinite(target):
        return 1.0
    k = math.floor(math.log10(target))
    for m in (5.0, 2.0, 1.0):
        if m * 10**k <= target:
            return m * 10**k
    return 10.0**k


def scale_bar(surface: pygame.Surface, view: View, bottom_left: Point,
              target_px: float = 120.0) -> None:
    """A scale bar of a round number of metres, about ``target_px`` long."""
    metres = nice_length(target_px / view.scale_px_per_m)
    length = metres * view.scale_px_per_m
    x, y = bottom_left
    half = metres / 2
    # Alternate black and white halves, as on a survey plan, so the bar reads at any background.
    pygame.draw.rect(surface, TEXT_COLOUR, pygame.Rect(round(x), round(y - 6), round(length / 2), 6))
    pygame.draw.rect(surface, (255, 255, 255), pygame.Rect(round(x + length / 2), round(y - 6),
                                                          round(length / 2), 6))
    pygame.draw.rect(surface, TEXT_COLOUR, pygame.Rect(round(x), round(y - 6), round(length), 6), 1)
    label = f"{metres:g} m" if metres >= 1 else f"{metres * 100:g} cm"
    text(surface, "0", (x, y - 8), 16, anchor="midbottom")
    text(surface, f"{half:g}" if metres >= 1 else f"{half * 100:g}", (x + length / 2, y - 8), 16,
         anchor="midbottom")
    text(surface, label, (x + length, y - 8), 16, anchor="midbottom")


def north_arrow(surface: pygame.Surface, centre: Point, length_px: float = 34.0) -> None:
    """An arrow pointing up the screen (+Y, north) with an N above it."""
    cx, cy = centre
    top, bottom = cy - length_px / 2, cy + length_px / 2
    pygame.draw.polygon(surface, TEXT_COLOUR, [(cx, top), (cx + 7, top + 14), (cx, top + 10)])
    pygame.draw.polygon(surface, TEXT_COLOUR, [(cx, top), (cx - 7, top + 14), (cx, top + 10)], 1)
    pygame.draw.line(surface, TEXT_COLOUR, (cx, top + 10), (cx, bottom), 2)
    text(surface, "N", (cx, top - 2), 18, anchor="midbottom", bold=True)


def grid(surface: pygame.Surface, view: View, step_m: float, colour: Colour,
         axis_colour: Colour | None = None) -> None:
    """Lines every ``step_m`` metres of the ground frame; the X and Y axes in ``axis_colour``."""
    w, h = view.size
    x0, y1 = view.to_world(0, 0)
    x1, y0 = view.to_world(w, h)
    for i in range(math.ceil(x0 / step_m), math.floor(x1 / step_m) + 1):
        px = round(view.to_px(i * step_m, 0.0)[0])
        c = axis_colour if (i == 0 and axis_colour) else colour
        pygame.draw.line(surface, c, (px, 0), (px, h))
    for j in range(math.ceil(y0 / step_m), math.floor(y1 / step_m) + 1):
        py = round(view.to_px(0.0, j * step_m)[1])
        c = axis_colour if (j == 0 and axis_colour) else colour
        pygame.draw.line(surface, c, (0, py), (w, py))


def tyre_rectangles(wheel_positions: np.ndarray) -> np.ndarray:
    """Body-frame footprints of the four tyres, shape (4, 4, 2) (wheel, corner, xy)."""
    hl, hw = TYRE_LENGTH_M / 2, TYRE_WIDTH_M / 2
    box = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    return np.asarray(wheel_positions, float)[:, None, :] + box[None, :, :]


def wheels(surface: pygame.Surface, tyres_px: np.ndarray, locked: Sequence[bool]) -> None:
    """Tyre footprints (4, 4, 2) px: locked ones filled black, rolling ones white with an edge."""
    for poly, is_locked in zip(tyres_px, locked):
        pts = poly.tolist()
        if is_locked:
            pygame.draw.polygon(surface, LOCKED_WHEEL_COLOUR, pts)
        else:
            pygame.draw.polygon(surface, ROLLING_WHEEL_COLOUR, pts)
            pygame.draw.polygon(surface, LOCKED_WHEEL_COLOUR, pts, 1)


def _inside_convex(poly: np.ndarray, p: np.ndarray, eps: float) -> bool:
    d = np.roll(poly, -1, axis=0) - poly
    r = p[None, :] - poly
    cross = d[:, 0] * r[:, 1] - d[:, 1] * r[:, 0]
    return bool(np.all(cross > eps) or np.all(cross < -eps))


def boundary_edges(pieces: Sequence[np.ndarray], probe_m: float = 1e-4,
                   tol_m: float = 1e-6) -> np.ndarray:
    """The edges of the union of convex ``pieces`` (body frame), shape (m, 2, 2).

    A stretch of edge with the inside of some piece on both of its sides is a seam between
    pieces and is left out, so that a car cut into pieces is drawn with one outline. Edges are
    first cut where a corner of another piece touches them: a piece may share only part of an
    edge (a T-junction, as where a dent meets the undamaged body).
    """
    polys = [np.asarray(p, float) for p in pieces if len(p) >= 3]
    corners = np.vstack(polys) if polys else np.zeros((0, 2))
    edges = []
    for poly in polys:
        for a, b in zip(poly, np.roll(poly, -1, axis=0)):
            d = b - a
            n = math.hypot(d[0], d[1])
            if n == 0.0:
                continue
            u = d / n
            normal = np.array([-u[1], u[0]])
            rel = corners - a
            along = rel @ u
            off = np.abs(rel @ normal)
            cuts = along[(off < tol_m) & (along > tol_m) & (along < n - tol_m)] / n
            ts = np.unique(np.concatenate(([0.0, 1.0], cuts)))
            for t0, t1 in zip(ts[:-1], ts[1:]):
                if (t1 - t0) * n < tol_m:
                    continue
                mid = a + d * (0.5 * (t0 + t1))
                both = [any(_inside_convex(q, mid + sgn * probe_m * normal, 1e-12) for q in polys)
                        for sgn in (1.0, -1.0)]
                if not all(both):
                    edges.append((a + d * t0, a + d * t1))
    return np.asarray(edges, float).reshape(-1, 2, 2)
