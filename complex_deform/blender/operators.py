"""Bind, Unbind and Rebind on the active object (``bpy.ops.complex_deform.*``)."""

import bpy
from bpy.props import BoolProperty

from . import evaluate, guards, notices, rest, scene_io
from .messages import run_reported


def _active_mesh(context):
    obj = context.active_object
    return obj if obj is not None and obj.type == "MESH" else None


class _BindBase:
    rebind = False

    at_start_frame: BoolProperty(
        name="At Start Frame", default=False,
        description="Bind the pose at the scene's start frame (not the current frame's) as the rest",
    )

    def execute(self, context):
        scene = context.scene
        frame = scene.frame_current
        if not self.at_start_frame or frame == scene.frame_start:
            return self._bind(context)
        scene.frame_set(scene.frame_start)
        try:
            return self._bind(context)
        finally:
            scene.frame_set(frame)

    def _bind(self, context):
        obj = context.active_object
        if obj is not None and obj.type == "MESH":
            bound = rest.is_bound(obj.complex_deform)
            if bound and not self.rebind:
                self.report({"ERROR"}, f"'{obj.name}' is already bound: use Rebind to take the current cage "
                                       "and controls as the new rest, or Unbind first")
                return {"CANCELLED"}
            if not bound and self.rebind:
                self.report({"ERROR"}, f"'{obj.name}' is not bound yet: use Bind")
                return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, 1)
        try:
            return run_reported(self, "bind", lambda: self._bound(context, obj))
        finally:
            wm.progress_end()

    def _bound(self, context, obj):
        data = evaluate.bind(obj, context.evaluated_depsgraph_get())
        # Handlers change mesh data during renders; Blender asks for a locked UI then.
        context.scene.render.use_lock_interface = True
        self.report({"INFO"}, f"Bound '{obj.name}': {data.n_vertices} vertices, "
                              f"{data.cage.size} cage points, {data.controls.size} controls "
                              f"in {data.seconds:.2f} s")
        inputs = scene_io.driving_objects(obj.complex_deform)
        moving = [o.name for o in inputs if notices.animated(o)]
        if moving and context.scene.frame_current != context.scene.frame_start:
            self.report({"WARNING"}, f"Bound at frame {context.scene.frame_current}, where {', '.join(moving)} "
                                     "are animated: this pose is now the rest. To take the start frame's pose, "
                                     "Rebind with At Start Frame")
        hidden = [o.name for o in inputs if scene_io.hidden_from_render(o)]
        if hidden:
            self.report({"WARNING"}, f"{', '.join(hidden)} disabled in renders: renders will not follow "
                                     "them; enable them in renders (they draw nothing there)")
        return {"FINISHED"}


class COMPLEX_DEFORM_OT_bind(_BindBase, bpy.types.Operator):
    """Capture the rest cage, controls and vertices and precompute the deformation"""

    bl_idname = "complex_deform.bind"
    bl_label = "Bind"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return guards.passes(cls, guards.object_mode_problem(context.active_object, "bind"))


class COMPLEX_DEFORM_OT_rebind(_BindBase, bpy.types.Operator):
    """Take the current cage and controls as the new rest of the original (rest) vertices"""

    bl_idname = "complex_deform.rebind"
    bl_label = "Rebind"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return guards.passes(cls, guards.bound_problem(context.active_object, "rebind"))
    rebind = True


class COMPLEX_DEFORM_OT_unbind(bpy.types.Operator):
    """Restore the rest vertices exactly and remove the binding"""

    bl_idname = "complex_deform.unbind"
    bl_label = "Unbind"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        # A linked plane can be unbound too: Unbind restores what it can and says what it could not.
        return guards.passes(cls, guards.bound_problem(context.active_object, "unbind", editable=False))

    def execute(self, context):
        obj = _active_mesh(context)
        if obj is None or not rest.is_bound(obj.complex_deform):
            name = "nothing" if context.active_object is None else f"'{context.active_object.name}'"
            self.report({"ERROR"}, f"Cannot unbind: the active object {name} is not a bound mesh")
            return {"CANCELLED"}
        if obj.mode == "EDIT":
            self.report({"ERROR"}, f"Cannot unbind: '{obj.name}' is in Edit Mode; switch to Object Mode first")
            return {"CANCELLED"}
        warning = evaluate.unbind(obj)
        if warning:
            self.report({"WARNING"}, f"Unbound '{obj.name}', but {warning}")
        else:
            self.report({"INFO"}, f"Unbound '{obj.name}': rest shape restored")
        return {"FINISHED"}


classes = (COMPLEX_DEFORM_OT_bind, COMPLEX_DEFORM_OT_rebind, COMPLEX_DEFORM_OT_unbind)


register, unregister = bpy.utils.register_classes_factory(classes)
