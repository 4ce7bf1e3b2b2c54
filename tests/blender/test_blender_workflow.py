"""Issue 4, items 1-3: image to plane, a cage in one click, control points in one click.

Test images are made here (NumPy -> PNG) with an analytic alpha shape, so
the plane, its UVs and the cage are checked against the exact shape.
"""

import bpy
import numpy as np
import pytest
from mathutils import Vector

import blender_scene as bs
from complex_deform.core.geometry import boundary_distance, find_self_intersection, winding_numbers

WIDTH, HEIGHT = 96, 64  # pixels; the plane is 2 x 4/3 (longer side 2)
CENTRE, RADIUS = complex(40, 32), 22.0  # the opaque disc, in pixels
SCALE = 2.0 / WIDTH  # plane units per pixel
TOL = 2e-5


def write_png(path, alpha):
    """An RGBA PNG whose colour encodes the pixel position and whose alpha is ``alpha`` (rows bottom up)."""
    height, width = alpha.shape
    rows, cols = np.mgrid[0:height, 0:width]
    rgba = np.stack([(cols + 0.5) / width, (rows + 0.5) / height, np.full(alpha.shape, 0.5), alpha], axis=-1)
    image = bpy.data.images.new("written", width, height, alpha=True)
    image.pixels.foreach_set(rgba.astype(np.float32).ravel())
    image.filepath_raw = str(path)
    image.file_format = "PNG"
    image.save()
    bpy.data.images.remove(image)
    return str(path)


def disc_alpha():
    rows, cols = np.mgrid[0:HEIGHT, 0:WIDTH]
    distance = np.abs(cols + 0.5 + 1j * (rows + 0.5) - CENTRE)
    return np.clip(RADIUS - distance + 0.5, 0.0, 1.0)  # anti-aliased edge; alpha 0.5 at RADIUS


@pytest.fixture
def disc_png(tmp_path):
    return write_png(tmp_path / "disc.png", disc_alpha())


def to_pixels(obj):
    """Each vertex's position as image pixel coordinates (the plane is centred on its origin)."""
    co = bs.data_positions(obj)
    return (co[:, 0] / SCALE + WIDTH / 2) + 1j * (co[:, 1] / SCALE + HEIGHT / 2)


def uvs_per_vertex(mesh):
    uv = np.empty(len(mesh.loops) * 2)
    mesh.uv_layers.active.data.foreach_get("uv", uv)
    index = np.empty(len(mesh.loops), dtype=int)
    mesh.loops.foreach_get("vertex_index", index)
    out = np.full((len(mesh.vertices), 2), np.nan)
    out[index] = uv.reshape(-1, 2)
    return out


def mesh_area(mesh):
    return sum(p.area for p in mesh.polygons)


def make_plane(path, **options):
    assert bpy.ops.complex_deform.image_to_plane(filepath=path, **options) == {"FINISHED"}
    return bpy.context.active_object


# --- item 1: image to plane ----------------------------------------------------

def test_plane_follows_the_alpha_outline_with_exact_uvs(scene, disc_png):
    scene.cursor.location = (0.5, -0.25, 0.0)
    plane = make_plane(disc_png, vertex_count=1200, outline="THRESHOLD")
    mesh = plane.data
    assert plane.type == "MESH" and tuple(plane.location) == pytest.approx((0.5, -0.25, 0.0))
    assert all(len(p.vertices) == 3 for p in mesh.polygons)
    assert 0.75 * 1200 <= len(mesh.vertices) <= 1.25 * 1200, len(mesh.vertices)
    # Only the disc: no vertex beyond its edge (half a pixel of anti-aliasing), area about pi r^2.
    pixels = to_pixels(plane)
    assert np.abs(pixels - CENTRE).max() <= RADIUS + 0.5
    assert mesh_area(mesh) == pytest.approx(np.pi * (RADIUS * SCALE) ** 2, rel=0.02)
    # UVs: each vertex shows the image point it sits on.
    uv = uvs_per_vertex(mesh)
    assert np.abs(uv[:, 0] - pixels.real / WIDTH).max() < TOL
    assert np.abs(uv[:, 1] - pixels.imag / HEIGHT).max() < TOL
    # Faces point up (+Z), so the image is not mirrored.
    assert all(p.normal.z > 0.99 for p in mesh.polygons)
    # Material: image -> BSDF colour and alpha.
    tree = mesh.materials[0].node_tree
    texture = next(n for n in tree.nodes if n.type == "TEX_IMAGE")
    assert texture.image.filepath == disc_png
    linked = {(link.from_socket.name, link.to_socket.name) for link in tree.links if link.from_node == texture}
    assert linked == {("Color", "Base Color"), ("Alpha", "Alpha")}


