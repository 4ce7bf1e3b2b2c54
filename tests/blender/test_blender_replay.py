"""A drag of control empties replays the last full update's plan (issue 13), and gives what the
full update gives: every frame equals the source-tree core on targets read from the scene with
mathutils, and anything else that changed with the drag (the plane, Controls, a name, the mesh,
a Depth) sends the frame the full way, with its usual result or message."""

import importlib

import bpy
import numpy as np
import pytest

import blender_scene as bs

SPOTS = [(-0.7, -0.7, 0), (0.7, -0.7, 0), (0.0, 0.8, 0)]
TIGHT = 2e-5  # float32 storage against the core in complex128


def _full_updates(ext, monkeypatch) -> list:
    """Calls of the full update are appended here."""
    evaluate = importlib.import_module(f"{ext.__name__}.blender.evaluate")
    calls = []
    real = evaluate._update
    monkeypatch.setattr(evaluate, "_update", lambda *args: calls.append(1) or real(*args))
    return calls


def _bound(method="P2P", **params):
    plane, cage = bs.grid(subdivisions=12), bs.bezier_circle(radius=1.8)
    collection, empties = bs.empties(SPOTS)
    reference = bs.Reference(plane, cage, method.lower(), cage=cage, controls=empties, **params)
    assert bs.bind(plane, cage=cage, controls=collection, method=method) == {"FINISHED"}
    bpy.context.view_layer.update()
    return plane, collection, empties, reference


def _world(empties):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    return [e.evaluated_get(depsgraph).matrix_world.translation.copy() for e in empties]


def _drag(empties, step):
    empties[step % len(empties)].location.x += 0.05 * (1 + step)
    empties[(step + 1) % len(empties)].location.y -= 0.03
    bpy.context.view_layer.update()


@pytest.mark.parametrize("method", ["P2P", "MLS_AFFINE", "MLS_RIGID", "P2P_RIGID"])
def test_a_drag_of_empties_is_replayed_and_equals_the_core(scene, ext, monkeypatch, method):
    plane, _collection, empties, reference = _bound(method)
    core_deformer = reference.deformer()  # P2P Rigid keeps state: driven through the same frames
    full = _full_updates(ext, monkeypatch)
    _drag(empties, 0)  # the first drag after bind: the plan is made by a full update
    reference.expected(_world(empties), deformer=core_deformer)
    made = len(full)
    for step in range(1, 6):
        _drag(empties, step)
        expected = reference.expected(_world(empties), deformer=core_deformer)
        assert np.abs(bs.positions(plane) - expected).max() < TIGHT, step
    assert len(full) == made  # every later frame was a replay
    assert plane.complex_deform.last_error == ""


def _with_a_fixed_control(reference, empties):
    """P2P's core for ``reference``'s plane with the last empty's rotation Fixed, from the rest state
    ``reference`` captured at bind (the empties may have moved since)."""
    fixed = bs.Reference(reference.obj, reference.obj, "p2p", cage=reference.cage, controls=empties,
                         derivative_targets=np.array([False] * (len(empties) - 1) + [True]))
    for name in ("frame", "rest_xy", "rest_normal", "controls_xy", "cage_xy"):
        setattr(fixed, name, getattr(reference, name))
    return fixed


def test_a_fixed_rotation_set_between_drags_is_used_by_the_next_replay(scene, ext, monkeypatch):
    plane, _collection, empties, reference = _bound("P2P")
    _drag(empties, 0)
    empties[2].complex_deform.rotation = "FIXED"  # its update refreshes the plane: a new plan
    rest_axis = complex(1, 0)
    fixed = _with_a_fixed_control(reference, empties)
    _drag(empties, 1)  # (with the echo of that refresh's write: a full update)
    full = _full_updates(ext, monkeypatch)
    empties[2].rotation_euler.z = 0.3
    _drag(empties, 2)
    column = empties[2].matrix_world.col[0]
    expected = fixed.expected(_world(empties), np.array([complex(column.x, column.y) / rest_axis]))
    assert not full and np.abs(bs.positions(plane) - expected).max() < TIGHT


