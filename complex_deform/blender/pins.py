"""Control empties ("pins") placed, moved and removed by clicking in the 3D viewport.

The Pin tool (toolbar, Object Mode) runs ``complex_deform.pin`` on a click:

- on a control empty of any plane: drag it (in the plane of that control's
  plane object); auto-keying is honoured when the drag ends;
- Ctrl-click on a control: remove it;
- elsewhere on a mesh: add a control there, to that mesh's Controls
  collection (created on first use).

The operator works on a ray (origin and direction in world space): ``invoke``
takes it from the mouse, scripts and tests give it directly, so everything
but the mouse is testable headlessly.  ``Add Control`` in the Set Up panel
uses the same helpers to make its empties.
"""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, FloatVectorProperty
from mathutils import Vector, geometry

from . import guards, rest

PICK_RADIUS = 1.5  # a control is hit within this many times its display size of the ray
DISPLAY_SIZE = 0.03  # a new control's size, as a fraction of its plane's size


def controls_of(obj, scene):
    """``obj``'s Controls collection, created (and linked to ``scene``) on first use."""
    settings = obj.complex_deform
    if settings.controls is None:
        collection = bpy.data.collections.new(f"{obj.name} Controls")
        scene.collection.children.link(collection)
        settings.controls = collection
    return settings.controls


def new_control(obj, collection, location, fraction: float = DISPLAY_SIZE):
    """A sphere empty at world ``location`` in ``collection``, sized to ``obj``."""
    # Controls are ordered by name: numbered names keep the order they were added in.
    number = len(collection.all_objects) + 1
    while f"{obj.name} Control {number:02d}" in bpy.data.objects:
        number += 1
    empty = bpy.data.objects.new(f"{obj.name} Control {number:02d}", None)
    empty.empty_display_type = "SPHERE"
    empty.empty_display_size = fraction * max(max(obj.dimensions), 1e-6)
    empty.show_name = True
    empty.show_in_front = True
    empty.location = location
    collection.objects.link(empty)
    return empty


def _all_controls(scene):
    """(empty, plane) for every empty in a Controls collection of a mesh in ``scene``."""
    for obj in scene.objects:
        if obj.type == "MESH" and obj.complex_deform.controls is not None:
            for empty in obj.complex_deform.controls.all_objects:
                if empty.type == "EMPTY":
                    yield empty, obj


def picked_control(scene, origin: Vector, direction: Vector):
    """The control nearest ``origin`` along the ray among those it passes within reach of, or None."""
    best, best_depth = None, float("inf")
    direction = direction.normalized()
    for empty, plane in _all_controls(scene):
        where = empty.matrix_world.translation
        depth = (where - origin).dot(direction)
        reach = PICK_RADIUS * empty.empty_display_size * max(empty.matrix_world.to_scale())
        if depth > 0 and (origin + depth * direction - where).length <= reach and depth < best_depth:
            best, best_depth = (empty, plane), depth
    return best


def hit_mesh(context, origin: Vector, direction: Vector):
    """(mesh object, world location) where the ray first meets a mesh, or None."""
    depsgraph = context.evaluated_depsgraph_get()
    found, location, _normal, _index, obj, _matrix = context.scene.ray_cast(depsgraph, origin, direction)
    if not found or obj is None or obj.original.type != "MESH":
        return None
    return obj.original, location


def on_plane_of(obj, origin: Vector, direction: Vector, through: Vector) -> Vector | None:
    """Where the ray meets the plane parallel to ``obj``'s local XY through ``through`` (None: parallel)."""
    normal = (obj.matrix_world.to_3x3() @ Vector((0, 0, 1))).normalized()
    return geometry.intersect_line_plane(origin, origin + direction, through, normal)


def _autokey(context, empty) -> None:
    if context.scene.tool_settings.use_keyframe_insert_auto:
        empty.keyframe_insert("location")


