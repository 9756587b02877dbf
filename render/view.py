"""The world-to-pixel transform shared by every picture of one trajectory.

Ground frame: X right, Y up, metres. Screen: x right, y down, pixels. The transform is a uniform
scale (the same on both axes, so shapes and angles are true) and a flip of Y.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from sim import geometry as geo
from sim.trajectory import Trajectory
from sim.vehicle import Pose

MIN_SPAN_M = 2.0
"""Smallest extent fitted on either axis, m: keeps the scale finite for a degenerate scene."""


body_to_world = geo.to_world
"""Body-frame points (k, 2) placed at pose (x, y, heading) in the ground frame, (k, 2)."""
body_to_world_many = geo.to_world_many
"""Body-frame points (k, 2) placed at every pose of ``states`` (n, >=3), shape (n, k, 2)."""


@dataclass(frozen=True)
class View:
    """Maps ground-frame metres to pixel coordinates of an image of ``size`` (width, height).

    ``world_center`` lands on ``pixel_center``; one metre is ``scale_px_per_m`` pixels on both
    axes, and +Y points up the screen.
    """

    size: tuple[int, int]
    scale_px_per_m: float
    world_center: tuple[float, float]
    pixel_center: tuple[float, float]

    @classmethod
    def fit_bounds(cls, xmin: float, xmax: float, ymin: float, ymax: float,
                   size: tuple[int, int] = (800, 600), margin_px: int = 40,
                   header_px: int = 0) -> "View":
        """The largest view that shows the box [xmin, xmax] x [ymin, ymax] inside the margins.

        ``header_px`` keeps a band of that height free at the top (for a title or a clock).
        """
        w, h = int(size[0]), int(size[1])
        avail_w = w - 2 * margin_px
        avail_h = h - 2 * margin_px - header_px
        if avail_w < 1 or avail_h < 1:
            raise ValueError(f"image {w}x{h} too small for a {margin_px} px margin "
                             f"and a {header_px} px header")
        span_x = max(xmax - xmin, MIN_SPAN_M)
        span_y = max(ymax - ymin, MIN_SPAN_M)
        scale = min(avail_w / span_x, avail_h / span_y)
        return cls(
            size=(w, h), scale_px_per_m=float(scale),
            world_center=(0.5 * (xmin + xmax), 0.5 * (ymin + ymax)),
            pixel_center=(margin_px + 0.5 * avail_w, header_px + margin_px + 0.5 * avail_h),
        )

    @classmethod
    def fit(cls, traj: Trajectory, size: tuple[int, int] = (800, 600), margin_px: int = 40,
            extra_poses: Mapping[str, Pose | None] | None = None, header_px: int = 0) -> "View":
        """A view showing both cars over the whole of ``traj``.

        Fits every outline corner of both cars at every sample, the impact centres and, for
        ``extra_poses`` (vehicle id -> pose, e.g. the measured rest poses; ``None`` entries are
        skipped), the undeformed outline placed at that pose.
        """
        chunks: list[np.ndarray] = []
        for c in range(2):
            corners = np.vstack([traj.original_outlines[c], *traj.outlines[c]])
            chunks.append(body_to_world_many(corners, traj.states[:, c]).reshape(-1, 2))
        for vid, pose in (extra_poses or {}).items():
            if pose is None or vid not in traj.ids:
                continue
            c = traj.ids.index(vid)
            chunks.append(body_to_world(traj.original_outlines[c], pose.x, pose.y, pose.heading_rad))
        for e in traj.impacts:
            chunks.append(np.asarray([e.center], float))
        pts = np.vstack(chunks)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) == 0:
            pts = np.zeros((1, 2))
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return cls.fit_bounds(float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]),
                              size=size, margin_px=margin_px, header_px=header_px)

    def to_px(self, x: float, y: float) -> tuple[float, float]:
        """Pixel coordinates (column, row) of the ground point (x, y); not rounded."""
        s = self.scale_px_per_m
        return (self.pixel_center[0] + (x - self.world_center[0]) * s,
                self.pixel_center[1] - (y - self.world_center[1]) * s)

    def to_px_array(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates of ground points of shape (..., 2), same shape, float."""
        p = np.asarray(points, float)
        out = np.empty_like(p)
        s = self.scale_px_per_m
        out[..., 0] = self.pixel_center[0] + (p[..., 0] - self.world_center[0]) * s
        out[..., 1] = self.pixel_center[1] - (p[..., 1] - self.world_center[1]) * s
        return out

    def to_world(self, px: float, py: float) -> tuple[float, float]:
        """The ground point under pixel (px, py); inverse of :meth:`to_px`."""
        s = self.scale_px_per_m
        return (self.world_center[0] + (px - self.pixel_center[0]) / s,
                self.world_center[1] - (py - self.pixel_center[1]) / s)
