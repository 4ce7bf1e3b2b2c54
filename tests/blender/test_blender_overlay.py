"""Issue 4, item 6: the distortion overlay (local scale |g'| as a colour attribute, folds flagged).

References are computed here: finite differences of the deformed vertex
positions on the grid, finite differences of the source-tree core's map (not
its derivative coordinates), and triangle orientations of the deformed mesh.
"""

import bpy
import numpy as np
import pytest

import blender_scene as bs

SQUARE = [(-1.5, -1.5), (1.5, -1.5), (1.5, 1.5), (-1.5, 1.5)]
SPACING = 0.1  # grid of size 2 with 20 subdivisions


def _attribute(obj, name, field, width):
    data = obj.data.attributes[name].data
    values = np.empty(len(data) * width, np.float32)
    data.foreach_get(field, values)
    return values.reshape(-1, width) if width > 1 else values


def _scale(obj):
    return _attribute(obj, "complex_deform_scale", "value", 1)


def _colors(obj):
    return _attribute(obj, "complex_deform_distortion", "color", 4)


def _move_cage(cage, moves):
    points = cage.data.splines[0].points
    for index, (x, y) in moves.items():
        points[index].co = (x, y, 0.0, 1.0)
    bpy.context.view_layer.update()


def _bound(method="CAUCHY_GREEN", subdivisions=20):
    plane = bs.grid(subdivisions=subdivisions)
    cage = bs.poly_cage(SQUARE)
    reference = bs.Reference(plane, cage, method=method.lower(), cage=cage)
    assert bs.bind(plane, cage=cage, method=method) == {"FINISHED"}
    plane.complex_deform.show_distortion = True
    return plane, cage, reference


def _core_scale(reference, targets, step=1e-4):
    """|g'| by central differences of the source-tree core's map (not its derivative coordinates)."""
    from complex_deform import core

    maps = [core.bind(reference.method, reference.cage_xy, reference.rest_xy + d, reference.controls_xy,
                      dtype=np.complex128, **reference.params) for d in (step, -step)]
    return np.abs(maps[0].deform(targets) - maps[1].deform(targets)) / (2 * step)


def _grid_neighbours(rest_xy):
    """Index pairs (left, right) and (below, above) one grid step apart, for interior vertices."""
    where = {(round(z.real / SPACING), round(z.imag / SPACING)): i for i, z in enumerate(rest_xy)}
    centre, pairs = [], []
    for (i, j), index in where.items():
        around = [where.get(k) for k in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1))]
        if None not in around:
            centre.append(index)
            pairs.append(around)
    return np.array(centre), np.array(pairs)


def _flipped_vertices(obj, rest_xy):
    """Vertices of triangles whose orientation in the plane differs from the rest (computed here)."""
    mesh = obj.data
    mesh.calc_loop_triangles()
    triangles = np.array([t.vertices[:] for t in mesh.loop_triangles])
    now = bs.data_positions(obj)
    now = now[:, 0] + 1j * now[:, 1]

    def orientation(z):
        a, b, c = z[triangles[:, 0]], z[triangles[:, 1]], z[triangles[:, 2]]
        return np.sign(((b - a).conjugate() * (c - a)).imag)

    return np.unique(triangles[orientation(now) != orientation(rest_xy)])


def test_scale_matches_finite_differences(scene):
    plane, cage, reference = _bound()
    moves = {2: (2.1, 1.9), 0: (-1.2, -1.0)}  # stretch one corner out, push the opposite one in
    _move_cage(cage, moves)
    scale = _scale(plane)
    assert scale.min() < 0.95 and scale.max() > 1.1  # both shrink and growth happen

    # Finite differences of the deformed mesh on its own grid (the plane is the cage's XY).
    now = bs.data_positions(plane)
    now = now[:, 0] + 1j * now[:, 1]
    centre, around = _grid_neighbours(reference.rest_xy)
    by_x = np.abs(now[around[:, 1]] - now[around[:, 0]]) / (2 * SPACING)
    by_y = np.abs(now[around[:, 3]] - now[around[:, 2]]) / (2 * SPACING)
    np.testing.assert_allclose(by_x, by_y, rtol=0.05)  # conformal: the same scale in every direction
    np.testing.assert_allclose(scale[centre], (by_x + by_y) / 2, rtol=0.04)

    # Central differences of the core's map itself, at a step far below the grid's.
    targets = reference.cage_xy.copy()
    for index, (x, y) in moves.items():
        targets[index] = x + 1j * y
    np.testing.assert_allclose(scale, _core_scale(reference, targets), rtol=2e-3)


