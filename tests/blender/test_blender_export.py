"""Issue 4, item 5: exporting the deformed plane to a transparent PNG.

The reference is computed here: the evaluated mesh's triangles projected
with Blender's ``world_to_camera_view`` through the export camera, a
point-in-triangle test per pixel centre, and the texture sampled at the
pixel's preimage (barycentric coordinates in the deformed triangle applied
to the triangle's UVs).
"""

import os

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

import blender_scene as bs

WIDTH, HEIGHT = 48, 32
CAMERA = "Complex Deform Export Camera"


def _texture() -> np.ndarray:
    """A smooth RGBA texture (rows from the bottom, as Blender stores them)."""
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH] + 0.5
    rgba = np.ones((HEIGHT, WIDTH, 4), np.float32)
    rgba[..., 0] = 0.1 + 0.8 * x / WIDTH
    rgba[..., 1] = 0.1 + 0.8 * y / HEIGHT
    rgba[..., 2] = 0.5 + 0.3 * np.sin(2 * np.pi * x / WIDTH)
    return rgba


def _textured_plane():
    plane = bs.grid(subdivisions=12)
    plane.scale = (1.5, 1, 1)  # the picture's aspect (primitive_grid_add ignores its scale argument)
    image = bpy.data.images.new("Checker", WIDTH, HEIGHT, alpha=True)
    image.pixels.foreach_set(_texture().ravel())
    material = bpy.data.materials.new("Picture")
    if material.node_tree is None:  # Blender < 5 creates materials without nodes
        material.use_nodes = True
    nodes = material.node_tree.nodes
    texture = nodes.new("ShaderNodeTexImage")
    texture.image = image
    material.node_tree.links.new(texture.outputs["Color"], nodes["Principled BSDF"].inputs["Base Color"])
    nodes.active = texture
    plane.data.materials.append(material)
    return plane


def _deformed_scene():
    plane = _textured_plane()
    cage = bs.bezier_circle(radius=2.2)
    assert bs.bind(plane, cage=cage, method="CAUCHY_GREEN") == {"FINISHED"}
    points = cage.data.splines[0].bezier_points
    for attr in ("co", "handle_left", "handle_right"):
        getattr(points[0], attr).x += 0.6  # pull the right side out, and twist the top
        getattr(points[1], attr).x -= 0.5
    bpy.context.view_layer.update()
    return plane


def _rendered(path) -> np.ndarray:
    image = bpy.data.images.load(str(path))
    try:
        assert tuple(image.size) == (WIDTH, HEIGHT)
        return np.array(image.pixels[:], np.float32).reshape(HEIGHT, WIDTH, 4)
    finally:
        bpy.data.images.remove(image)


def _projected_triangles(scene, plane, camera):
    """Deformed triangles in pixel coordinates ``(t, 3, 2)`` and their UVs ``(t, 3, 2)``."""
    render = scene.render
    saved = render.resolution_x, render.resolution_y, render.resolution_percentage
    render.resolution_x, render.resolution_y, render.resolution_percentage = WIDTH, HEIGHT, 100
    evaluated = plane.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    mesh.calc_loop_triangles()
    uv = mesh.uv_layers.active.data
    pixels = [world_to_camera_view(scene, camera, evaluated.matrix_world @ v.co) for v in mesh.vertices]
    pixels = np.array([(p.x * WIDTH, p.y * HEIGHT) for p in pixels])
    triangles = np.array([pixels[list(t.vertices)] for t in mesh.loop_triangles])
    uvs = np.array([[uv[i].uv[:] for i in t.loops] for t in mesh.loop_triangles])
    evaluated.to_mesh_clear()
    render.resolution_x, render.resolution_y, render.resolution_percentage = saved
    return triangles, uvs


def _coverage(triangles):
    """For every pixel centre: the index of the triangle holding it (-1: none) and its barycentrics."""
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH] + 0.5
    centres = np.stack([x.ravel(), y.ravel()], axis=1)
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    det = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    d = centres[:, None, :] - a[None]
    l1 = (d[..., 0] * (c - a)[:, 1] - d[..., 1] * (c - a)[:, 0]) / det
    l2 = ((b - a)[:, 0] * d[..., 1] - (b - a)[:, 1] * d[..., 0]) / det
    weights = np.stack([1 - l1 - l2, l1, l2], axis=-1)
    inside = (weights >= -1e-9).all(axis=-1)
    index = np.where(inside.any(axis=1), inside.argmax(axis=1), -1)
    return index.reshape(HEIGHT, WIDTH), weights[np.arange(index.size), np.maximum(index, 0)].reshape(HEIGHT, WIDTH, 3)


