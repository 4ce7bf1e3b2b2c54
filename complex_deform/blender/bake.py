"""Bake a frame range of the deformation so a Blender without this extension plays it back.

Two targets:

- a point cache (PC2 or MDD, see ``complex_deform.pointcache``) read by a
  Mesh Cache modifier put first in the stack, which replaces the vertex
  positions the extension writes (so the live deformation may stay bound:
  the cache wins, and a rebake refreshes it);
- shape keys, one per frame, keyed so only the frame's key is 1 (linear in
  between, like the cache's linear interpolation).  The keys *are* the
  deformation afterwards, so the object is unbound (its rest shape is the
  basis); a live bind would otherwise move the new keys too.

The positions baked are the mesh's own (object-local, shape keys mixed,
before any modifier): what the Mesh Cache modifier replaces.
"""

from __future__ import annotations

import os
import tempfile
import time
from contextlib import contextmanager

import bpy
import numpy as np
from bpy.props import EnumProperty, IntProperty, StringProperty

from .. import pointcache
from . import compat, evaluate, guards, rest, scene_io
from .compat import PATH_OPTIONS
from .outputs import frames_of, writable_target
from .messages import Fault, run_reported

CACHE_MODIFIER = "Complex Deform Cache"
KEY_PREFIX = "Complex Deform "
FORMAT_ITEMS = [
    ("PC2", "PC2 Cache", "Point cache (.pc2) read by a Mesh Cache modifier; also read by 3ds Max, Maya, Houdini"),
    ("MDD", "MDD Cache", "Point cache (.mdd) read by a Mesh Cache modifier; also read by LightWave, Cinema 4D"),
    ("SHAPE_KEYS", "Shape Keys", "One shape key per frame in the .blend, keyed so only the frame's key is on; "
                                 "unbinds the object"),
]


# --- where the cache goes -----------------------------------------------------

def default_cache_path(obj, format: str) -> str:
    """``//<blend>_<object>.<ext>`` beside a saved .blend, else the system temp folder (absolute)."""
    name = bpy.path.clean_name(obj.name)
    extension = format.lower()
    if bpy.data.is_saved:
        stem = bpy.path.clean_name(bpy.path.display_name_from_filepath(bpy.data.filepath))
        return f"//{stem}_{name}.{extension}"
    return os.path.join(tempfile.gettempdir(), "complex_deform", f"{name}.{extension}")


# --- stepping through the frames ----------------------------------------------

@contextmanager
def modifiers_off(obj):
    """Hide ``obj``'s modifiers from the viewport depsgraph while baking (restored afterwards)."""
    shown = [(modifier, modifier.show_viewport) for modifier in obj.modifiers]
    try:
        for modifier, _ in shown:
            modifier.show_viewport = False
        yield
    finally:
        for modifier, visible in shown:
            modifier.show_viewport = visible


def mixed_positions(obj, depsgraph) -> np.ndarray:
    """Object-local positions with shape keys mixed and (hidden) modifiers skipped, float32 ``(m, 3)``."""
    return scene_io.mesh_positions(obj.evaluated_get(depsgraph).data)


# --- what a bake leaves in the scene ------------------------------------------

def set_up_cache_modifier(obj, path: str, format: str, first_frame: int):
    """A Mesh Cache modifier, first in the stack, playing ``path`` so scene frame ``first_frame`` is sample 0."""
    modifier = obj.modifiers.get(CACHE_MODIFIER)
    if modifier is None or modifier.type != "MESH_CACHE":
        modifier = obj.modifiers.new(CACHE_MODIFIER, "MESH_CACHE")
    obj.modifiers.move(obj.modifiers.find(modifier.name), 0)
    modifier.cache_format = format
    modifier.filepath = path
    modifier.deform_mode = "OVERWRITE"
    modifier.interpolation = "LINEAR"
    modifier.factor = 1.0
    modifier.play_mode, modifier.time_mode = "SCENE", "FRAME"
    # Sample index = scene frame * frame_scale - frame_start (clamped to the cache).
    modifier.frame_start, modifier.frame_scale = float(first_frame), 1.0
    # The cache holds Blender's own object-local axes: no conversion.
    modifier.forward_axis, modifier.up_axis = "POS_Y", "POS_Z"
    compat.clear_mesh_cache_flips(modifier)
    modifier.vertex_group = ""
    return modifier


