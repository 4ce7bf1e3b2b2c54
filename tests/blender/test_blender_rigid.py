"""Issue 10: Point to Point — Rigid in Blender, and the per-control Rotation (Auto / Fixed).

References are computed here: the source-tree ``core.bind`` on targets read
from the scene with mathutils (``blender_scene.Reference``).  P2P Rigid is
warm-started from the previous frame, so its reference deformer is driven
through the same frames as the scene; where the extension starts cold (a
fresh process) it is compared with a cold core solve, and with the warm
playback to a tolerance tied to the solver's.
"""

import json
import textwrap

import bpy
import numpy as np
import pytest
from mathutils import Vector

import blender_scene as bs
from conftest import play_without_extension, run_blender_script
from test_blender_export import CAMERA, _coverage, _grow, _projected_triangles, _rendered, _textured_plane
from complex_deform import pointcache
from complex_deform.core import p2p_rigid

FRAMES = (1, 2, 3, 4)
SPOTS = [(-0.7, -0.7, 0), (0.7, -0.7, 0), (0.0, 0.8, 0)]
DRAG = ((0.0, 0.0), (0.3, 0.2), (0.5, 0.6), (-0.2, 0.4))  # the top empty's offset per frame
RADIUS = 1.8  # the cage circle
TIGHT = 2e-5  # the same solve in float32: extension and reference differ by rounding only
# A cold solve and a warm-started one stop at a relative energy change of DEFAULT_TOLERANCE:
# they agree to about that fraction of the shape's size.
WARM_VS_COLD = p2p_rigid.DEFAULT_TOLERANCE * 2 * RADIUS


def _rigid_scene(scene, subdivisions=12):
    """A P2P Rigid plane whose top empty is keyframed over FRAMES; its reference and empties."""
    plane, cage = bs.grid(subdivisions=subdivisions), bs.bezier_circle(radius=RADIUS)
    collection, empties = bs.empties(SPOTS)
    reference = bs.Reference(plane, cage, "p2p_rigid", cage=cage, controls=empties)
    assert bs.bind(plane, cage=cage, controls=collection, method="P2P_RIGID") == {"FINISHED"}
    for frame, (dx, dy) in zip(FRAMES, DRAG):
        empties[2].location = Vector((dx, 0.8 + dy, 0))
        empties[2].keyframe_insert("location", frame=frame)
    scene.frame_start, scene.frame_end = FRAMES[0], FRAMES[-1]
    scene.frame_set(FRAMES[0])
    return plane, reference, empties


def _targets(empties):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    return [e.evaluated_get(depsgraph).matrix_world.translation.copy() for e in empties]


def _played(scene, plane, reference, empties, frames=FRAMES):
    """What the extension shows at each frame, and what the core gives driven through the same frames."""
    core_deformer = reference.deformer()
    shown, expected = {}, {}
    for frame in frames:
        scene.frame_set(frame)
        shown[frame] = bs.positions(plane)
        expected[frame] = reference.expected(_targets(empties), deformer=core_deformer)
    return shown, expected


def test_binds_follows_keyframed_empties_and_matches_the_core(scene):
    plane, reference, empties = _rigid_scene(scene)
    settings = plane.complex_deform
    assert settings.is_bound and settings.control_count == 3 and settings.last_error == ""
    shown, expected = _played(scene, plane, reference, empties)
    for frame in FRAMES:
        assert np.abs(shown[frame] - expected[frame]).max() < TIGHT, frame
    assert np.abs(shown[4] - shown[1]).max() > 0.2  # the drag moves the plane
    # The pins land near their empties (soft pins: within 2 % of the shape's size).
    top = int(np.argmin(np.abs(reference.rest_xy - 0.8j)))  # a grid vertex under the top empty's rest spot
    assert abs(reference.rest_xy[top] - 0.8j) < 0.1
    for frame, (dx, dy) in zip(FRAMES, DRAG):
        moved = shown[frame][top, :2] - (reference.rest_xy[top].real, reference.rest_xy[top].imag)
        assert np.hypot(*(moved - (dx, dy))) < 0.02 * 2 * RADIUS, frame
    assert settings.last_error == "" and "without folding" not in settings.notice  # reachable: no fold note