def test_full_rectangle_option_and_opaque_images(scene, disc_png, tmp_path):
    plane = make_plane(disc_png, vertex_count=400, use_alpha_outline=False, shader="EMISSION", size=3.0)
    co = bs.data_positions(plane)
    assert co[:, 0].min() == pytest.approx(-1.5) and co[:, 0].max() == pytest.approx(1.5)
    assert co[:, 1].min() == pytest.approx(-1.0) and co[:, 1].max() == pytest.approx(1.0)
    assert mesh_area(plane.data) == pytest.approx(6.0, rel=1e-5)
    uv = uvs_per_vertex(plane.data)
    assert np.abs(uv - (co[:, :2] / [3.0, 2.0] + 0.5)).max() < TOL
    tree = plane.data.materials[0].node_tree
    assert {n.type for n in tree.nodes} >= {"TEX_IMAGE", "EMISSION", "BSDF_TRANSPARENT", "MIX_SHADER"}
    # An image without transparency always gives the rectangle.
    opaque = make_plane(write_png(tmp_path / "opaque.png", np.ones((HEIGHT, WIDTH))), vertex_count=400)
    assert mesh_area(opaque.data) == pytest.approx(2.0 * 4 / 3, rel=1e-5)


def test_ui_entries_are_registered(ext):
    assert bpy.types.OBJECT_PT_complex_deform_setup.bl_parent_id == "OBJECT_PT_complex_deform"
    names = {getattr(f, "__name__", "") for f in bpy.types.VIEW3D_MT_image_add._dyn_ui_initialize()}
    assert "_add_menu_entry" in names


def test_an_already_loaded_image(scene, disc_png):
    image = bpy.data.images.load(disc_png)
    assert bpy.ops.complex_deform.image_to_plane(image_name=image.name, vertex_count=300) == {"FINISHED"}
    plane = bpy.context.active_object
    assert plane.data.materials[0].node_tree.nodes["Image Texture"].image == image
    assert len(bpy.data.images) == 1


def scene_state():
    return {kind: sorted(getattr(bpy.data, kind).keys()) for kind in ("objects", "meshes", "images", "curves",
                                                                        "collections", "materials")}


def test_bad_input_is_refused_and_changes_nothing(scene, tmp_path):
    before = scene_state()
    with pytest.raises(RuntimeError, match="does not exist"):
        bpy.ops.complex_deform.image_to_plane(filepath=str(tmp_path / "missing.png"))
    clear = write_png(tmp_path / "clear.png", np.zeros((8, 8)))
    with pytest.raises(RuntimeError, match="fully transparent"):
        bpy.ops.complex_deform.image_to_plane(filepath=clear)
    with pytest.raises(RuntimeError, match="(?i)no pixel is more opaque"):
        bpy.ops.complex_deform.image_to_plane(filepath=clear, outline="THRESHOLD")
    with pytest.raises(RuntimeError, match="no image named"):
        bpy.ops.complex_deform.image_to_plane(image_name="nope")
    assert scene_state() == before
    # Cage and controls need an active mesh.
    with pytest.raises(RuntimeError, match="active object is nothing"):
        bpy.ops.complex_deform.add_cage()
    empty = bpy.data.objects.new("Lonely", None)
    scene.collection.objects.link(empty)
    bs.activate(empty)
    before = scene_state()
    with pytest.raises(RuntimeError, match="'Lonely' \\(empty\\)"):
        bpy.ops.complex_deform.add_cage()
    with pytest.raises(RuntimeError, match="'Lonely' \\(empty\\)"):
        bpy.ops.complex_deform.add_control()
    assert scene_state() == before


# --- item 2: cage --------------------------------------------------------------

def cage_polygon(cage):
    """The cage's points in the plane's local XY (the cage shares the plane's transform)."""
    points = cage.data.splines[0].points
    return np.array([p.co.x + 1j * p.co.y for p in points])