def test_planes_sharing_a_cage_and_controls_replay_each_its_own_binding(scene, ext, monkeypatch):
    """Planes on one cage and one Controls collection share their inputs' reads in a pass; what is
    each plane's own stays its own: the second is bound after an empty turned and was set Fixed (another
    rest axis), the third is a cage method, and each frame equals that plane's core."""
    first, collection, empties, reference = _bound("P2P")
    cage, turned = reference.cage, np.array([False, False, True])
    empties[2].complex_deform.rotation = "FIXED"  # for both planes: the first's rest axis is at 0
    fixed_first = _with_a_fixed_control(reference, empties)
    empties[2].rotation_euler.z = 0.4
    bpy.context.view_layer.update()
    second = bs.grid(name="Second", size=1.2, subdivisions=9, location=(0.3, -0.2, 0))
    fixed = bs.Reference(second, cage, "p2p", cage=cage, controls=empties, derivative_targets=turned)
    third = bs.grid(name="Third", size=1.0, subdivisions=7, location=(-0.4, 0.3, 0))
    cage_only = bs.Reference(third, cage, "cauchy_green", cage=cage)
    assert bs.bind(second, cage=cage, controls=collection, method="P2P") == {"FINISHED"}
    assert bs.bind(third, cage=cage, method="CAUCHY_GREEN") == {"FINISHED"}
    _drag(empties, 0)  # full updates that leave the plans
    full = _full_updates(ext, monkeypatch)
    for step in range(1, 4):
        empties[2].rotation_euler.z += 0.1
        _drag(empties, step)
        column = empties[2].matrix_world.col[0]
        axis = np.array([complex(column.x, column.y)])
        assert np.abs(bs.positions(first) - fixed_first.expected(_world(empties), axis)).max() < TIGHT, step
        turn = axis / complex(np.cos(0.4), np.sin(0.4))
        assert np.abs(bs.positions(second) - fixed.expected(_world(empties), turn)).max() < TIGHT, step
        assert np.abs(bs.positions(third) - cage_only.expected(bs.cage_points_world(cage))).max() < TIGHT, step
    assert not full
    assert [o.complex_deform.last_error for o in (first, second, third)] == ["", "", ""]


@pytest.mark.parametrize("overlay", [False, True], ids=["mesh image", "distortion overlay on (no mesh image)"])
@pytest.mark.parametrize("method", ["P2P", "CAUCHY_GREEN"])
def test_a_plane_turned_and_scaled_in_its_plane_equals_the_core(scene, ext, method, overlay):
    """A plane turned about its normal and scaled evenly lies flat in its binding's plane: its frames add the
    turned, scaled points onto the positions' x, y (a mesh image's and a full update's own form)."""
    plane = bs.grid(subdivisions=10, location=(0.1, -0.2, 0.0), rotation=(0, 0, 0.6), scale=(1.3, 1.3, 1.3))
    cage = bs.bezier_circle(radius=2.4)
    collection, empties = bs.empties(SPOTS)
    driven_by_empties = method == "P2P"
    reference = bs.Reference(plane, cage, method.lower(), cage=cage, controls=empties if driven_by_empties else ())
    assert bs.bind(plane, cage=cage, controls=collection if driven_by_empties else None, method=method) == {"FINISHED"}
    plane.complex_deform.show_distortion = overlay
    points = list(cage.data.splines[0].bezier_points)
    for step in range(4):
        if driven_by_empties:
            _drag(empties, step)
            expected = reference.expected(_world(empties))
        else:
            _drag_points(cage, points, step)
            expected = reference.expected(bs.cage_points_world(cage))
        assert np.abs(bs.positions(plane) - expected).max() < TIGHT, step
    assert plane.complex_deform.last_error == ""