def test_pc2_bake_plays_back_without_the_extension(scene, tmp_path):
    plane, reference, empties = _rigid_scene(scene)
    shown_during_bake = {}

    def record(scene_, *_):  # runs after the extension's own handler: what it showed at this frame
        shown_during_bake[scene_.frame_current] = bs.data_positions(plane)

    blend = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.app.handlers.frame_change_post.append(record)
    try:
        bs.activate(plane)
        assert bpy.ops.complex_deform.bake(format="PC2") == {"FINISHED"}
    finally:
        bpy.app.handlers.frame_change_post.remove(record)
    assert set(FRAMES) <= set(shown_during_bake)
    # What the bake showed is the core's answer on the same frame sequence.
    core_deformer = reference.deformer()
    for frame in FRAMES:
        scene.frame_set(frame)  # (reads the empties; the extension's own write is not looked at)
        expected = reference.expected(_targets(empties), deformer=core_deformer)
        assert np.abs(shown_during_bake[frame] - expected).max() < TIGHT, frame
    assert pointcache.read(tmp_path / "shot_Plane.pc2").samples.shape == (len(FRAMES), len(plane.data.vertices), 3)
    bpy.ops.wm.save_mainfile()
    present, out = play_without_extension(blend, (4, 2, 3, 1), tmp_path)
    assert present is False
    for frame in FRAMES:
        assert np.abs(out[frame] - shown_during_bake[frame]).max() < 1e-6, frame
    assert np.abs(out[4] - out[1]).max() > 0.2


def test_export_deformed_image_shows_the_rigid_pose(scene, tmp_path):
    plane = _textured_plane()  # 3 x 2, a smooth texture
    cage = bs.bezier_circle(radius=2.2)
    collection, empties = bs.empties([(-1.0, -0.5, 0), (1.0, -0.5, 0), (0.0, 0.6, 0)])
    rest = bs.data_positions(plane)
    assert bs.bind(plane, cage=cage, controls=collection, method="P2P_RIGID") == {"FINISHED"}
    empties[1].location = (1.3, 0.2, 0)
    bpy.context.view_layer.update()
    assert plane.complex_deform.last_error == ""
    path = tmp_path / "rigid.png"
    bs.activate(plane)
    assert bpy.ops.complex_deform.export_image(filepath=str(path), keep_camera=True) == {"FINISHED"}
    alpha = _rendered(path)[..., 3]
    index, _weights = _coverage(_projected_triangles(scene, plane, bpy.data.objects[CAMERA])[0])
    inside = index >= 0
    assert (alpha[~_grow(~inside, 2)] > 0.99).all()  # the deformed mesh, not the rest one, is drawn
    assert (alpha[~_grow(inside, 2)] < 0.01).all()
    assert np.abs(bs.data_positions(plane) - rest).max() > 0.1  # and it is a deformed pose


def _grid_flips(plane, rest_xy):
    """Vertices of triangles whose orientation flipped (the deformed mesh, read here)."""
    plane.data.calc_loop_triangles()
    triangles = np.array([t.vertices[:] for t in plane.data.loop_triangles])
    now = bs.data_positions(plane)
    z = now[:, 0] + 1j * now[:, 1]

    def area(points):
        a, b, c = (points[triangles[:, k]] for k in range(3))
        return ((b - a).conjugate() * (c - a)).imag

    return np.unique(triangles[np.sign(area(z)) != np.sign(area(rest_xy))])


def _overlay(plane, name, width=1):
    data = plane.data.attributes[name].data
    values = np.empty(len(data) * width, np.float32)
    data.foreach_get("value" if width == 1 else "color", values)
    return values.reshape(-1, width) if width > 1 else values