def test_cage_around_the_outline(scene, disc_png):
    plane = make_plane(disc_png, vertex_count=800, outline="THRESHOLD")
    plane.location, plane.rotation_euler = (1.0, 2.0, 0.5), (0.3, 0.0, 0.7)
    assert bpy.ops.complex_deform.add_cage(point_count=20, margin=0.15) == {"FINISHED"}
    cage = plane.complex_deform.cage
    assert cage is not None and cage.type == "CURVE" and bpy.context.active_object == plane
    splines = cage.data.splines
    assert len(splines) == 1 and splines[0].type == "POLY" and splines[0].use_cyclic_u
    assert len(splines[0].points) == 20
    assert np.allclose(np.array(cage.matrix_world), np.array(plane.matrix_world))
    polygon = cage_polygon(cage)
    assert find_self_intersection(polygon) is None
    vertices = bs.data_positions(plane)
    xy = vertices[:, 0] + 1j * vertices[:, 1]
    assert np.all(winding_numbers(polygon, xy) != 0)
    assert boundary_distance(polygon, xy).min() > 0.1
    # About the margin from the opaque disc everywhere along the cage.
    disc_centre = (CENTRE - complex(WIDTH, HEIGHT) / 2) * SCALE
    along = np.concatenate([a + (b - a) * np.linspace(0, 1, 20) for a, b in zip(polygon, np.roll(polygon, -1))])
    gap = np.abs(along - disc_centre) - RADIUS * SCALE
    assert gap.min() > 0.15 - 0.01 and gap.max() < 0.15 + 0.06, (gap.min(), gap.max())


def test_cage_for_a_rectangle_and_impossible_requests(scene, disc_png):
    plane = make_plane(disc_png, vertex_count=300, use_alpha_outline=False)
    assert bpy.ops.complex_deform.add_cage(point_count=4, margin=0.1) == {"FINISHED"}
    polygon = cage_polygon(plane.complex_deform.cage)
    assert polygon.size == 4
    assert np.allclose(sorted(np.abs(polygon.real)), [1.1] * 4, atol=0.02)
    assert np.allclose(sorted(np.abs(polygon.imag)), [2 / 3 + 0.1] * 4, atol=0.02)
    # A bound plane keeps its cage.
    assert bs.bind(plane) == {"FINISHED"}
    with pytest.raises(RuntimeError, match="Unbind it first"):
        bpy.ops.complex_deform.add_cage()


# --- item 3: controls ----------------------------------------------------------

def test_controls_at_cursor_and_at_selected_vertices(scene, disc_png):
    plane = make_plane(disc_png, vertex_count=300)
    plane.location = (0.2, 0.0, 0.0)
    scene.cursor.location = (0.1, 0.2, 0.0)
    assert bpy.ops.complex_deform.add_control() == {"FINISHED"}
    controls = plane.complex_deform.controls
    assert controls is not None and controls.name == f"{plane.name} Controls"
    assert controls.name in scene.collection.children
    (empty,) = controls.objects
    assert tuple(empty.location) == pytest.approx((0.1, 0.2, 0.0))
    assert empty.empty_display_type == "SPHERE" and empty.show_name and empty.show_in_front
    assert 0 < empty.empty_display_size < 0.2 * max(plane.dimensions)
    # At selected vertices, in Edit Mode.
    chosen = [3, 50, 120]
    mesh = plane.data
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="DESELECT")
    bpy.ops.object.mode_set(mode="OBJECT")
    for index in chosen:
        mesh.vertices[index].select = True
    bpy.ops.object.mode_set(mode="EDIT")
    assert bpy.ops.complex_deform.add_control(at="SELECTED") == {"FINISHED"}
    bpy.ops.object.mode_set(mode="OBJECT")
    empties = sorted(controls.objects, key=lambda e: e.name)
    assert len(empties) == 4 and empties[0] == empty  # names keep the order they were added in
    expected = sorted(tuple(plane.matrix_world @ plane.data.vertices[i].co) for i in chosen)
    got = sorted(tuple(e.location) for e in empties[1:])
    assert np.allclose(got, expected, atol=1e-6)
    for vertex in mesh.vertices:
        vertex.select = False
    with pytest.raises(RuntimeError, match="no vertex"):
        bpy.ops.complex_deform.add_control(at="SELECTED")


# --- the chains ------------------------------------------------------------------

def test_image_plane_cage_bind_and_deform(scene, disc_png):
    plane = make_plane(disc_png, vertex_count=600)
    bpy.ops.complex_deform.add_cage(point_count=16, margin=0.1)
    cage = plane.complex_deform.cage
    rest = bs.data_positions(plane)
    ref = bs.Reference(plane, cage, "cauchy_green", cage=cage)
    assert bs.bind(plane, method="CAUCHY_GREEN") == {"FINISHED"}
    point = cage.data.splines[0].points[0]
    point.co = (point.co.x * 1.4, point.co.y * 1.4, 0.0, 1.0)
    bpy.context.view_layer.update()
    got = bs.positions(plane)
    assert np.abs(got - ref.expected(bs.cage_points_world(cage))).max() < TOL
    assert np.abs(got - rest).max() > 0.02


