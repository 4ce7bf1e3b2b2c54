"""Overlap order: where a part is dragged over another, the control with the higher Depth is in front,
in rendered pixels (Cycles, EEVEE, Workbench), for parts on separate planes sharing one Controls collection."""

import bpy
import numpy as np
import pytest

import blender_scene as bs

RED, BLUE = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
SIZE = 32  # rendered pixels per side; the camera sees [-2, 2]^2


def _emission(name, rgb):
    material = bpy.data.materials.new(name)
    material.diffuse_color = (*rgb, 1.0)  # what Workbench shows
    if material.node_tree is None:  # 4.2 to 4.5; from 5.0 every material has its node tree
        material.use_nodes = True
    nodes = material.node_tree.nodes
    nodes.clear()
    emission, output = nodes.new("ShaderNodeEmission"), nodes.new("ShaderNodeOutputMaterial")
    emission.inputs["Color"].default_value = (*rgb, 1.0)
    material.node_tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    return material


def _two_parts(scene):
    """A red part on the left, a blue one on the right, one cage and one Controls collection for both."""
    cage = bs.bezier_circle(radius=2.2)
    collection, (red_pin, blue_pin, anchor) = bs.empties([(-0.6, 0.0, 0.0), (0.6, 0.0, 0.0), (0.0, -0.9, 0.0)])
    parts = []
    for name, x, rgb in (("Red", -0.6, RED), ("Blue", 0.6, BLUE)):
        plane = bs.grid(name=name, size=1.0, subdivisions=16, location=(x, 0, 0))
        plane.data.materials.append(_emission(name, rgb))
        assert bs.bind(plane, cage=cage, controls=collection, method="P2P") == {"FINISHED"}
        parts.append(plane)
    bs.ortho_camera(scene, 4.0)
    scene.render.resolution_x = scene.render.resolution_y = SIZE
    scene.render.film_transparent = True
    scene.view_settings.view_transform = "Standard"
    red_pin.location.x += 0.9  # drag the red part over the blue one
    bpy.context.view_layer.update()
    return parts, red_pin, blue_pin


def _render(scene, engine, tmp_path):
    scene.render.engine = engine
    if engine == "CYCLES":
        scene.cycles.samples, scene.cycles.device = 1, "CPU"
    elif engine == "BLENDER_WORKBENCH":
        scene.display.shading.light, scene.display.shading.color_type = "FLAT", "MATERIAL"
    else:
        scene.eevee.taa_render_samples = 1
    scene.render.filepath = str(tmp_path / f"{engine}.png")
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(scene.render.filepath)
    pixels = np.array(image.pixels[:], np.float32).reshape(SIZE, SIZE, 4)
    bpy.data.images.remove(image)
    return pixels


def _overlap_mask(parts):
    """Pixels covered by both parts' deformed triangles (their centres), from the mesh itself."""
    centres = (np.stack(np.meshgrid(np.arange(SIZE), np.arange(SIZE)), -1) + 0.5) / SIZE * 4 - 2
    covered = []
    for plane in parts:
        xy = bs.positions(plane)[:, :2] + np.array(plane.location[:2])  # world (the planes are not rotated)
        plane.data.calc_loop_triangles()
        hit = np.zeros((SIZE, SIZE), bool)
        for triangle in plane.data.loop_triangles:
            a, b, c = xy[list(triangle.vertices)]
            s1, s2, s3 = _cross(b - a, centres - a), _cross(c - b, centres - b), _cross(a - c, centres - c)
            hit |= ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
        covered.append(hit)
    both = covered[0] & covered[1]
    # Away from the edges by a pixel: edge pixels blend both parts and the background (anti-aliasing).
    inner = both.copy()
    inner[1:-1, 1:-1] &= both[:-2, 1:-1] & both[2:, 1:-1] & both[1:-1, :-2] & both[1:-1, 2:]
    inner[[0, -1], :] = inner[:, [0, -1]] = False
    return inner


def _cross(u, v):
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