def test_a_drag_with_the_plane_moved_too_is_a_full_update(scene, ext, monkeypatch):
    plane, _collection, empties, reference = _bound()
    _drag(empties, 0)
    full = _full_updates(ext, monkeypatch)
    plane.location.x += 0.2
    _drag(empties, 1)
    assert full
    assert np.abs(bs.positions(plane) - reference.expected(_world(empties))).max() < TIGHT


def test_a_renamed_empty_still_drives_the_plane(scene, ext):
    """The plan knows the empties by session id, the full update by pointer: a new name changes nothing."""
    plane, _collection, empties, reference = _bound()
    _drag(empties, 0)
    empties[1].name = "Hand"
    for step in (1, 2):
        _drag(empties, step)
        assert plane.complex_deform.last_error == ""
        assert np.abs(bs.positions(plane) - reference.expected(_world(empties))).max() < TIGHT


def test_an_empty_taken_out_of_controls_stops_the_replay_with_the_usual_message(scene, ext):
    plane, collection, empties, _reference = _bound()
    _drag(empties, 0)
    before = bs.data_positions(plane)
    collection.objects.unlink(empties[0])
    bpy.context.scene.collection.objects.link(empties[0])
    _drag(empties, 1)
    assert "changed since bind" in plane.complex_deform.last_error
    assert np.abs(bs.data_positions(plane) - before).max() == 0  # the last shape is kept


def test_vertices_changed_outside_pause_the_plane_during_a_drag(scene, ext):
    plane, _collection, empties, _reference = _bound()
    _drag(empties, 0)
    plane.data.vertices[0].co.z += 0.5  # a script, without telling the depsgraph
    changed = bs.data_positions(plane)
    _drag(empties, 1)
    assert "changed outside Complex Deform" in plane.complex_deform.last_error
    assert np.abs(bs.data_positions(plane) - changed).max() == 0  # the script's edit is kept


def test_a_plane_with_a_depth_is_not_replayed(scene, ext, monkeypatch):
    plane, _collection, empties, _reference = _bound()
    empties[2].complex_deform.depth = 1.0
    _drag(empties, 0)
    full = _full_updates(ext, monkeypatch)
    _drag(empties, 1)
    assert full  # an animated Depth would not show in the empties' transforms


CHANGES = {  # (plane, Controls, its empties, another collection, another curve, an empty outside Controls)
    "Controls set to another collection": lambda plane, _c, _e, other, _curve, _x: plane.complex_deform.__setitem__(
        "controls", other),
    "Cage set to another curve": lambda plane, _c, _e, _other, curve, _x: plane.complex_deform.__setitem__(
        "cage", curve),
    "an object added to Controls": lambda _p, collection, _e, _other, _curve, extra: collection.objects.link(extra),
    "an empty deleted": lambda _p, _c, empties, _other, _curve, _x: bpy.data.objects.remove(empties[1]),
    "a vertex moved by a script": lambda plane, *_: plane.data.vertices[0].co.__setitem__(2, 0.5),
}


@pytest.mark.parametrize("change", CHANGES, ids=list(CHANGES))
def test_a_replay_itself_refuses_a_plane_whose_inputs_changed(scene, ext, change):
    """Whatever the depsgraph's updates say, a plan is checked against the plane's Controls and Cage,
    the collection's members (by session id) and the mesh before it is used (a script can
    change these without the depsgraph seeing the plane)."""
    evaluate = importlib.import_module(f"{ext.__name__}.blender.evaluate")
    plane, collection, empties, _reference = _bound()
    other, _ = bs.empties([(0.1, 0.1, 0)], collection_name="Other")
    curve, extra = bs.bezier_circle(radius=3.0), bpy.data.objects.new("Extra", None)
    _drag(empties, 0)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    assert evaluate._replay(plane, depsgraph) is not None  # the plan is there and would be used
    CHANGES[change](plane, collection, empties, other, curve, extra)
    assert evaluate._replay(plane, depsgraph) is None


