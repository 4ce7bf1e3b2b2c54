"""Bind captures the rest in the cage's plane; live edits; bad input changes nothing."""

import bpy
import numpy as np
import pytest

import blender_scene as bs

TOL = 2e-5


def test_bind_with_object_transforms_preserves_normal_component(scene):
    plane = bs.grid(location=(0.3, -0.2, 0.5), rotation=(0.4, 0.2, 0.3), scale=(0.7, 0.9, 1.1))
    # Bend the plane out of its plane: the component along the cage normal must survive.
    for v in plane.data.vertices:
        v.co.z = 0.3 * np.sin(3 * v.co.x) * np.cos(2 * v.co.y)
    cage = bs.bezier_circle(radius=2.5, location=(0.2, 0.1, 0.4), rotation=(0.5, 0.1, 0.2), scale=(1.3, 1.3, 1.3))
    rest = bs.data_positions(plane)
    ref = bs.Reference(plane, cage, "cauchy_green", cage=cage)
    assert bs.bind(plane, cage=cage, method="CAUCHY_GREEN") == {"FINISHED"}
    settings = plane.complex_deform
    assert settings.is_bound and settings.vertex_count == len(rest) and settings.cage_count == 48
    assert settings.last_error == ""
    # Right after bind the mesh is still at rest.
    assert np.abs(bs.positions(plane) - rest).max() < TOL

    # Edit the cage in object mode (its points and its object transform).
    points = cage.data.splines[0].bezier_points
    points[0].co.x -= 0.8
    points[0].handle_left.y += 0.3
    cage.location.z += 0.2
    cage.rotation_euler.z += 0.3
    bpy.context.view_layer.update()  # fires depsgraph_update_post
    got = bs.positions(plane)
    expected = ref.expected(bs.cage_points_world(cage))
    assert np.abs(got - expected).max() < TOL
    assert np.abs(got - rest).max() > 0.05  # it really moved
    # The normal component (cage-frame z) is unchanged.
    frame_inverse = ref.current_frame().inverted()
    normal = [(frame_inverse @ (plane.matrix_world @ bs.Vector(p))).z for p in got]
    assert np.allclose(normal, ref.rest_normal, atol=TOL)


def test_tilting_the_cage_object_carries_the_plane_rigidly(scene):
    """A parent of cage and plane turned 90 degrees about X: the plane turns with it, not flattened."""
    pivot = bpy.data.objects.new("Pivot", None)
    scene.collection.objects.link(pivot)
    plane = bs.grid(location=(0.1, 0.2, 0.0))
    cage = bs.bezier_circle(radius=2.5)
    plane.parent = cage.parent = pivot
    bpy.context.view_layer.update()
    rest_world = np.array([(plane.matrix_world @ v.co)[:] for v in plane.data.vertices])
    assert bs.bind(plane, cage=cage, method="SZEGO") == {"FINISHED"}
    pivot.rotation_euler.x = np.pi / 2
    bpy.context.view_layer.update()
    got_world = np.array([(plane.matrix_world @ bs.Vector(p))[:] for p in bs.positions(plane)])
    turned = rest_world @ np.array(pivot.matrix_world.to_3x3()).T
    assert plane.complex_deform.last_error == ""
    assert np.abs(got_world - turned).max() < 1e-4
    assert np.ptp(got_world[:, 2]) > 1.9  # the 2-wide grid stands up, as the pivot turned it


def test_edit_mode_cage_edits_update_live_without_loops(scene, ext):
    plane = bs.grid()
    cage = bs.bezier_circle(radius=2.2)
    ref = bs.Reference(plane, cage, cage=cage)
    bs.bind(plane, cage=cage)
    bs.activate(cage)
    bpy.ops.object.mode_set(mode="EDIT")
    cage.data.splines[0].bezier_points[1].co.y += 0.7
    cage.data.update_tag()
    calls = []
    evaluate = ext.blender.evaluate
    original = evaluate.update
    evaluate.update = lambda obj, dg: calls.append(obj.name) or original(obj, dg)
    try:
        bpy.context.view_layer.update()
        bpy.context.view_layer.update()  # nothing changed: no write
    finally:
        evaluate.update = original
    expected = ref.expected(bs.cage_points_world(cage))
    bpy.ops.object.mode_set(mode="OBJECT")
    assert np.abs(bs.data_positions(plane) - expected).max() < TOL
    assert len(calls) <= 2  # the edit, then at most one echo of our own write


def _snapshot(plane):
    stored = {k: v for k, v in plane.complex_deform.items() if k.startswith("cd_")}
    return bs.data_positions(plane), stored


@pytest.mark.parametrize("case", [
    "open", "two_points", "two_splines", "self_intersecting", "outside", "controls_outside",
    "no_controls", "non_mesh", "no_cage", "filled",
])
def test_bad_input_reports_and_changes_nothing(scene, case):
    plane = bs.grid(size=2.0)
    square = [(-2, -2), (2, -2), (2, 2), (-2, 2)]
    settings = {"method": "CAUCHY_GREEN"}
    if case == "open":
        settings["cage"] = bs.poly_cage(square, cyclic=False)
    elif case == "two_points":
        settings["cage"] = bs.poly_cage([(-2, -2), (2, 2)])
    elif case == "two_splines":
        cage = bs.poly_cage(square)
        extra = cage.data.splines.new("POLY")
        extra.points.add(2)
        extra.use_cyclic_u = True
        settings["cage"] = cage
    elif case == "self_intersecting":
        settings["cage"] = bs.poly_cage([(-2, -2), (2, 2), (2, -2), (-2, 2)])
    elif case == "outside":
        settings["cage"] = bs.poly_cage([(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)])
    elif case == "controls_outside":
        settings["cage"] = bs.poly_cage(square)
        settings["controls"], _ = bs.empties([(0, 0, 0), (5, 5, 0)])
        settings["method"] = "P2P"
    elif case == "no_controls":
        settings["cage"] = bs.poly_cage(square)
        settings["method"] = "P2P"
    elif case == "no_cage":
        pass
    elif case == "filled":
        settings["cage"] = bs.poly_cage(square)
        settings["cage"].data.dimensions, settings["cage"].data.fill_mode = "2D", "FRONT"
    for key, value in settings.items():
        setattr(plane.complex_deform, key, value)
    if case == "non_mesh":
        bs.activate(bs.poly_cage(square, name="NotAMesh"))
    else:
        bs.activate(plane)
    before = _snapshot(plane)
    with pytest.raises(RuntimeError) as error:  # bpy.ops turns an ERROR report into RuntimeError
        bpy.ops.complex_deform.bind()
    message = str(error.value)
    assert "Cannot bind" in message and len(message) > 40
    if case == "filled":
        assert "set Fill Mode to None" in message
    after = _snapshot(plane)
    assert np.array_equal(before[0], after[0]) and before[1] == after[1]
    assert not plane.complex_deform.is_bound
