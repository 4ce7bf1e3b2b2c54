"""Issue 11: every pixel the artist drew goes in, and exactly those pixels come back out.

The images are made here (``tests/core/artwork.py``: a glow, a 1-pixel line
drawing, an anti-aliased star, an opaque photo-like texture, a slab with
holes).  References are independent of the code under test: coverage by
winding numbers of the mesh's own boundary at sub-pixel points, triangle
quality by cross products here, exports against the source PNG itself
(shifted by whole pixels for a translated pose).
"""

import os
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

import blender_scene as bs
from complex_deform.core.geometry import winding_numbers

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "core"))
import artwork  # noqa: E402

SIZE = 2.0  # plane units along the longer image side (the operator's default)
NAMES = list(artwork.IMAGES)
OPAQUE_TOL = 2.0 / 255 + 1e-6


def write_png(path, rgba):
    height, width = rgba.shape[:2]
    image = bpy.data.images.new("written", width, height, alpha=True)
    image.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).ravel())
    image.filepath_raw = str(path)
    image.file_format = "PNG"
    image.save()
    bpy.data.images.remove(image)
    return str(path)


def read_png(path) -> np.ndarray:
    image = bpy.data.images.load(str(path), check_existing=False)
    try:
        width, height = image.size
        pixels = np.empty(width * height * 4, np.float32)
        image.pixels.foreach_get(pixels)
        return pixels.reshape(height, width, 4)
    finally:
        bpy.data.images.remove(image)


@pytest.fixture
def art(tmp_path):
    """Each test image as a PNG, and its pixels as Blender reads them back (8-bit)."""
    def make(name):
        path = write_png(tmp_path / f"{name}.png", artwork.IMAGES[name]())
        return path, read_png(path)
    return make


def make_plane(path, **options):
    assert bpy.ops.complex_deform.image_to_plane(filepath=path, **options) == {"FINISHED"}
    return bpy.context.active_object


def triangles_of(mesh) -> np.ndarray:
    mesh.calc_loop_triangles()
    out = np.empty(len(mesh.loop_triangles) * 3, np.int64)
    mesh.loop_triangles.foreach_get("vertices", out)
    return out.reshape(-1, 3)


def pixel_xy(obj, width, height) -> np.ndarray:
    co = bs.data_positions(obj)
    scale = SIZE / max(width, height)
    return co[:, 0] / scale + width / 2 + 1j * (co[:, 1] / scale + height / 2)


def boundary_polygons(z, triangles):
    """The mesh's boundary as closed polygons, traced here from edges used once."""
    directed = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    counts = {}
    for a, b in directed.tolist():
        key = (min(a, b), max(a, b))
        counts[key] = counts.get(key, 0) + 1
    nxt = {a: b for a, b in directed.tolist() if counts[(min(a, b), max(a, b))] == 1}
    loops = []
    while nxt:
        start = next(iter(nxt))
        loop, v = [start], nxt.pop(start)
        while v != start:
            loop.append(v)
            v = nxt.pop(v)
        loops.append(z[loop])
    return loops


def covered_alpha(alpha, loops, samples=3) -> float:
    rows, cols = np.nonzero(alpha > 0)
    offsets = (np.arange(samples) + 0.5) / samples
    inside = np.zeros(rows.size)
    for dy in offsets:
        for dx in offsets:
            points = (cols + dx) + 1j * (rows + dy)
            winding = sum(winding_numbers(loop, points) for loop in loops)
            inside += np.abs(np.round(winding)) > 0
    return float((alpha[rows, cols] * inside).sum() / samples ** 2 / alpha.sum())


def quality(z, triangles):
    """Triangle areas and their smallest angles (degrees), by cross and dot products."""
    a, b, c = z[triangles[:, 0]], z[triangles[:, 1]], z[triangles[:, 2]]
    area = 0.5 * (np.conj(b - a) * (c - a)).imag
    angles = []
    for p, q, r in ((a, b, c), (b, c, a), (c, a, b)):
        angles.append(np.degrees(np.abs(np.angle((r - p) / (q - p)))))
    return area, np.min(angles, axis=0), np.stack(angles, axis=1)


@pytest.mark.parametrize("name", NAMES)
def test_mesh_covers_every_visible_pixel_without_slivers(scene, art, name):
    path, pixels = art(name)
    height, width = pixels.shape[:2]
    plane = make_plane(path)  # the default Vertex Count and Outline
    triangles = triangles_of(plane.data)
    z = pixel_xy(plane, width, height)
    assert covered_alpha(pixels[..., 3], boundary_polygons(z, triangles)) >= 0.999
    area, smallest, angles = quality(z, triangles)
    assert area.min() > 1e-6 * area.mean()
    # A small angle is only allowed where the mesh's whole angle at that vertex is that small.
    whole = np.bincount(triangles.ravel(), weights=angles.ravel(), minlength=z.size)
    assert not ((angles < 5) & (whole[triangles] >= 5)).any(), smallest.min()


