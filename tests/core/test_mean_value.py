"""Mean-value coordinates against Floater's definition with explicit angles."""

import numpy as np
import pytest

from complex_deform.core.mean_value_coordinates import mean_value
from polygons import blob, interior_points, random_simple_polygon, u_shape

RNG = np.random.default_rng(2006)
SQUARE = np.array([0, 1, 1 + 1j, 1j])


def floater_reference(polygon, v):
    """w_i = (tan(a_(i-1) / 2) + tan(a_i / 2)) / |v_i - v| with signed angles from np.angle.

    Floater's definition (Hormann and Floater's for non-convex polygons: the
    angles are signed), one point at a time, in the polygon's own order.
    """
    s = polygon - v
    angles = np.angle(np.roll(s, -1) / s)
    half = np.tan(angles / 2)
    w = (np.roll(half, 1) + half) / np.abs(s)
    return w / w.sum()


CAGES = {
    "blob300": blob(300),
    "u_shape": u_shape(40),
    "random_bent": random_simple_polygon(RNG, 120, star=False),
}


@pytest.mark.parametrize("name", CAGES)
def test_partition_of_unity_and_linear_precision(name):
    cage = CAGES[name]
    z = interior_points(RNG, cage, 2000)
    W = mean_value(cage, z)
    assert W.shape == (2000, cage.size) and W.dtype == np.float64
    assert np.abs(W.sum(axis=1) - 1).max() < 1e-12
    assert np.abs(W @ cage - z).max() < 1e-12 * np.abs(cage).max()


@pytest.mark.parametrize("name", CAGES)
def test_agrees_with_floaters_definition(name):
    cage = CAGES[name]
    z = interior_points(RNG, cage, 40)
    expected = np.array([floater_reference(cage, v) for v in z])
    assert np.abs(mean_value(cage, z) - expected).max() < 1e-11


def test_positive_on_a_convex_polygon_and_equal_at_the_centre():
    polygon = np.exp(2j * np.pi * np.arange(9) / 9)
    W = mean_value(polygon, interior_points(RNG, polygon, 300))
    assert W.min() > 0
    assert np.allclose(mean_value(polygon, [0j]), 1 / 9, atol=1e-15)


def test_interpolates_at_the_vertices():
    cage = u_shape(10)
    assert np.abs(mean_value(cage, cage) - np.eye(cage.size)).max() == 0


def test_linear_along_the_edges():
    cage = blob(40)
    edge = RNG.integers(0, cage.size, 200)
    t = RNG.uniform(0.001, 0.999, 200)
    following = (edge + 1) % cage.size
    z = cage[edge] + t * (cage[following] - cage[edge])
    expected = np.zeros((200, cage.size))
    expected[np.arange(200), edge] = 1 - t
    expected[np.arange(200), following] += t
    assert np.abs(mean_value(cage, z) - expected).max() < 1e-12


def test_clockwise_cage_gives_the_same_columns_in_the_callers_order():
    cage = u_shape(12)
    z = interior_points(RNG, cage, 300)
    clockwise = cage[::-1]
    W = mean_value(clockwise, z)
    assert np.abs(W - mean_value(cage, z)[:, ::-1]).max() < 1e-14
    assert np.abs(W[:5] - [floater_reference(clockwise, v) for v in z[:5]]).max() < 1e-12


def test_finite_next_to_vertices_and_on_the_lines_of_edges():
    cage = u_shape(8)
    n = cage.size
    inward = np.exp(1j * RNG.uniform(0, 2 * np.pi, n))
    near = np.concatenate([cage + eps * inward for eps in (1e-300, 1e-16, 1e-14, 1e-10)])
    # On each edge's line beyond its ends (off the segment), inside and outside the cage.
    direction = np.roll(cage, -1) - cage
    collinear = np.concatenate([cage - 0.3 * direction, cage + 1.3 * direction])
    z = np.concatenate([near, collinear])
    W = mean_value(cage, z)
    assert np.isfinite(W).all()
    assert np.abs(W.sum(axis=1) - 1).max() < 1e-10
    assert np.abs(W @ cage - z).max() < 1e-10
    unit = np.tile(np.eye(n), (4, 1))
    assert np.abs(W[: 4 * n] - unit).max() < 1e-8


def test_the_real_axis_square_in_xy_form():
    xy = np.array([[0.25, 0.5], [0.75, 0.1]])
    W = mean_value(np.column_stack([SQUARE.real, SQUARE.imag]), xy)
    assert np.abs(W @ SQUARE - (xy[:, 0] + 1j * xy[:, 1])).max() < 1e-15


def test_many_points_over_several_chunks():
    cage = blob(272)
    z = interior_points(RNG, cage, 9000)  # about three chunks at n = 272
    W = mean_value(cage, z)
    assert np.abs(W.sum(axis=1) - 1).max() < 1e-12
    assert np.abs(W @ cage - z).max() < 1e-12
    assert np.abs(W[::1000] - [floater_reference(cage, v) for v in z[::1000]]).max() < 1e-11
