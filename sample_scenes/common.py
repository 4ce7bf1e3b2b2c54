"""What every sample scene is made of, built with plain bpy (no operators of this extension
but Bind): a textured dense plane from an outline, a poly cage, control empties, keyframes,
a fitted orthographic camera and fast Cycles settings.

A scene is one or more *copies*: a shape bound with one method and animated by one pose
function (cage keyframes for cage methods, empty keyframes for control methods).  Copies
side by side with different methods make the comparison scenes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector
from mathutils.geometry import delaunay_2d_cdt

from complex_deform.core import methods
from complex_deform.samples import grid_inside, resample_outline

from . import textures
from .shapes import Shape

FIRST_FRAME = 1


@dataclass
class Copy:
    """One bound plane of a scene and what drives it."""

    plane: bpy.types.Object
    cage: bpy.types.Object
    empties: list = field(default_factory=list)
    method: str = "CAUCHY_GREEN"

    @property
    def core_method(self) -> str:
        return self.method.lower()


def reset() -> bpy.types.Scene:
    """An empty scene (the extension stays enabled)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    return bpy.context.scene


# --- the textured plane ------------------------------------------------------------

def triangulate(outline: np.ndarray, spacing: float) -> tuple[np.ndarray, list]:
    """Vertices ``(k,)`` complex and triangles filling ``outline``: its edges split to about
    ``spacing`` plus a grid inside, by constrained Delaunay (triangles outside dropped)."""
    boundary = resample_outline(outline, spacing)
    points = np.concatenate([boundary, grid_inside(boundary, spacing)])
    coords = [Vector((z.real, z.imag)) for z in points]
    verts, _edges, faces, *_ = delaunay_2d_cdt(coords, [], [list(range(boundary.size))], 1, spacing * 1e-4)
    if len(verts) != points.size:
        raise RuntimeError(f"triangulation merged vertices ({points.size} -> {len(verts)}): use a larger spacing")
    return np.array([v.x + 1j * v.y for v in verts]), faces


def packed_image(name: str, rgba: np.ndarray) -> bpy.types.Image:
    """A Blender image holding ``rgba`` (rows bottom-up), packed into the .blend."""
    height, width, _ = rgba.shape
    image = bpy.data.images.new(name, width, height, alpha=True)
    image.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).ravel())
    image.pack()
    return image


def emission_material(name: str, image: bpy.types.Image | None = None, color=(0.1, 0.1, 0.1)) -> bpy.types.Material:
    """The image (or a flat colour) as emitted colour: renders show it exactly, whatever the lighting."""
    material = bpy.data.materials.new(name)
    if material.node_tree is None:  # Blender < 5 creates materials without nodes
        material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    nodes.clear()
    emission, output = nodes.new("ShaderNodeEmission"), nodes.new("ShaderNodeOutputMaterial")
    emission.inputs["Color"].default_value = (*color, 1.0)
    if image is not None:
        texture = nodes.new("ShaderNodeTexImage")
        texture.image = image
        links.new(texture.outputs["Color"], emission.inputs["Color"])
    links.new(emission.outputs[0], output.inputs[0])
    return material


