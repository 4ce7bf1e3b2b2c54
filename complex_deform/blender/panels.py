"""The Complex Deform panel, in Object properties and in the 3D viewport's sidebar: settings,
Bind/Unbind/Rebind, status."""

import bpy

from ..core.methods import CONTROLS
from .properties import method_spec


class MeshObjectPanel:
    """Where every Complex Deform panel lives: Object properties of a mesh."""

    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        obj = context.object
        return obj is not None and obj.type == "MESH"


SIDEBAR_TAB = "Complex Deform"


def sidebar_twin(panel):
    """The same panel (the same draw code) in the 3D viewport's sidebar, in the Complex Deform tab.

    A sibling class with the panel's own attributes, not a subclass: Blender's
    registration writes to a registered class and would reach its subclasses.
    """
    name = panel.__name__.replace("OBJECT_PT_", "VIEW3D_PT_", 1)
    attributes = {key: value for key, value in vars(panel).items() if key not in ("__dict__", "__weakref__")}
    attributes.update(bl_idname=name, bl_space_type="VIEW_3D", bl_region_type="UI", bl_context="",
                      bl_category=SIDEBAR_TAB)
    if getattr(panel, "bl_parent_id", ""):
        attributes["bl_parent_id"] = panel.bl_parent_id.replace("OBJECT_PT_", "VIEW3D_PT_", 1)
    return type(name, panel.__bases__, attributes)


class OBJECT_PT_complex_deform(MeshObjectPanel, bpy.types.Panel):
    bl_label = "Complex Deform"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        settings = context.object.complex_deform
        spec = method_spec(settings)

        layout.prop(settings, "enabled")
        layout.prop(settings, "method")
        layout.prop(settings, "cage")
        if spec.driven_by == CONTROLS:
            layout.prop(settings, "controls")
        for parameter in spec.parameters:
            layout.prop(settings, parameter.setting)

        row = layout.row(align=True)
        if settings.is_bound:
            row.operator("complex_deform.rebind", icon="FILE_REFRESH")
            row.operator("complex_deform.unbind", icon="UNLINKED")
        else:
            row.operator("complex_deform.bind", icon="LINKED")
        self.draw_status(layout.column(align=True), settings)

    @staticmethod
    def draw_status(col, settings):
        if settings.last_error:
            for index, line in enumerate(_wrap(settings.last_error, 48)):
                col.label(text=line, icon="ERROR" if index == 0 else "BLANK1")
        for notice in filter(None, settings.notice.split("\n")):
            for index, line in enumerate(_wrap(notice, 48)):
                col.label(text=line, icon="INFO" if index == 0 else "BLANK1")
        if not settings.is_bound:
            col.label(text="Not bound", icon="INFO")
            return
        col.label(text=f"Bound: {settings.vertex_count} vertices, {settings.cage_count} cage points, "
                       f"{settings.control_count} controls")
        col.label(text=f"Matrix: {settings.matrix_size}; bind {settings.bind_seconds:.2f} s")


class OBJECT_PT_complex_deform_control(bpy.types.Panel):
    """On a control empty: its Depth (which part is drawn in front where parts overlap) and Rotation."""

    bl_label = "Complex Deform Control"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        obj = context.object
        return obj is not None and obj.type == "EMPTY"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(context.object.complex_deform, "depth")
        layout.prop(context.object.complex_deform, "rotation")


def _wrap(text, width):
    words, line = text.split(), ""
    for word in words:
        if line and len(line) + 1 + len(word) > width:
            yield line
            line = word
        else:
            line = f"{line} {word}".strip()
    if line:
        yield line


classes = (OBJECT_PT_complex_deform, sidebar_twin(OBJECT_PT_complex_deform),
           OBJECT_PT_complex_deform_control, sidebar_twin(OBJECT_PT_complex_deform_control))


register, unregister = bpy.utils.register_classes_factory(classes)
