"""core.bezier: the linear map from Bézier controls to evaluated points, against de Casteljau's construction."""

import numpy as np
import pytest

from complex_deform.core import bezier

RNG = np.random.default_rng(7)


def de_casteljau(p0, p1, p2, p3, t):
    """The cubic at ``t`` by repeated linear interpolation (no Bernstein polynomials)."""
    a, b, c = p0 + t * (p1 - p0), p1 + t * (p2 - p1), p2 + t * (p3 - p2)
    d, e = a + t * (b - a), b + t * (c - b)
    return d + t * (e - d)


def reference_points(left, points, right, resolution, cyclic, straight):
    n = len(points)
    out = []
    for segment in range(n if cyclic else n - 1):
        end = (segment + 1) % n
        steps = 1 if straight[segment] else resolution
        for j in range(steps):
            out.append(de_casteljau(points[segment], right[segment], left[end], points[end], j / resolution))
    if not cyclic:
        out.append(points[-1])
    return np.array(out)


@pytest.mark.parametrize("cyclic", [True, False])
@pytest.mark.parametrize("resolution", [1, 5, 12])
def test_the_map_gives_de_casteljaus_points(cyclic, resolution):
    n = 9
    points, left, right = (RNG.normal(size=(n, 3)) for _ in range(3))
    straight = RNG.random(n if cyclic else n - 1) < 0.3
    matrix = bezier.evaluation_matrix(n, resolution, cyclic, straight)
    got = matrix @ bezier.stack_controls(left, points, right)
    expected = reference_points(left, points, right, resolution, cyclic, straight)
    assert got.shape == expected.shape
    assert np.abs(got - expected).max() < 1e-12


def test_complex_controls_and_counts():
    n, resolution = 6, 4
    points = np.exp(2j * np.pi * np.arange(n) / n)
    controls = bezier.stack_controls(points * 0.9, points, points * 1.1)
    straight = np.zeros(n, bool)
    straight[2] = True
    counts = bezier.segment_counts(n, resolution, True, straight)
    assert counts.tolist() == [4, 4, 1, 4, 4, 4]
    got = bezier.evaluation_matrix(n, resolution, True, straight) @ controls
    assert got.shape == (counts.sum(),)
    assert np.allclose(got[np.concatenate([[0], np.cumsum(counts)[:-1]])], points)  # each segment starts at its point


def test_bad_arguments_say_what_is_wrong():
    with pytest.raises(ValueError, match="resolution"):
        bezier.evaluation_matrix(4, 0)
    with pytest.raises(ValueError, match="one flag per segment"):
        bezier.evaluation_matrix(4, 3, True, [True])


@pytest.mark.parametrize("method", ["cauchy_green", "szego", "mean_value"])
def test_a_composed_deformer_moves_points_as_the_outline_deformer_does(method):
    from complex_deform.core import bind

    n, resolution = 8, 6
    angles = 2 * np.pi * np.arange(n) / n
    points = 2.0 * np.exp(1j * angles) * (1 + 0.1 * np.cos(3 * angles))
    tangent = np.roll(points, -1) - np.roll(points, 1)
    controls = bezier.stack_controls(points - tangent / 6, points, points + tangent / 6)
    straight = np.zeros(n, bool)
    straight[3] = True
    evaluation = bezier.evaluation_matrix(n, resolution, True, straight)
    outline = evaluation @ controls
    inside = 0.6 * (RNG.random(400) - 0.5 + 1j * (RNG.random(400) - 0.5)) * 2
    deformer = bind(method, outline, inside)
    composed = bezier.compose(deformer, evaluation, outline, rows_per_block=97)  # blocks that do not divide m
    assert composed.matrix.shape == (inside.size, 3 * n)
    assert np.allclose(evaluation @ composed.rest_targets, outline)  # its rest controls evaluate to the rest cage
    moved = controls * (1 + 0.2j) + 0.3 + 0.4 * RNG.normal(size=controls.size) * (1 + 1j)
    size = np.ptp(outline.real)
    expected = deformer.deform(evaluation @ moved)  # today's path: evaluate the curve, then the outline's matrix
    assert np.abs(composed.deform(moved) - expected).max() < 1e-6 * size
    assert np.abs(composed.deform(composed.rest_targets) - deformer.deform(outline)).max() < 1e-6 * size


def test_compose_refuses_what_it_cannot_compose():
    from complex_deform.core import bind

    outline = np.exp(2j * np.pi * np.arange(12) / 12)
    deformer = bind("cauchy_green", outline, np.array([0.1 + 0.1j]))
    with pytest.raises(ValueError, match="cannot compose"):
        bezier.compose(deformer, bezier.evaluation_matrix(5, 2), outline)  # 10 rows for 12 targets
