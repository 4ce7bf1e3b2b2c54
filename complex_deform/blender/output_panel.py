"""The Output sub-panel of Complex Deform: distortion overlay, bake buttons, image export."""

import bpy

from .bake import CACHE_MODIFIER, FORMAT_ITEMS
from .panels import MeshObjectPanel


class OBJECT_PT_complex_deform_output(MeshObjectPanel, bpy.types.Panel):
    bl_label = "Bake, Export, Distortion"
    bl_parent_id = "OBJECT_PT_complex_deform"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        obj = context.object
        settings = obj.complex_deform
        layout.prop(settings, "show_distortion")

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


classes = (OBJECT_PT_complex_deform_output,)


register, unregister = bpy.utils.register_classes_factory(classes)
