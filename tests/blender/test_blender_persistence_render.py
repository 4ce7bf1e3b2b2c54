"""Headless Cycles renders show the deformation; a saved file deforms the same
in a fresh process without rebinding."""

import json
import textwrap

import bpy
import numpy as np
import pytest
from mathutils import Vector

import blender_scene as bs
from conftest import run_blender_script


def _animated_scene(scene):
    plane = bs.grid(subdivisions=16)
    cage = bs.bezier_circle(radius=1.8)
    collection, empties = bs.empties([(-0.7, -0.7, 0), (0.7, -0.7, 0), (0.0, 0.8, 0)])
    assert bs.bind(plane, cage=cage, controls=collection, method="P2P", smoothness=0.05) == {"FINISHED"}
    mover = empties[2]
    mover.keyframe_insert("location", frame=1)
    mover.location += Vector((0.5, 0.6, 0))
    mover.keyframe_insert("location", frame=2)
    scene.frame_start, scene.frame_end = 1, 2
    return plane, cage, empties


def test_cycles_animation_render_shows_the_deformation(scene, tmp_path):
    plane, _cage, _empties = _animated_scene(scene)
    material = bpy.data.materials.new("Emit")
    if material.node_tree is None:  # Blender < 5 creates materials without nodes
        material.use_nodes = True
    nodes = material.node_tree.nodes
    nodes.clear()
    emission, output = nodes.new("ShaderNodeEmission"), nodes.new("ShaderNodeOutputMaterial")
    emission.inputs["Strength"].default_value = 1.0
    material.node_tree.links.new(emission.outputs[0], output.inputs[0])
    plane.data.materials.append(material)
    bs.ortho_camera(scene, 4.0)
    render = scene.render
    render.engine = "CYCLES"
    scene.cycles.samples, scene.cycles.device = 2, "CPU"
    render.resolution_x = render.resolution_y = 48
    render.resolution_percentage = 100
    render.filepath = str(tmp_path / "frame_")
    render.image_settings.file_format = "PNG"
    assert render.use_lock_interface  # set by bind, as the API docs ask for data-changing handlers
    bpy.ops.render.render(animation=True)
    images = []
    for frame in (1, 2):
        image = bpy.data.images.load(str(tmp_path / f"frame_{frame:04d}.png"))
        pixels = np.array(image.pixels[:]).reshape(48, 48, 4)[..., :3].mean(axis=2)
        images.append(pixels > 0.5)
    lit_1, lit_2 = images
    assert 200 < lit_1.sum() < 48 * 48 - 200  # the plane is in view
    changed = lit_1 != lit_2
    assert changed.sum() > 20  # the deformation moved the plane between the frames
    # The plane grew towards +x+y where the empty was dragged: new pixels there.
    rows, cols = np.nonzero(lit_2 & ~lit_1)
    assert len(rows) and cols.mean() > 24 and rows.mean() > 24  # Blender's pixel rows start at the bottom


FRESH_PROCESS = textwrap.dedent("""
    import json, sys
    import bpy
    import addon_utils
    import numpy as np
    module = "bl_ext.user_default.complex_deform"
    addon_utils.enable(module)  # installed in the same BLENDER_USER_RESOURCES
    bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
    plane = bpy.data.objects["Plane"]
    out = {"bound": plane.complex_deform.is_bound, "bind_id": plane.complex_deform["cd_bind_id"]}
    for frame in (2, 1, 2):
        bpy.context.scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        mesh = plane.evaluated_get(depsgraph).to_mesh()
        out[f"frame{frame}"] = [v.co[:] for v in mesh.vertices]
    out["status"] = plane.complex_deform.last_error
    out["matrix"] = plane.complex_deform.matrix_size
    print("RESULT" + json.dumps(out))
""")


def test_saved_file_deforms_identically_in_a_fresh_process(scene, tmp_path):
    plane, _cage, _empties = _animated_scene(scene)
    scene.frame_set(2)
    expected_2 = bs.positions(plane)
    scene.frame_set(1)
    expected_1 = bs.positions(plane)
    bind_id = plane.complex_deform["cd_bind_id"]
    path = tmp_path / "saved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    result = run_blender_script(FRESH_PROCESS, path)
    assert result.returncode == 0, result.stderr[-2000:]
    line = next(l for l in result.stdout.splitlines() if l.startswith("RESULT"))
    out = json.loads(line[len("RESULT"):])
    assert out["bound"] and out["bind_id"] == bind_id  # no rebind happened
    assert out["status"] == "" and "x" in out["matrix"]  # the matrix was rebuilt lazily
    assert np.abs(np.array(out["frame2"]) - expected_2).max() < 1e-6
    assert np.abs(np.array(out["frame1"]) - expected_1).max() < 1e-6
    assert np.abs(expected_2 - expected_1).max() > 0.05
    assert "Traceback" not in result.stdout + result.stderr


@pytest.mark.parametrize("where", ["on the cage", "on its collection"])
def test_a_cage_disabled_in_renders_is_explained_once_not_per_frame(scene, tmp_path, capfd, where):
    plane = bs.grid(subdivisions=8)
    cage = bs.bezier_circle(radius=1.8)
    if where == "on the cage":
        cage.hide_render = True
    else:
        bs.hidden_collection(cage, hide_render=True)
    bs.activate(plane)
    plane.complex_deform.cage = cage
    assert bpy.ops.complex_deform.bind() == {"FINISHED"}
    assert "disabled in renders" in capfd.readouterr().out  # the bind's warning
    cage.keyframe_insert("scale", frame=1)
    cage.scale = (1.4, 1.4, 1.4)
    cage.keyframe_insert("scale", frame=3)
    bs.ortho_camera(scene, 4.0)
    scene.render.engine, scene.cycles.samples = "CYCLES", 1
    scene.render.resolution_x = scene.render.resolution_y = 8
    scene.frame_start, scene.frame_end = 1, 3
    scene.render.filepath = str(tmp_path / "frame_")
    bpy.ops.render.render(animation=True)
    out = capfd.readouterr()
    notices = [line for line in out.out.splitlines() if "keeps its last shape in this render" in line]
    assert len(notices) == 1 and "disabled in renders" in notices[0]
    assert "Traceback" not in out.out + out.err
