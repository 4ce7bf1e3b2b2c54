"""Cauchy–Green coordinates against quadrature, Green's third identity and their limits."""

import numpy as np
import pytest

from complex_deform.core import cauchy_green, cauchy_green_derivative
from polygons import (
    blob, cauchy_integral, green_third_identity, interior_points, inward_normal, u_shape,
)

RNG = np.random.default_rng(20090330)


@pytest.mark.parametrize("cage", [blob(300), u_shape(40), blob(7, lobes=3, depth=0.5)],
                         ids=["blob300", "u_shape", "blob7"])
def test_constant_and_linear_precision(cage):
    z = interior_points(RNG, cage, 500)
    C = cauchy_green(cage, z)
    assert C.shape == (500, cage.size)
    assert np.abs(C.sum(axis=1) - 1).max() < 1e-12
    assert np.abs(C @ cage - z).max() < 1e-12 * np.abs(cage).max()


def test_agrees_with_quadrature_of_the_cauchy_integral():
    cage = u_shape(6)
    f = cage + 0.3 * np.exp(1j * np.arange(cage.size)) * RNG.uniform(0, 1, cage.size)
    z = interior_points(RNG, cage, 6)
    expected = np.array([cauchy_integral(cage, f, p) for p in z])
    assert np.abs(cauchy_green(cage, z) @ f - expected).max() < 1e-10


def test_outside_points_get_the_cauchy_integral_which_sums_to_zero():
    cage = blob(9)
    f = RNG.normal(size=9) + 1j * RNG.normal(size=9)
    z = np.array([2.0 + 0.5j, -1.8j, 3.0])
    C = cauchy_green(cage, z)
    assert np.abs(C.sum(axis=1)).max() < 1e-12
    expected = np.array([cauchy_integral(cage, f, p) for p in z])
    assert np.abs(C @ f - expected).max() < 1e-10


def test_equals_lipman_green_coordinates_theorem_3():
    cage = blob(8, lobes=3, depth=0.4)
    f = cage * (1 + 0.2j) + 0.25 * (RNG.normal(size=8) + 1j * RNG.normal(size=8))
    z = interior_points(RNG, cage, 5)
    expected = np.array([green_third_identity(cage, f, p) for p in z])
    assert np.abs(cauchy_green(cage, z) @ f - expected).max() < 1e-10


def test_edge_limit_from_inside_converges_to_the_boundary_value():
    cage = u_shape(8)
    for edge in (0, 5, cage.size - 1):
        on_edge = cage[edge] + 0.37 * (cage[(edge + 1) % cage.size] - cage[edge])
        boundary = cauchy_green(cage, [on_edge])
        assert np.isfinite(boundary).all()
        errors = [np.abs(cauchy_green(cage, [on_edge + d * inward_normal(cage, edge)]) - boundary).max()
                  for d in (1e-3, 1e-6, 1e-10)]
        assert errors[0] < 1e-2 and errors[1] < 1e-5 and errors[2] < 1e-9
        assert errors[0] > errors[1] > errors[2]


@pytest.mark.parametrize("vertex", [0, 3, 4, 6])
def test_vertex_limit_from_inside_converges_to_the_boundary_value(vertex):
    cage = u_shape(1)  # convex and reflex corners
    at_vertex = cauchy_green(cage, [cage[vertex]])
    assert np.isfinite(at_vertex).all()
    assert abs(at_vertex.sum() - 1) < 1e-12 and abs(at_vertex @ cage - cage[vertex]) < 1e-12
    # Approach along the interior angle's bisector.
    prev = cage[vertex - 1] - cage[vertex]
    nxt = cage[(vertex + 1) % cage.size] - cage[vertex]
    half = np.angle(prev / nxt) % (2 * np.pi) / 2
    direction = nxt / abs(nxt) * np.exp(1j * half)
    for d in (1e-3, 1e-6, 1e-10):
        near = cauchy_green(cage, [cage[vertex] + d * direction])
        assert np.abs(near - at_vertex).max() < 50 * d * max(1, -np.log(d))


