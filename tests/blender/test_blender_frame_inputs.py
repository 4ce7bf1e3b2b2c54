"""The frame's inputs without Blender's curve evaluation: a plain Poly or Bézier cage's points read directly
(through core.bezier's map) equal what ``to_mesh`` evaluates; a cage that evaluation changes (a hook) still goes
through ``to_mesh``; the update our own write triggers reads nothing."""

import importlib

import bpy
import numpy as np
import pytest
from mathutils import Vector

import blender_scene as bs


def _module(ext, name):
    return importlib.import_module(f"{ext.__name__}.blender.{name}")


def _count_cage_reads(ext, monkeypatch) -> list:
    """Calls of every cage reader (evaluated points, or a Bézier cage's controls, in a full update;
    the spline's points in a replay) are appended here."""
    reads = []
    for module, name in (("scene_io", "cage_world"), ("scene_io", "cage_controls_world"),
                         ("frame_inputs", "cage_targets")):
        real = getattr(_module(ext, module), name)
        monkeypatch.setattr(_module(ext, module), name, lambda *args, real=real: reads.append(1) or real(*args))
    return reads


def _bezier_cage(resolution=7):
    cage = bs.bezier_circle(radius=2.0, location=(0.3, -0.2, 0.1), rotation=(0.2, 0.1, 0.7), scale=(1.3, 0.8, 1))
    points = cage.data.splines[0].bezier_points
    points.add(3)  # 7 points: a random wobbly outline
    rng = np.random.default_rng(3)
    angles = 2 * np.pi * np.arange(len(points)) / len(points)
    for point, angle in zip(points, angles):
        radius = 2.0 + 0.3 * rng.random()
        point.handle_left_type = point.handle_right_type = "FREE"
        point.co = (radius * np.cos(angle), radius * np.sin(angle), 0.05 * rng.random())
        point.handle_left = point.co + Vector(0.4 * rng.standard_normal(3))
        point.handle_right = point.co + Vector(0.4 * rng.standard_normal(3))
    points[2].handle_right_type = points[3].handle_left_type = "VECTOR"  # a straight segment: one point
    points[5].handle_right_type = "VECTOR"  # one vector handle: still curved
    cage.data.splines[0].resolution_u = resolution
    return cage


def _poly_cage():
    angles = 2 * np.pi * np.arange(9) / 9
    return bs.poly_cage([(2 * np.cos(a), 1.5 * np.sin(a)) for a in angles], location=(0.5, 0, 0),
                        rotation=(0, 0.3, 0.4))


@pytest.mark.parametrize("kind", ["poly", "bezier"])
def test_cage_points_read_directly_equal_blenders_evaluation(scene, ext, kind):
    scene_io = _module(ext, "scene_io")
    cage = _poly_cage() if kind == "poly" else _bezier_cage()
    parent = bpy.data.objects.new("Parent", None)
    scene.collection.objects.link(parent)
    cage.parent = parent
    parent.location = (0.2, 0.1, 0)
    parent.keyframe_insert("location", frame=1)
    parent.location = (-0.4, 0.3, 0.2)
    parent.keyframe_insert("location", frame=5)
    points = cage.data.splines[0].points if kind == "poly" else cage.data.splines[0].bezier_points
    points[1].keyframe_insert("co", frame=1)
    points[1].co.x += 0.7
    points[1].keyframe_insert("co", frame=5)
    for frame in (1, 3, 5):
        scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        assert scene_io.points_are_exact(cage, depsgraph)  # the direct read is what is tested
        expected = np.array([tuple(p) for p in bs.cage_points_world(cage)])
        got = scene_io.cage_world(cage, depsgraph)
        assert got.shape == expected.shape
        size = np.ptp(expected, axis=0).max()
        assert np.abs(got - expected).max() < 1e-6 * size


