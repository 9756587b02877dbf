"""The split line of the first impact's crush: exact, against the area it must leave."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from sim.geometry import area, clip_halfplane, split_line_offset


def beyond(poly, point, n, s):
    tangent = np.array([n[1], -n[0]])
    return area(clip_halfplane(poly, point + s * n, tangent, keep_left=True))


def test_a_rectangle_splits_where_the_share_of_its_length_says():
    poly = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 1.0], [0.0, 1.0]])
    for share in (0.1, 0.25, 0.5, 0.9):
        assert split_line_offset(poly, np.zeros(2), np.array([1.0, 0.0]), share) == pytest.approx(4.0 * (1 - share))


def test_a_triangle_splits_at_the_square_root_of_the_share():
    # the area beyond x = s of the triangle (0,0), (1,0), (0,1) is (1 - s)^2 / 2
    poly = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    for share in (0.01, 0.3, 0.5, 0.99):
        s = split_line_offset(poly, np.zeros(2), np.array([1.0, 0.0]), share)
        assert s == pytest.approx(1.0 - np.sqrt(share), abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), share=st.floats(0.01, 0.99), angle=st.floats(0.0, 6.283))
def test_the_split_leaves_its_share_of_any_convex_polygon(seed, share, angle):
    pts = np.random.default_rng(seed).normal(size=(8, 2))
    hull = pts[ConvexHull(pts).vertices]  # counter-clockwise
    n = np.array([np.cos(angle), np.sin(angle)])
    point = hull.mean(axis=0) + 0.1
    s = split_line_offset(hull, point, n, share)
    assert beyond(hull, point, n, s) == pytest.approx(share * area(hull), rel=1e-9, abs=1e-12)
