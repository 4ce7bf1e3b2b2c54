"""Issue 4, item 4: baking the deformation to a point cache or shape keys.

The reference is what the live extension showed at each frame (evaluated
mesh, modifiers included), recorded by the test before baking.  After the
bake the deformation is removed (unbind: rest shape) or the file is opened
in a Blender without the extension, and Blender's own Mesh Cache modifier or
shape keys must show the same vertices.
"""

import os
import tempfile

import bpy
import numpy as np
import pytest
from mathutils import Vector

import blender_scene as bs
from conftest import play_without_extension
from complex_deform import pointcache

FRAMES = (1, 2, 3, 4)


def _animated(scene, with_modifier=True):
    """A P2P-bound grid whose top empty is keyframed over FRAMES, with a Displace after the deformer."""
    plane = bs.grid(subdivisions=8)
    if with_modifier:
        displace = plane.modifiers.new("Lift", "DISPLACE")  # no texture: a uniform offset along the normal
        displace.direction, displace.strength = "Z", 0.2
    cage = bs.bezier_circle(radius=1.8)
    collection, empties = bs.empties([(-0.7, -0.7, 0), (0.7, -0.7, 0), (0.0, 0.8, 0)])
    assert bs.bind(plane, cage=cage, controls=collection, method="P2P", smoothness=0.05) == {"FINISHED"}
    mover = empties[2]
    for frame, offset in zip(FRAMES, ((0, 0), (0.3, 0.2), (0.5, 0.6), (-0.2, 0.4))):
        mover.location = Vector((offset[0], 0.8 + offset[1], 0))
        mover.keyframe_insert("location", frame=frame)
    scene.frame_start, scene.frame_end = FRAMES[0], FRAMES[-1]
    return plane


def _live(scene, plane, frames=FRAMES):
    """What the extension shows at each frame (the reference)."""
    shown = {}
    for frame in frames:
        scene.frame_set(frame)
        shown[frame] = bs.positions(plane)
    scene.frame_set(1)
    assert np.abs(shown[frames[-1]] - shown[frames[0]]).max() > 0.1  # the animation moves the plane
    return shown


def _unbind(plane):
    bs.activate(plane)
    assert bpy.ops.complex_deform.unbind() == {"FINISHED"}


def _assert_plays(scene, plane, shown, frames=FRAMES):
    rest = bs.data_positions(plane)
    for frame in frames:
        scene.frame_set(frame)
        evaluated = bs.positions(plane)
        assert np.abs(evaluated - shown[frame]).max() < 1e-6, frame
        assert np.abs(evaluated - rest).max() > 0.05  # not merely the rest shape


def test_pc2_bake_plays_back_without_the_extension(scene, tmp_path):
    plane = _animated(scene)
    shown = _live(scene, plane)
    blend = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bs.activate(plane)
    assert bpy.ops.complex_deform.bake(format="PC2") == {"FINISHED"}

    modifier = plane.modifiers[0]
    assert (modifier.type, modifier.cache_format) == ("MESH_CACHE", "PC2")
    assert modifier.filepath == "//shot_Plane.pc2"  # next to the .blend, relative
    assert plane.modifiers[1].name == "Lift" and scene.frame_current == 1
    cache = pointcache.read(tmp_path / "shot_Plane.pc2")
    assert cache.samples.shape == (len(FRAMES), len(plane.data.vertices), 3)
    assert cache.start_frame == FRAMES[0]

    bpy.ops.wm.save_mainfile()
    # A fresh Blender whose user folder has no extension at all.
    present, out = play_without_extension(blend, (4, 2, 3, 1), tmp_path)
    assert present is False
    for frame in FRAMES:
        assert np.abs(out[frame] - shown[frame]).max() < 1e-6, frame

    _unbind(plane)  # and here, with the extension's deformation gone
    _assert_plays(scene, plane, shown)


def test_mdd_bake_of_a_sub_range_clamps_outside_it(scene, tmp_path):
    plane = _animated(scene)
    shown = _live(scene, plane)
    path = tmp_path / "cache" / "plane.mdd"  # the folder is created
    bs.activate(plane)
    assert bpy.ops.complex_deform.bake(format="MDD", frame_start=2, frame_end=3, filepath=str(path)) == {"FINISHED"}
    cache = pointcache.read(path)
    assert cache.format == "MDD" and cache.samples.shape[0] == 2
    np.testing.assert_allclose(cache.times, np.array([2, 3]) / scene.render.fps, rtol=1e-6)
    _unbind(plane)
    _assert_plays(scene, plane, shown, (2, 3))
    scene.frame_set(4)  # after the range: the last baked frame, as a clamped cache does
    assert np.abs(bs.positions(plane) - shown[3]).max() < 1e-6


