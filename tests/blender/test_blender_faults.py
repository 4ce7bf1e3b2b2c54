"""Faults never raise per frame; the status says why and how to fix it."""

from types import SimpleNamespace

import bpy
import numpy as np
import pytest

import blender_scene as bs

FRAMES = (2, 3, 4)


def _setup(scene, method="CAUCHY_GREEN"):
    plane = bs.grid()
    cage = bs.bezier_circle(radius=2.2)
    collection, empties = bs.empties([(-0.8, -0.8, 0), (0.8, -0.8, 0), (0.0, 0.9, 0)])
    assert bs.bind(plane, cage=cage, controls=collection, method=method) == {"FINISHED"}
    point = cage.data.splines[0].bezier_points[0]
    point.keyframe_insert("co", frame=1)
    point.co.x -= 0.5
    point.keyframe_insert("co", frame=4)
    empties[0].keyframe_insert("location", frame=1)
    empties[0].location.x += 0.3
    empties[0].keyframe_insert("location", frame=4)
    scene.frame_set(1)
    scene.frame_set(3)
    assert plane.complex_deform.last_error == ""
    return plane, cage, collection, empties


def _scrub(scene, capfd):
    for frame in FRAMES:
        scene.frame_set(frame)  # must not raise
    captured = capfd.readouterr()
    assert "Traceback" not in captured.out + captured.err


