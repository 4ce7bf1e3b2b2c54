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