def test_show_distortion_on_a_fold_free_pose_is_the_areas_scale(scene):
    plane, reference, empties = _rigid_scene(scene, subdivisions=16)
    plane.complex_deform.show_distortion = True
    core_deformer = reference.deformer()
    for frame in FRAMES:
        scene.frame_set(frame)
        reference.expected(_targets(empties), deformer=core_deformer)
    singular = core_deformer.singular_values()
    assert singular[:, 1].min() > 0  # the reference pose is fold-free
    scale = _overlay(plane, "complex_deform_scale")
    np.testing.assert_allclose(scale, np.sqrt(singular[:, 0] * singular[:, 1]), rtol=1e-4)
    assert np.ptp(scale) > 0.05  # the drag does change the scale somewhere
    colors = _overlay(plane, "complex_deform_distortion", 4)
    assert not np.all(colors == (0.0, 1.0, 0.0, 1.0), axis=1).any()  # no vertex marked as a fold
    assert _grid_flips(plane, reference.rest_xy).size == 0


FRESH_PROCESS = textwrap.dedent("""
    import json, sys
    import bpy
    import addon_utils
    addon_utils.enable("bl_ext.user_default.complex_deform")  # installed in the same BLENDER_USER_RESOURCES
    bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
    plane = bpy.data.objects["Plane"]
    bpy.context.scene.frame_set(4)  # straight to the last frame: a cold solve
    mesh = plane.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
    out = {"bound": plane.complex_deform.is_bound, "method": plane.complex_deform.method,
           "frame4": [v.co[:] for v in mesh.vertices], "status": plane.complex_deform.last_error}
    print("RESULT" + json.dumps(out))
""")


def test_saved_file_gives_the_same_frame_in_a_fresh_process(scene, tmp_path):
    plane, reference, empties = _rigid_scene(scene)
    shown, _expected = _played(scene, plane, reference, empties)
    scene.frame_set(1)
    path = tmp_path / "rigid.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    result = run_blender_script(FRESH_PROCESS, path)
    assert result.returncode == 0, result.stderr[-2000:]
    out = json.loads(next(l for l in result.stdout.splitlines() if l.startswith("RESULT"))[len("RESULT"):])
    assert out["bound"] and out["method"] == "P2P_RIGID" and out["status"] == ""
    reopened = np.array(out["frame4"])
    scene.frame_set(4)
    cold = reference.expected(_targets(empties))  # a fresh core deformer: one solve from the rest pose
    assert np.abs(reopened - cold).max() < TIGHT
    assert np.abs(reopened - shown[4]).max() < WARM_VS_COLD  # the warm-started playback, within the tolerance
    assert "Traceback" not in result.stdout + result.stderr


def test_a_pose_that_would_fold_says_so_and_writes_no_nan(scene):
    plane, cage = bs.grid(subdivisions=12), bs.bezier_circle(radius=RADIUS)
    collection, empties = bs.empties(SPOTS + [(0.0, 0.0, 0)])
    reference = bs.Reference(plane, cage, "p2p_rigid", cage=cage, controls=empties)
    assert bs.bind(plane, cage=cage, controls=collection, method="P2P_RIGID") == {"FINISHED"}
    plane.complex_deform.show_distortion = True
    empties[3].location = (0.0, -1.6, 0)  # the centre pulled below the two bottom pins
    bpy.context.view_layer.update()
    core_deformer = reference.deformer()
    expected = reference.expected(_targets(empties), deformer=core_deformer)
    assert core_deformer.message == p2p_rigid.FOLD_MESSAGE  # the pose does need a fold (checked in core)
    settings = plane.complex_deform
    assert settings.last_error == ""  # a note on a frame it did write, not a fault
    note = next(line for line in settings.notice.splitlines() if "without folding" in line)
    assert note[0].isupper()
    now = bs.data_positions(plane)
    assert np.isfinite(now).all()
    assert np.abs(now - expected).max() < TIGHT  # the nearest fold-free shape, as the core keeps it
    assert _grid_flips(plane, reference.rest_xy).size == 0
    green = np.all(_overlay(plane, "complex_deform_distortion", 4) == (0.0, 1.0, 0.0, 1.0), axis=1)
    assert not green.any()
    empties[3].location = (0.1, 0.1, 0)  # a reachable pose again: the note goes
    bpy.context.view_layer.update()
    assert "without folding" not in plane.complex_deform.notice


