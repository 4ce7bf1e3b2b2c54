"""Szegő correction: precision, best boundary fit, and a well-conditioned solve."""

import numpy as np
import pytest

from complex_deform.core import bind, cauchy_green, szego_correction
from complex_deform.core.geometry import make_cage
from complex_deform.core.sampling import boundary_samples
from polygons import blob, interior_points, u_shape

RNG = np.random.default_rng(7)


def boundary_misfit(cage, u, target, samples_per_edge=40):
    """Arc-length integral of |g - f|^2 by a fine quadrature independent of the solve's."""
    inside = make_cage(cage)
    samples = boundary_samples(inside, samples_per_edge)
    g = cauchy_green(cage, samples.points) @ u
    f = inside.to_caller(samples.H) @ target  # H's columns are the internal vertices
    return float(np.sum(samples.weights * np.abs(g - f) ** 2))


@pytest.mark.parametrize("cage", [u_shape(40), blob(272)], ids=["u_shape", "blob272"])
def test_rows_sum_to_one_and_the_cage_is_reproduced(cage):
    M = szego_correction(cage)
    assert M.shape == (cage.size, cage.size)
    assert np.abs(M.sum(axis=1) - 1).max() < 1e-10
    assert np.abs(M @ cage - cage).max() < 1e-10


def test_the_solve_does_not_square_the_condition_number():
    # On this cage the normal equations C*C lose about 1e-7 in M z = z; QR keeps 1e-11.
    cage = make_cage(u_shape(40))
    samples = boundary_samples(cage, 8)
    A = np.sqrt(samples.weights)[:, None] * cauchy_green(cage, samples.points)
    B = np.sqrt(samples.weights)[:, None] * samples.H
    normal = np.linalg.solve(A.conj().T @ A, A.conj().T @ B)
    assert np.abs(normal @ cage.vertices - cage.vertices).max() > 1e-9  # the test can tell
    M = szego_correction(cage)
    assert np.abs(M @ cage.vertices - cage.vertices).max() < 1e-10


@pytest.mark.parametrize("seed", range(4))
def test_boundary_misfit_never_exceeds_cauchy_green(seed):
    rng = np.random.default_rng(seed)
    cage = u_shape(10)
    bent = cage * np.exp(0.3j * cage.real / 3) + 0.03 * (rng.normal(size=cage.size) + 1j * rng.normal(size=cage.size))
    M = szego_correction(cage)
    szego = boundary_misfit(cage, M @ bent, bent)
    plain = boundary_misfit(cage, bent, bent)
    assert szego <= plain
    assert szego < 0.8 * plain  # and by a clear margin on a bent cage


def test_szego_is_the_best_fit_in_the_cauchy_green_subspace():
    cage = blob(16, lobes=3)
    target = cage + 0.2 * (RNG.normal(size=16) + 1j * RNG.normal(size=16))
    best = boundary_misfit(cage, szego_correction(cage) @ target, target, samples_per_edge=8)
    for _ in range(5):
        nudge = 1e-3 * (RNG.normal(size=16) + 1j * RNG.normal(size=16))
        other = boundary_misfit(cage, szego_correction(cage) @ target + nudge, target, samples_per_edge=8)
        assert other > best


def test_clockwise_cage_gives_the_same_coordinates_in_caller_order():
    cage = u_shape(6)
    z = interior_points(RNG, cage, 20)
    ccw = cauchy_green(cage, z) @ szego_correction(cage)
    cw = cauchy_green(cage[::-1], z) @ szego_correction(cage[::-1])
    assert np.abs(cw[:, ::-1] - ccw).max() < 1e-12


def test_bound_szego_deformer_matches_the_definition():
    cage = u_shape(6)
    z = interior_points(RNG, cage, 200)
    target = cage * np.exp(0.2j) + 0.1 * RNG.normal(size=cage.size)
    deformer = bind("szego", cage, z, dtype=np.complex128)
    expected = cauchy_green(cage, z) @ (szego_correction(cage) @ target)
    assert np.abs(deformer.deform(target) - expected).max() < 1e-12
    with pytest.raises(ValueError, match="samples_per_edge"):
        szego_correction(cage, samples_per_edge=0)
