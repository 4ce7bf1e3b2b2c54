"""Render the deformed plane alone to a transparent PNG, through an orthographic camera fitted to it.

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
import tempfile
import time
from contextlib import contextmanager

import bpy
import numpy as np
from bpy.props import BoolProperty, IntProperty, StringProperty
from mathutils import Matrix

from . import evaluate, rest, scene_io
from .bake import PATH_OPTIONS, writable_target
from .scene_io import Fault

CAMERA_NAME = "Complex Deform Export Camera"
MARGIN_PIXELS = 2  # empty pixels kept around the shape, so antialiased edges are not cut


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


def deformed_bounds(obj, depsgraph, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest corner of the evaluated mesh in ``frame``'s coordinates."""
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        local = scene_io.mesh_positions(mesh).astype(np.float64)
    finally:
        evaluated.to_mesh_clear()
    if local.shape[0] == 0:
        raise Fault(f"'{obj.name}' has no vertices to render")
    points = scene_io.transform(np.linalg.inv(frame) @ scene_io.as_array(evaluated.matrix_world), local)
    return points.min(axis=0), points.max(axis=0)


def output_size(image, low, high, longest: int) -> tuple[int, int]:
    """The source image's pixel size, else ``longest`` pixels along the shape's longer side."""
    if image is not None:
        return int(image.size[0]), int(image.size[1])
    width, height = high[:2] - low[:2]
    if width >= height:
        return longest, max(1, round(longest * height / width))
    return max(1, round(longest * width / height)), longest


def fit_camera(camera, frame: np.ndarray, low, high, size: tuple[int, int]) -> None:
    """Point the orthographic ``camera`` down the frame's -Z at the box ``low``-``high``, filling ``size``."""
    width, height = high[:2] - low[:2]
    if min(width, height) <= 1e-9 * max(width, height, 1e-30):
        raise Fault("the deformed mesh has no area in its plane (all vertices on a line): nothing to render")
    inner = np.array(size) - 2 * MARGIN_PIXELS
    per_pixel = max(width / inner[0], height / inner[1])  # square pixels, the whole shape inside
    data = camera.data
    data.type, data.sensor_fit = "ORTHO", "AUTO"  # AUTO: ortho_scale spans the longer side
    data.ortho_scale = per_pixel * max(size)
    data.shift_x = data.shift_y = 0.0
    depth = high[2] - low[2]
    lift = 1.0 + depth
    data.clip_start, data.clip_end = 0.01 * lift, 2.0 * lift + depth
    centre = (low + high) / 2
    camera.matrix_world = Matrix(frame.tolist()) @ Matrix.Translation((centre[0], centre[1], high[2] + lift))


@contextmanager
def isolated_scene(context, obj, camera, size):
    """A temporary scene with ``obj``, its inputs and ``camera``, set up for a flat, transparent PNG."""
    temporary = bpy.data.scenes.new("Complex Deform Export")
    try:
        for linked in {obj, camera, *_inputs(obj)}:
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
        temporary.display.render_aa = "8"
        view = temporary.view_settings
        view.view_transform, view.look, view.exposure, view.gamma = "Standard", "None", 0.0, 1.0
        view.use_curve_mapping = False
        temporary.display_settings.display_device = "sRGB"
        yield temporary
    finally:
        bpy.data.scenes.remove(temporary)


def _inputs(obj) -> list:
    settings = obj.complex_deform
    found = [settings.cage] if settings.cage is not None else []
    if settings.controls is not None:
        found += list(settings.controls.all_objects)
    return found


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


def default_image_path(obj) -> str:
    name = bpy.path.clean_name(obj.name)
    if bpy.data.is_saved:
        stem = bpy.path.clean_name(bpy.path.display_name_from_filepath(bpy.data.filepath))
        return f"//{stem}_{name}.png"
    return os.path.join(tempfile.gettempdir(), "complex_deform", f"{name}.png")


class COMPLEX_DEFORM_OT_export_image(bpy.types.Operator):
    """Render the deformed plane alone to a transparent PNG at its image's resolution, through an
    orthographic camera fitted to it (the scene and its camera are left as they are)"""

    bl_idname = "complex_deform.export_image"
    bl_label = "Export Deformed Image"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(
        name="File Path", subtype="FILE_PATH", options=PATH_OPTIONS,
        description="PNG to write; empty: next to the .blend (//<blend>_<object>.png), or the system temp "
        "folder while the .blend is unsaved",
    )
    resolution: IntProperty(
        name="Resolution", default=1024, min=4, soft_max=8192,
        description="Pixels along the shape's longer side when the material has no image texture",
    )
    keep_camera: BoolProperty(
        name="Keep Camera", default=False,
        description=f"Leave the fitted camera '{CAMERA_NAME}' in the scene (not as its active camera)",
    )

    def execute(self, context):
        try:
            return self._export(context)
        except (Fault, OSError, RuntimeError) as problem:  # RuntimeError: the render itself failed
            self.report({"ERROR"}, f"Cannot export: {evaluate.artist_message(problem)}")
            return {"CANCELLED"}

    def _export(self, context):
        obj = context.active_object
        if obj is None or obj.type != "MESH":
            name = "nothing" if obj is None else f"'{obj.name}' ({obj.type.lower()})"
            raise Fault(f"the active object is {name}: select the plane to export")
        path = self.filepath or default_image_path(obj)
        target = writable_target(path)
        started = time.perf_counter()
        frame = view_frame(obj)
        low, high = deformed_bounds(obj, context.evaluated_depsgraph_get(), frame)
        image = source_image(obj)
        size = output_size(image, low, high, self.resolution)
        camera = export_camera()
        wm = context.window_manager
        wm.progress_begin(0, 1)  # one render: a busy cursor for its second or so
        rendered = False
        try:
            fit_camera(camera, frame, low, high, size)
            with isolated_scene(context, obj, camera, size) as temporary:
                temporary.render.filepath = target
                bpy.ops.render.render(write_still=True, scene=temporary.name)
            rendered = True
        finally:
            wm.progress_end()
            if rendered and self.keep_camera:
                keep_in_scene(context, camera)
            else:
                discard_camera(camera)  # also after a failure: nothing is left behind
        if not os.path.isfile(target):
            raise Fault(f"the render did not write '{target}'")
        source = f"the resolution of '{image.name}'" if image is not None else \
            f"{self.resolution} px on the longer side (no image texture found)"
        self.report({"INFO"}, f"Exported '{obj.name}' to {target}: {size[0]} x {size[1]} px ({source}), "
                              f"{os.path.getsize(target) / 1024:.0f} KiB in {time.perf_counter() - started:.2f} s")
        return {"FINISHED"}


classes = (COMPLEX_DEFORM_OT_export_image,)


register, unregister = bpy.utils.register_classes_factory(classes)