def textured_plane(name: str, texture: str, shape: Shape, location=(0, 0, 0)) -> bpy.types.Object:
    """A dense triangulated plane filling the shape's outline, UV-mapped to its texture."""
    z, faces = triangulate(shape.outline, shape.spacing)
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([(p.real, p.imag, 0.0) for p in z], [], faces)
    x0, x1, y0, y1 = shape.extent
    uv = np.stack([(z.real - x0) / (x1 - x0), (z.imag - y0) / (y1 - y0)], axis=1)
    corners = np.empty(len(mesh.loops), dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", corners)
    mesh.uv_layers.new(name="UVMap").data.foreach_set("uv", uv[corners].astype(np.float32).ravel())
    image = packed_image(f"{name} texture", textures.image(texture, shape.extent))
    mesh.materials.append(emission_material(f"{name} material", image))
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    bpy.context.scene.collection.objects.link(obj)
    return obj


# --- cage, controls and keyframes ----------------------------------------------------

def poly_cage(name: str, points: np.ndarray, location=(0, 0, 0)) -> bpy.types.Object:
    curve = bpy.data.curves.new(name, "CURVE")
    curve.dimensions = "2D"
    spline = curve.splines.new("POLY")
    spline.points.add(points.size - 1)
    spline.points.foreach_set("co", np.column_stack([points.real, points.imag, 0 * points.real,
                                                     1 + 0 * points.real]).ravel())
    spline.use_cyclic_u = True
    obj = bpy.data.objects.new(name, curve)
    obj.location = location
    bpy.context.scene.collection.objects.link(obj)
    return obj


def control_empties(name: str, points: np.ndarray, location=(0, 0, 0), size: float = 0.06):
    """A collection of empties at ``points`` (plane coordinates), named so that name order is index order."""
    collection = bpy.data.collections.new(name)
    bpy.context.scene.collection.children.link(collection)
    made = []
    for index, z in enumerate(points):
        empty = bpy.data.objects.new(f"{name}.{index:02d}", None)
        empty.empty_display_type, empty.empty_display_size = "SPHERE", size
        empty.location = Vector(location) + Vector((z.real, z.imag, 0.0))
        collection.objects.link(empty)
        made.append(empty)
    return collection, made


def key_cage(cage: bpy.types.Object, frame: int, points: np.ndarray) -> None:
    for point, z in zip(cage.data.splines[0].points, points):
        point.co = (z.real, z.imag, 0.0, 1.0)
        point.keyframe_insert("co", frame=frame)


def key_empties(empties: list, frame: int, points: np.ndarray, location=(0, 0, 0)) -> None:
    for empty, z in zip(empties, points):
        empty.location = Vector(location) + Vector((z.real, z.imag, 0.0))
        empty.keyframe_insert("location", frame=frame)


def key_frames(last_frame: int, keys: int) -> list[tuple[int, float]]:
    """(frame, phase) pairs: ``keys`` keyframes spread evenly from the first to ``last_frame``."""
    frames = np.linspace(FIRST_FRAME, last_frame, keys).round().astype(int)
    return [(int(f), float(t)) for f, t in zip(frames, np.linspace(0, 1, keys))]


def bind(copy: Copy) -> None:
    """Bind with the installed extension through its scripting contract; fail loudly."""
    view_layer = bpy.context.view_layer
    for other in view_layer.objects:
        other.select_set(False)
    view_layer.objects.active = copy.plane
    copy.plane.select_set(True)
    settings = copy.plane.complex_deform
    settings.cage, settings.method = copy.cage, copy.method
    if copy.empties:
        settings.controls = copy.empties[0].users_collection[0]
    if bpy.ops.complex_deform.bind() != {"FINISHED"} or not settings.is_bound:
        raise RuntimeError(f"binding '{copy.plane.name}' failed: {settings.last_error}")


def add_copy(name: str, texture: str, shape: Shape, method: str, pose, last_frame: int, keys: int,
             offset: float = 0.0) -> Copy:
    """Build, keyframe and bind one copy of ``shape`` at x = ``offset``.

    ``pose(t)`` gives the cage (cage methods) or the control targets (control methods) at
    phase ``t`` in [0, 1]; phase 0 must be the rest shape, which is what Bind captures.
    """
    location = (offset, 0.0, 0.0)
    copy = Copy(textured_plane(name, texture, shape, location), poly_cage(f"{name} cage", shape.cage, location),
                method=method)
    driven_by_cage = methods.get(copy.core_method).driven_by == methods.CAGE
    if not driven_by_cage:
        _collection, copy.empties = control_empties(f"{name} controls", shape.controls, location)
    for frame, t in key_frames(last_frame, keys):
        if driven_by_cage:
            key_cage(copy.cage, frame, pose(t))
        else:
            key_empties(copy.empties, frame, pose(t), location)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = FIRST_FRAME, last_frame
    scene.frame_set(FIRST_FRAME)
    bind(copy)
    return copy


# --- camera, render and save ---------------------------------------------------------

def side_by_side(name: str, texture: str, shape: Shape, pose, last_frame: int,
                 methods: list[tuple[str, str, str]], gap: float = 3.0) -> list[Copy]:
    """The same shape and keyframes bound with each method, ``gap`` apart, captioned.

    ``methods``: ``(object suffix, METHOD, caption)`` for each copy, left to right.
    """
    copies = [add_copy(f"{name} {suffix}", texture, shape, method, pose, last_frame, keys=9, offset=k * gap)
              for k, (suffix, method, _) in enumerate(methods)]
    for copy, (_, _, caption) in zip(copies, methods):
        label(caption, copy.plane.location.x + sum(shape.extent[:2]) / 2, -0.35)
    return copies


def label(text: str, x: float, y: float, size: float = 0.22) -> bpy.types.Object:
    """A rendered caption centred at (x, y), so comparison renders say which side is which."""
    curve = bpy.data.curves.new(f"Label {text}", "FONT")
    curve.body, curve.size, curve.align_x = text, size, "CENTER"
    curve.materials.append(emission_material(f"Label {text}"))
    obj = bpy.data.objects.new(f"Label {text}", curve)
    obj.location = (x, y, 0.0)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _world_xy(obj) -> np.ndarray:
    """World x, y of an object's evaluated vertices (a plane) or of its bounding box (a label)."""
    if obj.type == "MESH":
        co = np.empty(len(obj.data.vertices) * 3)
        obj.data.vertices.foreach_get("co", co)
        local = co.reshape(-1, 3)
    else:
        local = np.array(obj.bound_box)
    matrix = np.array(obj.matrix_world)
    return (local @ matrix[:3, :3].T + matrix[:3, 3])[:, :2]


def world_bounds(copies: list[Copy], frames) -> tuple[float, float, float, float]:
    """x/y bounds of every copy's deformed plane and the labels over ``frames`` (world space)."""
    scene = bpy.context.scene
    shown = [c.plane for c in copies] + [o for o in scene.objects if o.type == "FONT"]
    xy = []
    for frame in frames:
        scene.frame_set(frame)
        xy += [_world_xy(obj) for obj in shown]
    scene.frame_set(FIRST_FRAME)
    xy = np.concatenate(xy)
    return xy[:, 0].min(), xy[:, 0].max(), xy[:, 1].min(), xy[:, 1].max()


def set_up_render(copies: list[Copy], height: int = 240, samples: int = 4) -> None:
    """An orthographic camera framing the animation, and small fast Cycles CPU frames."""
    scene = bpy.context.scene
    x0, x1, y0, y1 = world_bounds(copies, range(scene.frame_start, scene.frame_end + 1, 3))
    pad = 0.05 * max(x1 - x0, y1 - y0)
    x0, x1, y0, y1 = x0 - pad, x1 + pad, y0 - pad, y1 + pad
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.data.type, camera.data.ortho_scale = "ORTHO", max(x1 - x0, y1 - y0)
    camera.location = ((x0 + x1) / 2, (y0 + y1) / 2, 10.0)
    scene.collection.objects.link(camera)
    scene.camera = camera
    render = scene.render
    render.engine = "CYCLES"
    scene.cycles.samples, scene.cycles.device = samples, "CPU"
    scene.cycles.use_denoising = False
    render.resolution_y = height
    render.resolution_x = 2 * round(height * (x1 - x0) / (y1 - y0) / 2)
    render.resolution_percentage = 100
    render.image_settings.file_format = "PNG"
    scene.view_settings.view_transform = "Standard"  # emitted texture colours come out as painted
    world = bpy.data.worlds.new("World")
    world.color = (0.92, 0.92, 0.9)
    if world.node_tree is None:
        world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.92, 0.92, 0.9, 1.0)
    scene.world = world


def save(path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(path.resolve()), compress=True)
    return path