def test_a_frame_that_would_fold_between_vertices_keeps_the_last_shape_and_says_so(scene, ext, monkeypatch):
    """The solver checks its map at the mesh's vertices; the mesh's triangles are checked in Blender.
    A deformer whose output flips triangles (here: mirrored, every triangle flipped) is not written."""
    plane, _reference, empties = _rigid_scene(scene)
    scene.frame_set(2)
    shown = bs.data_positions(plane)
    deformers = ext.blender.runtime.entry(plane.name, plane.complex_deform["cd_bind_id"]).deformers
    deformer = next(reversed(deformers.values()))
    solve = deformer.deform
    monkeypatch.setattr(deformer, "deform", lambda *args: np.conj(solve(*args)))  # mirrored in x
    scene.frame_set(3)
    assert np.abs(bs.data_positions(plane) - shown).max() == 0  # the last shape stays
    settings = plane.complex_deform
    assert settings.last_error == ""  # a notice, not a fault
    assert any("fold the picture between mesh vertices" in line for line in settings.notice.splitlines())
    monkeypatch.setattr(deformer, "deform", solve)
    scene.frame_set(4)
    assert np.abs(bs.data_positions(plane) - shown).max() > 1e-3  # deforms again, the notice goes
    assert "between mesh vertices" not in plane.complex_deform.notice


def _axis(empty) -> complex:
    """The empty's X axis in the plane (world XY here): its turn and scale about the normal."""
    column = empty.matrix_world.col[0]
    return complex(column.x, column.y)


@pytest.mark.parametrize("method", ["P2P", "P2P_RIGID"])
def test_auto_pins_no_angle_and_fixed_turns_the_picture_around_one_empty(scene, method):
    key = method.lower()
    results = {}
    for case in ("auto", "fixed"):
        bpy.ops.wm.read_homefile(use_empty=True)
        plane, cage = bs.grid(subdivisions=12), bs.bezier_circle(radius=RADIUS)
        collection, empties = bs.empties(SPOTS)
        spin = empties[2]
        spin.complex_deform.rotation = "FIXED" if case == "fixed" else "AUTO"
        params = {"smoothness": 0.02}
        if case == "fixed":
            params["derivative_targets"] = np.array([False, False, True])
        reference = bs.Reference(plane, cage, key, cage=cage, controls=empties, **params)
        # The old Use Empty Rotation: every empty's angle pinned (unrotated ones at 0 degrees).
        pinned = bs.Reference(plane, cage, key, cage=cage, controls=empties, smoothness=0.02,
                              derivative_targets=np.ones(3, bool))
        rest_axis = _axis(spin)
        assert bs.bind(plane, cage=cage, controls=collection, method=method, smoothness=0.02) == {"FINISHED"}
        spin.rotation_euler.z = 0.3  # (a Fixed turn of 0.4 already folds P2P Rigid here)
        spin.location = (0.2, 0.9, 0)
        bpy.context.view_layer.update()
        assert plane.complex_deform.last_error == "" and "without folding" not in plane.complex_deform.notice
        derivatives = np.array([_axis(spin) / rest_axis]) if case == "fixed" else None
        expected = reference.expected(_targets(empties), derivatives)
        results[case] = bs.positions(plane)
        assert np.abs(results[case] - expected).max() < TIGHT, case
        if case == "auto":
            # Every empty in Auto: no angle pinned, not even the unrotated ones' 0 degrees.
            assert np.abs(results[case] - pinned.expected(_targets(empties), np.ones(3))).max() > 1e-3
    assert np.abs(results["fixed"] - results["auto"]).max() > 0.02  # Fixed does turn the picture


