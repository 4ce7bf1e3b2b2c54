"""Bad input raises ValueError with a message a person can act on, never NaN."""

import numpy as np
import pytest

from complex_deform.core import bind, cauchy_green, szego_correction
from polygons import blob, interior_points

SQUARE = np.array([0, 1, 1 + 1j, 1j])
INSIDE = np.array([0.5 + 0.5j, 0.25 + 0.75j])


@pytest.mark.parametrize("cage, message", [
    ([0, 1], "at least 3 vertices"),
    ([0, 1, 1, 1j], "vertices 1 and 2 coincide"),
    ([0, 1, 1 + 1j, 1j, 0], "the last vertex repeats the first"),
    ([0, 1, 2], "zero area"),
    ([0, 1, 1j, 1 + 1j], "intersects itself"),
    ([0, 2, 2 + 2j, 1 - 1j, 2j], "intersects itself"),
    ([0, 1, np.nan], "NaN or infinite"),
    ([0, np.inf, 1j], "NaN or infinite"),
    (np.zeros((4, 3)), "expected a 1-D array"),
])
def test_bad_cages_are_refused(cage, message):
    with pytest.raises(ValueError, match=message):
        cauchy_green(cage, INSIDE)
    with pytest.raises(ValueError, match=message):
        bind("cauchy_green", cage, INSIDE)


def test_nan_points_are_refused():
    with pytest.raises(ValueError, match=r"points: 1 value\(s\) are NaN"):
        cauchy_green(SQUARE, [0.5, np.nan])


def test_points_outside_the_cage_are_refused_by_bind_with_count_and_place():
    with pytest.raises(ValueError, match=r"2 of 4 point\(s\) lie outside the cage \(first: index 1 at \(2, 0.5\)\)"):
        bind("cauchy_green", SQUARE, [0.5 + 0.5j, 2 + 0.5j, 0.2 + 0.2j, -1])
    deformer = bind("cauchy_green", SQUARE, [0.5 + 0.5j, 2 + 0.5j], allow_outside=True)
    assert np.isfinite(deformer.deform(SQUARE)).all()


def test_points_on_the_boundary_bind():
    deformer = bind("cauchy_green", SQUARE, [0, 0.5, 1 + 1j, 0.5j], dtype=np.complex128)
    assert np.abs(deformer.deform(SQUARE) - np.array([0, 0.5, 1 + 1j, 0.5j])).max() < 1e-12


@pytest.mark.parametrize("method", ["p2p", "mls_similarity"])
def test_control_points_outside_or_coincident_are_refused(method):
    with pytest.raises(ValueError, match="control_points: 1 of 2 point"):
        bind(method, SQUARE, INSIDE, control_points=[0.5 + 0.5j, 3j])
    with pytest.raises(ValueError, match="coincide"):
        bind(method, SQUARE, INSIDE, control_points=[0.5 + 0.5j, 0.5 + 0.5j])


def test_targets_of_the_wrong_count_or_shape_are_refused():
    deformer = bind("cauchy_green", SQUARE, INSIDE)
    with pytest.raises(ValueError, match="expected 4 value"):
        deformer.deform(SQUARE[:3])
    with pytest.raises(ValueError, match="expected a 1-D array"):
        deformer.deform(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="NaN"):
        deformer.deform([0, 1, np.nan, 1j])
    with pytest.raises(ValueError, match="bound without derivative_targets"):
        deformer.deform(SQUARE, derivatives=[1])


def test_unknown_method_and_parameters_are_refused():
    with pytest.raises(ValueError, match="method must be one of"):
        bind("green", SQUARE, INSIDE)
    with pytest.raises(ValueError, match="unknown parameter"):
        bind("cauchy_green", SQUARE, INSIDE, smoothness=1)
    with pytest.raises(ValueError, match="driven by the cage alone"):
        bind("szego", SQUARE, INSIDE, control_points=[0.5 + 0.5j])
    with pytest.raises(ValueError, match="dtype"):
        bind("cauchy_green", SQUARE, INSIDE, dtype=np.float32)


def test_a_bind_over_the_memory_limit_refuses_before_allocating():
    cage = blob(272)
    # 10 million points: the complex64 matrix would need ~21 GB; refuse at once.
    points = np.zeros(10_000_000, dtype=np.complex128)
    with pytest.raises(ValueError, match=r"needs \d+ MiB, over the limit"):
        bind("cauchy_green", cage, points, allow_outside=True)
    small = interior_points(np.random.default_rng(0), cage, 1000)
    with pytest.raises(ValueError, match="raise memory_limit"):
        bind("szego", cage, small, memory_limit=1000)
    assert bind("szego", cage, small).nbytes == 1000 * 272 * 8


def test_szego_refuses_bad_sampling():
    with pytest.raises(ValueError, match="positive whole number"):
        szego_correction(SQUARE, samples_per_edge=2.5)
