"""core.depth: a point takes the depth of the controls that move it, shape-aware."""

import numpy as np
import pytest

from complex_deform.core import bind, depth

from polygons import u_shape


def test_weights_are_a_partition_of_unity_and_favour_the_near_control():
    cage = np.array([0, 4, 4 + 1j, 1j])
    controls = np.array([0.5 + 0.5j, 3.5 + 0.5j])
    points = np.linspace(0.5, 3.5, 40) + 0.5j  # from one control to the other
    weights = depth.influence(cage, points, controls)
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-12)
    assert (weights >= 0).all()
    assert weights[0, 0] > 0.99 and weights[-1, 1] > 0.99  # at each control, its own depth
    assert np.all(np.diff(weights[:, 0]) <= 1e-9)  # fading monotonically from one to the other


def test_depth_follows_the_shape_not_the_straight_line():
    """U-shape: a point in the right arm near the left arm's control still takes the right arm's depth."""
    cage = u_shape()  # arms x < 1.3 and x > 1.7, the gap between them up to y = 2
    controls = [1.0 + 1.8j, 2.9 + 1.0j, 1.5 + 0.25j]  # left arm's top, right arm, the base
    point = 1.75 + 1.8j  # in the right arm by the gap: nearest, in a straight line, to the left arm's control
    assert np.argmin(np.abs(point - np.array(controls))) == 0
    in_front = [1.0, 0.0, 0.0]  # only the left arm is brought forward
    assert depth.point_depths(depth.influence(cage, [point], controls), in_front)[0] < 0.05
    assert depth.point_depths(depth.influence(None, [point], controls), in_front)[0] > 0.5  # straight line
    # The order comes from the bound P2P map itself: the left arm's control hardly moves this point.
    strength = np.abs(bind("p2p", cage, [point], controls, dtype=np.complex128).matrix)[0]
    assert strength[0] < strength[1:].min()


def test_one_control_gives_its_depth_everywhere_and_none_gives_nothing():
    cage = np.array([0, 2, 2 + 2j, 2j])
    points = np.array([0.5 + 0.5j, 1.5 + 1.5j])
    np.testing.assert_allclose(depth.point_depths(depth.influence(cage, points, [1 + 1j]), [3.0]), 3.0)
    assert depth.influence(cage, points, []).shape == (2, 0)


def test_without_a_cage_inverse_distance_weights():
    controls = np.array([0, 10])
    points = np.array([1, 5, 9])
    weights = depth.influence(None, points, controls, sharpness=1)
    inverse = 1 / np.abs(points[:, None] - controls[None, :])
    np.testing.assert_allclose(weights, inverse / inverse.sum(axis=1, keepdims=True))


def test_bad_depths_are_refused():
    weights = depth.influence(None, [1, 2], [0, 3])
    with pytest.raises(ValueError, match="one per control"):
        depth.point_depths(weights, [1.0])
    with pytest.raises(ValueError, match="finite"):
        depth.point_depths(weights, [1.0, np.nan])
