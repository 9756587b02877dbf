"""One frame of the animation: the scene at a given time after the first impact.

A frame shows both cars (deformed outline filled in the car's colour, wheels: locked filled
black, rolling white), their CG paths and the marks of sliding tyres so far, the impact centres
whose time has passed, the measured rest poses as dashed undeformed outlines, a clock, each car's
speed, a scale bar and a north arrow (+Y is north).

:class:`FrameRenderer` keeps what does not change between frames (background, fonts, geometry
in pixels) and draws paths and tyre marks incrementally, so an animation costs little more per
frame than the cars themselves.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pygame

from sim.trajectory import TH, VX, VY, X, Y, Trajectory
from sim.units import ms_to_kmh
from sim.vehicle import Pose

from . import draw
from .style import (
    AXIS_COLOUR, BACKGROUND, CAR_COLOURS, CAR_EDGE_COLOURS, GRID_COLOUR, MEASURED_COLOURS,
    PATH_COLOURS, TEXT_COLOUR, TYRE_MARK_COLOUR, TYRE_WIDTH_M,
)
from .view import View, body_to_world, body_to_world_many

__all__ = ["CAR_COLOURS", "FrameRenderer", "draw_frame", "frame_array", "surface_to_array",
           "HEADER_PX"]

HEADER_PX = 56
"""Band kept free at the top of a frame for the clock, the title and the speeds."""


def surface_to_array(surface: pygame.Surface) -> np.ndarray:
    """The pixels of ``surface`` as a C-contiguous (H, W, 3) uint8 array."""
    w, h = surface.get_size()
    # Same content as surfarray.array3d(...).swapaxes(0, 1), but row-major in one copy, which
    # is what the encoders want.
    return np.frombuffer(bytearray(pygame.image.tobytes(surface, "RGB")), np.uint8).reshape(h, w, 3)


def _sample_index(t: np.ndarray, time_s: float) -> int:
    """Index of the last sample at or before ``time_s`` (0 before the start)."""
    return max(0, int(np.searchsorted(t, time_s, side="right")) - 1)


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (first, last) index ranges where ``flags`` is True."""
    f = np.concatenate(([False], flags.astype(bool), [False]))
    d = np.diff(f.astype(np.int8))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


