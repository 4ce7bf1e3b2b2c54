"""Unbind is exact; shape keys and later modifiers keep working; enabled; shared cages."""

import bpy
import numpy as np

import blender_scene as bs

TOL = 2e-5


def _float32_positions(mesh):
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.attributes["position"].data.foreach_get("vector", co)
    return co


def _bend_cage(cage, dx=0.6):
    point = cage.data.splines[0].bezier_points[0]
    point.co.x -= dx
    point.handle_left.x -= dx
    point.handle_right.x -= dx
    cage.data.update_tag()
    bpy.context.view_layer.update()


def test_unbind_restores_rest_bit_for_bit(scene):
    plane = bs.grid(rotation=(0.1, 0.2, 0.3), scale=(1.1, 0.9, 1.0))
    cage = bs.bezier_circle(radius=2.5, location=(0.1, 0, 0))
    rest = _float32_positions(plane.data)
    bs.bind(plane, cage=cage)
    _bend_cage(cage)
    assert not np.array_equal(_float32_positions(plane.data), rest)
    assert bpy.ops.complex_deform.unbind() == {"FINISHED"}
    assert np.array_equal(_float32_positions(plane.data), rest)
    assert not plane.complex_deform.is_bound
    assert not [k for k in plane.complex_deform.keys() if k.startswith("cd_")]
    _bend_cage(cage)  # unbound: the cage no longer moves it
    assert np.array_equal(_float32_positions(plane.data), rest)


def _bound_and_bent(cage_radius):
    """A grid bound to a Bézier circle whose first point was then dragged; also its rest positions."""
    plane = bs.grid()
    cage = bs.bezier_circle(radius=cage_radius)
    rest = _float32_positions(plane.data)
    bs.bind(plane, cage=cage)
    _bend_cage(cage)
    return plane, cage, rest


def test_rebind_takes_current_cage_as_rest_of_the_original_vertices(scene):
    plane, cage, rest = _bound_and_bent(2.5)
    assert bpy.ops.complex_deform.rebind() == {"FINISHED"}
    assert np.array_equal(_float32_positions(plane.data), rest)  # not the deformed shape
    ref = bs.Reference(plane, cage, cage=cage)
    _bend_cage(cage, dx=-0.3)
    assert np.abs(bs.positions(plane) - ref.expected(bs.cage_points_world(cage))).max() < TOL


def test_shape_keys_and_later_modifiers(scene):
    plane = bs.grid()
    plane.shape_key_add(name="Basis")
    lift = plane.shape_key_add(name="Lift")
    for index, point in enumerate(lift.data):
        point.co.z += 0.1 * (index % 7) + 0.05 * point.co.x
    lift.value = 0.5
    array = plane.modifiers.new("Array", "ARRAY")
    array.count, array.use_relative_offset, array.use_constant_offset = 2, False, True
    array.constant_offset_displace = (0, 0, 1.0)
    cage = bs.bezier_circle(radius=2.2)
    basis_rest = np.array([p.co[:] for p in plane.data.shape_keys.key_blocks["Basis"].data])
    lift_rest = np.array([p.co[:] for p in lift.data])
    keys_rest = {b.name: np.array([p.co[:] for p in b.data]) for b in plane.data.shape_keys.key_blocks}
    positions_rest = _float32_positions(plane.data)
    ref = bs.Reference(plane, cage, cage=cage)
    assert bs.bind(plane, cage=cage) == {"FINISHED"}
    _bend_cage(cage)
    deformed_basis = ref.expected(bs.cage_points_world(cage))
    expected = deformed_basis + 0.5 * (lift_rest - basis_rest)  # key offsets added after the deformer
    got = bs.positions(plane)
    m = len(plane.data.vertices)
    assert got.shape[0] == 2 * m  # the Array modifier ran on the deformed mesh
    assert np.abs(got[:m] - expected).max() < TOL
    assert np.abs(got[m:] - (expected + [0, 0, 1.0])).max() < TOL
    bs.activate(plane)
    bpy.ops.complex_deform.unbind()
    for block in plane.data.shape_keys.key_blocks:
        assert np.array_equal(np.array([p.co[:] for p in block.data]), keys_rest[block.name])
    assert np.array_equal(_float32_positions(plane.data), positions_rest)


