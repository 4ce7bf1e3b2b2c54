"""What the panel says where nothing visible happens: a setting with no effect, a cache that overrides.

Read by the ``notice`` status property (a getter: computing it writes nothing).
"""

from __future__ import annotations

from . import scene_io
from .bake import CACHE_MODIFIER
from ..core.methods import CONTROLS
from .properties import method_spec


def notices(obj) -> list[str]:
    """Sentences for the artist about ``obj``'s set-up, empty when all is as it looks."""
    if obj is None or obj.type != "MESH":
        return []
    settings = obj.complex_deform
    found = []
    spec = method_spec(settings)
    if spec.driven_by != CONTROLS and scene_io.control_empties(settings.controls):
        found.append(f"The Controls are not used: {spec.label} follows the cage alone. To drive the plane with "
                     "the empties, pick Point to Point (or an MLS method), then Bind")
    cache = obj.modifiers.get(CACHE_MODIFIER)
    if cache is not None and cache.type == "MESH_CACHE" and cache.show_viewport:
        found.append(f"The baked cache (modifier '{CACHE_MODIFIER}') overrides the live deformation: "
                     "changes show after Bake again, or turn the modifier off or remove it to see them live")
    return found


def animated(obj) -> bool:
    """Whether keyframes or drivers move ``obj``: its own, its data's (curve points) or a parent's."""
    while obj is not None:
        for owner in (obj, getattr(obj, "data", None)):
            animation = getattr(owner, "animation_data", None)
            if animation is not None and (animation.action is not None or len(animation.drivers)):
                return True
        obj = obj.parent
    return False
