"""AffineImage: one float32 product against the complex128 map carried by T in float64."""

import numpy as np
import pytest

from complex_deform.core import bind
from complex_deform.core.affine_image import MAX_COLUMNS, AffineImage, supports
from polygons import blob, interior_points

RNG = np.random.default_rng(7)
CAGE = blob(24)
POINTS = interior_points(RNG, CAGE, 500)
CONTROLS = np.array([0.2, -0.3j, 0.1 + 0.4j, -0.35 + 0.05j])


def random_affine(m):
    """A rotated, scaled, tilted plane -> object map, and a per-point normal offset as its constant."""
    linear = RNG.normal(size=(2, 3))
    constant = RNG.normal(size=3) + RNG.normal(size=(m, 1)) * RNG.normal(size=3) * 0.01
    return linear, constant


def reference(deformer, targets, derivatives, linear, constant):
    """The public complex128 map, then T in float64 (an independent route)."""
    moved = deformer.deform(targets, derivatives)
    return np.column_stack([moved.real, moved.imag]) @ linear + constant


def check(deformer, targets, derivatives=None, offset=0j):
    linear, constant = random_affine(deformer.n_points)
    image = AffineImage(deformer, linear, constant)
    got = image.positions(deformer.input_vector(targets, derivatives))
    want = reference(deformer, targets, derivatives, linear, constant)
    assert got.dtype == np.float32 and got.shape == (deformer.n_points, 3)
    size = np.ptp(CAGE.real) * np.abs(linear).max()
    # float32 storage and output: a few ulps of the result's size (plus the centre's distance)
    scale = size + np.abs(want).max()
    assert np.abs(got - want).max() <= 2e-6 * scale, np.abs(got - want).max() / scale
    return got, want


@pytest.mark.parametrize("method", ["cauchy_green", "szego"])
def test_cage_methods_match_the_complex_product(method):
    deformer = bind(method, CAGE, POINTS)
    check(deformer, CAGE * np.exp(0.3j) * 1.2 + (0.5 - 0.2j) + 0.02 * RNG.normal(size=CAGE.size))


def test_p2p_with_derivative_targets_and_a_lone_control_offset():
    deformer = bind("p2p", CAGE, POINTS, CONTROLS, derivative_targets=[0, 2])
    check(deformer, CONTROLS + 0.1 * RNG.normal(size=CONTROLS.size), np.array([np.exp(0.4j), 1.3]))
    lone = bind("p2p", CAGE, POINTS, [0.1])  # one control: its offset carries the points
    assert lone.offset is not None
    check(lone, [0.3 - 0.1j])


@pytest.mark.parametrize("method", ["mean_value", "mls_affine"])
def test_real_matrices_match_their_product(method):
    if method == "mean_value":
        deformer = bind(method, CAGE, POINTS)
        targets = CAGE * 0.9 + 0.05 * RNG.normal(size=CAGE.size)
    else:
        deformer = bind(method, None, POINTS, CONTROLS)
        targets = CONTROLS + 0.05 * RNG.normal(size=CONTROLS.size)
    assert not np.iscomplexobj(deformer.matrix)
    check(deformer, targets)


def test_far_from_the_origin_keeps_the_digits_of_the_shape():
    far = 1e4 * (1 + 1j)  # the cage 1e4 of its size away: float32 keeps ~1e-3 of the size there
    deformer = bind("cauchy_green", CAGE + far, POINTS + far)
    linear = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    constant = -np.array([far.real, far.imag, 0.0])  # the mesh's own origin sits at the cage
    targets = CAGE * np.exp(0.2j) + far
    got = AffineImage(deformer, linear, constant).positions(deformer.input_vector(targets))
    want = reference(deformer, targets, None, linear, constant)
    assert np.abs(got - want).max() < 1e-5 * np.ptp(CAGE.real)


def test_points_outside_the_cage_follow_their_row_sums():
    outside = np.concatenate([POINTS[:50], [3.0 + 0j, -2.5 + 1j]])  # two points far outside
    deformer = bind("cauchy_green", CAGE, outside, allow_outside=True)
    assert isinstance(deformer.row_sum, np.ndarray)
    check(deformer, CAGE + 0.4)


def test_what_it_does_not_take_is_said():
    assert not supports(bind("mls_rigid", None, POINTS, CONTROLS))  # not one product
    big = bind("cauchy_green", blob(MAX_COLUMNS + 1), interior_points(RNG, blob(MAX_COLUMNS + 1), 20))
    assert not supports(big)
    with pytest.raises(ValueError, match="uncompressed matrix deformer"):
        AffineImage(big, np.eye(2, 3), np.zeros(3))