def test_enabled_off_shows_rest_and_is_keyframable(scene):
    plane, cage, rest = _bound_and_bent(2.2)
    settings = plane.complex_deform
    settings.enabled = True
    settings.keyframe_insert("enabled", frame=1)
    settings.enabled = False
    settings.keyframe_insert("enabled", frame=2)
    scene.frame_set(2)
    assert np.array_equal(_float32_positions(plane.data), rest)
    scene.frame_set(1)
    deformed = _float32_positions(plane.data)
    assert np.abs(deformed - rest).max() > 0.05


def test_several_objects_on_one_cage(scene):
    cage = bs.bezier_circle(radius=2.5)
    left = bs.grid("Left", size=1.0, location=(-0.8, 0, 0))
    right = bs.grid("Right", size=1.0, location=(0.8, 0, 0.2), rotation=(0, 0, 0.5))
    refs = [bs.Reference(o, cage, cage=cage) for o in (left, right)]
    assert bs.bind(left, cage=cage) == {"FINISHED"}
    assert bs.bind(right, cage=cage, method="SZEGO") == {"FINISHED"}
    refs[1].method = "szego"
    _bend_cage(cage)
    targets = bs.cage_points_world(cage)
    for obj, ref in zip((left, right), refs):
        assert np.abs(bs.positions(obj) - ref.expected(targets)).max() < TOL
        assert obj.complex_deform.last_error == ""


def _bound_p2p_after_a_drag(scene):
    plane = bs.grid()
    cage = bs.bezier_circle(radius=2.0)
    collection, empties = bs.empties([(-0.6, 0, 0), (0.6, 0, 0), (0, 0.6, 0), (0, -0.6, 0)])
    rest = _float32_positions(plane.data)
    assert bs.bind(plane, cage=cage, controls=collection, method="P2P") == {"FINISHED"}
    empties[1].location.x += 0.3
    bpy.context.view_layer.update()
    assert np.abs(_float32_positions(plane.data) - rest).max() > 0.1
    return plane, rest


def test_settings_changed_from_python_apply_at_once(scene):
    """enabled, method and smoothness are ID properties: their update callbacks re-deform."""
    plane, rest = _bound_p2p_after_a_drag(scene)
    deformed = _float32_positions(plane.data)
    settings = plane.complex_deform
    settings.enabled = False
    assert np.array_equal(_float32_positions(plane.data), rest)
    settings.enabled = True
    assert np.array_equal(_float32_positions(plane.data), deformed)
    settings.smoothness = 0.5  # a much stiffer map lands elsewhere
    stiff = _float32_positions(plane.data)
    assert np.abs(stiff - deformed).max() > 1e-3
    settings.method = "MLS_SIMILARITY"
    assert np.abs(_float32_positions(plane.data) - stiff).max() > 1e-3


def test_unbind_after_shape_keys_were_added_shows_the_rest_and_warns(scene, capfd):
    plane, cage, rest = _bound_and_bent(2.5)
    assert np.abs(_float32_positions(plane.data) - rest).max() > 0.05
    plane.shape_key_add(name="Basis")  # captures the deformed shape
    extra = plane.shape_key_add(name="Extra")
    bs.activate(plane)
    capfd.readouterr()
    assert bpy.ops.complex_deform.unbind() == {"FINISHED"}
    assert "Extra were added after bind" in capfd.readouterr().out  # left as it is, and said so
    basis = np.empty(rest.size, np.float32)
    plane.data.shape_keys.reference_key.data.foreach_get("co", basis)
    assert np.array_equal(basis, rest)  # the basis got the rest back
    extra.value = 0.0
    assert np.abs(bs.positions(plane).ravel() - rest).max() < 1e-6
