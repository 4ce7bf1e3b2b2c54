"""Issue 8 item 7: faults that came from outside the deformer are refused or reported, never hidden."""

import bpy
import numpy as np
import pytest

import blender_scene as bs

PACKAGE = "bl_ext.user_default.complex_deform"


def _bound(scene, method="CAUCHY_GREEN"):
    plane = bs.grid()
    cage = bs.bezier_circle(radius=2.2)
    assert bs.bind(plane, cage=cage, method=method) == {"FINISHED"}
    scene.frame_set(1)
    return plane, cage


def _bind_error(plane, **settings) -> str:
    with pytest.raises(RuntimeError) as error:  # bpy.ops turns an ERROR report into RuntimeError
        bs.bind(plane, **settings)
    return str(error.value)


def _linked_back(scene, path, plane, cage):
    """``plane`` and ``cage`` written to the library ``path``, removed, and linked back from it: the plane."""
    names = [plane.name, cage.name]
    bpy.data.libraries.write(str(path), {plane, cage})
    bpy.data.objects.remove(plane)
    bpy.data.objects.remove(cage)
    with bpy.data.libraries.load(str(path), link=True) as (_source, target):
        target.objects = list(names)  # Blender replaces the names in this list by the linked objects
    for obj in target.objects:
        scene.collection.objects.link(obj)
    return target.objects[0]


def test_a_plane_linked_from_a_library_is_refused_at_bind(scene, tmp_path):
    plane = bs.grid(name="LinkedPlane")
    cage = bs.bezier_circle(name="LinkedCage", radius=2.2)
    plane.complex_deform.cage = cage
    linked = _linked_back(scene, tmp_path / "library.blend", plane, cage)
    assert linked.library is not None
    message = _bind_error(linked)
    assert "linked from library" in message and "make it local" in message.lower(), message
    assert not linked.complex_deform.is_bound


def test_a_change_from_outside_the_deformer_pauses_the_plane_and_is_kept(scene):
    plane, cage = _bound(scene)
    point = cage.data.splines[0].bezier_points[0]
    point.co.x -= 0.4
    scene.frame_set(2)
    assert plane.complex_deform.last_error == ""
    # A script (or an applied Displace) writes the positions.
    displaced = bs.data_positions(plane).copy()
    displaced[:, 2] += 0.25
    plane.data.attributes["position"].data.foreach_set("vector", displaced.ravel())
    plane.data.update_tag()
    point.co.x += 0.2
    scene.frame_set(3)
    status = plane.complex_deform.last_error
    assert "changed outside" in status and "Unbind" in status and "Rebind" in status, status
    assert np.array_equal(bs.data_positions(plane), displaced)


def test_unbind_succeeds_on_damaged_rest_data(scene):
    plane, _cage = _bound(scene)
    del plane.complex_deform["cd_xyz"]
    bs.activate(plane)
    assert bpy.ops.complex_deform.unbind() == {"FINISHED"}
    assert not plane.complex_deform.is_bound


def test_the_memory_message_names_the_preference(scene):
    plane = bs.grid()
    cage = bs.bezier_circle(radius=2.2)
    preferences = bpy.context.preferences.addons[PACKAGE].preferences
    preferences.memory_limit = 16
    try:
        message = _bind_error(plane, cage=cage, method="MEAN_VALUE")
    finally:
        preferences.memory_limit = 1024
    assert "Memory Limit in the add-on preferences" in message, message
    assert "memory_limit" not in message, message


def test_a_cage_seen_edge_on_says_zero_area(scene):
    plane = bs.grid()
    curve = bpy.data.curves.new("EdgeOn", "CURVE")
    curve.dimensions = "3D"
    spline = curve.splines.new("POLY")
    corners = [(-2, 0, -2), (2, 0, -2), (2, 0, 2), (-2, 0, 2)]
    spline.points.add(len(corners) - 1)
    for point, (x, y, z) in zip(spline.points, corners):
        point.co = (x, y, z, 1.0)
    spline.use_cyclic_u = True
    cage = bpy.data.objects.new("EdgeOn", curve)
    scene.collection.objects.link(cage)
    message = _bind_error(plane, cage=cage)
    assert "zero area" in message, message