def test_colour_ramp_is_white_at_one_red_when_growing_blue_when_shrinking(scene):
    plane, cage, _reference = _bound(subdivisions=8)
    assert np.allclose(_colors(plane), 1.0)  # bound, not yet moved: the identity, white everywhere
    _move_cage(cage, {2: (2.1, 1.9), 0: (-1.2, -1.0)})
    scale, rgba = _scale(plane), _colors(plane)
    grow, shrink = scale > 1.01, scale < 0.99
    assert grow.any() and shrink.any()
    for range_ in (0.3, 3.0):  # the default (saturating at 1.3x and 1/1.3x), and 4x and 1/4
        plane.complex_deform.distortion_range = range_
        rgba = _colors(plane)
        t = np.clip(np.log(scale) / np.log(1 + range_), -1, 1)
        np.testing.assert_allclose(rgba[grow], np.column_stack([np.ones(grow.sum()), 1 - t[grow], 1 - t[grow],
                                                               np.ones(grow.sum())]), atol=1e-5)
        np.testing.assert_allclose(rgba[shrink, 2], 1.0)
        np.testing.assert_allclose(rgba[shrink, 0], 1 + t[shrink], atol=1e-5)


def _green(obj):
    return np.all(_colors(obj) == (0.0, 1.0, 0.0, 1.0), axis=1)


@pytest.mark.parametrize("method, moves", [
    # Conformal: the map cannot flip a small triangle, it folds where g' vanishes (the two top corners
    # swapped: a critical point at the top edge's middle).
    ("CAUCHY_GREEN", {2: (-1.5, 1.5), 3: (1.5, 1.5)}),
    # Mean value: the top-right corner dragged across the square flips triangles.
    ("MEAN_VALUE", {2: (-0.5, -0.3)}),
])
def test_a_cage_pulled_through_itself_is_flagged_as_a_fold(scene, method, moves):
    plane, cage, reference = _bound(method)
    _move_cage(cage, moves)
    flipped = np.isin(np.arange(len(plane.data.vertices)), _flipped_vertices(plane, reference.rest_xy))
    if method == "CAUCHY_GREEN":
        targets = reference.cage_xy.copy()
        for index, (x, y) in moves.items():
            targets[index] = x + 1j * y
        vanishing = _core_scale(reference, targets) < 0.05
    else:
        vanishing = np.zeros_like(flipped)
    folded = flipped | vanishing
    assert folded.sum() > 0
    np.testing.assert_array_equal(_green(plane), folded)


def test_no_fold_without_one(scene):
    plane, cage, _reference = _bound(subdivisions=8)
    _move_cage(cage, {2: (1.9, 1.7)})
    assert not _green(plane).any()


def test_non_conformal_methods_use_area_ratios(scene):
    plane, cage, _reference = _bound(method="MEAN_VALUE", subdivisions=6)
    _move_cage(cage, {index: (2 * x, y) for index, (x, y) in enumerate(SQUARE)})  # stretch x by 2
    # Mean-value coordinates reproduce affine maps: every area doubles, lengths scale by sqrt(2) on average.
    np.testing.assert_allclose(_scale(plane), np.sqrt(2), rtol=1e-5)


def test_toggle_and_disable(scene):
    plane, cage, _reference = _bound(subdivisions=6)
    _move_cage(cage, {2: (2.1, 1.9)})
    assert not np.allclose(_scale(plane), 1)
    plane.complex_deform.enabled = False
    scene.frame_set(scene.frame_current)
    assert np.allclose(_scale(plane), 1) and np.allclose(_colors(plane), 1)  # the rest shape: white
    plane.complex_deform.enabled = True
    scene.frame_set(scene.frame_current)
    plane.complex_deform.show_distortion = False
    assert "complex_deform_distortion" not in plane.data.attributes
    assert "complex_deform_scale" not in plane.data.attributes
    plane.complex_deform.show_distortion = True  # drawn at once, without waiting for a change
    assert not np.allclose(_scale(plane), 1)
    bs.activate(plane)
    assert bpy.ops.complex_deform.unbind() == {"FINISHED"}
    assert "complex_deform_distortion" not in plane.data.attributes


@pytest.mark.parametrize("method", ["P2P"])
def test_control_point_method_uses_the_derivative_coordinates(scene, method):
    plane = bs.grid(subdivisions=10)
    cage = bs.poly_cage(SQUARE)
    collection, empties = bs.empties([(-0.8, -0.8, 0), (0.8, -0.8, 0), (0.0, 0.8, 0)])
    reference = bs.Reference(plane, cage, method="p2p", cage=cage, controls=empties, smoothness=0.05)
    assert bs.bind(plane, cage=cage, controls=collection, method=method, smoothness=0.05) == {"FINISHED"}
    plane.complex_deform.show_distortion = True
    empties[2].location = (0.3, 1.1, 0)
    bpy.context.view_layer.update()
    targets = reference.controls_xy.copy()
    targets[2] = 0.3 + 1.1j
    np.testing.assert_allclose(_scale(plane), _core_scale(reference, targets), rtol=2e-3)