def _keyframed(empties, first=1, last=9):
    for index, empty in enumerate(empties):
        empty.keyframe_insert("location", frame=first)
        empty.location.x += 0.15 * (index + 1)
        empty.location.y -= 0.1
        empty.keyframe_insert("location", frame=last)


def _core_on(reference, empties):
    """The core's positions for the empties where they are now, when called."""
    return lambda: reference.expected(_world(empties))


def _played_after_two_frames(scene, ext, monkeypatch, plane, expected, frames) -> list:
    """Play frames 1 and 2 (full updates that leave a plan), then ``frames``, each equal to what
    ``expected()`` (the core on the scene's inputs) gives; returns the full updates of those."""
    scene.frame_set(1)
    scene.frame_set(2)
    full = _full_updates(ext, monkeypatch)
    for frame in frames:
        scene.frame_set(frame)
        assert np.abs(bs.positions(plane) - expected()).max() < TIGHT, frame
    return full


def test_playback_of_animated_empties_is_replayed_and_equals_the_core(scene, ext, monkeypatch):
    plane, _collection, empties, reference = _bound()
    _keyframed(empties)
    assert not _played_after_two_frames(scene, ext, monkeypatch, plane, _core_on(reference, empties), range(3, 9))
    assert plane.complex_deform.last_error == ""


def test_playback_applies_an_animated_depth(scene, ext):
    """An animated Depth is not in the empties' transforms: its frames update in full and give what a
    fresh update of the same frame gives."""
    plane, _collection, empties, _reference = _bound()
    _keyframed(empties)
    _play_an_animated_depth(scene, ext, plane, empties[2])


def _play_an_animated_depth(scene, ext, plane, empty):
    """Key ``empty``'s Depth from 0 (frame 4) to 2 (frame 6), play frames 1 to 5: the plane is flat until
    the Depth starts, then lifted as a fresh full update of frame 5 gives it."""
    evaluate = importlib.import_module(f"{ext.__name__}.blender.evaluate")
    empty.complex_deform.keyframe_insert("depth", frame=4)
    empty.complex_deform.depth = 2.0
    empty.complex_deform.keyframe_insert("depth", frame=6)
    for frame in range(1, 5):
        scene.frame_set(frame)
    assert np.ptp(bs.data_positions(plane)[:, 2]) == 0  # no Depth yet: flat
    scene.frame_set(5)
    played = bs.data_positions(plane)
    assert np.ptp(played[:, 2]) > 1e-3  # the Depth lifts a part
    assert evaluate.refresh(plane, bpy.context, force=True)
    np.testing.assert_allclose(played, bs.data_positions(plane), atol=TIGHT)


def test_playback_of_an_animated_plane_is_a_full_update(scene, ext, monkeypatch):
    plane, _collection, empties, reference = _bound()
    _keyframed(empties)
    plane.keyframe_insert("location", frame=1)
    plane.location.x += 0.3
    plane.keyframe_insert("location", frame=9)
    assert len(_played_after_two_frames(scene, ext, monkeypatch, plane, _core_on(reference, empties), range(3, 6))) == 3


def test_an_animated_camera_and_a_moving_mesh_elsewhere_do_not_stop_the_replays(scene, ext, monkeypatch):
    """What cannot move the plane (a camera, another mesh) does not send its frames the full way."""
    plane, _collection, empties, reference = _bound()
    _keyframed(empties)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    other = bs.grid(name="Other", subdivisions=2)
    other.location.x = 5.0
    for obj in (camera, other):
        if obj.name not in scene.collection.objects:
            scene.collection.objects.link(obj)
        obj.keyframe_insert("location", frame=1)
        obj.location.y += 1.0
        obj.keyframe_insert("location", frame=9)
    assert not _played_after_two_frames(scene, ext, monkeypatch, plane, _core_on(reference, empties), range(3, 7))


# --- a cage method: a drag of the cage's points replays too ---------------------------------

