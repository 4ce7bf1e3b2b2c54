"""The Output sub-panel of Complex Deform: distortion overlay, bake buttons, image export."""

import bpy

from .bake import CACHE_MODIFIER, FORMAT_ITEMS
from .panels import MeshObjectPanel, sidebar_twin


class OBJECT_PT_complex_deform_output(MeshObjectPanel, bpy.types.Panel):
    bl_label = "Bake, Export, Distortion"
    bl_parent_id = "OBJECT_PT_complex_deform"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        obj = context.object
        settings = obj.complex_deform
        layout.prop(settings, "show_distortion")
        if settings.show_distortion:
            draw_distortion_legend(layout.column(align=True), settings.distortion_range)
            layout.prop(settings, "distortion_range")

        col = layout.column(align=True)
        col.enabled = settings.is_bound
        scene = context.scene
        col.label(text=f"Bake frames {scene.frame_start}-{scene.frame_end} to:")
        row = col.row(align=True)
        for key, label, _description in FORMAT_ITEMS:
            row.operator("complex_deform.bake", text=label).format = key
        cache = obj.modifiers.get(CACHE_MODIFIER)
        if cache is not None and cache.type == "MESH_CACHE":
            col.label(text=f"Cache: {cache.filepath}", icon="FILE_CACHE")

        layout.operator("complex_deform.export_image", icon="IMAGE_DATA")


def draw_distortion_legend(col, range_: float) -> None:
    """What the overlay's colours mean (Viewport Shading > Color > Attribute shows them)."""
    top = 1.0 + range_
    col.label(text=f"Blue: shrinks to 1/{top:.2f} or less", icon="TRIA_DOWN")
    col.label(text="White: keeps its size", icon="RADIOBUT_OFF")
    col.label(text=f"Red: grows to {top:.2f}x or more", icon="TRIA_UP")
    col.label(text="Green: folded (flipped or collapsed)", icon="ERROR")


classes = (OBJECT_PT_complex_deform_output, sidebar_twin(OBJECT_PT_complex_deform_output))


register, unregister = bpy.utils.register_classes_factory(classes)
