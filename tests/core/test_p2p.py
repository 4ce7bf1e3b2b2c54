"""Point-to-point Cauchy–Green coordinates: precision, limits, pins, derivatives, defaults."""

import numpy as np
import pytest

from complex_deform.core import bind, cauchy_green, cauchy_green_derivative, p2p_correction
from polygons import blob, interior_points, u_shape

RNG = np.random.default_rng(11)
CAGE = blob(60, lobes=3, depth=0.3)
# Controls spread over the shape, as an artist places them: centre and lobes.
CONTROLS = np.array([0, 0.7, 0.7 * np.exp(2.1j), 0.7 * np.exp(-2.1j), 0.3 + 0.4j, -0.35 - 0.2j])
POINTS = interior_points(RNG, CAGE, 400)


def p2p_map(cage, controls, points, targets, **params):
    return cauchy_green(cage, points) @ (p2p_correction(cage, controls, **params) @ targets)


def test_constant_and_linear_precision():
    P = cauchy_green(CAGE, POINTS) @ p2p_correction(CAGE, CONTROLS)
    assert P.shape == (POINTS.size, CONTROLS.size)
    assert np.abs(P.sum(axis=1) - 1).max() < 1e-10
    assert np.abs(P @ CONTROLS - POINTS).max() < 1e-10


@pytest.mark.parametrize("exact", [False, True])
def test_a_similarity_of_the_controls_is_reproduced_exactly(exact):
    a, b = 0.8 * np.exp(0.7j), 0.4 - 1.1j
    got = p2p_map(CAGE, CONTROLS, POINTS, a * CONTROLS + b, exact=exact)
    assert np.abs(got - (a * POINTS + b)).max() < 1e-9


def test_constraint_residual_goes_to_zero_with_smoothness():
    targets = CONTROLS + 0.2 * (RNG.normal(size=6) + 1j * RNG.normal(size=6))
    residuals = [np.abs(p2p_map(CAGE, CONTROLS, CONTROLS, targets, smoothness=s) - targets).max()
                 for s in (1e-2, 1e-4, 1e-6, 1e-8)]
    assert all(a > b for a, b in zip(residuals, residuals[1:]))
    assert residuals[-1] < 1e-6


def test_smoothness_is_scale_free():
    targets = CONTROLS + 0.1 * (RNG.normal(size=6) + 1j * RNG.normal(size=6))
    small = p2p_map(CAGE, CONTROLS, POINTS, targets, smoothness=1e-3)
    s = 1000.0
    large = p2p_map(s * CAGE, s * CONTROLS, s * POINTS, s * targets, smoothness=1e-3)
    assert np.abs(large / s - small).max() < 1e-9


def test_exact_pins_interpolate():
    targets = CONTROLS + 0.15 * (RNG.normal(size=6) + 1j * RNG.normal(size=6))
    got = p2p_map(CAGE, CONTROLS, CONTROLS, targets, exact=True)
    assert np.abs(got - targets).max() < 1e-9


def test_no_control_is_the_identity_and_one_is_a_translation():
    none = bind("p2p", CAGE, POINTS, control_points=[])
    assert np.abs(none.deform([]) - POINTS).max() < 1e-6
    one = bind("p2p", CAGE, POINTS, control_points=[0.1 + 0.1j])
    moved = one.deform([0.4 - 0.2j])
    assert np.abs(moved - (POINTS + 0.3 - 0.3j)).max() < 1e-6


@pytest.mark.parametrize("exact", [False, True])
def test_derivative_constraints_are_met(exact):
    index = [0, 2]
    N = p2p_correction(CAGE, CONTROLS, derivative_targets=index, exact=exact, smoothness=1e-7)
    assert N.shape == (CAGE.size, 8)
    targets = CONTROLS.copy()
    targets[2] += 0.1
    rotation = np.array([1.2 * np.exp(0.5j), 0.9 * np.exp(-0.3j)])
    u = N @ np.concatenate([targets, rotation])
    derivative = cauchy_green_derivative(CAGE, CONTROLS[index]) @ u
    position = cauchy_green(CAGE, CONTROLS) @ u
    tolerance = 1e-8 if exact else 1e-4
    assert np.abs(derivative - rotation).max() < tolerance
    assert np.abs(position - targets).max() < tolerance


def test_one_control_with_a_derivative_target_is_a_similarity_about_it():
    r = np.array([0.2 - 0.1j])
    deformer = bind("p2p", CAGE, POINTS, control_points=r, derivative_targets=[0], dtype=np.complex128)
    rotation = 1.5 * np.exp(1j)
    moved = deformer.deform([0.5 + 0.5j], derivatives=[rotation])
    assert np.abs(moved - (0.5 + 0.5j + rotation * (POINTS - r[0]))).max() < 1e-8
    assert np.abs(deformer.deform(r) - POINTS).max() < 1e-9  # derivatives default to 1


def test_default_smoothness_follows_a_drag_closely_and_keeps_the_map_smooth_and_local():
    """On a shape with arms, a dragged arm control lands within a few percent of
    its target, the map does not fold, and the other arm barely moves."""
    cage = u_shape(16)
    controls = np.array([0.65 + 1.8j, 0.65 + 0.25j, 1.5 + 0.2j, 2.35 + 0.25j, 2.35 + 1.8j])
    targets = controls.copy()
    drag = 0.4 + 0.2j
    targets[0] += drag
    N = p2p_correction(cage, controls)
    z = interior_points(np.random.default_rng(3), cage, 3000)
    u = N @ targets
    landed = cauchy_green(cage, controls) @ u
    assert np.abs(landed - targets).max() < 0.05 * abs(drag)
    assert np.abs(cauchy_green_derivative(cage, z) @ u).min() > 0.2  # no fold
    other_arm = z[(z.real > 1.8) & (z.imag > 1.2)]
    moved = np.abs(cauchy_green(cage, other_arm) @ u - other_arm)
    assert moved.max() < 0.1 * abs(drag)


def test_bad_parameters_are_refused_with_a_message():
    with pytest.raises(ValueError, match="exact=True"):
        p2p_correction(CAGE, CONTROLS, smoothness=0)
    with pytest.raises(ValueError, match="smoothness"):
        p2p_correction(CAGE, CONTROLS, smoothness=float("nan"))
    with pytest.raises(ValueError, match="smoothness must be a number"):
        p2p_correction(CAGE, CONTROLS, smoothness="soft")
    with pytest.raises(ValueError, match="indices must lie"):
        p2p_correction(CAGE, CONTROLS, derivative_targets=[9])
    with pytest.raises(ValueError, match="outside"):
        p2p_correction(CAGE, [0, 5.0])
    with pytest.raises(ValueError, match="coincide"):
        p2p_correction(CAGE, [0.1, 0.1, 0.3j])
    with pytest.raises(ValueError, match="constraints but only"):
        p2p_correction(blob(5), interior_points(RNG, blob(5), 6), exact=True)