def add_frame_keys(obj, frames, samples) -> None:
    """One shape key per frame (replacing earlier baked ones), keyed 1 on its frame and 0 on its neighbours."""
    if obj.data.shape_keys is None:
        obj.shape_key_add(name="Basis", from_mix=False)
    for block in [b for b in obj.data.shape_keys.key_blocks if b.name.startswith(KEY_PREFIX)]:
        obj.shape_key_remove(block)
    first, last = frames[0], frames[-1]
    for number, co in zip(frames, samples):
        block = obj.shape_key_add(name=f"{KEY_PREFIX}{number}", from_mix=False)
        block.data.foreach_set("co", np.ascontiguousarray(co, np.float32).ravel())
        # The first key holds before the range and the last after it (as a clamped cache does).
        for at, value in ((number - 1, 0.0), (number, 1.0), (number + 1, 0.0)):
            if first <= at <= last:
                block.value = value
                block.keyframe_insert("value", frame=at)
    _linear(obj.data.shape_keys)


def _linear(id_data) -> None:
    """Linear interpolation on the baked keys' curves (the default Bézier would overshoot between frames)."""
    curves = compat.action_fcurves(id_data.animation_data)
    for curve in curves:
        if curve.data_path.startswith(f'key_blocks["{KEY_PREFIX}'):
            for point in curve.keyframe_points:
                point.interpolation = "LINEAR"


# --- the operator -------------------------------------------------------------

class COMPLEX_DEFORM_OT_bake(bpy.types.Operator):
    """Bake the deformation over a frame range to a point cache (with a Mesh Cache modifier) or to
    shape keys, so the .blend plays and renders it without this extension"""

    bl_idname = "complex_deform.bake"
    bl_label = "Bake Deformation"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return guards.passes(cls, guards.bound_problem(context.active_object, "bake"))

    format: EnumProperty(name="Format", items=FORMAT_ITEMS, default="PC2")
    frame_start: IntProperty(name="Start", description="First frame to bake (default: the scene's start)")
    frame_end: IntProperty(name="End", description="Last frame to bake (default: the scene's end)")
    filepath: StringProperty(
        name="File Path", subtype="FILE_PATH", options=PATH_OPTIONS,
        description="Cache file; empty: next to the .blend (//<blend>_<object>.pc2), or the system temp "
        "folder while the .blend is unsaved",
    )

    def execute(self, context):
        scene = context.scene
        for name in ("frame_start", "frame_end"):
            if not self.properties.is_property_set(name):
                setattr(self, name, getattr(scene, name))
        return run_reported(self, "bake", lambda: self._bake(context), expected=(OSError,))

    def _bake(self, context):
        obj = context.active_object
        if obj is None or obj.type != "MESH" or not rest.is_bound(obj.complex_deform):
            name = "nothing" if obj is None else f"'{obj.name}'"
            raise Fault(f"the active object ({name}) is not a bound mesh: select a bound plane")
        if obj.mode == "EDIT":
            raise Fault(f"'{obj.name}' is in Edit Mode: switch to Object Mode first")
        if self.frame_end < self.frame_start:
            raise Fault(f"the frame range {self.frame_start}-{self.frame_end} is empty: End must not be before Start")
        frames = list(range(self.frame_start, self.frame_end + 1))
        started = time.perf_counter()
        if self.format == "SHAPE_KEYS":
            return self._bake_keys(context, obj, frames, started)
        path = self.filepath or default_cache_path(obj, self.format)
        target = writable_target(path)
        with modifiers_off(obj), pointcache.CacheWriter(
            target, self.format, len(obj.data.vertices), len(frames),
            start_frame=frames[0], fps=context.scene.render.fps / context.scene.render.fps_base,
        ) as writer:
            for positions in frames_of(context, obj, frames, mixed_positions):
                writer.write(positions)
        set_up_cache_modifier(obj, path, self.format, frames[0])
        size = os.path.getsize(target)
        where = "" if bpy.data.is_saved or self.filepath else " (the .blend is unsaved: save it and rebake to keep the cache next to it)"
        self.report({"INFO"}, f"Baked {len(frames)} frames ({frames[0]}-{frames[-1]}) of '{obj.name}' to {target}, "
                              f"{size / 2**20:.2f} MiB, in {time.perf_counter() - started:.1f} s; "
                              f"modifier '{CACHE_MODIFIER}' plays it{where}")
        return {"FINISHED"}

    def _bake_keys(self, context, obj, frames, started):
        # The deformed reference key (or positions): the other keys add their offsets on top.
        samples = list(frames_of(context, obj, frames, lambda o, _d: scene_io.deformation_input(o.data)))
        evaluate.unbind(obj)  # rest shape back; the keys now carry the deformation
        add_frame_keys(obj, frames, samples)
        self.report({"INFO"}, f"Baked {len(frames)} frames ({frames[0]}-{frames[-1]}) of '{obj.name}' to shape keys "
                              f"'{KEY_PREFIX}{frames[0]}'...; the object is unbound (Bind again to deform it live) "
                              f"- {time.perf_counter() - started:.1f} s")
        return {"FINISHED"}


classes = (COMPLEX_DEFORM_OT_bake,)


register, unregister = bpy.utils.register_classes_factory(classes)