def _grow(mask, steps):
    grown = mask.copy()
    for _ in range(steps):
        padded = np.pad(grown, 1)
        grown = padded[1:-1, 1:-1] | padded[:-2, 1:-1] | padded[2:, 1:-1] | padded[1:-1, :-2] | padded[1:-1, 2:]
    return grown


def _bilinear(texture, uv):
    x = np.clip(uv[0] * WIDTH - 0.5, 0, WIDTH - 1)
    y = np.clip(uv[1] * HEIGHT - 0.5, 0, HEIGHT - 1)
    x0, y0 = min(int(x), WIDTH - 2), min(int(y), HEIGHT - 2)
    fx, fy = x - x0, y - y0
    top = texture[y0, x0] * (1 - fx) + texture[y0, x0 + 1] * fx
    bottom = texture[y0 + 1, x0] * (1 - fx) + texture[y0 + 1, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


def test_export_matches_the_deformed_mesh_pixel_for_pixel(scene, tmp_path):
    plane = _deformed_scene()
    engine, camera_before, scenes = scene.render.engine, scene.camera, len(bpy.data.scenes)
    deformed = bs.data_positions(plane)
    path = tmp_path / "deformed.png"
    bs.activate(plane)
    assert bpy.ops.complex_deform.export_image(filepath=str(path), keep_camera=True) == {"FINISHED"}
    assert (scene.render.engine, scene.camera, len(bpy.data.scenes)) == (engine, camera_before, scenes)
    bpy.context.view_layer.update()
    assert plane.complex_deform.last_error == "" and np.array_equal(bs.data_positions(plane), deformed)
    pixels = _rendered(path)
    camera = bpy.data.objects[CAMERA]
    triangles, uvs = _projected_triangles(scene, plane, camera)
    # The camera frames the source image: the rest plane's corners fall on the canvas corners.
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = WIDTH, HEIGHT, 100
    corners = [world_to_camera_view(scene, camera, Vector((x, y, 0))) for x in (-1.5, 1.5) for y in (-1, 1)]
    assert np.allclose([(c.x * WIDTH, c.y * HEIGHT) for c in corners],
                       [(0, 0), (0, HEIGHT), (WIDTH, 0), (WIDTH, HEIGHT)], atol=1e-3)

    index, weights = _coverage(triangles)
    inside = index >= 0
    alpha = pixels[..., 3]
    assert 0.3 * inside.size < inside.sum() < 0.95 * inside.size
    assert (alpha[~_grow(~inside, 2)] > 0.99).all()  # two pixels inside the outline: opaque
    assert (alpha[~_grow(inside, 2)] < 0.01).all()  # two pixels outside: transparent

    texture = _texture()
    deep = np.argwhere(~_grow(~inside, 3))
    for row, col in deep[np.random.default_rng(0).choice(len(deep), 25, replace=False)]:
        uv = weights[row, col] @ uvs[index[row, col]]
        expected = _bilinear(texture, uv)[:3]
        assert np.abs(pixels[row, col, :3] - expected).max() < 0.02, (row, col, pixels[row, col], expected)


def test_without_an_image_the_resolution_sets_the_longer_side(scene, tmp_path):
    plane = bs.grid(subdivisions=4)  # unbound, no material: its own frame
    plane.scale = (2, 1, 1)
    path = tmp_path / "plain.png"
    assert bpy.ops.complex_deform.export_image(filepath=str(path), resolution=40) == {"FINISHED"}
    image = bpy.data.images.load(str(path))
    assert tuple(image.size) == (40, 20)
    assert CAMERA not in bpy.data.objects and len(bpy.data.cameras) == 0  # the temporary camera is gone


@pytest.mark.parametrize("case", ["not a mesh", "unwritable", "flat"])
def test_bad_input_cancels(scene, tmp_path, case):
    plane = _textured_plane()
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    path = str(blocker / "x.png")
    if case == "not a mesh":
        bs.activate(bs.bezier_circle())
        path = str(tmp_path / "x.png")
    if case == "flat":  # no area to frame, and Keep Camera asked: still nothing left behind
        for vertex in plane.data.vertices:
            vertex.co.y = 0.0
        path = str(tmp_path / "x.png")
    with pytest.raises(RuntimeError, match="(?i)cannot export: .*(select the plane|a file is in the way|area)"):
        bpy.ops.complex_deform.export_image(filepath=path, keep_camera=case == "flat")
    assert sorted(os.listdir(tmp_path)) == ["a_file"] and CAMERA not in bpy.data.objects
    assert plane.name in bpy.data.objects
