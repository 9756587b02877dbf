"""The trajectory plate: one PNG showing the whole motion, in the manner of a paper figure.

Both cars are drawn every ``every_ms`` from the first impact to rest as thin outlines in a light
shade of their colour; the impact and rest poses bold, lightly filled and labelled ("A impact", "A rest"); the
measured rest poses dashed ("A measured"); tyre marks, CG paths, the impact centres, a scale bar,
a north arrow, a legend and a title with the scenario name and the impact speeds.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pygame

from sim.trajectory import TH, X, Y, Trajectory
from sim.units import ms_to_kmh
from sim.vehicle import Pose

from . import RenderError, draw
from .output import atomic_output
from .style import (
    AXIS_COLOUR, CAR_COLOURS, CAR_EDGE_COLOURS, GRID_COLOUR, MEASURED_COLOURS, PATH_COLOURS,
    TEXT_COLOUR, THIN_COLOURS, TINT_COLOURS, TYRE_MARK_COLOUR, TYRE_WIDTH_M,
)
from .view import View, body_to_world, body_to_world_many

PAPER: tuple[int, int, int] = (255, 255, 255)
"""Plate background: white, as printed."""

HEADER_PX = 64
MARGIN_PX = 48


def plate_title(title: str, ids: Sequence[str], speeds_kmh: Mapping[str, float] | None) -> str:
    """``"<title> — A 40.7 km/h, B 40.4 km/h"``; either part may be missing."""
    parts = [f"{vid} {speeds_kmh[vid]:.1f} km/h" for vid in ids
             if speeds_kmh and speeds_kmh.get(vid) is not None]
    speeds = ", ".join(parts)
    if title and speeds:
        return f"{title} \u2014 {speeds}"
    return title or speeds


def impact_speeds_kmh(traj: Trajectory) -> dict[str, float]:
    """Each car's CG speed just before the first impact, km/h (empty without an impact)."""
    first = traj.impact(1) or (traj.impacts[0] if traj.impacts else None)
    if first is None:
        return {}
    return {vid: ms_to_kmh(math.hypot(v[0], v[1])) for vid, v in first.pre.items()}


