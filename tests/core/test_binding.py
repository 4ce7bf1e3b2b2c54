"""bind(): every deformer reproduces the rest shape and equals its definition."""

import numpy as np
import pytest

from complex_deform.core import bind, cauchy_green, methods, p2p_correction, szego_correction
from polygons import interior_points, u_shape

RNG = np.random.default_rng(5)
CAGE = u_shape(6)
POINTS = interior_points(RNG, CAGE, 300)
CONTROLS = np.array([0.65 + 1.8j, 0.65 + 0.25j, 1.5 + 0.2j, 2.35 + 0.25j, 2.35 + 1.8j])
CONTROL_METHODS = {spec.key for spec in methods.specs() if spec.driven_by == methods.CONTROLS}


def bind_method(method, **kwargs):
    controls = CONTROLS if method in CONTROL_METHODS else None
    return bind(method, CAGE, POINTS, control_points=controls, **kwargs)


@pytest.mark.parametrize("method", methods.keys())
@pytest.mark.parametrize("dtype, tolerance", [(np.complex64, 2e-6), (np.complex128, 1e-10)])
def test_rest_targets_give_the_identity(method, dtype, tolerance):
    deformer = bind_method(method, dtype=dtype)
    rest = deformer.deform(deformer.rest_targets)
    assert rest.shape == POINTS.shape
    assert np.abs(rest - POINTS).max() < tolerance * np.abs(CAGE).max()
    assert deformer.nbytes > 0 and deformer.bind_seconds > 0


@pytest.mark.parametrize("method", ["cauchy_green", "szego", "p2p", "mls_similarity"])
def test_a_similarity_of_the_targets_moves_the_points_by_it(method):
    deformer = bind_method(method, dtype=np.complex128)
    a, b = 1.3 * np.exp(-0.4j), 2 - 1j
    moved = deformer.deform(a * deformer.rest_targets + b)
    assert np.abs(moved - (a * POINTS + b)).max() < 1e-9


def test_complex64_storage_matches_complex128_to_float32_precision():
    targets = CAGE * np.exp(0.1j * CAGE.real) + 0.05
    single_deformer = bind("cauchy_green", CAGE, POINTS)
    double_deformer = bind("cauchy_green", CAGE, POINTS, dtype=np.complex128)
    assert single_deformer.matrix.dtype == np.complex64 and double_deformer.matrix.dtype == np.complex128
    single, double = single_deformer.deform(targets), double_deformer.deform(targets)
    # The result is complex128 either way: a complex64 one could not hold positions far from the origin.
    assert single.dtype == double.dtype == np.complex128
    assert np.abs(single - double).max() < 1e-5 * np.abs(targets).max()


def test_p2p_deformer_stores_m_by_p_and_is_the_definition():
    deformer = bind("p2p", CAGE, POINTS, control_points=CONTROLS, dtype=np.complex128)
    assert deformer.matrix.shape == (POINTS.size, CONTROLS.size)
    assert deformer.nbytes == POINTS.size * CONTROLS.size * 16
    targets = CONTROLS + 0.2j
    targets[0] += 0.3
    expected = cauchy_green(CAGE, POINTS) @ (p2p_correction(CAGE, CONTROLS) @ targets)
    assert np.abs(deformer.deform(targets) - expected).max() < 1e-11


def test_clockwise_cage_takes_targets_in_the_callers_order():
    targets = CAGE * 1.1 + 0.2 * np.sin(np.arange(CAGE.size))
    ccw = bind("szego", CAGE, POINTS, dtype=np.complex128).deform(targets)
    cw = bind("szego", CAGE[::-1], POINTS, dtype=np.complex128).deform(targets[::-1])
    assert np.abs(cw - ccw).max() < 1e-11


