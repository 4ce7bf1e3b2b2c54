"""One-click set-up: an image as a deformable plane, a cage around it, control empties.

Operators ``complex_deform.image_to_plane``, ``complex_deform.add_cage`` and
``complex_deform.add_control``, a "Set Up" sub-panel under Complex Deform,
and an entry in Add > Image.  Geometry comes from ``core.outline`` and
``image_plane``; this module only makes and links the scene objects.
"""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from mathutils import Vector

from .. import core
from ..core import outline
from . import evaluate, guards, image_plane, pins, rest, runtime, scene_io
from .export import source_image
from .panels import MeshObjectPanel, sidebar_twin
from .messages import Fault, artist_message


def _mesh_or_report(operator, context, doing: str):
    obj = context.active_object
    problem = guards.mesh_problem(obj, doing)
    if problem:
        operator.report({"ERROR"}, problem)
        return None
    if obj.mode == "EDIT":
        obj.update_from_editmode()  # read what is being edited
    return obj


def _local_positions(mesh) -> np.ndarray:
    # Not scene_io.mesh_positions: in Edit Mode the mesh has no "position"
    # attribute, while its vertices hold the last update_from_editmode().
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float64)
    mesh.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def _progress(context):
    wm = context.window_manager
    wm.progress_begin(0, 100)
    return wm


# --- image to plane -----------------------------------------------------------

VERTEX_COUNT = dict(name="Vertex Count", default=4000, min=16, soft_max=100000, max=1000000)  # make and remesh