def test_tight_outline_option_leaves_the_faint_part_out(scene, art):
    path, pixels = art("glow")
    height, width = pixels.shape[:2]
    plane = make_plane(path, outline="THRESHOLD", alpha_threshold=0.5)
    z = pixel_xy(plane, width, height)
    loops = boundary_polygons(z, triangles_of(plane.data))
    alpha = pixels[..., 3]
    # The old outline: the pixels above the threshold, and only about those.
    above = np.where(alpha > 0.5, 1.0, 0.0)
    assert covered_alpha(above, loops) > 0.97
    assert covered_alpha(alpha, loops) < 0.8


def test_lines_deform_with_the_shape(scene, art):
    """The stick of the line drawing, apart from everything else, is in the cage and follows it."""
    path, pixels = art("line_drawing")
    plane = make_plane(path)
    assert bpy.ops.complex_deform.add_cage() == {"FINISHED"}
    cage = plane.complex_deform.cage
    assert bs.bind(plane, method="CAUCHY_GREEN") == {"FINISHED"}
    rest = bs.data_positions(plane)
    for point in cage.data.splines[0].points:
        point.co.x, point.co.y = 1.5 * point.co.x, 1.5 * point.co.y  # a similarity: reproduced exactly
    bpy.context.view_layer.update()
    moved = bs.data_positions(plane)
    assert plane.complex_deform.last_error == ""
    assert np.abs(moved[:, :2] - 1.5 * rest[:, :2]).max() < 1e-4


@pytest.mark.parametrize("method", ["CAUCHY_GREEN", "MEAN_VALUE", "P2P", "MLS_RIGID"])
def test_show_distortion_finds_no_fold_at_rest_or_on_a_gentle_pose(scene, art, method):
    path, _pixels = art("glow")
    plane = make_plane(path)
    assert bpy.ops.complex_deform.add_cage() == {"FINISHED"}
    cage = plane.complex_deform.cage
    for x, y in ((-0.4, -0.2), (0.3, -0.1), (0.0, 0.35)):
        scene.cursor.location = (x, y, 0.0)
        assert bpy.ops.complex_deform.add_control(at="CURSOR") == {"FINISHED"}
    empties = list(plane.complex_deform.controls.objects)
    assert bs.bind(plane, method=method) == {"FINISHED"}
    plane.complex_deform.show_distortion = True  # drawn at once

    def folds():
        bpy.context.view_layer.update()
        colours = np.empty(len(plane.data.vertices) * 4, np.float32)
        plane.data.attributes["complex_deform_distortion"].data.foreach_get("color", colours)
        colours = colours.reshape(-1, 4)
        return int(np.sum((colours[:, 1] > 0.99) & (colours[:, 0] < 0.01) & (colours[:, 2] < 0.01)))

    assert plane.complex_deform.last_error == "" and folds() == 0
    for point in cage.data.splines[0].points:  # a gentle bend: the top leans right
        point.co.x += 0.05 * point.co.y
    empties[2].location.x += 0.03
    assert folds() == 0


# --- export -------------------------------------------------------------------

def export(path, **options):
    result = bpy.ops.complex_deform.export_image(filepath=str(path), **options)
    assert result == {"FINISHED"}
    return read_png(path)


def assert_same_image(got, expected, where=None):
    """Colours within 2/255 where the source is at least half opaque, alpha within 2/255 everywhere."""
    assert got.shape == expected.shape
    mask = np.ones(got.shape[:2], bool) if where is None else where
    solid = mask & (expected[..., 3] >= 0.5)
    assert solid.any()
    assert np.abs(got[..., :3] - expected[..., :3])[solid].max() <= OPAQUE_TOL
    assert np.abs(got[..., 3] - expected[..., 3])[mask].max() <= OPAQUE_TOL


@pytest.mark.parametrize("name", NAMES)
def test_rest_pose_export_is_the_source(scene, art, tmp_path, name):
    path, pixels = art(name)
    make_plane(path)
    got = export(tmp_path / "rest.png")
    assert_same_image(got, pixels)


def cage_plane(path):
    plane = make_plane(path)
    assert bpy.ops.complex_deform.add_cage() == {"FINISHED"}
    assert bs.bind(plane, method="CAUCHY_GREEN") == {"FINISHED"}
    return plane, plane.complex_deform.cage