def test_a_cage_scaled_to_zero_is_reported_not_collapsing_the_plane(scene):
    plane, cage = _bound(scene)
    before = bs.data_positions(plane).copy()
    cage.scale = (0.0, 0.0, 0.0)
    scene.frame_set(2)
    status = plane.complex_deform.last_error
    assert "scaled to zero" in status, status
    assert np.array_equal(bs.data_positions(plane), before)


def test_the_soft_constraint_message_names_exact_pins(scene):
    plane = bs.grid()
    cage = bs.bezier_circle(radius=2.2)
    collection, _ = bs.empties([(-0.8, -0.8, 0), (0.8, -0.8, 0), (0.0, 0.9, 0)])
    message = _bind_error(plane, cage=cage, controls=collection, method="P2P", smoothness=0.0, exact_pins=False)
    assert "Exact Pins" in message and "exact=True" not in message, message


def test_a_bound_plane_linked_from_a_library_is_never_reported_restored(scene, tmp_path, capfd):
    plane, cage = _bound(scene)
    plane.name, cage.name = "BoundPlane", "BoundCage"
    linked = _linked_back(scene, tmp_path / "bound.blend", plane, cage)
    assert linked.complex_deform.is_bound
    bs.activate(linked)
    assert bpy.ops.complex_deform.unbind() == {"FINISHED"}  # must not raise
    captured = capfd.readouterr()
    assert "rest shape restored" not in captured.out + captured.err
    assert "not restored" in captured.out + captured.err


def test_an_edit_mode_edit_pauses_the_plane_and_is_kept(scene):
    import bmesh

    plane, cage = _bound(scene)
    bs.activate(plane)
    bpy.ops.object.mode_set(mode="EDIT")
    edit = bmesh.from_edit_mesh(plane.data)
    edit.verts.ensure_lookup_table()
    edit.verts[0].co.z += 0.3
    bmesh.update_edit_mesh(plane.data)
    bpy.ops.object.mode_set(mode="OBJECT")
    edited = bs.data_positions(plane).copy()
    cage.data.splines[0].bezier_points[0].co.x -= 0.4
    scene.frame_set(2)
    assert "changed outside" in plane.complex_deform.last_error
    assert np.array_equal(bs.data_positions(plane), edited)


def test_with_shape_keys_playback_is_not_paused_but_an_outside_write_is(scene):
    # The handler keeps the array it wrote instead of reading the mesh back: with shape keys the
    # positions it writes are the rest positions plus the basis's displacement, not its product.
    plane = bs.grid()
    plane.shape_key_add(name="Basis")
    lift = plane.shape_key_add(name="Lift")
    for index, point in enumerate(lift.data):
        point.co.z += 0.05 * (index % 5)
    lift.value = 0.5
    own = bs.data_positions(plane).copy()  # the mesh's own positions, apart from the basis key's
    own[:, 2] += 0.01
    plane.data.attributes["position"].data.foreach_set("vector", own.ravel())
    cage = bs.bezier_circle(radius=2.2)
    assert bs.bind(plane, cage=cage) == {"FINISHED"}
    point = cage.data.splines[0].bezier_points[0]
    for frame in range(2, 6):  # several writes: each frame compares the mesh with the last write
        point.co.x += 0.05 if frame % 2 else -0.08
        scene.frame_set(frame)
        assert plane.complex_deform.last_error == "", frame
    displaced = bs.data_positions(plane).astype(np.float32)
    displaced[:, 2] += np.float32(0.25)
    plane.data.attributes["position"].data.foreach_set("vector", displaced.ravel())
    plane.data.update_tag()
    point.co.x += 0.2
    scene.frame_set(6)
    status = plane.complex_deform.last_error
    assert "changed outside" in status, status
    assert np.array_equal(bs.data_positions(plane), displaced)
