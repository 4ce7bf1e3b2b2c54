"""Item 3: animated empties (keyframed, parented, constrained), keyframed curve points, hooks and
curve shape keys drive the deformation; ``frame_set`` equals the core on the same targets."""

import bpy
import numpy as np
import pytest
from mathutils import Vector

import blender_scene as bs

TOL = 2e-5
CONTROL_SPOTS = [(-0.8, -0.8, 0), (0.8, -0.8, 0), (0.8, 0.8, 0), (-0.8, 0.8, 0), (0.0, 0.1, 0)]


def _empties_world(empties):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    return [e.evaluated_get(depsgraph).matrix_world.copy() for e in empties]


def _key(obj, path, frame, value, index=-1):
    setattr(obj, path, value) if index < 0 else getattr(obj, path).__setitem__(index, value)
    obj.keyframe_insert(path, index=index, frame=frame)


@pytest.mark.parametrize("rig", ["keyframed", "parented", "constrained"])
def test_p2p_follows_animated_empties(scene, rig):
    plane = bs.grid(rotation=(0.3, 0, 0.2), location=(0.1, 0.2, 0.3))
    cage = bs.bezier_circle(radius=2.0, rotation=(0.3, 0, 0.2), location=(0.1, 0.2, 0.3))
    driver = bpy.data.objects.new("Driver", None)
    scene.collection.objects.link(driver)
    collection, empties = bs.empties([(x + 0.1, y + 0.2, 0.3) for x, y, _ in CONTROL_SPOTS])
    for e in empties:
        e.location = cage.matrix_world @ Vector(CONTROL_SPOTS[empties.index(e)])  # in the cage plane
    bpy.context.view_layer.update()
    ref = bs.Reference(plane, cage, "p2p", cage=cage, controls=empties, smoothness=0.05)
    assert bs.bind(plane, cage=cage, controls=collection, method="P2P", smoothness=0.05) == {"FINISHED"}

    moving = empties[1]
    if rig == "keyframed":
        _key(moving, "location", 1, moving.location.copy())
        _key(moving, "location", 10, moving.location + Vector((0.3, 0.4, 0.0)))
    elif rig == "parented":
        moving.parent = driver  # driver at the origin: the world position is unchanged
        _key(driver, "location", 1, Vector((0, 0, 0)))
        _key(driver, "location", 10, Vector((-0.2, 0.3, 0.0)))
    else:
        constraint = moving.constraints.new("COPY_LOCATION")
        constraint.target, constraint.use_offset = driver, True
        _key(driver, "location", 1, Vector((0, 0, 0)))
        _key(driver, "location", 10, Vector((0.25, -0.3, 0.0)))
    for frame in (1, 4, 10, 7):  # scrub forwards and backwards
        scene.frame_set(frame)
        targets = [m.translation for m in _empties_world(empties)]
        got = bs.positions(plane)
        assert np.abs(got - ref.expected(targets)).max() < TOL, frame
        assert plane.complex_deform.last_error == ""
    assert np.abs(bs.positions(plane) - np.array([v[:] for v in ref.rest_local])).max() > 0.05


def test_p2p_control_rotation_and_smoothness_keyframes(scene):
    plane = bs.grid()
    cage = bs.bezier_circle(radius=2.0)
    collection, empties = bs.empties(CONTROL_SPOTS)
    ref = bs.Reference(plane, cage, "p2p", cage=cage, controls=empties, smoothness=0.02,
                       derivative_targets=list(range(len(empties))))
    for empty in empties:
        empty.complex_deform.rotation = "FIXED"  # every empty's rotation and scale imposed
    bs.bind(plane, cage=cage, controls=collection, method="P2P", smoothness=0.02)
    spin = empties[4]
    _key(spin, "rotation_euler", 1, 0.0, index=2)
    _key(spin, "rotation_euler", 5, 0.6, index=2)
    _key(spin, "scale", 1, Vector((1.0, 1.0, 1.0)))
    _key(spin, "scale", 5, Vector((1.3, 1.3, 1.3)))
    settings = plane.complex_deform
    settings.smoothness = 0.02
    settings.keyframe_insert("smoothness", frame=1)
    settings.smoothness = 0.2
    settings.keyframe_insert("smoothness", frame=5)
    scene.frame_set(5)
    matrices = _empties_world(empties)
    derivatives = np.array([(1.3 * np.exp(0.6j) if e is spin else 1.0) for e in empties])
    ref.params["smoothness"] = 0.2
    expected = ref.expected([m.translation for m in matrices], derivatives)
    assert np.abs(bs.positions(plane) - expected).max() < TOL
    scene.frame_set(1)
    ref.params["smoothness"] = 0.02
    assert np.abs(bs.positions(plane) - ref.expected([m.translation for m in _empties_world(empties)],
                                                     np.ones(len(empties)))).max() < TOL


@pytest.mark.parametrize("driver", ["keyframed_points", "hook", "shape_key"])
def test_cage_animation_drives_the_plane(scene, driver):
    plane = bs.grid()
    cage = bs.bezier_circle(radius=2.0, rotation=(0.2, 0.1, 0.0))
    ref = bs.Reference(plane, cage, "cauchy_green", cage=cage)
    bs.bind(plane, cage=cage, method="CAUCHY_GREEN")
    points = cage.data.splines[0].bezier_points
    if driver == "keyframed_points":
        for frame, dx in ((1, 0.0), (8, 0.7)):
            points[2].co.x = 2.0 + dx
            points[2].handle_left.x = points[2].handle_right.x = 2.0 + dx
            for attr in ("co", "handle_left", "handle_right"):
                points[2].keyframe_insert(attr, frame=frame)
    elif driver == "hook":
        hook = bpy.data.objects.new("Hook", None)
        hook.location = points[0].co
        scene.collection.objects.link(hook)
        modifier = cage.modifiers.new("Hook", "HOOK")
        modifier.object = hook
        modifier.vertex_indices_set([0, 1, 2])  # handle, point, handle of Bézier point 0
        bpy.context.view_layer.update()
        modifier.matrix_inverse = hook.matrix_world.inverted()
        modifier.center = hook.location
        _key(hook, "location", 1, hook.location.copy())
        _key(hook, "location", 8, hook.location + Vector((-0.6, 0.4, 0)))
    else:
        cage.shape_key_add(name="Basis")
        key = cage.shape_key_add(name="Bulge")
        key.data[1].co.y += 0.8
        key.data[1].handle_left.y += 0.8
        key.data[1].handle_right.y += 0.8
        _key(key, "value", 1, 0.0)
        _key(key, "value", 8, 1.0)
    for frame in (1, 8, 4):
        scene.frame_set(frame)
        got = bs.positions(plane)
        assert np.abs(got - ref.expected(bs.cage_points_world(cage))).max() < TOL, frame
        assert plane.complex_deform.last_error == ""
    scene.frame_set(8)
    assert np.abs(bs.positions(plane) - np.array([v[:] for v in ref.rest_local])).max() > 0.05