@pytest.mark.parametrize("engine", ["CYCLES", "BLENDER_WORKBENCH", "EEVEE"])
def test_the_part_with_the_higher_depth_is_in_front_where_they_overlap(scene, tmp_path, engine):
    parts, red_pin, blue_pin = _two_parts(scene)
    overlap = _overlap_mask(parts)
    assert overlap.sum() >= 12, overlap.sum()  # the drag made a real overlap
    engine = bs.eevee_engine() if engine == "EEVEE" else engine
    for front, back, rgb in ((red_pin, blue_pin, RED), (blue_pin, red_pin, BLUE)):
        front.complex_deform.depth, back.complex_deform.depth = 1.0, 0.0
        pixels = _render(scene, engine, tmp_path)  # Blender images: row 0 at the bottom (y = -2)
        inside = pixels[overlap][:, :3]
        assert np.abs(inside - rgb).max() < 0.1, (engine, rgb, inside.mean(axis=0))


def test_depth_offsets_are_small_along_the_normal_and_keyframable(scene):
    parts, red_pin, _blue_pin = _two_parts(scene)
    before = bs.positions(parts[0])
    red_pin.complex_deform.depth = 2.0  # the update callback re-deforms at once
    after = bs.positions(parts[0])
    np.testing.assert_allclose(after[:, :2], before[:, :2], atol=1e-6)  # only along the normal
    # The red plane has only the red pin on it: it takes that depth whole, 2 steps of 1e-3 of the cage's size.
    np.testing.assert_allclose(after[:, 2] - before[:, 2], 2.0 * 1e-3 * 4.4, rtol=1e-4)
    np.testing.assert_allclose(bs.positions(parts[1])[:, 2], 0.0)  # the blue plane: its own pin, depth 0
    red_pin.keyframe_insert('complex_deform.depth', frame=1)
    red_pin.complex_deform.depth = 0.0
    red_pin.keyframe_insert('complex_deform.depth', frame=10)
    scene.frame_set(10)
    np.testing.assert_allclose(bs.positions(parts[0])[:, 2], before[:, 2], atol=1e-7)  # depth 0: no offset
    scene.frame_set(1)
    np.testing.assert_allclose(bs.positions(parts[0]), after, atol=1e-6)


def test_a_three_plane_character_sharing_controls_animates_and_bakes_with_its_order(scene, tmp_path):
    """Body, arm and head planes, one cage and one Controls collection; the arm in front (Depth 1)."""
    cage = bs.bezier_circle(radius=2.4)
    collection, (body_pin, arm_pin, head_pin) = bs.empties([(0.0, -0.6, 0), (0.9, 0.0, 0), (0.0, 0.9, 0)])
    parts = {}
    for name, location, size in (("Body", (0, -0.6, 0), 1.0), ("Arm", (0.9, 0, 0), 0.6), ("Head", (0, 0.9, 0), 0.6)):
        parts[name] = bs.grid(name=name, size=size, subdivisions=10, location=location)
        assert bs.bind(parts[name], cage=cage, controls=collection, method="P2P") == {"FINISHED"}
    arm_pin.complex_deform.depth = 1.0
    for frame, x in ((1, 0.9), (2, 0.5), (3, 0.1)):  # the arm swings in over the body
        arm_pin.location.x = x
        arm_pin.keyframe_insert("location", frame=frame)
    scene.frame_start, scene.frame_end = 1, 3
    shown = {}
    for frame in (1, 2, 3):
        scene.frame_set(frame)
        shown[frame] = {name: bs.positions(plane) for name, plane in parts.items()}
    assert np.abs(shown[3]["Arm"] - shown[1]["Arm"]).max() > 0.3  # the arm moved
    arm_lift = shown[3]["Arm"][:, 2].min()
    assert arm_lift > 0 and shown[3]["Body"][:, 2].max() < arm_lift  # the arm is in front wherever it goes

    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "character.blend"))
    for plane in parts.values():
        bs.activate(plane)
        assert bpy.ops.complex_deform.bake(format="PC2") == {"FINISHED"}
        assert bpy.ops.complex_deform.unbind() == {"FINISHED"}  # the cache alone plays it now
    for frame in (1, 2, 3):
        scene.frame_set(frame)
        for name, plane in parts.items():
            np.testing.assert_allclose(bs.positions(plane), shown[frame][name], atol=1e-6)
