"""Bindings match the cage and controls by the objects themselves: renames change nothing."""

import bpy
import numpy as np
import pytest

import blender_scene as bs


def _animated(scene, method):
    plane = bs.grid(subdivisions=14)
    cage = bs.bezier_circle(radius=2.2)
    collection, empties = bs.empties([(-0.8, -0.7, 0), (0.8, -0.7, 0), (0.0, 0.9, 0), (0.1, 0.0, 0)])
    assert bs.bind(plane, cage=cage, controls=collection, method=method) == {"FINISHED"}
    point = cage.data.splines[0].bezier_points[1]
    point.keyframe_insert("co", frame=1)
    point.co.x += 0.4
    point.keyframe_insert("co", frame=10)
    empties[2].keyframe_insert("location", frame=1)
    empties[2].location.x += 0.3
    empties[2].location.y += 0.2
    empties[2].keyframe_insert("location", frame=10)
    return plane, cage, collection, empties


@pytest.mark.parametrize("method", ["P2P", "SZEGO", "MLS_SIMILARITY"])
def test_renaming_every_object_and_collection_leaves_frame_10_identical(scene, method):
    plane, cage, collection, empties = _animated(scene, method)
    scene.frame_set(10)
    expected = bs.data_positions(plane)
    scene.frame_set(1)
    assert np.abs(bs.data_positions(plane) - expected).max() > 0.01  # the animation moves it

    # In reverse order of the old names: the sorted-by-name order is now reversed too.
    for index, empty in enumerate(empties):
        empty.name = f"zz {len(empties) - index}"
    collection.name = "Renamed Controls"
    cage.name, plane.name = "Renamed Cage", "Renamed Plane"
    scene.frame_set(10)
    assert plane.complex_deform.last_error == ""
    np.testing.assert_array_equal(bs.data_positions(plane), expected)


def test_a_linked_namesake_does_not_collide(scene):
    """An object named like a bound control, but another datablock, is not taken for it."""
    plane, _cage, collection, empties = _animated(scene, "P2P")
    scene.frame_set(10)
    expected = bs.data_positions(plane)
    old_name = empties[0].name
    empties[0].name = "moved away"
    stranger = bpy.data.objects.new(old_name, None)  # takes the freed name, outside Controls
    scene.collection.objects.link(stranger)
    stranger.location = (5, 5, 0)
    scene.frame_set(1)
    scene.frame_set(10)
    assert plane.complex_deform.last_error == ""
    np.testing.assert_array_equal(bs.data_positions(plane), expected)