def _cage_bound(method, kind):
    plane = bs.grid(subdivisions=12)
    if kind == "POLY":
        cage = bs.poly_cage([(1.8 * np.cos(t), 1.6 * np.sin(t)) for t in np.linspace(0, 2 * np.pi, 9)[:-1]])
    else:
        cage = bs.bezier_circle(radius=1.8)
    reference = bs.Reference(plane, cage, method.lower(), cage=cage)
    assert bs.bind(plane, cage=cage, method=method) == {"FINISHED"}
    bpy.context.view_layer.update()
    spline = cage.data.splines[0]
    points = list(spline.points if kind == "POLY" else spline.bezier_points)
    return plane, cage, points, reference


def _drag_points(cage, points, step):
    point = points[step % len(points)]
    point.co.x += 0.05 * (1 + step)
    point.co.y -= 0.03
    if hasattr(point, "handle_left"):  # a Bézier point's handles move with it, as in the viewport
        point.handle_left.x += 0.05 * (1 + step)
        point.handle_right.y -= 0.02
    cage.data.update_tag()
    bpy.context.view_layer.update()


@pytest.mark.parametrize("method, kind", [("CAUCHY_GREEN", "POLY"), ("CAUCHY_GREEN", "BEZIER"),
                                          ("SZEGO", "BEZIER"), ("MEAN_VALUE", "BEZIER")])
def test_a_drag_of_cage_points_is_replayed_and_equals_the_core(scene, ext, monkeypatch, method, kind):
    """A linear method on a Bézier cage replays on its controls and handles, the others on the
    evaluated points; every frame as the core gives it on the points read with mathutils."""
    plane, cage, points, reference = _cage_bound(method, kind)
    full = _full_updates(ext, monkeypatch)
    _drag_points(cage, points, 0)  # the first drag after bind: the plan is made by a full update
    made = len(full)
    for step in range(1, 6):
        _drag_points(cage, points, step)
        expected = reference.expected(bs.cage_points_world(cage))
        assert np.abs(bs.positions(plane) - expected).max() < TIGHT, step
    assert len(full) == made  # every later frame was a replay
    assert plane.complex_deform.last_error == ""


def test_playback_of_animated_cage_points_is_replayed_and_equals_the_core(scene, ext, monkeypatch):
    plane, cage, points, reference = _cage_bound("CAUCHY_GREEN", "POLY")
    for index, point in enumerate(points):
        point.keyframe_insert("co", frame=1)
        point.co.x += 0.05 * (index % 3)
        point.keyframe_insert("co", frame=9)
    assert not _played_after_two_frames(scene, ext, monkeypatch, plane,
                                        lambda: reference.expected(bs.cage_points_world(cage)), range(3, 9))


def test_playback_of_a_poly_cages_shape_keys_is_replayed_and_equals_blenders_mix(scene, ext, monkeypatch):
    """A Poly cage animated the way an artist animates a curve, by shape keys: its relative keys are mixed
    as Blender mixes them (the reference key, each unmuted key's value times its change from its own
    relative key; here one relative to another, one muted, one negative), every frame as ``to_mesh`` has it."""
    plane, cage, points, reference = _cage_bound("CAUCHY_GREEN", "POLY")
    cage.shape_key_add(name="Basis")
    lean, bulge, muted = (cage.shape_key_add(name=name) for name in ("Lean", "Bulge", "Muted"))
    for index, point in enumerate(lean.data):
        point.co.x += 0.1 * point.co.y
        bulge.data[index].co = point.co * 1.15  # relative to Lean, below
        muted.data[index].co.y += 0.5
    bulge.relative_key, muted.mute = lean, True
    for frame, values in ((1, (0.0, 0.0, 1.0)), (9, (1.0, -0.4, 1.0))):
        for block, value in zip((lean, bulge, muted), values):
            block.slider_min = -1.0
            block.value = value
            block.keyframe_insert("value", frame=frame)
    assert not _played_after_two_frames(scene, ext, monkeypatch, plane,
                                        lambda: reference.expected(bs.cage_points_world(cage)), range(3, 9))
    lean.id_data.animation_data_clear()  # (its keyframes would set the value back)
    lean.value = 0.3  # the slider dragged
    bpy.context.view_layer.update()
    assert np.abs(bs.positions(plane) - reference.expected(bs.cage_points_world(cage))).max() < TIGHT
    assert plane.complex_deform.last_error == ""