FAULTS = {
    "delete_cage": ("CAUCHY_GREEN", lambda p, c, col, e: bpy.data.objects.remove(c), "cage"),
    "unlink_cage": ("CAUCHY_GREEN", lambda p, c, col, e: bpy.context.scene.collection.objects.unlink(c), "scene"),
    "cage_points_added": ("CAUCHY_GREEN", lambda p, c, col, e: setattr(c.data, "resolution_u", 5), "points"),
    "cage_spline_added": ("CAUCHY_GREEN", lambda p, c, col, e: c.data.splines.new("POLY").points.add(3), "splines"),
    "delete_empty": ("P2P", lambda p, c, col, e: bpy.data.objects.remove(e[1]), "E01"),
    "add_empty": ("P2P", lambda p, c, col, e: col.objects.link(bpy.data.objects.new("Extra", None)), "Extra added"),
    "unlink_empty": ("P2P", lambda p, c, col, e: col.objects.unlink(e[0]), "E00"),
    "vertex_count": ("CAUCHY_GREEN", lambda p, c, col, e: p.data.vertices.add(1), "vertices"),
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_fault_keeps_last_shape_and_explains(scene, capfd, fault):
    method, act, word = FAULTS[fault]
    plane, cage, collection, empties = _setup(scene, method)
    before = bs.data_positions(plane)
    act(plane, cage, collection, empties)
    _scrub(scene, capfd)
    status = plane.complex_deform.last_error
    assert word.lower() in status.lower(), status
    assert "rebind" in status.lower() or "bind" in status.lower(), status
    now = bs.data_positions(plane)[: len(before)]
    assert np.array_equal(now, before)  # frozen at the last valid shape


@pytest.mark.parametrize("method", ["P2P", "MLS_RIGID"])
def test_an_empty_dragged_out_of_range_keeps_the_last_shape_and_explains(scene, capfd, method):
    plane, _cage, _collection, empties = _setup(scene, method)
    empties[0].animation_data_clear()
    before = bs.data_positions(plane)
    empties[0].location.x = 1e30
    bpy.context.view_layer.update()  # a drag: replayed where a plan is kept
    _scrub(scene, capfd)
    assert "larger than" in plane.complex_deform.last_error
    assert np.array_equal(bs.data_positions(plane), before)


def test_renaming_the_cage_or_plane_keeps_working(scene, capfd):
    plane, cage, _collection, _empties = _setup(scene)
    cage.name = "NewCageName"
    plane.name = "NewPlaneName"
    scene.frame_set(1)
    at_1 = bs.data_positions(plane)
    scene.frame_set(4)
    assert np.abs(bs.data_positions(plane) - at_1).max() > 0.01
    assert plane.complex_deform.last_error == ""
    _scrub(scene, capfd)


def test_deleting_the_plane_is_harmless(scene, capfd):
    plane, *_ = _setup(scene)
    bpy.data.objects.remove(plane)
    _scrub(scene, capfd)


def test_undo_after_bind_and_redo(scene, capfd):
    plane = bs.grid()
    cage = bs.bezier_circle(radius=2.2)
    bs.activate(plane)
    plane.complex_deform.cage = cage
    bpy.ops.ed.undo_push(message="before bind")
    bpy.ops.complex_deform.bind()
    bpy.ops.ed.undo_push(message="bound")
    bpy.ops.ed.undo()
    plane = bpy.data.objects["Plane"]  # references go stale across undo
    assert not plane.complex_deform.is_bound
    _scrub(bpy.context.scene, capfd)
    bpy.ops.ed.redo()
    plane, cage = bpy.data.objects["Plane"], bpy.data.objects["Cage"]
    assert plane.complex_deform.is_bound
    point = cage.data.splines[0].bezier_points[0]
    point.co.x -= 0.6
    cage.data.update_tag()
    before = bs.data_positions(plane)
    bpy.context.view_layer.update()
    assert np.abs(bs.data_positions(plane) - before).max() > 0.05
    assert plane.complex_deform.last_error == ""
    _scrub(bpy.context.scene, capfd)


def test_panel_draws_in_every_state(scene, ext):
    """The panel's draw code runs for unbound, bound and faulty objects (the artist's whole workflow)."""
    panel_class = ext.blender.panels.OBJECT_PT_complex_deform
    plane, cage, *_ = _setup(scene)

    class Layout:  # records what the panel shows
        def __init__(self):
            self.texts, self.ops = [], []
            self.use_property_split = False

        def row(self, **_):
            return self

        column = row

        def prop(self, data, name, **_):
            self.texts.append(name)

        def operator(self, idname, **_):
            self.ops.append(idname)

        def label(self, text="", **_):
            self.texts.append(text)

    def draw():
        panel = SimpleNamespace(layout=Layout(), draw_status=panel_class.draw_status)
        panel_class.draw(panel, SimpleNamespace(object=plane))
        return panel.layout

    shown = draw()
    assert {"complex_deform.rebind", "complex_deform.unbind"} <= set(shown.ops)
    assert any(t.startswith("Bound: ") for t in shown.texts)
    bpy.data.objects.remove(cage)
    scene.frame_set(2)
    shown = draw()
    assert any("cage" in t.lower() for t in shown.texts if t)
    bpy.ops.complex_deform.unbind()
    shown = draw()
    assert "complex_deform.bind" in shown.ops and "Not bound" in shown.texts


def test_a_linked_duplicate_is_reported_and_the_original_keeps_its_shape(scene, capfd, ext):
    plane, cage, _collection, _empties = _setup(scene)
    shown = bs.data_positions(plane)
    twin = plane.copy()  # Alt+D: a new object sharing the mesh
    scene.collection.objects.link(twin)
    twin.location.x += 5.0
    bpy.context.view_layer.update()
    _scrub(scene, capfd)
    for obj in (plane, twin):
        assert "shared with other objects" in obj.complex_deform.last_error
    assert np.array_equal(bs.data_positions(plane), shown)  # neither wrote over the other
    bs.activate(twin)
    with pytest.raises(RuntimeError, match="shared with other objects"):
        bpy.ops.complex_deform.rebind()


def test_bind_refuses_a_shared_mesh(scene):
    plane = bs.grid()
    twin = plane.copy()
    scene.collection.objects.link(twin)
    cage = bs.bezier_circle(radius=2.2)
    rest = bs.data_positions(plane)
    with pytest.raises(RuntimeError, match="shared with other objects"):
        bs.bind(plane, cage=cage)
    assert not plane.complex_deform.is_bound and np.array_equal(bs.data_positions(plane), rest)


def test_renamed_or_deleted_objects_free_their_matrices(scene, ext):
    plane, cage, _collection, _empties = _setup(scene)
    entries = ext.blender.runtime._entries
    assert "Plane" in entries
    plane.name = "Renamed"
    for frame in (2, 3):  # the first frame notices the rename, the next rescan frees the entry
        scene.frame_set(frame)
    assert "Plane" not in entries and "Renamed" in entries
    bpy.data.objects.remove(plane)
    for frame in (2, 3):
        scene.frame_set(frame)
    assert "Renamed" not in entries


def test_a_bug_is_an_internal_error_reported_once_with_its_traceback(scene, capfd, ext):
    """Not the artist's mistake: the status asks for a report, the console gets the traceback once."""
    plane, cage, _collection, _empties = _setup(scene)
    evaluate = ext.blender.evaluate
    original = evaluate._write_frame

    def broken(*_args, **_kwargs):
        raise ZeroDivisionError("a bug")

    evaluate._write_frame = broken
    try:
        for frame in (2, 3, 4, 2):
            scene.frame_set(frame)
    finally:
        evaluate._write_frame = original
    status = plane.complex_deform.last_error
    assert status.lower().startswith("internal error") and "please report" in status and "a bug" in status
    out = capfd.readouterr()
    assert (out.out + out.err).count("Traceback") == 1  # once, not per frame
    scene.frame_set(3)
    assert plane.complex_deform.last_error == ""  # fixed: the next frame deforms again


def test_an_input_error_from_the_core_is_the_artists_message_not_a_bug(scene, capfd, ext):
    plane, cage, _collection, _empties = _setup(scene)
    deformers = ext.blender.runtime.entry(plane.name, plane.complex_deform["cd_bind_id"]).deformers
    core_error = ext.core.InputError("targets: expected 3 value(s), got 2")

    class Refusing:
        def deform(self, *_args):
            raise core_error

    for key in deformers:
        deformers[key] = Refusing()
    scene.frame_set(2)
    status = plane.complex_deform.last_error
    assert status.startswith("Cage or controls: expected 3") and "internal" not in status  # in scene terms
    assert "Traceback" not in capfd.readouterr().out


def test_a_control_method_picked_after_a_bind_without_controls_asks_for_empties(scene, capfd):
    plane, cage = bs.grid(), bs.bezier_circle(radius=2.2)
    assert bs.bind(plane, cage=cage, method="CAUCHY_GREEN") == {"FINISHED"}
    before = bs.data_positions(plane)
    plane.complex_deform.method = "P2P"
    _scrub(scene, capfd)
    status = plane.complex_deform.last_error
    assert "control empties" in status and "rebind" in status.lower(), status
    assert np.abs(bs.data_positions(plane) - before).max() == 0
