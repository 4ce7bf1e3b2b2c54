"""Every difference between the Blender versions this extension supports (4.2 LTS to 5.3).

Each function hides one API change and names the versions on either side of
it; nothing else in the extension looks at ``bpy.app.version``.  Branches
test the API itself (``hasattr``, the property's type) where that is exact,
so a point release that back-ports a change is handled too.
"""

from __future__ import annotations

import bpy


# A file-path property may hold "//" paths relative to the .blend: from 4.5 operators say so with
# this option (4.2 does not know it and accepts them without).
PATH_OPTIONS = ({"PATH_SUPPORTS_BLEND_RELATIVE"}
                if "is_path_supports_blend_relative" in bpy.types.Property.bl_rna.properties else set())


def clear_mesh_cache_flips(modifier) -> None:
    """No axis flip on a Mesh Cache modifier.

    4.2 and 4.3: ``flip_axis`` is an enum set ({'X', 'Y', 'Z'}); from 4.4 it is
    three booleans.
    """
    if modifier.bl_rna.properties["flip_axis"].is_enum_flag:
        modifier.flip_axis = set()
    else:
        modifier.flip_axis = (False, False, False)


def action_fcurves(animation_data):
    """The F-curves that animate ``animation_data``'s owner.

    From 4.4 actions are layered and their curves live in the channel bag of
    the assigned slot; 4.2 and 4.3 keep them on the action itself.
    """
    try:
        from bpy_extras.anim_utils import animdata_get_channelbag_for_assigned_slot
    except ImportError:  # 4.2, 4.3
        return animation_data.action.fcurves
    return animdata_get_channelbag_for_assigned_slot(animation_data).fcurves
