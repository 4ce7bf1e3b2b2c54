"""Harmonic coordinates against cases with known answers and the mean-value property."""

import numpy as np
import pytest

from complex_deform.core.harmonic_coordinates import default_resolution, harmonic
from polygons import blob, interior_points, u_shape

RNG = np.random.default_rng(2007)
TRIANGLE = np.array([0.1 + 0.2j, 1.3 + 0.1j, 0.6 + 1.1j])
SQUARE = np.array([0, 1, 1 + 1j, 1j])
U_SHAPE = u_shape(6)  # 37 vertices, two reflex corners, a gap between the arms


def barycentric(triangle, z):
    """Ordinary barycentric coordinates from the areas of the sub-triangles."""
    def area(a, b, c):
        return 0.5 * (np.conj(b - a) * (c - a)).imag

    a, b, c = triangle
    total = area(a, b, c)
    return np.stack([area(z, b, c), area(a, z, c), area(a, b, z)], axis=1) / total


def test_a_triangle_gives_its_barycentric_coordinates():
    # Linear functions are harmonic, and on a triangle the hat data are linear.
    z = interior_points(RNG, TRIANGLE, 500)
    assert np.abs(harmonic(TRIANGLE, z, resolution=32) - barycentric(TRIANGLE, z)).max() < 1e-12


def test_the_unit_square_gives_the_bilinear_coordinates():
    # xy is harmonic, so the bilinear interpolants are the square's harmonic coordinates.
    z = interior_points(RNG, SQUARE, 500)
    x, y = z.real, z.imag
    bilinear = np.stack([(1 - x) * (1 - y), x * (1 - y), x * y, (1 - x) * y], axis=1)
    assert np.abs(harmonic(SQUARE, z, resolution=32) - bilinear).max() < 1e-12


@pytest.mark.parametrize("cage", [U_SHAPE, blob(40)], ids=["u_shape", "blob40"])
def test_partition_of_unity_linear_precision_and_range(cage):
    z = interior_points(RNG, cage, 2000)
    W = harmonic(cage, z)
    assert W.shape == (2000, cage.size) and W.dtype == np.float64
    assert np.abs(W.sum(axis=1) - 1).max() < 1e-12
    assert np.abs(W @ cage - z).max() < 1e-12 * np.abs(cage).max()
    assert W.min() > -1e-3 and W.max() < 1 + 1e-3


def test_interpolates_at_the_vertices_and_linearly_along_the_edges():
    cage = blob(40)
    n = cage.size
    edge = RNG.integers(0, n, 100)
    t = RNG.uniform(0, 1, 100)
    following = (edge + 1) % n
    z = np.concatenate([cage, cage[edge] + t * (cage[following] - cage[edge])])
    expected = np.zeros((n + 100, n))
    expected[:n] = np.eye(n)
    expected[n + np.arange(100), edge] = 1 - t
    expected[n + np.arange(100), following] += t
    assert np.abs(harmonic(cage, z) - expected).max() < 1e-12


def test_doubling_the_resolution_changes_the_default_by_less_than_1e_3():
    # Random points, and points around a reflex corner, where the solution is singular.
    around_corner = 1.3 + 0.5j + 0.01 * np.exp(1j * np.linspace(np.pi / 2 + 0.1, 2 * np.pi - 0.1, 20))
    z = np.concatenate([interior_points(RNG, U_SHAPE, 1500), around_corner])
    default = harmonic(U_SHAPE, z)
    finer = harmonic(U_SHAPE, z, resolution=2 * default_resolution(U_SHAPE))
    assert np.abs(default - finer).max() < 1e-3


def test_values_have_the_mean_value_property_of_harmonic_functions():
    cage = blob(40)
    centres = np.array([0.1 + 0.2j, -0.2 + 0.1j, 0.15 - 0.2j])
    radius = 0.3  # the circles stay 0.18 inside the boundary
    circle = radius * np.exp(2j * np.pi * np.arange(128) / 128)
    W = harmonic(cage, np.concatenate([centres, (centres[:, None] + circle).ravel()]))
    means = W[3:].reshape(3, 128, -1).mean(axis=1)
    assert np.abs(W[:3] - means).max() < 1e-4


def test_symmetric_polygon_gives_equal_coordinates_at_its_centre():
    polygon = 2 * np.exp(2j * np.pi * (np.arange(12) + 0.5) / 12)
    assert np.abs(harmonic(polygon, [0j]) - 1 / 12).max() < 1e-5


def test_clockwise_cage_gives_the_same_columns_in_the_callers_order():
    z = interior_points(RNG, U_SHAPE, 200)
    ccw = harmonic(U_SHAPE, z)
    assert np.abs(harmonic(U_SHAPE[::-1], z) - ccw[:, ::-1]).max() < 1e-12


def test_points_a_rounding_error_outside_the_boundary_get_its_values():
    z = np.array([0.5 - 1e-13j, 1 + 1e-13 + 0.25j])
    expected = np.array([[0.5, 0.5, 0, 0], [0, 0.75, 0.25, 0]])
    assert np.abs(harmonic(SQUARE, z, resolution=16) - expected).max() < 1e-9


def test_points_outside_are_refused_with_how_many_and_where():
    z = np.array([0.5 + 0.5j, 1.5 + 0.5j, 0.2 + 0.2j, -1j])
    with pytest.raises(ValueError, match=r"2 of 4 point\(s\) lie outside.*index 1 at \(1.5, 0.5\)"):
        harmonic(SQUARE, z)


@pytest.mark.parametrize("resolution", [2, 10.5, "64", True])
def test_bad_resolution_is_refused(resolution):
    with pytest.raises(ValueError, match="resolution must be"):
        harmonic(SQUARE, [0.5 + 0.5j], resolution=resolution)


def test_the_default_resolution_follows_the_edge_lengths():
    assert default_resolution(SQUARE) == 24  # the floor: one edge spans the box
    assert default_resolution(blob(80)) < default_resolution(blob(272)) <= 320
