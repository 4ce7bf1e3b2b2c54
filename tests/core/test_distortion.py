"""core.distortion: areas, scales, folds and the colour ramp, against direct geometry."""

import numpy as np
import pytest

from complex_deform.core import distortion


def grid(n=6):
    """A triangulated n x n grid on [0, 1]^2: complex points and counter-clockwise triangles."""
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    points = (x + 1j * y).ravel()
    triangles = []
    for row in range(n - 1):
        for col in range(n - 1):
            a, b, c, d = row * n + col, row * n + col + 1, (row + 1) * n + col + 1, (row + 1) * n + col
            triangles += [(a, b, c), (a, c, d)]
    return points, np.array(triangles)


def test_signed_areas_are_twice_the_shoelace_area():
    rng = np.random.default_rng(3)
    points = rng.normal(size=30) + 1j * rng.normal(size=30)
    triangles = rng.integers(0, 30, size=(50, 3))
    a, b, c = (np.column_stack([points[triangles[:, k]].real, points[triangles[:, k]].imag]) for k in range(3))
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    np.testing.assert_allclose(distortion.signed_areas(points, triangles), cross, atol=1e-12)


def test_a_similarity_scales_every_vertex_by_its_factor_and_folds_nothing():
    points, triangles = grid()
    rest = distortion.signed_areas(points, triangles)
    moved = 1.7 * np.exp(0.4j) * points + (3 - 2j)
    areas = distortion.signed_areas(moved, triangles)
    scale = distortion.area_scale(rest, areas, triangles, points.size)
    np.testing.assert_allclose(scale, 1.7, rtol=1e-12)
    assert not distortion.folds(scale, rest, areas, triangles).any()


def test_a_mirror_flags_every_vertex_as_folded():
    points, triangles = grid()
    rest = distortion.signed_areas(points, triangles)
    areas = distortion.signed_areas(points.conjugate(), triangles)  # the same size, flipped
    scale = distortion.area_scale(rest, areas, triangles, points.size)
    np.testing.assert_allclose(scale, 1.0, rtol=1e-12)
    assert distortion.folds(scale, rest, areas, triangles).all()


def test_one_flipped_triangle_flags_exactly_its_corners():
    points, triangles = grid()
    rest = distortion.signed_areas(points, triangles)
    moved = points.copy()
    a, b, c = triangles[7]
    moved[c] = moved[a] + moved[b] - moved[c]  # reflect c across the midpoint of ab: a flip
    areas = distortion.signed_areas(moved, triangles)
    folded = distortion.folds(np.ones(points.size), rest, areas, triangles)
    flipped_triangles = np.flatnonzero(np.sign(areas) != np.sign(rest))
    assert 7 in flipped_triangles
    np.testing.assert_array_equal(np.flatnonzero(folded), np.unique(triangles[flipped_triangles]))


def test_per_vertex_is_the_mean_over_incident_triangles():
    triangles = np.array([[0, 1, 2], [0, 2, 3]])
    values = np.array([2.0, 4.0])
    np.testing.assert_allclose(distortion.per_vertex(values, triangles, 5), [3.0, 2.0, 3.0, 4.0, 0.0])


@pytest.mark.parametrize("range_", [0.3, 0.1, 3.0])
def test_ramp_is_white_at_one_saturated_at_the_range_and_green_at_folds(range_):
    top = 1 + range_
    scale = np.array([1.0, top, 1 / top, 10 * top, 1 / (10 * top), np.sqrt(top), 1.0])
    folded = np.array([False] * 6 + [True])
    rgba = distortion.colors(scale, folded, range_)
    assert rgba.dtype == np.float32 and rgba.shape == (7, 4)
    np.testing.assert_allclose(rgba[0], [1, 1, 1, 1])
    np.testing.assert_allclose(rgba[1], [1, 0, 0, 1], atol=1e-6)  # fully red at 1 + range
    np.testing.assert_allclose(rgba[2], [0, 0, 1, 1], atol=1e-6)  # fully blue at 1 / (1 + range)
    np.testing.assert_allclose(rgba[3], rgba[1])  # saturated beyond
    np.testing.assert_allclose(rgba[4], rgba[2])
    np.testing.assert_allclose(rgba[5], [1, 0.5, 0.5, 1], atol=1e-6)  # halfway on the log scale
    np.testing.assert_allclose(rgba[6], distortion.FOLD_COLOR)


def test_a_ten_percent_change_is_visible_at_the_default_range():
    rgba = distortion.colors(np.array([1.1, 1 / 1.1]), np.zeros(2, bool))
    assert rgba[0, 1] < 0.7 and rgba[1, 0] < 0.7  # at least 30 % towards red / blue


def test_a_non_positive_range_is_refused():
    with pytest.raises(ValueError, match="positive"):
        distortion.colors(np.ones(3), np.zeros(3, bool), 0.0)


def test_flipped_marks_the_triangles_turned_over_or_collapsed_not_the_degenerate_ones():
    points = np.array([0, 1, 1 + 1j, 1j, 0.5], complex)
    triangles = np.array([[0, 1, 2], [0, 2, 3], [0, 1, 4]])  # two counter-clockwise, one of zero area
    rest = distortion.signed_areas(points, triangles)
    moved = points.copy()
    moved[3] = 2 + 0.5j  # across the diagonal: the second triangle turns over
    assert distortion.flipped(rest, distortion.signed_areas(moved, triangles)).tolist() == [False, True, False]
    moved[2] = 0.5 + 0.5j  # with the next line: the first triangle collapses onto its diagonal
    moved[1] = 1 + 1j
    assert distortion.flipped(rest, distortion.signed_areas(moved, triangles))[0]
    assert not distortion.flipped(rest, distortion.signed_areas(points, triangles)).any()
