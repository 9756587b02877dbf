"""Planar polygon tools for the first impact: overlap, crush cut-out, default plane.

Polygons are (n, 2) arrays, counter-clockwise. Everything here runs once per scenario (the
impact poses are fixed evidence), never inside the simulation step.
"""

from __future__ import annotations

import math

import numpy as np

AREA_EPS = 1e-6


def to_world(points: np.ndarray, x: float, y: float, heading_rad: float) -> np.ndarray:
    """Body-frame points to the ground frame."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    p = np.asarray(points, float)
    return np.column_stack((x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]))


def to_world_many(points: np.ndarray, states: np.ndarray) -> np.ndarray:
    """Body-frame points (k, 2) placed at every pose of ``states`` (n, >=3: x, y, heading),
    shape (n, k, 2)."""
    p = np.asarray(points, float).reshape(-1, 2)
    c = np.cos(states[:, 2])[:, None]
    s = np.sin(states[:, 2])[:, None]
    wx = states[:, 0][:, None] + c * p[None, :, 0] - s * p[None, :, 1]
    wy = states[:, 1][:, None] + s * p[None, :, 0] + c * p[None, :, 1]
    return np.stack((wx, wy), axis=-1)


def to_body(points: np.ndarray, x: float, y: float, heading_rad: float) -> np.ndarray:
    """Ground-frame points to the body frame."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    p = np.asarray(points, float) - (x, y)
    return np.column_stack((c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]))


def point_to_world(px: float, py: float, x: float, y: float, heading_rad: float) -> tuple[float, float]:
    """One body-frame point to the ground frame, in plain floats (:func:`to_world` of one point,
    the same arithmetic, without numpy's per-call cost where it runs once per simulation)."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return (x + c * px - s * py, y + s * px + c * py)


def point_to_body(px: float, py: float, x: float, y: float, heading_rad: float) -> tuple[float, float]:
    """One ground-frame point to the body frame, in plain floats (:func:`to_body` of one point)."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    ex, ey = px - x, py - y
    return (c * ex + s * ey, -s * ex + c * ey)


def area(poly: np.ndarray) -> float:
    """Signed area (positive for counter-clockwise)."""
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    # the shoelace sum without np.roll's copies: this runs thousands of times per world built
    return 0.5 * float(x[:-1] @ y[1:] - x[1:] @ y[:-1] + x[-1] * y[0] - x[0] * y[-1])


def centroid(poly: np.ndarray) -> np.ndarray:
    """Area centroid of a simple polygon."""
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    a = 0.5 * cr.sum()
    return np.array([((x + xn) * cr).sum(), ((y + yn) * cr).sum()]) / (6.0 * a)


def clip_halfplane(poly: np.ndarray, p0: np.ndarray, d: np.ndarray, keep_left: bool = True) -> np.ndarray:
    """Part of a convex polygon left (or right) of the directed line through p0 along d."""
    out = []
    n = len(poly)
    if n == 0:
        return poly
    side = d[0] * (poly[:, 1] - p0[1]) - d[1] * (poly[:, 0] - p0[0])
    if not keep_left:
        side = -side
    for i in range(n):
        j = (i + 1) % n
        si, sj = side[i], side[j]
        if si >= 0:
            out.append(poly[i])
        if (si >= 0) != (sj >= 0):
            f = si / (si - sj)
            out.append(poly[i] + f * (poly[j] - poly[i]))
    return np.array(out) if out else np.zeros((0, 2))