@pytest.mark.parametrize("method", ["cauchy_green", "szego", "p2p"])
def test_derivative_deformer_matches_finite_differences_of_the_map(method):
    controls = CONTROLS if method == "p2p" else None
    deformer = bind(method, CAGE, POINTS, controls, dtype=np.complex128)
    slope = bind(method, CAGE, POINTS, controls, dtype=np.complex128, derivative=True)
    targets = deformer.rest_targets * np.exp(0.2j) + 0.1 * np.sin(np.arange(deformer.n_targets))
    h = 1e-6
    shifted = [bind(method, CAGE, POINTS + d, controls, dtype=np.complex128).deform(targets) for d in (h, -h)]
    assert np.abs(slope.deform(targets) - (shifted[0] - shifted[1]) / (2 * h)).max() < 1e-6
    assert np.abs(slope.deform(deformer.rest_targets) - 1).max() < 1e-9  # identity: g' = 1


def test_derivative_of_a_lone_control_translation_is_one_and_baselines_refuse():
    slope = bind("p2p", CAGE, POINTS, [1.5 + 0.2j], derivative=True)
    assert np.abs(slope.deform([2 + 1j]) - 1).max() < 1e-6
    with pytest.raises(ValueError, match="holomorphic"):
        bind("mean_value", CAGE, POINTS, derivative=True)


@pytest.mark.parametrize("method", sorted(CONTROL_METHODS))
def test_one_control_point_translates(method):
    deformer = bind(method, CAGE, POINTS, control_points=[1.5 + 0.2j], dtype=np.complex128)
    moved = deformer.deform([1.8 + 0.1j])
    assert np.abs(moved - (POINTS + 0.3 - 0.1j)).max() < 1e-9


def test_harmonic_refuses_points_outside_even_when_allowed_elsewhere():
    with pytest.raises(ValueError, match="outside"):
        bind("harmonic", CAGE, [1.5 + 0.2j, 10.0], allow_outside=True)


@pytest.mark.parametrize("method", ["cauchy_green", "szego"])
def test_points_a_rounding_error_outside_get_the_boundary_value(method):
    square = np.array([0, 1, 1 + 1j, 1j])
    on_edge = np.array([0.3, 1 + 0.6j])
    just_outside = on_edge + np.array([-1e-10j, 1e-10])  # below the bottom edge, right of the right one
    exact = bind(method, square, on_edge, dtype=np.complex128)
    rounded = bind(method, square, just_outside, dtype=np.complex128)
    targets = square * np.exp(0.3j) + 0.1
    assert np.abs(rounded.deform(targets) - exact.deform(targets)).max() < 1e-12
    with pytest.raises(ValueError, match="outside the cage"):
        bind(method, square, [0.3 - 1e-6j])  # beyond the tolerance: really outside


def test_a_clockwise_cage_stores_a_contiguous_matrix_in_caller_order():
    clockwise = CAGE[::-1]
    deformer = bind("cauchy_green", clockwise, POINTS, dtype=np.complex128)
    assert deformer.matrix.flags.f_contiguous  # column-major (see Deformer), not a reversed view
    expected = bind("cauchy_green", CAGE, POINTS, dtype=np.complex128).matrix[:, ::-1]
    assert np.array_equal(deformer.matrix, expected)


def test_points_allowed_outside_get_the_cauchy_integral_of_the_targets():
    """Outside the cage the rows sum to 0, not 1: the product relative to the targets' centre must
    not add the centre there.  Reference: the public coordinates times the targets, in complex128."""
    cage = np.array([0, 1, 1 + 1j, 1j]) + (5 + 5j)
    z = np.array([5.5 + 5.5j, 6.5 + 5.5j, 4.2 + 6.1j])  # one inside, two outside
    targets = cage * (1 + 0.2j) + 0.3
    controls = np.array([5.3 + 5.3j, 5.7 + 5.6j])
    moved = np.array([5.2 + 5.4j, 5.9 + 5.5j])
    C = cauchy_green(cage, z)
    expected = {"cauchy_green": C @ targets, "szego": C @ szego_correction(cage) @ targets,
                "p2p": C @ p2p_correction(cage, controls) @ moved}
    for method, reference in expected.items():
        extra = {"control_points": controls} if method == "p2p" else {}
        deformer = bind(method, cage, z, allow_outside=True, dtype=np.complex128, **extra)
        got = deformer.deform(moved if method == "p2p" else targets)
        assert np.abs(got - reference).max() < 1e-12, method