CAGE_CHANGES = {
    # Each goes the full way, which follows it or says what is wrong.
    "the cage object moved": (lambda cage, points: setattr(cage, "location", (0.2, 0.1, 0)), ""),
    "a modifier added (its points read through the evaluation)": (
        lambda cage, points: cage.modifiers.new("Wave", "WAVE"), ""),
    "a point added": (lambda cage, points: cage.data.splines[0].points.add(1), "points but was bound with"),
    "the curve opened": (lambda cage, points: setattr(cage.data.splines[0], "use_cyclic_u", False), "open curve"),
    "its collection disabled in viewports": (lambda cage, points: bs.hidden_collection(cage, hide_viewport=True),
                                             "is not in this scene's view layer"),
}


@pytest.mark.parametrize("change", CAGE_CHANGES, ids=list(CAGE_CHANGES))
def test_a_cage_changed_otherwise_than_its_points_updates_in_full(scene, ext, monkeypatch, change):
    plane, cage, points, reference = _cage_bound("CAUCHY_GREEN", "POLY")
    _drag_points(cage, points, 0)
    full = _full_updates(ext, monkeypatch)
    make, message = CAGE_CHANGES[change]
    make(cage, points)
    cage.data.update_tag()
    bpy.context.view_layer.update()
    assert full  # not a replay
    settings = plane.complex_deform
    if message:
        assert message in settings.last_error
    else:
        assert settings.last_error == ""
        assert np.abs(bs.positions(plane) - reference.expected(bs.cage_points_world(cage))).max() < TIGHT


def test_cage_playback_applies_an_animated_depth_of_the_planes_empties(scene, ext):
    """A cage method's plane takes its Depth from its Controls' empties: an animated Depth is not in the
    curve's points, so those frames update in full (as a fresh update of the same frame gives)."""
    plane, cage = bs.grid(subdivisions=12), bs.bezier_circle(radius=1.8)
    collection, empties = bs.empties(SPOTS)
    assert bs.bind(plane, cage=cage, controls=collection, method="CAUCHY_GREEN") == {"FINISHED"}
    for point in cage.data.splines[0].bezier_points:
        point.keyframe_insert("co", frame=1)
        point.co.x += 0.1
        point.keyframe_insert("co", frame=9)
    _play_an_animated_depth(scene, ext, plane, empties[2])


@pytest.mark.parametrize("planes", [2, 5], ids=["a few planes", "a layered character's count"])
def test_a_plane_in_another_scene_is_left_alone_by_this_scenes_updates(scene, ext, planes):
    """Each plane's scene is checked (for more than a few, against one set of the scene's names):
    the planes here follow the drag, the one linked only to another scene keeps its shape."""
    first, collection, empties, reference = _bound()
    cage = reference.cage
    others = [bs.grid(name=f"Part{index}", size=0.5, subdivisions=3, location=(0.2 * index - 0.4, 0.3, 0))
              for index in range(planes - 1)]
    for other in others:
        assert bs.bind(other, cage=cage, controls=collection, method="P2P") == {"FINISHED"}
    _drag(empties, 0)
    away = others[-1]
    bs.move_to(away, bpy.data.scenes.new("Elsewhere").collection)
    kept = bs.data_positions(away)
    for step in (1, 2):
        _drag(empties, step)
        assert np.abs(bs.positions(first) - reference.expected(_world(empties))).max() < TIGHT, step
    assert np.abs(bs.data_positions(away) - kept).max() == 0
    assert all(o.complex_deform.last_error == "" for o in [first, *others[:-1]])