class COMPLEX_DEFORM_OT_image_to_plane(bpy.types.Operator):
    """Make a plane showing an image, triangulated densely, cut to the image's opaque part"""

    bl_idname = "complex_deform.image_to_plane"
    bl_label = "Deformable Image Plane"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return guards.passes(cls, guards.object_mode_context_problem(context, "make an image plane"))

    filepath: StringProperty(name="File", subtype="FILE_PATH", description="Image file to load")
    image_name: StringProperty(name="Image", description="An image already loaded (instead of a file)")
    filter_image: BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})
    filter_folder: BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})
    size: FloatProperty(name="Size", default=2.0, min=1e-4, soft_max=100.0, subtype="DISTANCE",
                        description="Length of the image's longer side")
    vertex_count: IntProperty(**VERTEX_COUNT, description="About how many vertices the plane gets "
                              "(denser deforms smoother)")
    use_alpha_outline: BoolProperty(name="Alpha Outline", default=True,
                                    description="Leave out the transparent part: the mesh follows the "
                                    "image's alpha outline (off: the full rectangle)")
    outline: EnumProperty(name="Outline", default="VISIBLE", items=[
        ("VISIBLE", "Everything Visible", "Cover every pixel with any alpha (glows, fringes, 1-pixel lines), "
                                          "gaps of a few pixels closed; the texture's alpha does the cut-out"),
        ("THRESHOLD", "Alpha Threshold", "Follow the pixels above Alpha Threshold tightly (faint parts left out)"),
    ])
    alpha_threshold: FloatProperty(name="Alpha Threshold", default=0.5, min=0.001, max=0.999,
                                   description="Outline Alpha Threshold: pixels with alpha above this are meshed")
    pack_image: BoolProperty(name="Pack Image", default=True,
                             description="Store the image inside the .blend, so the file renders anywhere "
                             "(off: keep it a separate file, by a path relative to the saved .blend)")
    shader: EnumProperty(name="Shader", default="PRINCIPLED", items=[
        ("PRINCIPLED", "Principled", "Lit by the scene (Principled BSDF)"),
        ("EMISSION", "Shadeless", "Shows the image's own colours whatever the lighting (Emission)"),
    ])

    def invoke(self, context, _event):
        if self.filepath or self.image_name:
            return self.execute(context)
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        try:
            image, loaded = image_plane.load(self.filepath, self.image_name)
        except image_plane.ImageProblem as problem:
            self.report({"ERROR"}, f"Cannot make an image plane: {problem}")
            return {"CANCELLED"}
        wm = _progress(context)
        try:
            obj, follows = self._make(context, image, wm)
        except (image_plane.ImageProblem, ValueError) as problem:
            name = image.name
            if loaded and image.users == 0:
                bpy.data.images.remove(image)  # leave the file as it was
            self.report({"ERROR"}, f"Cannot make an image plane from '{name}': {artist_message(problem)}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        outline_note = "cut to its alpha outline" if follows else "full rectangle"
        self.report({"INFO"}, f"Image plane '{obj.name}': {len(obj.data.vertices)} vertices, "
                              f"{len(obj.data.polygons)} triangles, {outline_note}")
        warning = image_plane.keep_with_file(image, self.pack_image)
        if warning:
            self.report({"WARNING"}, f"Image plane '{obj.name}': {warning}")
        return {"FINISHED"}

    def _make(self, context, image, wm):
        width, height = image.size
        alpha = image_plane.alpha_of(image)
        wm.progress_update(10)
        mode = self.outline if self.use_alpha_outline else "RECTANGLE"
        loops, follows = image_plane.plane_loops(alpha, self.size, mode, self.alpha_threshold)
        wm.progress_update(40)
        xy, triangles = image_plane.triangulate(loops, self.vertex_count, keep_islands=mode == "VISIBLE")
        wm.progress_update(80)
        scale = self.size / max(width, height)
        name = Path(image.name).stem or image.name
        mesh = image_plane.make_mesh(name, xy, triangles, width * scale, height * scale)
        mesh.materials.append(image_plane.make_material(image, self.shader))
        mesh[PLANE_KEY] = {"size": self.size, "outline": mode, "alpha_threshold": self.alpha_threshold}
        obj = bpy.data.objects.new(name, mesh)
        obj.location = context.scene.cursor.location
        context.collection.objects.link(obj)
        for other in context.view_layer.objects.selected:
            other.select_set(False)
        context.view_layer.objects.active = obj
        obj.select_set(True)
        return obj, follows


# --- remesh -------------------------------------------------------------------

PLANE_KEY = "complex_deform_plane"  # on the mesh: how the image plane was made, for Remesh


def plane_mesh(obj, vertex_count: int):
    """A new mesh of ``obj``'s image plane at ``vertex_count``, in the same place, with its materials."""

    image = source_image(obj)
    if image is None:
        raise image_plane.ImageProblem(f"'{obj.name}' shows no image texture: Remesh rebuilds image planes")
    made = obj.data.get(PLANE_KEY)
    if made is None:
        raise image_plane.ImageProblem(f"'{obj.name}' was not made by Deformable Image Plane "
                                       "(or by an older version): make a new image plane instead")
    size, mode = float(made["size"]), str(made["outline"])
    width, height = image.size
    loops, _ = image_plane.plane_loops(image_plane.alpha_of(image), size, mode, float(made["alpha_threshold"]))
    xy, triangles = image_plane.triangulate(loops, vertex_count, keep_islands=mode == "VISIBLE")
    scale = size / max(width, height)
    mesh = image_plane.make_mesh(obj.data.name, xy, triangles, width * scale, height * scale)
    for material in obj.data.materials:
        mesh.materials.append(material)
    mesh[PLANE_KEY] = dict(made)
    return mesh


class COMPLEX_DEFORM_OT_remesh_plane(bpy.types.Operator):
    """Rebuild the active image plane at a new Vertex Count, keeping its material, cage, controls, method
    and settings; a bound plane is bound again at its rest shape, so its animation keeps working"""

    bl_idname = "complex_deform.remesh_plane"
    bl_label = "Remesh Image Plane"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return guards.passes(cls, guards.object_mode_problem(context.active_object, "remesh"))

    vertex_count: IntProperty(**VERTEX_COUNT, description="About how many vertices the rebuilt plane gets")

    def invoke(self, context, event):
        obj = context.active_object
        if obj is not None and obj.type == "MESH" and not self.properties.is_property_set("vertex_count"):
            self.vertex_count = len(obj.data.vertices)
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        obj = _mesh_or_report(self, context, "remesh")
        if obj is None:
            return {"CANCELLED"}
        if obj.mode == "EDIT":
            self.report({"ERROR"}, f"Cannot remesh: '{obj.name}' is in Edit Mode; switch to Object Mode first")
            return {"CANCELLED"}
        wm = _progress(context)
        try:
            mesh = plane_mesh(obj, self.vertex_count)
            wm.progress_update(60)
            try:
                data = self._rest(obj, mesh) if rest.is_bound(obj.complex_deform) else None
            except (Fault, ValueError):
                bpy.data.meshes.remove(mesh)
                raise
        except (image_plane.ImageProblem, Fault, ValueError) as problem:
            self.report({"ERROR"}, f"Cannot remesh '{obj.name}': {artist_message(problem)}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        old = obj.data
        before = len(old.vertices)
        obj.data = mesh
        if old.users == 0:
            bpy.data.meshes.remove(old)
        note = ""
        if data is not None:
            _adopt(obj, *data)
            evaluate.refresh(obj, context, force=True)  # the current pose, on the new vertices
            note = ", bound again at its rest shape"
        self.report({"INFO"}, f"Remeshed '{obj.name}': {before} -> {len(mesh.vertices)} vertices{note}")
        return {"FINISHED"}

    @staticmethod
    def _rest(obj, mesh):
        """The old binding's rest (cage, controls, frame) with the new mesh's vertices, and its deformer."""
        old = rest.load(obj.complex_deform)
        positions = scene_io.mesh_positions(mesh)
        to_frame = np.linalg.inv(old.frame) @ scene_io.as_array(obj.matrix_world)
        data = rest.Rest(bind_id="", positions=positions, xyz=scene_io.transform(to_frame, positions.astype(np.float64)),
                         frame=old.frame, cage=old.cage, controls=old.controls, axes=old.axes,
                         control_names=old.control_names)
        key = evaluate.settings_key(obj.complex_deform)
        return data, key, evaluate.build_deformer(data, key)  # a ValueError here changes nothing


def _adopt(obj, data, key, deformer) -> None:
    """Store ``data`` as ``obj``'s rest and hand the runtime its deformer (what Bind does after capture)."""
    settings = obj.complex_deform
    empties = rest.bound_empties(settings, data.control_names, bpy.data.objects.get)  # before store clears them
    data.bind_id = rest.store(settings, data, [e for e in empties if e is not None])
    runtime.forget(obj.name)
    item = runtime.entry(obj.name, data.bind_id)
    item.rest = data
    runtime.deformer(item, key, lambda: core.live(deformer))
    runtime.add_bound(obj.name)


# --- cage ---------------------------------------------------------------------

class COMPLEX_DEFORM_OT_add_cage(bpy.types.Operator):
    """Add a closed cage curve around the active plane's outline, with every vertex inside, and use it as Cage"""

    bl_idname = "complex_deform.add_cage"
    bl_label = "Add Cage"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return guards.passes(cls, guards.mesh_problem(context.active_object, "add a cage"))

    point_count: IntProperty(name="Points", default=24, min=3, soft_max=300, max=2000,
                             description="Number of cage points")
    margin: FloatProperty(name="Margin", default=0.1, min=1e-5, soft_max=1.0, subtype="DISTANCE",
                          description="Gap between the plane's outline and the cage (in the plane's own units)")

    def execute(self, context):
        obj = _mesh_or_report(self, context, "add a cage")
        if obj is None:
            return {"CANCELLED"}
        if rest.is_bound(obj.complex_deform):
            self.report({"ERROR"}, f"Cannot add a cage: '{obj.name}' is bound; Unbind it first")
            return {"CANCELLED"}
        xy = scene_io.to_plane(_local_positions(obj.data))
        loops = [xy[loop] for loop in outline.boundary_loops(_triangles(obj.data))]
        if not loops:
            self.report({"ERROR"}, f"Cannot add a cage: '{obj.name}' has no open boundary to trace "
                                   "(a flat plane has one)")
            return {"CANCELLED"}
        wm = _progress(context)
        try:
            polygon, margin = outline.enclosing_cage(loops, xy, self.point_count, self.margin)
        except ValueError as problem:
            self.report({"ERROR"}, f"Cannot add a cage around '{obj.name}': {artist_message(problem)}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        cage = _poly_curve(f"{obj.name} Cage", polygon)
        cage.matrix_world = obj.matrix_world  # the plane's local XY is the cage's
        for collection in obj.users_collection:
            collection.objects.link(cage)
        obj.complex_deform.cage = cage
        if margin > self.margin * (1 + 1e-9):
            self.report({"WARNING"}, f"Cage '{cage.name}': {polygon.size} points; the margin grew to "
                                     f"{margin:.3g} to keep every vertex inside")
        else:
            self.report({"INFO"}, f"Cage '{cage.name}': {polygon.size} points around '{obj.name}'")
        return {"FINISHED"}


def _triangles(mesh) -> np.ndarray:
    mesh.calc_loop_triangles()
    triangles = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", triangles)
    return triangles.reshape(-1, 3)


def _poly_curve(name: str, polygon: np.ndarray):
    """An ordinary editable curve: one closed poly spline through ``polygon``, not filled or rendered."""
    curve = bpy.data.curves.new(name, "CURVE")
    curve.dimensions = "2D"  # edits stay in the plane
    curve.fill_mode = "NONE"
    spline = curve.splines.new("POLY")
    spline.points.add(polygon.size - 1)
    co = np.column_stack([polygon.real, polygon.imag, np.zeros(polygon.size), np.ones(polygon.size)])
    spline.points.foreach_set("co", co.astype(np.float32).ravel())
    spline.use_cyclic_u = True
    cage = bpy.data.objects.new(name, curve)
    cage.show_in_front = True
    return cage


# --- controls -----------------------------------------------------------------

class COMPLEX_DEFORM_OT_add_control(bpy.types.Operator):
    """Add control empties to the active plane's Controls (at the 3D cursor or at the selected vertices)"""

    bl_idname = "complex_deform.add_control"
    bl_label = "Add Control"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return guards.passes(cls, guards.mesh_problem(context.active_object, "add a control"))

    at: EnumProperty(name="At", default="CURSOR", items=[
        ("CURSOR", "3D Cursor", "One empty at the 3D cursor"),
        ("SELECTED", "Selected Vertices", "One empty at each selected vertex of the plane"),
    ])
    display_size: FloatProperty(name="Display Size", default=pins.DISPLAY_SIZE, min=1e-4, soft_max=0.2,
                                description="Empty size as a fraction of the plane's size")

    def execute(self, context):
        obj = _mesh_or_report(self, context, "add a control")
        if obj is None:
            return {"CANCELLED"}
        if self.at == "CURSOR":
            locations = [context.scene.cursor.location.copy()]
        else:
            locations = _selected_vertices(obj)
            if not locations:
                self.report({"ERROR"}, f"Cannot add controls: no vertex of '{obj.name}' is selected "
                                       "(select some in Edit Mode, or add at the 3D cursor)")
                return {"CANCELLED"}
        collection = pins.controls_of(obj, context.scene)
        made = [pins.new_control(obj, collection, location, self.display_size) for location in locations]
        note = "; Rebind to use them" if rest.is_bound(obj.complex_deform) else ""
        self.report({"WARNING" if note else "INFO"},
                    f"Added {len(made)} control(s) to '{collection.name}'{note}")
        return {"FINISHED"}


def _selected_vertices(obj) -> list:
    mesh = obj.data
    selected = np.zeros(len(mesh.vertices), dtype=bool)
    mesh.vertices.foreach_get("select", selected)
    world = scene_io.transform(scene_io.as_array(obj.matrix_world), _local_positions(mesh)[selected])
    return [Vector(p) for p in world]


# --- UI -----------------------------------------------------------------------

class OBJECT_PT_complex_deform_setup(MeshObjectPanel, bpy.types.Panel):
    bl_label = "Set Up"
    bl_parent_id = "OBJECT_PT_complex_deform"

    def draw(self, context):
        layout = self.layout
        settings = context.object.complex_deform
        if settings.is_bound and settings.last_error:
            box = layout.box()
            box.alert = True
            box.label(text="The cage or controls changed since bind", icon="ERROR")
            box.operator("complex_deform.rebind", text="Rebind to the current cage and controls",
                         icon="FILE_REFRESH")
        col = layout.column(align=True)
        col.operator("complex_deform.image_to_plane", icon="IMAGE_DATA")
        col.operator("complex_deform.add_cage", icon="CURVE_NCURVE")
        col.operator("complex_deform.remesh_plane", icon="MOD_TRIANGULATE")
        row = col.row(align=True)
        row.operator("complex_deform.add_control", text="Control at Cursor", icon="EMPTY_AXIS").at = "CURSOR"
        row.operator("complex_deform.add_control", text="At Selected", icon="VERTEXSEL").at = "SELECTED"


def _add_menu_entry(self, _context):
    self.layout.operator(COMPLEX_DEFORM_OT_image_to_plane.bl_idname, icon="IMAGE_DATA")


classes = (COMPLEX_DEFORM_OT_image_to_plane, COMPLEX_DEFORM_OT_remesh_plane, COMPLEX_DEFORM_OT_add_cage,
           COMPLEX_DEFORM_OT_add_control, OBJECT_PT_complex_deform_setup, sidebar_twin(OBJECT_PT_complex_deform_setup))
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(classes)


def register():
    _register_classes()
    menu = getattr(bpy.types, "VIEW3D_MT_image_add", None)
    if menu is not None:
        menu.append(_add_menu_entry)


def unregister():
    menu = getattr(bpy.types, "VIEW3D_MT_image_add", None)
    if menu is not None:
        menu.remove(_add_menu_entry)
    _unregister_classes()
