"""MeshImage: a linear deformer and an affine map into 3-D as one real product, against the
deformer's own complex128 product carried through the affine map in float64."""

import numpy as np
import pytest

from complex_deform.core import bind, mesh_image
from complex_deform.core.mesh_image import MeshImage
from benchmarks.bench_core import lady_cage, points_inside
from polygons import blob, interior_points

RNG = np.random.default_rng(5)
CAGE = blob(24)
POINTS = interior_points(RNG, CAGE, 1500)
CONTROLS = POINTS[:6]
CASES = {  # method, its cage, its controls, bind parameters
    "p2p": (CAGE, CONTROLS, {}),
    "p2p with a Fixed rotation": (CAGE, CONTROLS, {"derivative_targets": np.array([0, 0, 1, 0, 0, 0], bool)}),
    "mls_similarity": (None, CONTROLS, {}),
    "mls_affine": (None, CONTROLS, {}),  # a real matrix
    "cauchy_green": (CAGE, None, {}),
    "mean_value": (CAGE, None, {}),  # a real matrix
}


def _affine():
    linear = RNG.normal(size=(2, 3))
    constant = RNG.normal(size=(POINTS.size, 3))
    return linear, constant


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
@pytest.mark.parametrize("far", [0.0, 1e4 + 3e3j], ids=["near", "far from the origin"])
@pytest.mark.parametrize("composed", [True, False], ids=["W", "the matrix, then the map"])
def test_positions_equal_the_product_carried_through_the_affine_map(case, far, composed, monkeypatch):
    monkeypatch.setattr(mesh_image, "MAX_BYTES", 2**40 if composed else 0)
    cage, controls, params = CASES[case]
    method = case.split()[0]
    cage = None if cage is None else cage + far
    controls = None if controls is None else controls + far
    deformer = bind(method, cage, POINTS + far, controls, **params)
    assert mesh_image.supports(deformer)
    rest = deformer.rest_targets
    linear, constant = _affine()
    derivatives = np.ones(deformer.n_derivatives, complex) if deformer.n_derivatives else None
    image = MeshImage(deformer, linear, constant, deformer.input_vector(rest, derivatives))
    assert (image.weights_t is not None) == composed
    size = np.ptp(POINTS.real)
    for _ in range(5):
        targets = rest + 0.1 * size * (RNG.normal(size=rest.size) + 1j * RNG.normal(size=rest.size))
        if derivatives is not None:
            derivatives = np.exp(1j * RNG.normal(size=deformer.n_derivatives))
        moved = deformer.deform(targets, derivatives).astype(np.complex128)
        expected = moved.real[:, None] * linear[0] + moved.imag[:, None] * linear[1] + constant
        got = image.positions(deformer.input_vector(targets, derivatives))
        assert got.dtype == np.float32 and got.shape == (POINTS.size, 3)
        scale = np.abs(linear).max() * size
        # float32 storage (the deformer's own complex64 product is as far from complex128), and the
        # float32 positions' own rounding where they are far from the origin
        rounding = 2 * np.finfo(np.float32).eps * np.abs(expected).max()
        assert np.abs(got - expected).max() < 2e-5 * scale + rounding, case


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_a_flat_plane_adds_the_product_onto_its_positions_as_complex_numbers(case):
    """A plane turned, scaled and moved in its binding's plane (the map's rows as a rotation gives
    them, rounding included): the inputs are turned instead, and no W is built however small."""
    cage, controls, params = CASES[case]
    deformer = bind(case.split()[0], cage, POINTS, controls, **params)
    angle, scale = 0.7, 2.5
    linear = scale * np.array([[np.cos(angle), np.sin(angle), 0.0], [-np.sin(angle), np.cos(angle), 0.0]])
    linear[1, 0] += 1e-16  # (a product of matrices: -sin is not exactly the other entry)
    constant = RNG.normal(size=(POINTS.size, 3))
    derivatives = np.ones(deformer.n_derivatives, complex) if deformer.n_derivatives else None
    image = MeshImage(deformer, linear, constant, deformer.input_vector(deformer.rest_targets, derivatives))
    assert image.turn is not None and image.weights_t is None
    size = np.ptp(POINTS.real)
    for _ in range(3):
        targets = deformer.rest_targets + 0.1 * size * (RNG.normal(size=deformer.n_targets) + 1j * RNG.normal(
            size=deformer.n_targets))
        moved = deformer.deform(targets, derivatives).astype(np.complex128)
        expected = moved.real[:, None] * linear[0] + moved.imag[:, None] * linear[1] + constant
        got = image.positions(deformer.input_vector(targets, derivatives))
        assert got.dtype == np.float32 and got.shape == (POINTS.size, 3)
        assert np.abs(got - expected).max() < 2e-5 * scale * size, case
    tilted = linear.copy()
    tilted[0, 2] = 1e-3  # out of the plane: the general form
    assert MeshImage(deformer, tilted, constant, deformer.rest_targets if derivatives is None else
                     deformer.input_vector(deformer.rest_targets, derivatives)).turn is None


def test_deformers_that_are_not_one_uncompressed_product_are_not_supported():
    assert not mesh_image.supports(bind("p2p_rigid", CAGE, POINTS, CONTROLS))
    assert not mesh_image.supports(bind("mls_rigid", None, POINTS, CONTROLS))
    cage = lady_cage()  # the paper's 272 points, as test_compressed binds it
    compressed = bind("cauchy_green", cage, points_inside(cage, 12321))
    assert compressed.compressed is not None and not mesh_image.supports(compressed)
    big = bind("cauchy_green", blob(200), interior_points(RNG, blob(200), 2000), compress=False)
    linear, constant = np.eye(2, 3), np.zeros(3)
    assert MeshImage(big, linear, constant, big.rest_targets).weights_t is None  # W would be 9.6 MB
    with pytest.raises(ValueError):
        MeshImage(bind("p2p_rigid", CAGE, POINTS, CONTROLS), np.eye(2, 3), np.zeros(3), CONTROLS)