def test_a_fixed_turn_that_would_fold_is_held_back_and_the_notice_says_so(scene):
    plane, cage = bs.grid(subdivisions=12), bs.bezier_circle(radius=RADIUS)
    collection, empties = bs.empties(SPOTS)
    spin = empties[2]
    spin.complex_deform.rotation = "FIXED"
    reference = bs.Reference(plane, cage, "p2p_rigid", cage=cage, controls=empties, smoothness=0.02,
                             derivative_targets=np.array([False, False, True]))
    rest_axis = _axis(spin)
    assert bs.bind(plane, cage=cage, controls=collection, method="P2P_RIGID", smoothness=0.02) == {"FINISHED"}
    spin.rotation_euler.z = 1.0  # far past the turn that folds here (about 0.4)
    spin.location = (0.2, 0.9, 0)
    bpy.context.view_layer.update()
    core_deformer = reference.deformer()
    expected = reference.expected(_targets(empties), np.array([_axis(spin) / rest_axis]), deformer=core_deformer)
    assert core_deformer.message == p2p_rigid.TURN_MESSAGE and 0 < core_deformer.status.turn < 1
    settings = plane.complex_deform
    assert settings.last_error == ""
    assert any("its turn is held back" in line for line in settings.notice.splitlines())
    shown = bs.positions(plane)
    assert np.isfinite(shown).all() and np.abs(shown - expected).max() < TIGHT
    assert _grid_flips(plane, reference.rest_xy).size == 0
    spin.rotation_euler.z = 0.1  # a turn it can make: the note goes
    bpy.context.view_layer.update()
    assert "held back" not in plane.complex_deform.notice


def test_a_plane_given_controls_by_the_pin_tool_defaults_to_p2p_rigid(scene):
    plane = bs.grid(subdivisions=12)
    assert plane.complex_deform.method == "CAUCHY_GREEN"  # the property's default (what old files read)
    down = (0.0, 0.0, -1.0)
    bs.activate(plane)
    assert bpy.ops.complex_deform.pin(ray_origin=(0.3, 0.2, 5.0), ray_direction=down) == {"FINISHED"}
    assert plane.complex_deform.method == "P2P_RIGID"
    bpy.ops.complex_deform.pin(ray_origin=(-0.4, -0.3, 5.0), ray_direction=down)
    plane.complex_deform.cage = bs.bezier_circle(radius=RADIUS)
    bs.activate(plane)
    assert bpy.ops.complex_deform.bind() == {"FINISHED"} and plane.complex_deform.control_count == 2
    picked = bs.grid("Picked", subdivisions=4, location=(5, 0, 0))
    picked.complex_deform.method = "CAUCHY_GREEN"  # chosen by the artist (even the default value): kept
    bs.activate(picked)
    assert bpy.ops.complex_deform.add_control(at="CURSOR") == {"FINISHED"}
    assert picked.complex_deform.controls is not None and picked.complex_deform.method == "CAUCHY_GREEN"


def test_a_bake_through_a_pose_held_back_from_a_fold_bakes_it(scene, tmp_path):
    plane, cage = bs.grid(subdivisions=8), bs.bezier_circle(radius=RADIUS)
    collection, empties = bs.empties(SPOTS + [(0.0, 0.0, 0)])
    assert bs.bind(plane, cage=cage, controls=collection, method="P2P_RIGID") == {"FINISHED"}
    centre = empties[3]
    centre.keyframe_insert("location", frame=1)
    centre.location = (0.0, -1.6, 0)  # as above: only reachable by folding
    centre.keyframe_insert("location", frame=2)
    scene.frame_start, scene.frame_end = 1, 2
    scene.frame_set(2)
    held = bs.data_positions(plane)
    assert "without folding" in plane.complex_deform.notice  # a note on the frame, not a fault
    scene.frame_set(1)
    bs.activate(plane)
    path = tmp_path / "held.pc2"
    assert bpy.ops.complex_deform.bake(format="PC2", filepath=str(path)) == {"FINISHED"}
    samples = pointcache.read(path).samples
    assert np.isfinite(samples).all() and np.abs(samples[1] - held).max() < TIGHT