class FrameRenderer:
    """Draws frames of one trajectory in one view; cheap to call for increasing times.

    Tyre marks: the step from sample ``i - 1`` to sample ``i`` leaves a mark under a wheel that
    slides at sample ``i``.
    """

    def __init__(self, traj: Trajectory, view: View, *,
                 measured_rest: Mapping[str, Pose | None] | None = None, title: str = "",
                 show_speeds: bool = True, clock_decimals: int = 2):
        self.traj = traj
        self.view = view
        self.title = title
        self.show_speeds = show_speeds
        self.clock_decimals = clock_decimals
        self._measured = dict(measured_rest or {})
        t = np.asarray(traj.t, float)
        self._t = t
        st = np.asarray(traj.states, float)
        self._cg_px = view.to_px_array(st[:, :, [X, Y]])                      # (n, 2, 2)
        self._cg_list = [self._cg_px[:, c].tolist() for c in range(2)]
        self._wheel_px = np.stack(
            [view.to_px_array(body_to_world_many(traj.wheel_positions[c], st[:, c]))
             for c in range(2)], axis=1)                                      # (n, 2, 4, 2)
        sliding = np.asarray(traj.sliding, bool).copy()
        sliding[0] = False  # sample 0 has no step leading into it
        self._mark_runs = [[_runs(sliding[:, c, w]) for w in range(4)] for c in range(2)]
        self._sliding = sliding
        self._mark_width = max(1, round(TYRE_WIDTH_M * view.scale_px_per_m))
        self._edges = [draw.boundary_edges(traj.outlines[c]) for c in range(2)]
        self._tyres = [draw.tyre_rectangles(traj.wheel_positions[c]) for c in range(2)]
        self._windscreen = [self._windscreen_line(traj.original_outlines[c]) for c in range(2)]
        self._rest_dashes: list[tuple[tuple[int, int, int], list]] = []
        for c, vid in enumerate(traj.ids):
            pose = self._measured.get(vid)
            if pose is not None:
                outline = body_to_world(traj.original_outlines[c], pose.x, pose.y, pose.heading_rad)
                self._rest_dashes.append(
                    (MEASURED_COLOURS[c], draw.dash_segments(view.to_px_array(outline))))
        self._base = self._background()
        self._trail = self._base.copy()
        self._trail_k = 0

    # ------------------------------------------------------------ static parts

    @staticmethod
    def _windscreen_line(outline: np.ndarray) -> np.ndarray:
        """A short line across the body near the front, so the heading reads at a glance."""
        o = np.asarray(outline, float)
        front, rear = o[:, 0].max(), o[:, 0].min()
        half = 0.5 * (o[:, 1].max() - o[:, 1].min())
        x = rear + 0.68 * (front - rear)
        return np.array([[x, 0.72 * half], [x, -0.72 * half]])

    def _background(self) -> pygame.Surface:
        v = self.view
        surf = pygame.Surface(v.size)
        surf.fill(BACKGROUND)
        step = draw.nice_length(60.0 / v.scale_px_per_m)
        draw.grid(surf, v, step, GRID_COLOUR, AXIS_COLOUR)
        w, h = v.size
        draw.scale_bar(surf, v, (16, h - 14))
        draw.north_arrow(surf, (w - 24, 34))
        if self.title:
            draw.text(surf, self.title, (w / 2, 8), 24, anchor="midtop", bold=True)
        if min(w, h) >= 300:
            self._legend(surf)
        return surf

    # ------------------------------------------------------------ trails

    def _extend_trail(self, k: int) -> None:
        """Draw the tyre marks of the steps up to sample ``k`` into the trail layer."""
        if k < self._trail_k:
            self._trail = self._base.copy()
            self._trail_k = 0
        k0 = self._trail_k
        if k == k0:
            return
        surf = self._trail
        for c in range(2):
            for w in range(4):
                pts = self._wheel_px[:, c, w]
                for first, last in self._mark_runs[c][w]:
                    lo, hi = max(first, k0 + 1), min(last, k)
                    if lo <= hi:
                        draw.thick_polyline(surf, TYRE_MARK_COLOUR, pts[lo - 1:hi + 1],
                                            self._mark_width)
        self._trail_k = k

    def _paths(self, surf: pygame.Surface, k: int, state: np.ndarray) -> None:
        """CG paths up to ``state``, and tyre marks of the last, partial step after sample ``k``.

        The paths are redrawn whole on every frame (one call per car) so that they stay on top
        of the tyre marks, which would otherwise bury them where the two cross.
        """
        if k + 1 < len(self._t):
            for c in range(2):
                s = state[c]
                wheels = self.view.to_px_array(body_to_world(self.traj.wheel_positions[c],
                                                             s[X], s[Y], s[TH]))
                for w in range(4):
                    if self._sliding[k + 1, c, w]:
                        draw.thick_polyline(surf, TYRE_MARK_COLOUR,
                                            [self._wheel_px[k, c, w], wheels[w]], self._mark_width)
        for c in range(2):
            pts = self._cg_list[c][:k + 1]
            pts.append(self.view.to_px(state[c, X], state[c, Y]))
            pygame.draw.lines(surf, PATH_COLOURS[c], False, pts, 2)

    # ------------------------------------------------------------ moving parts

    def _car(self, surf: pygame.Surface, c: int, s: np.ndarray) -> None:
        v = self.view
        x, y, th = float(s[X]), float(s[Y]), float(s[TH])
        for piece in self.traj.outlines[c]:
            pygame.draw.polygon(surf, CAR_COLOURS[c],
                                v.to_px_array(body_to_world(piece, x, y, th)).tolist())
        edge = CAR_EDGE_COLOURS[c]
        if len(self._edges[c]):
            e = v.to_px_array(body_to_world(self._edges[c].reshape(-1, 2), x, y, th)).reshape(-1, 2, 2)
            for a, b in e.tolist():
                pygame.draw.line(surf, edge, a, b, 2)
        ws = v.to_px_array(body_to_world(self._windscreen[c], x, y, th)).tolist()
        pygame.draw.line(surf, edge, ws[0], ws[1], 2)
        tyres = v.to_px_array(body_to_world(self._tyres[c].reshape(-1, 2), x, y, th)).reshape(4, 4, 2)
        draw.wheels(surf, tyres, self.traj.wheels_locked[c])

    def _hud(self, surf: pygame.Surface, time_s: float, state: np.ndarray) -> None:
        draw.text(surf, f"t = {time_s:.{self.clock_decimals}f} s", (12, 8), 26, bold=True)
        if not self.show_speeds:
            return
        speeds, before = hud_speeds_kmh(self.traj, time_s, state)
        x = 12.0
        for c, vid in enumerate(self.traj.ids):
            r = draw.text(surf, f"{vid}  {speeds[c]:5.1f} km/h", (x, 34), 20, CAR_EDGE_COLOURS[c], bold=True)
            x = r.right + 18
        if before:
            draw.text(surf, "before the impact", (x, 34), 18, TEXT_COLOUR)

    def _legend(self, surf: pygame.Surface) -> None:
        # what the wheels and the cut-away outline mean, in a corner
        w, h = self.view.size
        x, y = w - 215, h - 62
        for k, (locked, label) in enumerate(((True, "locked wheel"), (False, "rolling wheel"))):
            cy = y + 18 * k
            tyre = np.array([[x, cy - 4], [x + 14, cy - 4], [x + 14, cy + 4], [x, cy + 4]], float)
            draw.wheels(surf, tyre[None], [locked])
            draw.text(surf, label, (x + 20, cy), 15, TEXT_COLOUR, "midleft")
        cy = y + 36
        # an outline with a notch, in the text colour (the cars' own colours stay theirs alone)
        notch = [(x, cy - 5), (x + 14, cy - 5), (x + 14, cy - 1), (x + 10, cy - 1), (x + 10, cy + 2),
                 (x + 14, cy + 2), (x + 14, cy + 5), (x, cy + 5)]
        pygame.draw.polygon(surf, TEXT_COLOUR, notch, 1)
        draw.text(surf, "outline with the crush cut away", (x + 20, cy), 15, TEXT_COLOUR, "midleft")

    def surface(self, time_s: float) -> pygame.Surface:
        """A new surface with the scene at ``time_s`` (clamped to the trajectory)."""
        time_s = min(max(float(time_s), float(self._t[0])), float(self._t[-1]))
        k = _sample_index(self._t, time_s)
        self._extend_trail(k)
        state = self.traj.state_at(time_s)
        surf = self._trail.copy()
        self._paths(surf, k, state)
        for c in range(2):
            self._car(surf, c, state[c])
            p = self.view.to_px(state[c, X], state[c, Y])
            draw.text(surf, self.traj.ids[c], p, 18, CAR_EDGE_COLOURS[c], "center", True, antialias=False)
        for colour, dashes in self._rest_dashes:
            for a, b in dashes:
                pygame.draw.line(surf, colour, a, b, 2)
        for e in self.traj.impacts:
            if e.time_s <= time_s + 1e-9:
                p = self.view.to_px(*e.center)
                draw.star(surf, p)
                draw.text(surf, str(e.index), (p[0] + 9, p[1] - 6), 18, TEXT_COLOUR, "bottomleft", True,
                          background=BACKGROUND)
        self._hud(surf, time_s, state)
        return surf

    def array(self, time_s: float) -> np.ndarray:
        """The frame at ``time_s`` as an (H, W, 3) uint8 array."""
        return surface_to_array(self.surface(time_s))


