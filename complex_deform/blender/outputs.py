"""Where bakes and exports write, and how they step through frames (shared by bake and export)."""

from __future__ import annotations

import os

import bpy

from . import runtime
from .messages import Fault

def writable_target(path: str) -> str:
    """The absolute file ``path`` names, its folder created; a Fault says why it cannot be written."""
    if path.startswith("//") and not bpy.data.is_saved:
        raise Fault(f"'{path}' is relative to the .blend, which is not saved yet: save it or give an absolute path")
    target = os.path.abspath(bpy.path.abspath(path))
    if os.path.isdir(target):
        raise Fault(f"the cache path '{path}' is a folder: give a file name")
    folder = os.path.dirname(target)
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as problem:
        reason = "a file is in the way" if isinstance(problem, (FileExistsError, NotADirectoryError)) \
            else problem.strerror
        raise Fault(f"cannot create the folder '{folder}' ({reason}): pick another File Path")
    if not os.access(folder, os.W_OK):
        raise Fault(f"the folder of '{path}' is not writable: pick another File Path")
    return target


def frames_of(context, obj, frames, read):
    """Set each frame in turn (the extension's handler deforms ``obj``) and yield ``read(obj, depsgraph)``.

    A problem the handler records (a cage deleted, a count changed) stops
    the bake as a Fault.  The scene's frame is restored afterwards.
    """
    scene = context.scene
    frame, subframe = scene.frame_current, scene.frame_subframe
    wm = context.window_manager
    wm.progress_begin(0, len(frames))
    try:
        for index, number in enumerate(frames):
            scene.frame_set(number)
            problem = runtime.status(obj.name)
            if problem:
                raise Fault(f"at frame {number}: {problem}")
            yield read(obj, context.evaluated_depsgraph_get())
            wm.progress_update(index + 1)
    finally:
        wm.progress_end()
        scene.frame_set(frame, subframe=subframe)