def test_no_nan_for_collinear_points_and_points_ulps_from_a_vertex():
    cage = np.array([0, 1, 2, 2 + 1j, 1j])  # vertex 1 is a straight angle
    eps = np.finfo(float).eps
    z = np.array([
        0.5, 1.0, 1.5, 1 + 1e-300j,          # on the collinear bottom edges
        1 + 4 * eps * 1j, 4 * eps * (1 + 1j),  # a few ulps from vertices, inside
        2 + 0.5j, 1 + 1j, 1j * (1 - 1e-16),
        0.5 + 0.5j,
    ])
    C = cauchy_green(cage, z)
    assert np.isfinite(C).all()
    assert np.abs(C.sum(axis=1) - 1).max() < 1e-12
    assert np.abs(C @ cage - z).max() < 1e-12


def test_clockwise_cage_gives_the_same_columns_in_caller_order():
    cage = u_shape(5)
    z = interior_points(RNG, cage, 50)
    ccw = cauchy_green(cage, z)
    cw = cauchy_green(cage[::-1], z)
    assert np.array_equal(cw[:, ::-1], ccw)
    f = RNG.normal(size=cage.size) + 1j * RNG.normal(size=cage.size)
    assert np.abs(cw @ f[::-1] - ccw @ f).max() < 1e-14


def test_accepts_an_n_by_2_real_array():
    cage = blob(12)
    z = np.array([0.1 + 0.2j, -0.3j])
    xy = np.stack([cage.real, cage.imag], axis=1)
    pts = np.stack([z.real, z.imag], axis=1)
    assert np.array_equal(cauchy_green(xy, pts), cauchy_green(cage, z))


class TestDerivatives:
    cage = blob(11, lobes=3, depth=0.35)
    f = cage * np.exp(0.3j) + 0.2 * np.sin(3 * np.arange(11)) + 0.1j * np.arange(11) / 11
    z = np.array([0.1 + 0.2j, -0.4 + 0.1j, 0.3 - 0.5j])

    def test_first_derivative_matches_finite_differences(self):
        h = 1e-5
        for direction in (1, 1j):
            fd = (cauchy_green(self.cage, self.z + h * direction)
                  - cauchy_green(self.cage, self.z - h * direction)) / (2 * h * direction)
            assert np.abs(cauchy_green_derivative(self.cage, self.z) - fd).max() < 1e-8

    def test_second_derivative_matches_finite_differences(self):
        h = 2e-5
        fd = (cauchy_green_derivative(self.cage, self.z + h)
              - cauchy_green_derivative(self.cage, self.z - h)) / (2 * h)
        assert np.abs(cauchy_green_derivative(self.cage, self.z, order=2) - fd).max() < 1e-7

    @pytest.mark.parametrize("order", [1, 2])
    def test_derivatives_match_quadrature_of_the_differentiated_integral(self, order):
        expected = np.array([cauchy_integral(self.cage, self.f, p, power=order + 1) for p in self.z])
        got = cauchy_green_derivative(self.cage, self.z, order=order) @ self.f
        assert np.abs(got - expected).max() < 1e-9

    def test_derivatives_of_a_similarity(self):
        a, b = 1.5 - 0.5j, 0.3 + 2j
        assert np.abs(cauchy_green_derivative(self.cage, self.z) @ (a * self.cage + b) - a).max() < 1e-12
        assert np.abs(cauchy_green_derivative(self.cage, self.z, 2) @ (a * self.cage + b)).max() < 1e-10

    def test_second_derivative_on_an_edge_is_the_formula_and_vertices_refuse(self):
        edge_point = self.cage[2] + 0.5 * (self.cage[3] - self.cage[2])
        inside = edge_point + 1e-7 * inward_normal(self.cage, 2)
        d_edge = cauchy_green_derivative(self.cage, [edge_point], order=2)
        d_inside = cauchy_green_derivative(self.cage, [inside], order=2)
        assert np.abs(d_edge - d_inside).max() < 1e-4 * np.abs(d_edge).max()
        with pytest.raises(ValueError, match=r"singular at cage vertices: a point at \(-0\.16\d*, 1\.13"):
            cauchy_green_derivative(self.cage, [self.z[0], self.cage[3]])
        with pytest.raises(ValueError, match="order"):
            cauchy_green_derivative(self.cage, self.z, order=3)