def intersect_convex(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection of two convex counter-clockwise polygons."""
    out = a
    for i in range(len(b)):
        out = clip_halfplane(out, b[i], b[(i + 1) % len(b)] - b[i])
        if len(out) == 0:
            break
    return out


def subtract_convex(a: np.ndarray, b: np.ndarray) -> list[np.ndarray]:
    """``a`` minus convex ``b`` as convex pieces.

    Piece i is the part of ``a`` outside edge i of ``b`` and inside edges 0..i-1, so the pieces
    tile the difference without overlapping.
    """
    pieces = []
    rest = a
    for i in range(len(b)):
        p0, d = b[i], b[(i + 1) % len(b)] - b[i]
        outside = clip_halfplane(rest, p0, d, keep_left=False)
        if len(outside) >= 3 and area(outside) > AREA_EPS:
            pieces.append(_dedupe(outside))
        rest = clip_halfplane(rest, p0, d, keep_left=True)
        if len(rest) < 3:
            break
    return pieces


def _dedupe(poly: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    keep = [p for i, p in enumerate(poly) if np.linalg.norm(p - poly[i - 1]) > tol]
    return np.array(keep)


def edge_inside_length(a: np.ndarray, i: int, b: np.ndarray) -> float:
    """Length of edge i of polygon ``a`` that lies inside convex polygon ``b``."""
    p, q = a[i], a[(i + 1) % len(a)]
    t0, t1 = 0.0, 1.0
    for j in range(len(b)):
        e0, d = b[j], b[(j + 1) % len(b)] - b[j]
        # inside = left of each edge: cross(d, x - e0) >= 0, linear in t along p->q
        f0 = d[0] * (p[1] - e0[1]) - d[1] * (p[0] - e0[0])
        f1 = d[0] * (q[1] - e0[1]) - d[1] * (q[0] - e0[0])
        if f0 < 0 and f1 < 0:
            return 0.0
        if f0 < 0 or f1 < 0:
            t = f0 / (f0 - f1)
            if f0 < 0:
                t0 = max(t0, t)
            else:
                t1 = min(t1, t)
    return max(0.0, t1 - t0) * float(np.linalg.norm(q - p))


def _area_beyond(pts: list[tuple[float, float]], proj: list[float], s: float) -> float:
    """Area of the convex polygon ``pts`` where the projection ``proj`` is at least ``s``
    (plain floats: a polygon of a few vertices, evaluated a few times per world)."""
    out = []
    n = len(pts)
    for i in range(n):
        j = (i + 1) % n
        si, sj = proj[i] - s, proj[j] - s
        if si >= 0.0:
            out.append(pts[i])
        if (si >= 0.0) != (sj >= 0.0):
            f = si / (si - sj)
            out.append((pts[i][0] + f * (pts[j][0] - pts[i][0]), pts[i][1] + f * (pts[j][1] - pts[i][1])))
    m = len(out)
    if m < 3:
        return 0.0
    return 0.5 * sum(out[k][0] * out[(k + 1) % m][1] - out[(k + 1) % m][0] * out[k][1] for k in range(m))


def split_line_offset(poly: np.ndarray, point: np.ndarray, normal: np.ndarray, share_beyond: float) -> float:
    """Offset ``s`` along ``normal`` of the line through ``point + s * normal`` (across ``normal``)
    that leaves ``share_beyond`` of the convex polygon's area on the side ``normal`` points to.

    The area beyond the line falls monotonically with ``s`` and is a quadratic in ``s`` between
    two consecutive vertices' projections, so the vertex bracketing the target area and a
    quadratic through three points of that interval give ``s`` exactly (up to rounding).
    """
    nx, ny = float(normal[0]), float(normal[1])
    px, py = float(point[0]), float(point[1])
    pts = [(float(x), float(y)) for x, y in poly]
    proj = [(x - px) * nx + (y - py) * ny for x, y in pts]
    total = _area_beyond(pts, proj, min(proj))
    target = share_beyond * total
    levels = sorted(set(proj))
    areas = [_area_beyond(pts, proj, t) for t in levels]  # falling from total to 0
    k = next((i for i in range(1, len(levels)) if areas[i] <= target), len(levels) - 1)
    a, b = levels[k - 1], levels[k]
    fa, fb = areas[k - 1], areas[k]
    if fa == fb or b == a:
        return a
    m = 0.5 * (a + b)
    fm = _area_beyond(pts, proj, m)
    # f(s) = fa + c1 (s - a) + c2 (s - a)(s - b) through (a, fa), (m, fm), (b, fb)
    c1 = (fb - fa) / (b - a)
    c2 = (fm - fa - c1 * (m - a)) / ((m - a) * (m - b))
    # solve c2 u^2 + (c1 - c2 (b - a)) u + (fa - target) = 0 for u = s - a in [0, b - a]
    qa, qb, qc = c2, c1 - c2 * (b - a), fa - target
    if abs(qa) < 1e-15 * max(abs(qb), 1e-300):
        u = -qc / qb
    else:
        disc = math.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))
        # the numerically stable root pair; keep the one inside the interval
        q = -0.5 * (qb + math.copysign(disc, qb))
        roots = [r for r in ((q / qa) if qa else math.inf, (qc / q) if q else math.inf) if math.isfinite(r)]
        u = min(roots, key=lambda r: max(-r, r - (b - a), 0.0))
    return a + min(max(u, 0.0), b - a)


def crushed_outlines(wa: np.ndarray, wb: np.ndarray, center: np.ndarray, normal: np.ndarray,
                     mode: str = "split", share_a: float = 0.5) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Both cars' ground-frame outlines with the first impact's crush taken out, as convex pieces.

    ``normal`` points from car A to car B. ``"split"``: the overlap is cut once, along a line
    parallel to the impact plane, so that A loses ``share_a`` of its area and B the rest; the
    crushed surfaces meet on that line. ``"full"``: each car loses the whole overlap (the crush
    counted twice, a gap as deep as the overlap between them; kept for comparison). Returns the
    two lists of pieces.
    """
    ov = intersect_convex(wa, wb)
    if len(ov) < 3 or area(ov) < AREA_EPS:
        return [wa], [wb]
    if mode == "full":
        return subtract_convex(wa, wb), subtract_convex(wb, wa)
    if mode != "split":
        raise ValueError(f"crush mode {mode!r}: use split or full")
    n = np.asarray(normal, float) / math.hypot(*normal)
    tangent = np.array([n[1], -n[0]])
    s = split_line_offset(ov, np.asarray(center, float), n, share_a)
    p0 = np.asarray(center, float) + s * n
    # A is on the -normal side: it loses the overlap beyond the line, B the part before it
    lost_a = clip_halfplane(ov, p0, tangent, keep_left=True)
    lost_b = clip_halfplane(ov, p0, tangent, keep_left=False)
    out = []
    for mine, lost in ((wa, lost_a), (wb, lost_b)):
        ok = len(lost) >= 3 and area(lost) > AREA_EPS
        out.append(subtract_convex(mine, _dedupe(lost)) if ok else [mine])
    return out[0], out[1]


def distance_to_polygon(p: np.ndarray, poly: np.ndarray) -> float:
    """Distance from point ``p`` to a convex CCW polygon (0 inside)."""
    p = np.asarray(p, float)
    n = len(poly)
    inside = all((poly[(i + 1) % n][0] - poly[i][0]) * (p[1] - poly[i][1]) -
                 (poly[(i + 1) % n][1] - poly[i][1]) * (p[0] - poly[i][0]) >= 0 for i in range(n))
    if inside:
        return 0.0
    best = math.inf
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        ab = b - a
        f = 0.0 if ab @ ab < 1e-18 else min(max(((p - a) @ ab) / (ab @ ab), 0.0), 1.0)
        best = min(best, float(np.linalg.norm(p - a - f * ab)))
    return best


def edge_covered(p0: np.ndarray, p1: np.ndarray, polys, tol: float = 1e-6) -> bool:
    """True when the whole segment p0-p1 lies along edges of the polygons ``polys`` (other pieces
    of the same body share it: it is inside the body). An edge shared only in part keeps a
    stretch on the outline and counts as outline."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    ln = float(np.hypot(*d))
    if ln < tol:
        return False
    u = d / ln
    spans = []
    for poly in polys:
        for i in range(len(poly)):
            a, b = poly[i], poly[(i + 1) % len(poly)]
            if max(abs(u[0] * (q[1] - p0[1]) - u[1] * (q[0] - p0[0])) for q in (a, b)) > tol:
                continue  # not on the segment's line
            ta, tb = float((a - p0) @ u), float((b - p0) @ u)
            lo, hi = max(min(ta, tb), 0.0), min(max(ta, tb), ln)
            if hi > lo:
                spans.append((lo, hi))
    reach = 0.0
    for lo, hi in sorted(spans):
        if lo > reach + tol:
            return False
        reach = max(reach, hi)
    return reach >= ln - tol
