"""The extension's preferences (Edit > Preferences > Add-ons > Complex Deform)."""

import bpy
from bpy.props import IntProperty

# Blender names an extension's preferences after its package.
PACKAGE = __package__.rpartition(".")[0]
DEFAULT_MIB = 1024


class COMPLEX_DEFORM_preferences(bpy.types.AddonPreferences):
    bl_idname = PACKAGE

    memory_limit: IntProperty(
        name="Memory Limit", default=DEFAULT_MIB, min=16, soft_max=16384, subtype="NONE",
        description="The most memory (MiB) one bind may use for its matrix and working data; "
                    "larger binds are refused before they start",
    )

    def draw(self, _context):
        self.layout.prop(self, "memory_limit", text="Memory Limit (MiB)")


def memory_limit_bytes() -> int:
    """The Memory Limit in bytes (the default when the preferences are not registered)."""
    addon = bpy.context.preferences.addons.get(PACKAGE)
    mib = addon.preferences.memory_limit if addon is not None and addon.preferences is not None else DEFAULT_MIB
    return int(mib) << 20


register, unregister = bpy.utils.register_classes_factory((COMPLEX_DEFORM_preferences,))