def shift_cage(cage, dx, dy):
    for point in cage.data.splines[0].points:
        point.co.x += dx
        point.co.y += dy
    bpy.context.view_layer.update()


def test_poses_share_the_source_pixel_grid(scene, art, tmp_path):
    """A cage moved by whole pixels moves the picture by those pixels; the canvas can grow to hold it."""
    path, pixels = art("antialiased_shape")
    height, width = pixels.shape[:2]
    plane, cage = cage_plane(path)
    pixel = SIZE / max(width, height)
    right = pixel_xy(plane, width, height).real.max()  # the mesh's right edge at rest, in pixels
    assert_same_image(export(tmp_path / "bound_rest.png"), pixels)  # bound: the stored rest shape
    shift_cage(cage, 7 * pixel, -3 * pixel)
    got = export(tmp_path / "moved.png")
    shifted = np.zeros_like(pixels)
    shifted[:height - 3, 7:] = pixels[3:, :width - 7]  # right 7, down 3
    assert_same_image(got, shifted)
    # Grown: 40 px right leaves the source canvas; whole columns are added up to the mesh's edge.
    shift_cage(cage, 33 * pixel, 3 * pixel)
    grown = export(tmp_path / "grown.png", grow_canvas=True)
    extra = grown.shape[1] - width
    assert grown.shape[0] == height and extra == int(np.ceil(right + 40 - 1e-6)) - width
    expected = np.zeros((height, width + extra, 4), np.float32)
    expected[:, 40:40 + width] = pixels[:, :width + extra - 40] if extra < 40 else pixels
    assert_same_image(grown, expected)
    once = export(tmp_path / "once.png")
    twice = export(tmp_path / "twice.png", scale=2.0)
    assert twice.shape[:2] == (2 * height, 2 * width)
    halved = twice[..., 3].reshape(height, 2, width, 2).mean(axis=(1, 3))
    assert np.abs(halved - once[..., 3]).mean() < 0.01  # the same placement, twice as sharp


def test_frame_range_writes_a_numbered_sequence(scene, art, tmp_path):
    path, pixels = art("with_holes")
    height, width = pixels.shape[:2]
    plane, cage = cage_plane(path)
    pixel = SIZE / max(width, height)
    for point in cage.data.splines[0].points:
        x = point.co.x
        point.co.x = x
        point.keyframe_insert("co", frame=1)
        point.co.x = x + 4 * pixel
        point.keyframe_insert("co", frame=3)
    scene.frame_set(5)
    bs.activate(plane)
    result = bpy.ops.complex_deform.export_image(filepath=str(tmp_path / "seq" / "pose.png"),
                                                 use_frame_range=True, frame_start=1, frame_end=3)
    assert result == {"FINISHED"}
    assert sorted(os.listdir(tmp_path / "seq")) == ["pose_0001.png", "pose_0002.png", "pose_0003.png"]
    assert scene.frame_current == 5
    assert_same_image(read_png(tmp_path / "seq" / "pose_0001.png"), pixels)
    last = np.zeros_like(pixels)
    last[:, 4:] = pixels[:, :-4]
    assert_same_image(read_png(tmp_path / "seq" / "pose_0003.png"), last)


# --- transparency in renders ------------------------------------------------------

def half_alpha_png(tmp_path):
    """Left half alpha 0.5, right half opaque, one colour: a render's 50 % region is known exactly."""
    rgba = np.ones((24, 32, 4), np.float32)
    rgba[..., :3] = (0.8, 0.4, 0.2)
    rgba[:, :16, 3] = 0.5
    return write_png(tmp_path / "half.png", rgba)


@pytest.mark.parametrize("engine", ["EEVEE", "CYCLES"])
def test_half_transparent_pixels_render_smoothly(scene, tmp_path, engine):
    plane = make_plane(half_alpha_png(tmp_path), shader="EMISSION", vertex_count=100)
    bs.ortho_camera(scene, 2.0)
    render = scene.render
    render.engine = bs.eevee_engine() if engine == "EEVEE" else "CYCLES"
    render.resolution_x, render.resolution_y, render.resolution_percentage = 32, 24, 100
    render.film_transparent = True
    if engine == "EEVEE":
        scene.eevee.taa_render_samples = 4  # few samples: dithering would show as grain
    else:
        scene.cycles.samples, scene.cycles.device = 4, "CPU"
    render.filepath = str(tmp_path / "frame.png")
    bpy.ops.render.render(write_still=True)
    pixels = read_png(render.filepath)
    half = pixels[4:-4, 3:13]  # inside the 50 % region, away from its edges and the pixel filter
    assert plane.data.materials[0].surface_render_method == "BLENDED"
    assert abs(half[..., 3].mean() - 0.5) < 0.02
    assert half[..., 3].var() < 1e-5 and half[..., :3].var(axis=(0, 1)).max() < 1e-5