def p2p_plane(scene, path):
    """Image -> plane -> cage -> four controls around the disc's centre -> bound with P2P."""
    plane = make_plane(path, vertex_count=600)
    bpy.ops.complex_deform.add_cage(point_count=24, margin=0.1)
    disc_centre = (CENTRE - complex(WIDTH, HEIGHT) / 2) * SCALE
    for offset in (-0.2, 0.2, 0.2j, -0.2j):
        z = disc_centre + offset
        scene.cursor.location = plane.matrix_world @ Vector((z.real, z.imag, 0.0))
        assert bpy.ops.complex_deform.add_control() == {"FINISHED"}
    empties = sorted(plane.complex_deform.controls.objects, key=lambda e: e.name)
    ref = bs.Reference(plane, plane.complex_deform.cage, "p2p", cage=plane.complex_deform.cage, controls=empties)
    assert bs.bind(plane, method="P2P") == {"FINISHED"}
    return plane, empties, ref


def test_image_plane_controls_bind_p2p(scene, disc_png):
    plane, empties, ref = p2p_plane(scene, disc_png)
    rest = bs.data_positions(plane)
    empties[1].location.x += 0.1
    bpy.context.view_layer.update()
    got = bs.positions(plane)
    assert np.abs(got - ref.expected([e.matrix_world.translation for e in empties])).max() < 1e-4
    assert np.abs(got - rest).max() > 0.05


def test_deleted_control_is_reported_with_rebind(scene, disc_png, capfd):
    plane, empties, _ref = p2p_plane(scene, disc_png)
    name = empties[3].name
    bpy.data.objects.remove(empties[3])
    bpy.context.view_layer.update()
    scene.frame_set(2)
    status = plane.complex_deform.last_error
    assert name in status and "Rebind" in status
    assert "Traceback" not in "".join(capfd.readouterr())


def test_rebind_after_deleting_a_control(scene, disc_png):
    plane, empties, _ref = p2p_plane(scene, disc_png)
    bpy.data.objects.remove(empties[3])
    assert bpy.ops.complex_deform.rebind() == {"FINISHED"}
    assert plane.complex_deform.control_count == 3
    empties[0].location.x -= 0.05
    bpy.context.view_layer.update()
    assert plane.complex_deform.last_error == ""


def test_transparency_renders_in_cycles(scene, disc_png, tmp_path):
    """The full rectangle with the disc image: outside the disc the material is see-through."""
    plane = make_plane(disc_png, vertex_count=100, use_alpha_outline=False)
    bs.ortho_camera(scene, 2.0)
    render = scene.render
    render.engine, render.resolution_x, render.resolution_y = "CYCLES", WIDTH // 2, HEIGHT // 2
    render.resolution_percentage, render.film_transparent = 100, True
    scene.cycles.samples, scene.cycles.device = 4, "CPU"
    render.filepath = str(tmp_path / "frame.png")
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(render.filepath)
    alpha = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
    image.pixels.foreach_get(alpha)
    alpha = alpha[3::4].reshape(image.size[1], image.size[0])
    rows, cols = np.mgrid[0:image.size[1], 0:image.size[0]]
    from_centre = np.abs(2 * (cols + 0.5 + 1j * (rows + 0.5)) - CENTRE)  # render pixels are 2 image pixels
    assert plane.data.materials[0].surface_render_method == "BLENDED"  # EEVEE: smooth transparency
    assert alpha[from_centre > RADIUS + 4].max() < 0.02  # see-through outside the disc (beyond the pixel filter)
    assert alpha[from_centre < RADIUS - 4].min() > 0.98  # opaque inside it


def test_rebind_after_adding_a_control(scene, disc_png):
    """A longer rest array than the stored one (the case that overflowed the old buffer)."""
    plane, empties, _ref = p2p_plane(scene, disc_png)
    disc_centre = (CENTRE - complex(WIDTH, HEIGHT) / 2) * SCALE
    scene.cursor.location = plane.matrix_world @ Vector((disc_centre.real + 0.1, disc_centre.imag + 0.1, 0.0))
    bpy.context.view_layer.objects.active = plane
    assert bpy.ops.complex_deform.add_control() == {"FINISHED"}
    assert bpy.ops.complex_deform.rebind() == {"FINISHED"}
    assert plane.complex_deform.control_count == 5
    empties = sorted(plane.complex_deform.controls.objects, key=lambda e: e.name)
    ref = bs.Reference(plane, plane.complex_deform.cage, "p2p", cage=plane.complex_deform.cage, controls=empties)
    empties[4].location.x += 0.05
    bpy.context.view_layer.update()
    assert plane.complex_deform.last_error == ""
    got = bs.positions(plane)
    assert np.abs(got - ref.expected([e.matrix_world.translation for e in empties])).max() < 1e-4
