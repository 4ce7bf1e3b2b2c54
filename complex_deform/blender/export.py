"""Render the deformed plane alone to transparent PNGs on its source image's pixel grid.

The camera is orthographic and square to the plane; where the plane shows
an image through a plain projection of its rest shape (any image plane),
every export uses the image's own pixels (``core.image_grid``): the rest
pose writes the source image back, and an unmoved pixel stays put from pose
to pose.  Without such an image the camera is fitted to the deformed plane.

The render happens in a temporary scene that links only the plane (and the
cage and controls, so a handler that runs there sees the same inputs) and a
temporary camera, then is deleted: the artist's scene, its camera and its
render settings are never touched.  Workbench with flat lighting and the
material's image texture, under the Standard view transform, gives the
texture's own colours (no lights, no tone mapping) in well under a second
headless; Cycles would need the material rewired to an emission shader and
EEVEE takes 7-15 s here.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from contextlib import closing, contextmanager

import bpy
import numpy as np
from bpy.props import BoolProperty, FloatProperty, IntProperty, StringProperty
from mathutils import Matrix

from ..core import image_grid
from . import guards, rest, scene_io
from .compat import PATH_OPTIONS
from .outputs import frames_of, writable_target
from .messages import Fault, run_reported

CAMERA_NAME = "Complex Deform Export Camera"
MARGIN_PIXELS = 2  # fitted camera: empty pixels kept around the shape, so antialiased edges are not cut


def source_image(obj):
    """The image of the first Image Texture node (the active one first) in ``obj``'s materials, or None."""
    for slot in obj.material_slots:
        tree = slot.material.node_tree if slot.material is not None else None
        if tree is None:
            continue
        nodes = [tree.nodes.active] + list(tree.nodes)
        for node in nodes:
            if node is not None and node.type == "TEX_IMAGE" and node.image is not None and node.image.size[0]:
                return node.image
    return None


def view_frame(obj) -> np.ndarray:
    """The plane the shape lies in (4x4, rigid): the binding's frame, else the object's own."""
    settings = obj.complex_deform
    if rest.is_bound(settings):
        return np.array(settings["cd_frame"], dtype=np.float64).reshape(4, 4)
    return scene_io.rigid_frame(obj.matrix_world)


def deformed_points(obj, depsgraph, frame: np.ndarray) -> np.ndarray:
    """The evaluated mesh's vertices ``(m, 3)`` in ``frame``'s coordinates."""
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        local = scene_io.mesh_positions(mesh).astype(np.float64)
    finally:
        evaluated.to_mesh_clear()
    if local.shape[0] == 0:
        raise Fault(f"'{obj.name}' has no vertices to render")
    return scene_io.transform(np.linalg.inv(frame) @ scene_io.as_array(evaluated.matrix_world), local)


def _vertex_uvs(mesh) -> np.ndarray | None:
    layer = mesh.uv_layers.active
    if layer is None or len(mesh.loops) == 0:
        return None
    uv = np.empty(len(mesh.loops) * 2, dtype=np.float64)
    layer.data.foreach_get("uv", uv)
    index = np.empty(len(mesh.loops), dtype=np.int64)
    mesh.loops.foreach_get("vertex_index", index)
    out = np.zeros((len(mesh.vertices), 2))
    out[index] = uv.reshape(-1, 2)  # seams break the fit below, which then says no grid
    return out