# --- portable files ---------------------------------------------------------------

RENDER_SAVED = """
import sys, bpy, numpy as np
bpy.ops.wm.open_mainfile(filepath=sys.argv[-2])
image = next(i for i in bpy.data.images if i.name.startswith("half"))
scene = bpy.context.scene
scene.render.filepath = sys.argv[-1]
bpy.ops.render.render(write_still=True)
out = bpy.data.images.load(sys.argv[-1])
pixels = np.array(out.pixels[:]).reshape(out.size[1], out.size[0], 4)
print("PACKED", image.packed_file is not None)
print("MIDDLE", *pixels[12, 24])
sys.stdout.flush()
"""


def test_packed_image_renders_after_the_source_is_deleted(scene, tmp_path):
    source = half_alpha_png(tmp_path)
    make_plane(source, shader="EMISSION", vertex_count=100)
    bs.ortho_camera(scene, 2.0)
    render = scene.render
    render.engine, render.resolution_x, render.resolution_y = "BLENDER_WORKBENCH", 32, 24
    scene.display.shading.light, scene.display.shading.color_type = "FLAT", "TEXTURE"
    scene.view_settings.view_transform = "Standard"
    blend = tmp_path / "portable.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    os.remove(source)
    script = tmp_path / "render_saved.py"
    script.write_text(RENDER_SAVED)
    result = subprocess.run([sys.executable, str(script), str(blend), str(tmp_path / "saved.png")],
                            capture_output=True, text=True, timeout=300)
    lines = dict(line.split(" ", 1) for line in result.stdout.splitlines() if line.startswith(("PACKED", "MIDDLE")))
    assert lines.get("PACKED") == "True", result.stdout + result.stderr
    middle = np.array(lines["MIDDLE"].split(), float)  # an opaque pixel: the image's own colour
    assert np.abs(middle - (0.8, 0.4, 0.2, 1.0)).max() < 3 / 255, middle


def test_external_image_option_keeps_a_relative_path(scene, tmp_path):
    source = half_alpha_png(tmp_path)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "external.blend"))
    make_plane(source, pack_image=False, vertex_count=100)
    image = next(i for i in bpy.data.images if i.name.startswith("half"))
    assert image.packed_file is None and image.filepath == "//half.png"


# --- remesh -------------------------------------------------------------------------

def test_remesh_keeps_the_binding_and_the_animation(scene, art, tmp_path):
    path, pixels = art("with_holes")
    plane, cage = cage_plane(path)
    settings = plane.complex_deform
    settings.method = "SZEGO"  # a setting changed after bind: kept, and used by the new binding
    material = plane.data.materials[0]
    points = cage.data.splines[0].points
    for point in points:
        point.keyframe_insert("co", frame=1)
    points[0].co.x += 0.3
    points[5].co.y -= 0.2
    for point in points:
        point.keyframe_insert("co", frame=10)
    scene.frame_set(10)
    before = len(plane.data.vertices)
    bs.activate(plane)
    assert bpy.ops.complex_deform.remesh_plane(vertex_count=1500) == {"FINISHED"}
    assert abs(len(plane.data.vertices) - 1500) < 0.25 * 1500 and before > 3000
    assert plane.data.materials[0] == material and settings.cage == cage and settings.method == "SZEGO"
    assert settings.is_bound and settings.vertex_count == len(plane.data.vertices)
    # At frame 10 the new vertices are where the core puts them; at frame 1 they are at rest.
    scene.frame_set(1)
    rest_local = bs.data_positions(plane)
    reference = bs.Reference(plane, cage, method="szego", cage=cage)
    scene.frame_set(10)
    expected = reference.expected(bs.cage_points_world(cage))
    assert np.abs(bs.data_positions(plane) - expected).max() < 1e-4
    assert plane.complex_deform.last_error == ""
    scene.frame_set(1)
    assert np.abs(bs.data_positions(plane) - rest_local).max() < 1e-6
    assert_same_image(export(tmp_path / "rest.png"), pixels)  # the new UVs still show the image in place


def test_remesh_refuses_a_plane_it_did_not_make(scene):
    plane = bs.grid()
    bs.activate(plane)
    meshes = len(bpy.data.meshes)
    with pytest.raises(RuntimeError, match="(?i)cannot remesh"):
        bpy.ops.complex_deform.remesh_plane(vertex_count=100)
    assert len(bpy.data.meshes) == meshes and plane.data.name in bpy.data.meshes