def test_a_hooked_cage_goes_through_the_evaluation(scene, ext):
    scene_io = _module(ext, "scene_io")
    cage = _bezier_cage(resolution=4)
    hook = bpy.data.objects.new("Hook", None)
    scene.collection.objects.link(hook)
    modifier = cage.modifiers.new("Hook", "HOOK")
    modifier.object = hook
    bpy.ops.object.select_all(action="DESELECT")
    hook.location = (0.5, 0.5, 0)  # moves the hooked point once the hook's inverse is the rest
    cage.data.splines[0].bezier_points[0].select_control_point = True
    modifier.vertex_indices_set([0, 1, 2])  # the first point and its handles
    bpy.context.view_layer.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    assert not scene_io.points_are_exact(cage, depsgraph)
    expected = np.array([tuple(p) for p in bs.cage_points_world(cage)])
    assert np.abs(scene_io.cage_world(cage, depsgraph) - expected).max() < 1e-6


def test_the_update_our_write_triggers_reads_no_inputs(scene, ext, monkeypatch):
    plane = bs.grid()
    cage = bs.bezier_circle(radius=2.2)
    assert bs.bind(plane, cage=cage, method="CAUCHY_GREEN") == {"FINISHED"}
    point = cage.data.splines[0].bezier_points[0]
    reads = _count_cage_reads(ext, monkeypatch)
    point.co.x -= 0.3
    cage.data.update_tag()
    before = bs.data_positions(plane)
    bpy.context.view_layer.update()  # the cage moved: read, deform, write
    assert len(reads) == 1
    assert np.abs(bs.data_positions(plane) - before).max() > 0.01
    bpy.context.view_layer.update()  # evaluates our write only
    assert len(reads) == 1
    point.co.x += 0.3
    cage.data.update_tag()
    bpy.context.view_layer.update()  # a real change after it is read again
    assert len(reads) == 2
    assert np.abs(bs.data_positions(plane) - before).max() < 1e-5


def test_planes_sharing_a_cage_read_it_once_per_update(scene, ext, monkeypatch):
    cage = bs.bezier_circle(radius=3.0)
    planes = [bs.grid(name=f"Part{index}", size=1.0, location=(x, 0, 0)) for index, x in enumerate((-1.2, 0, 1.2))]
    for plane in planes:
        assert bs.bind(plane, cage=cage, method="CAUCHY_GREEN") == {"FINISHED"}
    reads = _count_cage_reads(ext, monkeypatch)
    before = [bs.data_positions(plane) for plane in planes]
    cage.data.splines[0].bezier_points[1].co.y += 0.4
    cage.data.update_tag()
    bpy.context.view_layer.update()
    assert len(reads) == 1
    assert all(np.abs(bs.data_positions(p) - b).max() > 1e-3 for p, b in zip(planes, before))  # each one moved


def test_the_stored_method_number_gives_the_methods_enum(scene, ext):
    frame_inputs, properties = _module(ext, "frame_inputs"), _module(ext, "properties")
    settings = bs.grid().complex_deform
    assert frame_inputs.method_spec(settings).blender_id == settings.method  # never set: the default
    for identifier, *_ in properties.method_items():
        settings.method = identifier
        assert frame_inputs.method_spec(settings).blender_id == identifier == settings.method


def test_a_bezier_cage_frame_multiplies_three_columns_per_bezier_point(scene, ext):
    runtime, stored = _module(ext, "runtime"), _module(ext, "rest")
    plane = bs.grid()
    cage = bs.bezier_circle(radius=2.2)  # 4 Bézier points, resolution 12: 48 outline points
    assert bs.bind(plane, cage=cage, method="CAUCHY_GREEN") == {"FINISHED"}
    rest = bs.data_positions(plane)
    outline = bs.in_plane(bs.rest_frame(cage.matrix_world), bs.cage_points_world(cage))
    reference = bs.core.bind("cauchy_green", outline, rest[:, 0] + 1j * rest[:, 1])
    cage.data.splines[0].bezier_points[2].co += Vector((0.3, -0.5, 0))
    cage.data.splines[0].bezier_points[2].handle_left.x += 0.2
    cage.data.update_tag()
    bpy.context.view_layer.update()
    latest = next(reversed(runtime.entry(plane.name, stored.bind_id(plane.complex_deform)).deformers.values()))
    assert latest.matrix.shape == (len(plane.data.vertices), 12)
    moved = reference.deform(bs.in_plane(bs.rest_frame(cage.matrix_world), bs.cage_points_world(cage)))
    got = bs.data_positions(plane)
    assert np.abs(got[:, 0] + 1j * got[:, 1] - moved).max() < 1e-5 * 4.4