def hud_speeds_kmh(traj: Trajectory, time_s: float, state: np.ndarray) -> tuple[list[float], bool]:
    """Each car's speed to show at ``time_s``, and whether it is the pre-impact one: until the
    first impulse (the first frame, t = 0) the cars still move as they came in."""
    first = traj.impact(1)
    if first is not None and time_s <= first.time_s + 1e-9:
        return [ms_to_kmh(math.hypot(*first.pre[vid][:2])) for vid in traj.ids], True
    return [ms_to_kmh(math.hypot(state[c, VX], state[c, VY])) for c in range(2)], False


def draw_frame(traj: Trajectory, time_s: float, view: View, *,
               measured_rest: Mapping[str, Pose | None] | None = None, title: str = "",
               show_speeds: bool = True) -> pygame.Surface:
    """The scene at ``time_s`` s after the first impact, as a new pygame surface.

    ``measured_rest`` maps vehicle ids to measured rest poses (heading in degrees) or ``None``.
    For many frames of one trajectory use :class:`FrameRenderer`, which reuses its work.
    """
    return FrameRenderer(traj, view, measured_rest=measured_rest, title=title,
                         show_speeds=show_speeds).surface(time_s)


def frame_array(traj: Trajectory, time_s: float, view: View, *,
                measured_rest: Mapping[str, Pose | None] | None = None, title: str = "",
                show_speeds: bool = True) -> np.ndarray:
    """:func:`draw_frame` as an (H, W, 3) uint8 array (rows top to bottom)."""
    return surface_to_array(draw_frame(traj, time_s, view, measured_rest=measured_rest,
                                       title=title, show_speeds=show_speeds))