class _Labels:
    """Places text boxes greedily where they overlap nothing placed so far, and where they can,
    none of the tyre marks either."""

    def __init__(self, surface: pygame.Surface, blocked: list[pygame.Rect], marks: Sequence[pygame.Rect] = ()):
        self.surface = surface
        self.taken = list(blocked)
        self.marks = list(marks)
        self.bounds = surface.get_rect().inflate(-8, -8)

    def place(self, s: str, box: pygame.Rect, colour: tuple[int, int, int], avoid: Sequence[pygame.Rect] = ()) -> None:
        """Write ``s`` next to ``box`` (above, below, right or left, whichever is free of what is
        placed, of ``avoid`` and of the tyre marks; free of the first two if none is free of all)."""
        img = draw.font(20, True).render(s, True, colour)
        r = img.get_rect()
        gap = 4
        candidates = [
            r.move(box.centerx - r.w // 2, box.top - gap - r.h),
            r.move(box.centerx - r.w // 2, box.bottom + gap),
            r.move(box.right + gap, box.centery - r.h // 2),
            r.move(box.left - gap - r.w, box.centery - r.h // 2),
            r.move(box.right + gap, box.top - gap - r.h),
            r.move(box.left - gap - r.w, box.bottom + gap),
        ]
        blocked = self.taken + list(avoid)
        inside = [c for c in candidates if self.bounds.contains(c)]
        free = [c for c in inside if c.collidelist(blocked) < 0]
        # the paper behind a label would wipe out the marks under it, but a label on the other car
        # misleads more than one over a stretch of mark
        clear = [c for c in free if c.collidelist(self.marks) < 0]
        chosen = (clear or free or inside or candidates)[0]
        pygame.draw.rect(self.surface, PAPER, chosen.inflate(4, 0))
        self.surface.blit(img, chosen)
        self.taken.append(chosen)


def _outline_px(view: View, edges: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Boundary edges (m, 2, 2) of a car at state ``s``, in pixels."""
    pts = body_to_world(edges.reshape(-1, 2), float(s[X]), float(s[Y]), float(s[TH]))
    return view.to_px_array(pts).reshape(-1, 2, 2)


def _draw_edges(surf: pygame.Surface, edges_px: np.ndarray, colour, width: int) -> None:
    for a, b in edges_px.tolist():
        pygame.draw.line(surf, colour, a, b, width)


LEGEND_W, LEGEND_ROW_H = 230, 22


def legend_rows(every_ms: float, marks: bool = False, measured: bool = False) -> list[tuple[str, str]]:
    """The legend's entries, ``(kind, label)``; the evidence only where it is drawn."""
    rows = [("thin", f"every {every_ms:g} ms"), ("bold", "impact and rest"),
            ("dash", "measured rest"), ("mark", "tyre marks"), ("star", "impact centre"),
            ("locked", "locked wheel"), ("rolling", "rolling wheel")]
    if marks:
        rows.append(("dot", "second-impact mark"))
    if measured:
        rows.append(("cross", "measured 2nd impact"))
    return rows


def legend_rect(surf_size: tuple[int, int], n_rows: int, cars: list[pygame.Rect]) -> pygame.Rect:
    """Where the legend goes: the first corner (bottom right, bottom left, top right, top left)
    where it covers no car; the emptiest one otherwise."""
    w, h = surf_size
    lw, lh = LEGEND_W, LEGEND_ROW_H * n_rows + 8
    corners = [pygame.Rect(w - 14 - lw, h - 12 - lh, lw, lh), pygame.Rect(14, h - 40 - lh, lw, lh),
               pygame.Rect(w - 14 - lw, HEADER_PX + 30, lw, lh), pygame.Rect(14, HEADER_PX, lw, lh)]

    def covered(r):
        return sum(x.w * x.h for x in (r.clip(c) for c in cars))
    return min(corners, key=covered)  # the first free one, if any is


def _legend(surf: pygame.Surface, rows: list[tuple[str, str]], rect: pygame.Rect) -> None:
    line_h = LEGEND_ROW_H
    pygame.draw.rect(surf, PAPER, rect)
    x0 = rect.left + 6
    y = rect.top + 4
    for kind, label in rows:
        cy = y + line_h // 2
        a, b = (x0, cy), (x0 + 36, cy)
        if kind == "thin":
            pygame.draw.line(surf, THIN_COLOURS[0], a, b, 1)
        elif kind == "bold":
            pygame.draw.line(surf, CAR_COLOURS[0], a, b, 3)
        elif kind == "dash":
            draw.dashed_polyline(surf, MEASURED_COLOURS[0], np.array([a, b]), closed=False,
                                 dash_px=8, gap_px=5)
        elif kind == "mark":
            pygame.draw.line(surf, TYRE_MARK_COLOUR, a, b, 4)
        elif kind in ("locked", "rolling"):
            tyre = np.array([[x0 + 10, cy - 5], [x0 + 26, cy - 5], [x0 + 26, cy + 5], [x0 + 10, cy + 5]], float)
            draw.wheels(surf, tyre[None], [kind == "locked"])
        elif kind == "dot":
            pygame.draw.circle(surf, CAR_EDGE_COLOURS[0], (x0 + 18, cy), 5)
        elif kind == "cross":
            _cross(surf, (x0 + 18, cy), 7)
        else:
            draw.star(surf, (x0 + 18, cy), 8)
        draw.text(surf, label, (x0 + 46, cy), 18, TEXT_COLOUR, "midleft")
        y += line_h


def _cross(surf: pygame.Surface, p, r: int) -> None:
    x, y = int(p[0]), int(p[1])
    pygame.draw.line(surf, TEXT_COLOUR, (x - r, y - r), (x + r, y + r), 3)
    pygame.draw.line(surf, TEXT_COLOUR, (x - r, y + r), (x + r, y - r), 3)


def render_plate(traj: Trajectory, *, every_ms: float = 100, size: tuple[int, int] = (1200, 900),
                 measured_rest: Mapping[str, Pose | None] | None = None, title: str = "",
                 speeds_kmh: Mapping[str, float] | None = None,
                 marks: Mapping[str, tuple[float, float] | None] | None = None,
                 measured_second_impact: tuple[float, float] | None = None) -> pygame.Surface:
    """The plate as a pygame surface (see :func:`write_plate` for the arguments)."""
    if isinstance(every_ms, bool) or not isinstance(every_ms, (int, float)) \
            or not math.isfinite(every_ms) or every_ms <= 0:
        raise RenderError(f"every_ms must be a positive number, got {every_ms!r}")
    measured = dict(measured_rest or {})
    try:
        view = View.fit(traj, size, margin_px=MARGIN_PX, extra_poses=measured, header_px=HEADER_PX)
    except ValueError as e:
        raise RenderError(str(e)) from None
    w, h = view.size
    surf = pygame.Surface((w, h))
    surf.fill(PAPER)
    draw.grid(surf, view, draw.nice_length(80.0 / view.scale_px_per_m), GRID_COLOUR, AXIS_COLOUR)

    st = np.asarray(traj.states, float)
    bold = [(c, what, st[i, c]) for c in range(2) for what, i in (("impact", 0), ("rest", -1))]
    # Light fills go first so that the marks and thin outlines stay visible through them.
    for c, _, s in bold:
        for piece in traj.outlines[c]:
            poly = view.to_px_array(body_to_world(piece, float(s[X]), float(s[Y]), float(s[TH])))
            pygame.draw.polygon(surf, TINT_COLOURS[c], poly.tolist())

    mark_boxes = _tyre_marks(surf, view, traj, st)
    for c in range(2):
        pts = view.to_px_array(st[:, c, [X, Y]]).tolist()
        if len(pts) >= 2:
            pygame.draw.lines(surf, PATH_COLOURS[c], False, pts, 2)

    edges = [draw.boundary_edges(traj.outlines[c]) for c in range(2)]
    step = every_ms / 1000.0
    duration = traj.duration_s
    n_thin = int(math.floor(duration / step + 1e-9))
    for k in range(1, n_thin + 1):
        t = k * step
        if duration - t < 0.25 * step:
            continue  # the rest pose is drawn bold below
        state = traj.state_at(t)
        for c in range(2):
            _draw_edges(surf, _outline_px(view, edges[c], state[c]), THIN_COLOURS[c], 1)

    boxes: list[tuple[int, str, pygame.Rect]] = []
    for c, what, s in bold:
        e_px = _outline_px(view, edges[c], s)
        tyres = draw.tyre_rectangles(traj.wheel_positions[c]).reshape(-1, 2)
        tyres_px = view.to_px_array(body_to_world(tyres, float(s[X]), float(s[Y]), float(s[TH])))
        draw.wheels(surf, tyres_px.reshape(4, 4, 2), traj.wheels_locked[c])
        _draw_edges(surf, e_px, CAR_COLOURS[c], 3)
        flat = e_px.reshape(-1, 2)
        lo, hi = flat.min(axis=0), flat.max(axis=0)
        boxes.append((c, what, pygame.Rect(int(lo[0]), int(lo[1]), int(hi[0] - lo[0]) + 1,
                                           int(hi[1] - lo[1]) + 1)))

    for c, vid in enumerate(traj.ids):
        pose = measured.get(vid)
        if pose is None:
            continue
        o = view.to_px_array(body_to_world(traj.original_outlines[c], pose.x, pose.y, pose.heading_rad))
        draw.dashed_polyline(surf, MEASURED_COLOURS[c], o, width=2)
        lo, hi = o.min(axis=0), o.max(axis=0)
        boxes.append((c, "measured", pygame.Rect(int(lo[0]), int(lo[1]), int(hi[0] - lo[0]) + 1,
                                                 int(hi[1] - lo[1]) + 1)))

    stars: list[pygame.Rect] = []
    for e in traj.impacts:
        p = view.to_px(*e.center)
        draw.star(surf, p, 11)
        r = draw.text(surf, str(e.index), (p[0] + 10, p[1] - 8), 20, TEXT_COLOUR, "bottomleft", True,
                      background=PAPER)
        stars.extend([pygame.Rect(int(p[0]) - 11, int(p[1]) - 11, 22, 22), r])

    evidence = _evidence(surf, view, traj, marks or {}, measured_second_impact)
    stars += evidence

    # Labels avoid each other, the stars and the evidence, and the other car's outlines: a label
    # stands next to its own car; and where they can, the tyre marks, which their paper would hide
    placed_boxes = [b for _, _, b in boxes]
    labels = _Labels(surf, stars, mark_boxes)
    for c, what, box in boxes:
        labels.place(f"{traj.ids[c]} {what}", box, CAR_EDGE_COLOURS[c], avoid=[b for k, _, b in boxes if k != c])

    heading = plate_title(title, traj.ids, speeds_kmh if speeds_kmh is not None
                          else impact_speeds_kmh(traj))
    if heading:
        draw.text(surf, heading, (w / 2, 14), 30, TEXT_COLOUR, "midtop", True)
    draw.scale_bar(surf, view, (20, h - 18), target_px=160)
    draw.north_arrow(surf, (w - 30, 40))
    drawn_marks = traj.impact(2) is not None and any(v is not None for v in (marks or {}).values())
    rows = legend_rows(every_ms, drawn_marks, measured_second_impact is not None)
    _legend(surf, rows, legend_rect((w, h), len(rows), placed_boxes + _thin_boxes(view, traj, edges, step)))
    return surf


def _tyre_marks(surf: pygame.Surface, view: View, traj: Trajectory, st: np.ndarray) -> list[pygame.Rect]:
    """Draw the marks of the sliding tyres; returns pixel boxes that together cover them."""
    sliding = np.asarray(traj.sliding, bool)
    mark_w = max(1, round(TYRE_WIDTH_M * view.scale_px_per_m))
    covered: list[pygame.Rect] = []
    for c in range(2):
        wheels_px = view.to_px_array(body_to_world_many(traj.wheel_positions[c], st[:, c]))
        for wi in range(4):
            # The step into sample i leaves a mark when the tyre slides at i (as in the frames).
            on = sliding[1:, c, wi]
            idx = np.flatnonzero(np.diff(np.concatenate(([0], on.astype(np.int8), [0]))))
            for first, stop in zip(idx[::2], idx[1::2]):
                line = wheels_px[first:stop + 1, wi]
                draw.thick_polyline(surf, TYRE_MARK_COLOUR, line, mark_w)
                covered += _segment_boxes(line, mark_w)
    return covered


def _segment_boxes(line_px: np.ndarray, width_px: int) -> list[pygame.Rect]:
    """Boxes around each step of a polyline drawn ``width_px`` wide: one per step, so that a
    curved or slanting line blocks little more than itself."""
    pad = width_px / 2 + 1
    a, b = line_px[:-1], line_px[1:]
    lo, hi = np.floor(np.minimum(a, b) - pad), np.ceil(np.maximum(a, b) + pad)
    return [pygame.Rect(int(x0), int(y0), int(x1 - x0), int(y1 - y0)) for (x0, y0), (x1, y1) in
            zip(lo.tolist(), hi.tolist())]


def _thin_boxes(view: View, traj: Trajectory, edges, step: float) -> list[pygame.Rect]:
    out = []
    t = 0.0
    while t <= traj.duration_s + 1e-9:
        state = traj.state_at(t)
        for c in range(2):
            flat = _outline_px(view, edges[c], state[c]).reshape(-1, 2)
            lo, hi = flat.min(axis=0), flat.max(axis=0)
            out.append(pygame.Rect(int(lo[0]), int(lo[1]), int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1))
        t += max(step, traj.duration_s / 200.0)
    return out


def _evidence(surf: pygame.Surface, view: View, traj: Trajectory, marks, measured) -> list[pygame.Rect]:
    """The second-impact marks on each body where the simulation has the second impact, the
    measured second-impact centre, and the distance between it and the simulated one."""
    taken = []
    k = traj.impact(2)
    if k is not None:
        state = traj.state_at(k.time_s)
        for c, vid in enumerate(traj.ids):
            m = marks.get(vid)
            if m is None:
                continue
            wpt = body_to_world(np.array([m]), float(state[c, X]), float(state[c, Y]), float(state[c, TH]))[0]
            p = view.to_px(*wpt)
            pygame.draw.circle(surf, CAR_EDGE_COLOURS[c], (int(p[0]), int(p[1])), 6)
            taken.append(draw.text(surf, f"{vid} mark", (p[0] + 8, p[1] + 4), 16, CAR_EDGE_COLOURS[c], "topleft",
                                   True, background=PAPER))
            taken.append(pygame.Rect(int(p[0]) - 6, int(p[1]) - 6, 12, 12))
    if measured is not None:
        p = view.to_px(*measured)
        _cross(surf, p, 8)
        taken.append(pygame.Rect(int(p[0]) - 8, int(p[1]) - 8, 16, 16))
        label = "measured 2nd impact"
        if k is not None:
            q = view.to_px(*k.center)
            draw.dashed_polyline(surf, TEXT_COLOUR, np.array([p, q]), closed=False, dash_px=6, gap_px=4)
            label += f", {math.dist(k.center, measured):.2f} m from the simulated one"
        taken.append(draw.text(surf, label, (p[0] + 10, p[1] + 10), 16, TEXT_COLOUR, "topleft", True,
                               background=PAPER))
    return taken


def write_plate(traj: Trajectory, path: str | os.PathLike, *, every_ms: float = 100,
                size: tuple[int, int] = (1200, 900),
                measured_rest: Mapping[str, Pose | None] | None = None, title: str = "",
                speeds_kmh: Mapping[str, float] | None = None,
                marks: Mapping[str, tuple[float, float] | None] | None = None,
                measured_second_impact: tuple[float, float] | None = None) -> None:
    """Write the trajectory plate of ``traj`` to ``path`` (.png).

    ``every_ms``: interval of the thin outlines, ms of scene time. ``measured_rest``: vehicle id
    -> measured rest pose (or ``None``), drawn dashed. ``title``: usually the scenario name.
    ``speeds_kmh``: vehicle id -> speed put in the title; ``None`` takes the CG speeds just
    before the first impact from the trajectory. ``marks``: vehicle id -> the second-impact
    mark on its body (body frame), drawn where the simulated second impact puts it;
    ``measured_second_impact``: the test's centre, drawn with its distance from the simulated
    one. Raises :class:`RenderError` on a bad argument or a failed write; nothing is left at
    ``path`` then.
    """
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise RenderError(f"{path}: a plate is a PNG image; use a .png file name")
    if len(size) != 2 or any(int(s) < 200 for s in size):
        raise RenderError(f"{path}: size must be (width, height) of at least 200 px, got {size!r}")
    try:
        surf = render_plate(traj, every_ms=every_ms, size=(int(size[0]), int(size[1])),
                            measured_rest=measured_rest, title=title, speeds_kmh=speeds_kmh, marks=marks,
                            measured_second_impact=measured_second_impact)
    except RenderError as e:
        raise RenderError(f"{path}: {e}") from None
    try:
        with atomic_output(path) as tmp:
            pygame.image.save(surf, str(tmp))
    except (OSError, pygame.error) as e:
        raise RenderError(f"{path}: cannot write: {getattr(e, 'strerror', None) or e}") from None