class COMPLEX_DEFORM_OT_pin(bpy.types.Operator):
    """Add a control where you click on a plane, drag a control to move it, Ctrl-click one to remove it"""

    bl_idname = "complex_deform.pin"
    bl_label = "Pin"
    bl_options = {"REGISTER", "UNDO"}

    ray_origin: FloatVectorProperty(name="Ray Origin", size=3, options={"SKIP_SAVE"},
                                    description="Start of the pick ray in world space (from the mouse)")
    ray_direction: FloatVectorProperty(name="Ray Direction", size=3, default=(0, 0, -1), options={"SKIP_SAVE"})
    remove: BoolProperty(name="Remove", options={"SKIP_SAVE"}, description="Remove the control under the ray")
    move_to: FloatVectorProperty(name="Move To", size=3, options={"SKIP_SAVE"},
                                 description="With a control under the ray: move it here (world space)")
    use_move_to: BoolProperty(options={"HIDDEN", "SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return guards.passes(cls, guards.object_mode_context_problem(context, "place pins"))

    def execute(self, context):
        origin, direction = Vector(self.ray_origin), Vector(self.ray_direction)
        if direction.length == 0:
            self.report({"ERROR"}, "Cannot pin: the ray has no direction")
            return {"CANCELLED"}
        picked = picked_control(context.scene, origin, direction)
        if picked is not None:
            empty, plane = picked
            if self.remove:
                return self._remove(empty, plane)
            if self.use_move_to:
                empty.location = empty.location + Vector(self.move_to) - empty.matrix_world.translation
                _autokey(context, empty)
            return {"FINISHED"}
        if self.remove:
            self.report({"INFO"}, "No control under the pointer to remove")
            return {"CANCELLED"}
        hit = hit_mesh(context, origin, direction)
        if hit is None:
            self.report({"INFO"}, "Click on a plane (a mesh) to add a control there")
            return {"CANCELLED"}
        plane, location = hit
        empty = new_control(plane, controls_of(plane, context.scene), location)
        context.view_layer.objects.active = plane
        note = "; Rebind to use it" if rest.is_bound(plane.complex_deform) else ""
        self.report({"WARNING" if note else "INFO"}, f"Added '{empty.name}' to "
                                                     f"'{plane.complex_deform.controls.name}'{note}")
        return {"FINISHED"}

    def _remove(self, empty, plane):
        name = empty.name
        bpy.data.objects.remove(empty)
        note = "; Rebind to stop using it" if rest.is_bound(plane.complex_deform) else ""
        self.report({"WARNING" if note else "INFO"}, f"Removed '{name}'{note}")
        return {"FINISHED"}

    # --- with a mouse -----------------------------------------------------------

    def invoke(self, context, event):
        if not self._ray_from(context, event):
            return {"CANCELLED"}
        self.remove = event.ctrl
        picked = picked_control(context.scene, Vector(self.ray_origin), Vector(self.ray_direction))
        if picked is None or self.remove:
            return self.execute(context)
        self._dragged, self._plane = picked
        self._start = self._dragged.location.copy()
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "MOUSEMOVE" and self._ray_from(context, event):
            where = on_plane_of(self._plane, Vector(self.ray_origin), Vector(self.ray_direction),
                                self._dragged.matrix_world.translation)
            if where is not None:
                self._dragged.location += where - self._dragged.matrix_world.translation
            return {"RUNNING_MODAL"}
        if event.type == "LEFTMOUSE" and event.value == "RELEASE":
            _autokey(context, self._dragged)
            return {"FINISHED"}
        if event.type in {"RIGHTMOUSE", "ESC"}:
            self._dragged.location = self._start
            return {"CANCELLED"}
        return {"RUNNING_MODAL"}

    def _ray_from(self, context, event) -> bool:
        from bpy_extras import view3d_utils

        region, view = context.region, context.region_data
        if region is None or view is None:
            return False
        coord = (event.mouse_region_x, event.mouse_region_y)
        self.ray_origin = view3d_utils.region_2d_to_origin_3d(region, view, coord)
        self.ray_direction = view3d_utils.region_2d_to_vector_3d(region, view, coord)
        return True


class PinTool(bpy.types.WorkSpaceTool):
    bl_space_type = "VIEW_3D"
    bl_context_mode = "OBJECT"
    bl_idname = "complex_deform.pin_tool"
    bl_label = "Complex Deform Pin"
    bl_description = ("Click on a plane: add a control there\n"
                      "Drag a control: move it (auto-keying is honoured)\n"
                      "Ctrl-click a control: remove it")
    bl_icon = "ops.generic.cursor"
    bl_widget = None
    bl_keymap = (
        ("complex_deform.pin", {"type": "LEFTMOUSE", "value": "PRESS"}, None),
        ("complex_deform.pin", {"type": "LEFTMOUSE", "value": "PRESS", "ctrl": True},
         {"properties": [("remove", True)]}),
    )


def register():
    bpy.utils.register_class(COMPLEX_DEFORM_OT_pin)
    bpy.utils.register_tool(PinTool, separator=True)


def unregister():
    bpy.utils.unregister_tool(PinTool)
    bpy.utils.unregister_class(COMPLEX_DEFORM_OT_pin)
