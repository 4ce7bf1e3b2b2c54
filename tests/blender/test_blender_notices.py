"""A word wherever something does not happen: each notice appears in its situation and goes when fixed."""

import bpy
import numpy as np

import blender_scene as bs


def _plane_cage_controls():
    plane = bs.grid(subdivisions=10)
    cage = bs.bezier_circle(radius=2.0)
    collection, empties = bs.empties([(-0.5, 0.0, 0.0), (0.5, 0.0, 0.0), (0.0, 0.6, 0.0)])
    return plane, cage, collection, empties


def test_controls_unused_by_a_cage_method_are_named_until_a_control_method_is_picked(scene):
    plane, cage, collection, _ = _plane_cage_controls()
    settings = plane.complex_deform
    settings.cage, settings.method = cage, "CAUCHY_GREEN"
    assert settings.notice == ""  # no Controls: nothing to say
    settings.controls = collection
    assert "Controls are not used" in settings.notice and "Cauchy" in settings.notice
    assert "Point to Point" in settings.notice  # and how to use them
    settings.method = "P2P"
    assert settings.notice == ""


def test_a_baked_cache_that_overrides_the_live_deformation_is_named(scene, tmp_path):
    plane, cage, collection, empties = _plane_cage_controls()
    assert bs.bind(plane, cage=cage, controls=collection, method="P2P") == {"FINISHED"}
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "shot.blend"))
    bs.activate(plane)
    assert bpy.ops.complex_deform.bake(format="PC2") == {"FINISHED"}
    assert "baked cache" in plane.complex_deform.notice and "overrides" in plane.complex_deform.notice
    plane.modifiers["Complex Deform Cache"].show_viewport = False
    assert plane.complex_deform.notice == ""


def test_binding_where_the_inputs_are_animated_warns_and_at_start_frame_binds_the_start_pose(scene, capfd):
    plane, cage, collection, empties = _plane_cage_controls()
    settings = plane.complex_deform
    settings.cage, settings.controls, settings.method = cage, collection, "P2P"
    start = empties[0].location.copy()
    empties[0].keyframe_insert("location", frame=1)
    empties[0].location.x += 0.3
    empties[0].keyframe_insert("location", frame=10)
    scene.frame_start, scene.frame_end = 1, 10
    scene.frame_set(6)
    bs.activate(plane)
    assert bpy.ops.complex_deform.bind() == {"FINISHED"}
    out = capfd.readouterr().out
    assert "Bound at frame 6" in out and "animated" in out and "At Start Frame" in out
    moved_rest = bs.data_positions(plane)
    assert bpy.ops.complex_deform.rebind(at_start_frame=True) == {"FINISHED"}
    assert scene.frame_current == 6  # the frame is given back
    scene.frame_set(1)  # at the start frame the plane shows its rest shape: the start pose is the rest
    np.testing.assert_allclose(bs.data_positions(plane), moved_rest, atol=1e-5)
    assert (empties[0].location - start).length < 1e-6


def test_binding_at_the_start_frame_or_without_animation_says_nothing_of_it(scene, capfd):
    plane, cage, collection, empties = _plane_cage_controls()
    scene.frame_set(5)  # not the start frame, but nothing is animated
    assert bs.bind(plane, cage=cage, controls=collection, method="P2P") == {"FINISHED"}
    assert "animated" not in capfd.readouterr().out
