"""Scene handlers: live updates on edits, every frame, and cache resets on load/undo.

All are ``@persistent`` (they survive file loads), registered once however
often the add-on is enabled, and removed on disable.  They never raise: the
per-object problems end up in the object's status.
"""

import bpy
from bpy.app.handlers import persistent

from ..core import blas_threads
from . import evaluate, frame_inputs, runtime
from .messages import internal_error

_busy = False  # our own writes can trigger evaluation; never re-enter


def _guarded(function):
    def run(*args):
        global _busy
        if _busy:
            return
        _busy = True
        try:
            function(*args)
        except Exception as problem:  # noqa: BLE001 - never a traceback per frame
            runtime.set_status("", internal_error(problem))  # the panel shows it on every plane
        finally:
            _busy = False

    return run


def _changed_ids(depsgraph) -> tuple[set[int], set[int], set[int]]:
    """Session ids of what the update changed; of those changed otherwise than as an empty's
    transform, a collection or an action (with none of these on a plane, its object, mesh or
    cage, only its control empties moved: a drag, or a frame of their animation); and of the
    objects whose transform changed (a cage among ``others`` that is not one of them changed
    only as a curve: its points moved)."""
    changed, others, moved = set(), set(), set()
    object_type, moved_with_empties = bpy.types.Object, (bpy.types.Collection, bpy.types.Action)
    for update in depsgraph.updates:
        original = update.id.original
        uid = original.session_uid
        changed.add(uid)
        if isinstance(original, object_type):
            transformed = update.is_updated_transform
            if transformed:
                moved.add(uid)
            if original.type != "EMPTY" or not transformed:
                others.add(uid)  # (an empty turned reports geometry too: it has none to change)
            if original.type == "MESH":
                # A bound object the registry does not know (duplicated, appended, redone).
                if original.name not in runtime.bound_names(bpy.data.objects) and original.complex_deform.is_bound:
                    runtime.invalidate_registry()
        elif not isinstance(original, moved_with_empties):
            others.add(uid)
    return changed, others, moved


@persistent
def on_depsgraph_update(scene, depsgraph):
    _run_update(depsgraph, True)


@persistent
def on_frame_change(scene, depsgraph):
    _run_update(depsgraph, False)


@_guarded
def _run_update(depsgraph, only_changed):
    if only_changed and frame_inputs.is_own_echo(depsgraph.updates):
        return  # the re-evaluation our last write asked for: none of the inputs moved
    with blas_threads.single_threaded():
        if only_changed:
            evaluate.update_scene(depsgraph, *_changed_ids(depsgraph))
        elif depsgraph.mode == "VIEWPORT":  # playback: every plane, replayed where only its empties moved
            evaluate.update_scene(depsgraph, None, *_changed_ids(depsgraph)[1:], plan=True)
        else:
            evaluate.update_scene(depsgraph)


@persistent
def on_load(*_args):
    frame_inputs.forget_written()
    runtime.reset()  # matrices are rebuilt lazily from the rest data in the file


@persistent
def on_undo(*_args):
    # Undo restores older data: names may point at other binds, and the
    # last-written signatures no longer describe the meshes.
    runtime.invalidate_registry()
    runtime.forget_signatures()
    frame_inputs.forget_written()


HANDLERS = (
    ("depsgraph_update_post", on_depsgraph_update),
    ("frame_change_post", on_frame_change),
    ("load_post", on_load),
    ("undo_post", on_undo),
    ("redo_post", on_undo),
)


def _remove_ours(handler_list, function):
    # Match by name and module too: a reloaded add-on has new function objects.
    for existing in list(handler_list):
        if existing is function or (
            getattr(existing, "__name__", None) == function.__name__
            and getattr(existing, "__module__", None) == function.__module__
        ):
            handler_list.remove(existing)


def register():
    for name, function in HANDLERS:
        handler_list = getattr(bpy.app.handlers, name)
        _remove_ours(handler_list, function)
        handler_list.append(function)


def unregister():
    for name, function in HANDLERS:
        _remove_ours(getattr(bpy.app.handlers, name), function)
    runtime.reset()