def source_grid(obj, image, frame: np.ndarray):
    """The image's pixel grid in ``frame``'s plane (a ``core.image_grid.Grid``), or None without one.

    Read from the rest shape (the points stored at bind, else the mesh as it
    is) and its UVs.
    """
    if image is None:
        return None
    mesh = obj.data
    uv = _vertex_uvs(mesh)
    if uv is None:
        return None
    settings = obj.complex_deform
    if rest.is_bound(settings) and rest.counts(settings)[0] == len(mesh.vertices):
        xyz = np.array(settings["cd_xyz"], dtype=np.float64).reshape(-1, 3)
    else:
        local = np.empty(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", local)
        xyz = scene_io.transform(np.linalg.inv(frame) @ scene_io.as_array(obj.matrix_world), local.reshape(-1, 3))
    try:
        return image_grid.image_grid(scene_io.to_plane(xyz), uv, *image.size)
    except ValueError:
        return None  # UVs of a hand-made mesh: the camera is fitted to the shape instead


def fitted_canvas(points: np.ndarray, longest: int) -> image_grid.Canvas:
    """``longest`` pixels along the longer side of the points' box, the box centred with a small margin."""
    low, high = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    width, height = high - low
    if min(width, height) <= 1e-9 * max(width, height, 1e-30):
        raise Fault("the deformed mesh has no area in its plane (all vertices on a line): nothing to render")
    if width >= height:
        size = (longest, max(1, round(longest * height / width)))
    else:
        size = (max(1, round(longest * width / height)), longest)
    inner = np.array(size) - 2 * MARGIN_PIXELS
    per_pixel = max(width / inner[0], height / inner[1])  # square pixels, the whole shape inside
    origin = complex(*((low + high) / 2)) - per_pixel * complex(*size) / 2
    return image_grid.canvas(image_grid.Grid(origin=origin, step=complex(per_pixel), width=size[0], height=size[1]))


def place_camera(camera, frame: np.ndarray, canvas: image_grid.Canvas, depth: tuple[float, float]) -> None:
    """Point the orthographic ``camera`` down the frame's -Z at ``canvas``, its x along the image's x.

    ``depth``: the lowest and highest point along the frame's normal.
    """
    data = camera.data
    data.type, data.sensor_fit = "ORTHO", "AUTO"  # AUTO: ortho_scale spans the longer side
    data.ortho_scale = canvas.pixel_size * max(canvas.size)
    data.shift_x = data.shift_y = 0.0
    low, high = depth
    lift = 1.0 + (high - low)
    data.clip_start, data.clip_end = 0.01 * lift, 2.0 * lift + (high - low)
    centre = canvas.centre
    camera.matrix_world = (Matrix(frame.tolist()) @ Matrix.Translation((centre.real, centre.imag, high + lift))
                           @ Matrix.Rotation(canvas.grid.angle, 4, "Z"))


@contextmanager
def isolated_scene(context, obj, camera, size):
    """A temporary scene with ``obj``, its inputs and ``camera``, set up for a flat, transparent PNG."""
    temporary = bpy.data.scenes.new("Complex Deform Export")
    try:
        for linked in {obj, camera, *scene_io.driving_objects(obj.complex_deform)}:
            temporary.collection.objects.link(linked)
        temporary.camera = camera
        temporary.frame_current = context.scene.frame_current
        render = temporary.render
        render.engine = "BLENDER_WORKBENCH"
        render.resolution_x, render.resolution_y = size
        render.resolution_percentage, render.pixel_aspect_x, render.pixel_aspect_y = 100, 1.0, 1.0
        render.film_transparent = True
        render.use_lock_interface = True  # the extension's handlers may write mesh data meanwhile
        render.use_file_extension = False
        settings = render.image_settings
        settings.file_format, settings.color_mode, settings.color_depth = "PNG", "RGBA", "8"
        shading = temporary.display.shading
        shading.light, shading.color_type = "FLAT", "TEXTURE"
        shading.show_object_outline = shading.show_cavity = shading.show_shadows = False
        shading.show_backface_culling = False
        view = temporary.view_settings  # the texture's own colours: no tone mapping (AgX would shift them)
        view.view_transform, view.look, view.exposure, view.gamma = "Standard", "None", 0.0, 1.0
        view.use_curve_mapping = False
        temporary.display_settings.display_device = "sRGB"
        yield temporary
    finally:
        bpy.data.scenes.remove(temporary)


def export_camera():
    """The named export camera (reused if it exists), not linked to any scene yet."""
    camera = bpy.data.objects.get(CAMERA_NAME)
    if camera is None or camera.type != "CAMERA":
        camera = bpy.data.objects.new(CAMERA_NAME, bpy.data.cameras.new(CAMERA_NAME))
    return camera


def keep_in_scene(context, camera) -> None:
    if context.scene.objects.get(camera.name) is None:
        context.scene.collection.objects.link(camera)


def discard_camera(camera) -> None:
    if camera.users_scene:
        return  # kept by the artist (or linked by an earlier export with Keep Camera)
    data = camera.data
    bpy.data.objects.remove(camera)
    if data.users == 0:
        bpy.data.cameras.remove(data)


def default_image_path(obj, sequence: bool = False) -> str:
    name = bpy.path.clean_name(obj.name)
    leaf = os.path.join(name, "pose.png") if sequence else f"{name}.png"
    if bpy.data.is_saved:
        stem = bpy.path.clean_name(bpy.path.display_name_from_filepath(bpy.data.filepath))
        return f"//{stem}_{leaf}"
    return os.path.join(tempfile.gettempdir(), "complex_deform", leaf)


def numbered(path: str, frame: int) -> str:
    """``folder/pose.png`` -> ``folder/pose_0001.png`` for frame 1."""
    stem, extension = os.path.splitext(path)
    return f"{stem}_{frame:04d}{extension or '.png'}"


class COMPLEX_DEFORM_OT_export_image(bpy.types.Operator):
    """Render the deformed plane alone to a transparent PNG on its image's pixel grid (at the rest pose:
    the source image), or a frame range to a numbered PNG sequence (the scene and its camera are left as
    they are)"""

    bl_idname = "complex_deform.export_image"
    bl_label = "Export Deformed Image"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return guards.passes(cls, guards.mesh_problem(context.active_object, "export"))

    filepath: StringProperty(
        name="File Path", subtype="FILE_PATH", options=PATH_OPTIONS,
        description="PNG to write (a frame range writes <name>_0001.png ...); empty: next to the .blend "
        "(//<blend>_<object>.png, or //<blend>_<object>/pose_0001.png ...), or the system temp folder "
        "while the .blend is unsaved",
    )
    scale: FloatProperty(
        name="Resolution Scale", default=1.0, min=0.01, soft_max=4.0, max=64.0,
        description="Pixels per source-image pixel (2: twice as sharp, the same placement)",
    )
    grow_canvas: BoolProperty(
        name="Grow Canvas", default=False,
        description="Add whole pixels around the source canvas so the deformed plane fits (on the same "
        "pixel grid; over a frame range one canvas holds every frame); off: the source image's canvas, "
        "so poses lay back over the source",
    )
    resolution: IntProperty(
        name="Resolution", default=1024, min=4, soft_max=8192,
        description="Pixels along the shape's longer side when the plane shows no image through its UVs "
        "(the camera is then fitted to the deformed shape)",
    )
    use_frame_range: BoolProperty(
        name="Frame Range", default=False,
        description="Export every frame from Start to End as a numbered PNG sequence",
    )
    frame_start: IntProperty(name="Start", description="First frame (default: the scene's start)")
    frame_end: IntProperty(name="End", description="Last frame (default: the scene's end)")
    antialias: BoolProperty(
        name="Antialias", default=False,
        description="8 samples per pixel: smoother outline edges and strongly shrunk detail, but a slightly "
        "softer texture (off: each pixel samples the texture at its centre, so the rest pose writes the "
        "source's pixels back)",
    )
    keep_camera: BoolProperty(
        name="Keep Camera", default=False,
        description=f"Leave the export camera '{CAMERA_NAME}' in the scene (not as its active camera)",
    )

    def execute(self, context):
        scene = context.scene
        for name in ("frame_start", "frame_end"):
            if not self.properties.is_property_set(name):
                setattr(self, name, getattr(scene, name))
        # RuntimeError: the render failed.
        return run_reported(self, "export", lambda: self._export(context), expected=(OSError, RuntimeError))

    def _export(self, context):
        obj = context.active_object
        if obj is None or obj.type != "MESH":
            name = "nothing" if obj is None else f"'{obj.name}' ({obj.type.lower()})"
            raise Fault(f"the active object is {name}: select the plane to export")
        if self.use_frame_range and self.frame_end < self.frame_start:
            raise Fault(f"the frame range {self.frame_start}-{self.frame_end} is empty: End must not be before Start")
        frames = list(range(self.frame_start, self.frame_end + 1)) if self.use_frame_range else None
        path = self.filepath or default_image_path(obj, sequence=frames is not None)
        targets = [writable_target(path)] if frames is None else [writable_target(numbered(path, f)) for f in frames]
        started = time.perf_counter()
        frame = view_frame(obj)
        image = source_image(obj)
        grid = source_grid(obj, image, frame)
        canvas, depth = self._canvas(context, obj, frame, grid, frames)
        camera = export_camera()
        rendered = False
        try:
            place_camera(camera, frame, canvas, depth)
            with isolated_scene(context, obj, camera, canvas.size) as temporary:
                if frames is None:
                    self._render(temporary, context.scene.frame_current, targets[0], obj, image)
                else:  # closing: the scene's frame is restored when the loop ends
                    with closing(frames_of(context, obj, frames, lambda _o, _d: None)) as shown:
                        for (number, target), _ in zip(zip(frames, targets), shown):
                            self._render(temporary, number, target, obj, image)
            rendered = True
        finally:
            if rendered and self.keep_camera:
                keep_in_scene(context, camera)
            else:
                discard_camera(camera)  # also after a failure: nothing is left behind
        missing = [t for t in targets if not os.path.isfile(t)]
        if missing:
            raise Fault(f"the render did not write '{missing[0]}'")
        if grid is not None:
            how = f"the pixel grid of '{image.name}' x {self.scale:g}"
            if canvas.offset != (0, 0) or canvas.size != (grid.width, grid.height):
                how += f", canvas grown: its first pixel is at {canvas.offset} of the scaled source's"
        else:
            how = f"{self.resolution} px on the longer side (no image shown through plain UVs)"
        what = targets[0] if frames is None else f"{len(frames)} frames {os.path.basename(targets[0])} ... " \
            f"{os.path.basename(targets[-1])} in {os.path.dirname(targets[0])}"
        self.report({"INFO"}, f"Exported '{obj.name}' to {what}: {canvas.size[0]} x {canvas.size[1]} px ({how}) "
                              f"in {time.perf_counter() - started:.2f} s")
        return {"FINISHED"}

    def _canvas(self, context, obj, frame, grid, frames):
        """The canvas and the depth range: of the current frame, or over every frame when growing one."""
        if frames is not None and (grid is None or self.grow_canvas):
            points = np.concatenate(list(frames_of(context, obj, frames,
                                                   lambda o, d: deformed_points(o, d, frame))))
        else:
            points = deformed_points(obj, context.evaluated_depsgraph_get(), frame)
        depth = (float(points[:, 2].min()), float(points[:, 2].max()))
        if grid is None:
            return fitted_canvas(points, self.resolution), depth
        contain = scene_io.to_plane(points) if self.grow_canvas else None
        return image_grid.canvas(grid, self.scale, contain), depth

    def _render(self, temporary, number: int, target: str, obj, image) -> None:
        temporary.frame_current = number
        temporary.display.render_aa = "8" if self.antialias else "OFF"
        if image is None or not image_has_alpha(image):
            render_to(temporary, target)
            return
        # Workbench draws textures opaque: a second pass renders the texture's alpha as
        # a grey image (Raw, so unchanged), and the PNG gets colour x (alpha x coverage).
        folder = tempfile.mkdtemp(prefix="complex_deform_export_")
        try:
            colour_path, alpha_path = os.path.join(folder, "colour.png"), os.path.join(folder, "alpha.png")
            render_to(temporary, colour_path)
            with alpha_texture(obj, image):
                view = temporary.view_settings
                view.view_transform = "Raw"
                try:
                    render_to(temporary, alpha_path)
                finally:
                    view.view_transform = "Standard"
            colour, alpha = read_rgba(colour_path), read_rgba(alpha_path)
            colour[..., 3] = alpha[..., 0] * alpha[..., 3]
            write_rgba(target, colour)
        finally:
            shutil.rmtree(folder, ignore_errors=True)


def render_to(temporary, path: str) -> None:
    temporary.render.filepath = path
    bpy.ops.render.render(write_still=True, scene=temporary.name)


def image_has_alpha(image) -> bool:
    return image.channels == 4 and image.alpha_mode != "NONE"


@contextmanager
def alpha_texture(obj, image):
    """Every Image Texture node of ``obj`` that shows ``image`` shows its alpha as grey meanwhile."""
    width, height = image.size
    pixels = np.empty(width * height * 4, np.float32)
    image.pixels.foreach_get(pixels)
    grey = np.repeat(pixels[3::4], 4)
    grey[3::4] = 1.0
    stand_in = bpy.data.images.new("Complex Deform Alpha", width, height, alpha=False, float_buffer=True)
    swapped = []
    try:
        stand_in.colorspace_settings.name = "Non-Color"
        stand_in.pixels.foreach_set(grey)
        for slot in obj.material_slots:
            tree = slot.material.node_tree if slot.material is not None else None
            for node in tree.nodes if tree is not None else ():
                if node.type == "TEX_IMAGE" and node.image == image:
                    node.image = stand_in
                    swapped.append(node)
        yield
    finally:
        for node in swapped:
            node.image = image
        bpy.data.images.remove(stand_in)


def read_rgba(path: str) -> np.ndarray:
    image = bpy.data.images.load(path, check_existing=False)
    try:
        width, height = image.size
        pixels = np.empty(width * height * 4, np.float32)
        image.pixels.foreach_get(pixels)
        return pixels.reshape(height, width, 4)
    finally:
        bpy.data.images.remove(image)


def write_rgba(path: str, rgba: np.ndarray) -> None:
    """An 8-bit RGBA PNG of ``rgba`` (straight alpha, values as stored: no colour conversion)."""
    height, width = rgba.shape[:2]
    image = bpy.data.images.new("Complex Deform Export", width, height, alpha=True)
    try:
        image.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).ravel())
        image.filepath_raw = path
        image.file_format = "PNG"
        image.save()
    finally:
        bpy.data.images.remove(image)


classes = (COMPLEX_DEFORM_OT_export_image,)


register, unregister = bpy.utils.register_classes_factory(classes)