def test_rebake_reuses_the_modifier(scene, tmp_path):
    plane = _animated(scene, with_modifier=False)
    bs.activate(plane)
    path = str(tmp_path / "a.pc2")
    assert bpy.ops.complex_deform.bake(format="PC2", filepath=path) == {"FINISHED"}
    assert bpy.ops.complex_deform.bake(format="MDD", filepath=str(tmp_path / "b.mdd")) == {"FINISHED"}
    assert [m.type for m in plane.modifiers] == ["MESH_CACHE"]
    assert plane.modifiers[0].cache_format == "MDD"
    assert sorted(os.listdir(tmp_path)) == ["a.pc2", "b.mdd"]  # no partial files left


def test_shape_key_bake_keys_one_frame_each(scene):
    plane = _animated(scene)
    shown = _live(scene, plane)
    bs.activate(plane)
    assert bpy.ops.complex_deform.bake(format="SHAPE_KEYS") == {"FINISHED"}
    assert not plane.complex_deform.is_bound  # the keys carry the deformation now
    blocks = plane.data.shape_keys.key_blocks
    assert [b.name for b in blocks] == ["Basis"] + [f"Complex Deform {f}" for f in FRAMES]
    _assert_plays(scene, plane, shown)
    for frame in FRAMES:
        scene.frame_set(frame)
        assert [b.value for b in blocks[1:]] == [1.0 if f == frame else 0.0 for f in FRAMES]
    scene.frame_set(2, subframe=0.5)  # halfway: a linear blend of frames 2 and 3
    values = {b.name: b.value for b in blocks[1:]}
    assert values["Complex Deform 2"] == pytest.approx(0.5) and values["Complex Deform 3"] == pytest.approx(0.5)


def test_unsaved_file_bakes_to_the_temp_folder(scene):
    plane = _animated(scene, with_modifier=False)
    bs.activate(plane)
    assert bpy.ops.complex_deform.bake(frame_start=1, frame_end=1) == {"FINISHED"}
    path = plane.modifiers[0].filepath
    assert os.path.isabs(path) and path.startswith(tempfile.gettempdir()) and os.path.isfile(path)


@pytest.mark.parametrize("case", ["unbound", "empty range", "unwritable", "relative, unsaved"])
def test_bad_input_cancels_and_changes_nothing(scene, tmp_path, case):
    plane = _animated(scene, with_modifier=False)
    bs.activate(plane)
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    arguments = {"filepath": str(tmp_path / "x.pc2")}
    if case == "unbound":
        bs.activate(bpy.data.objects["Cage"])
        message = "(?i)not a bound mesh"
    elif case == "empty range":
        arguments.update(frame_start=4, frame_end=2)
        message = "(?i)range 4-2 is empty"
    elif case == "relative, unsaved":
        arguments["filepath"] = "//x.pc2"
        message = "(?i)not saved yet"
    else:
        arguments["filepath"] = str(blocker / "x.pc2")  # a folder that is a file: even root cannot write there
        message = "(?i)cannot create the folder .*a file is in the way"
    scene.frame_set(1)  # the live deformation is up to date
    before = bs.data_positions(plane)
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.complex_deform.bake(**arguments)
    assert len(plane.modifiers) == 0 and plane.data.shape_keys is None
    assert sorted(os.listdir(tmp_path)) == ["a_file"]
    assert np.array_equal(bs.data_positions(plane), before) and scene.frame_current == 1


@pytest.mark.parametrize("format", ["PC2", "SHAPE_KEYS"])
def test_meshes_with_their_own_shape_keys_bake_too(scene, tmp_path, format):
    plane = bs.grid(subdivisions=8)
    plane.shape_key_add(name="Basis", from_mix=False)
    bulge = plane.shape_key_add(name="Bulge", from_mix=False)
    for point in bulge.data:
        point.co.z += 0.3 * (1 - point.co.x ** 2)
    bulge.value = 0.5
    cage = bs.bezier_circle(radius=1.8)
    collection, empties = bs.empties([(-0.7, -0.7, 0), (0.7, -0.7, 0), (0.0, 0.8, 0)])
    assert bs.bind(plane, cage=cage, controls=collection, method="P2P", smoothness=0.05) == {"FINISHED"}
    for frame, x in zip((1, 2), (0.0, 0.5)):
        empties[2].location.x = x
        empties[2].keyframe_insert("location", frame=frame)
    scene.frame_start, scene.frame_end = 1, 2
    shown = _live(scene, plane, (1, 2))
    assert np.abs(shown[1][:, 2]).max() > 0.1  # the artist's key shows
    assert bpy.ops.complex_deform.bake(format=format, filepath=str(tmp_path / "a.pc2")) == {"FINISHED"}
    if plane.complex_deform.is_bound:
        _unbind(plane)
    _assert_plays(scene, plane, shown, (1, 2))


def test_output_panel_sits_under_the_main_panel(ext):
    panel = bpy.types.OBJECT_PT_complex_deform_output
    assert panel.bl_parent_id == "OBJECT_PT_complex_deform"
    assert {"complex_deform.bake", "complex_deform.export_image"} <= {
        f"complex_deform.{name}" for name in dir(bpy.ops.complex_deform)}
