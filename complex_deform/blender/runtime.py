"""What lives only in memory: bound deformers, last-written signatures, status.

Entries are keyed by object name and checked against the bind id stored in
the .blend, so a stale entry (after undo, reload or a rebind elsewhere) is
never used: the deformer is rebuilt lazily from the stored rest data.
Nothing here holds a reference to Blender data (those go stale on undo).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import core
from .rest import Rest

# Deformers kept per object for recently used settings (so scrubbing an
# animated smoothness back and forth does not rebind every frame).
CACHE_PER_OBJECT = 4


@dataclass
class Entry:
    bind_id: str = ""
    rest: Rest | None = None  # loaded once per bind id
    deformers: dict[tuple, core.Deformer] = field(default_factory=dict)  # by settings key
    signature: tuple | None = None  # inputs of the last write, to skip redundant frames
    showing_rest: bool = False  # Enabled is off and the rest shape was written
    status: str = ""
    written: np.ndarray | None = None  # (m, 3) float32 positions of the last write; None: take the mesh as is
    to_local: tuple = ()  # (key, xy part, fixed part, turn) of the plane -> mesh transform, see evaluate
    note: str = ""  # what the deformer said of the last frame (not an error), shown as a notice
    depth_weights: np.ndarray | None = None  # (m, p) core.depth.influence at the rest, once a Depth is set
    plan: object = None  # evaluate.Plan: how the last full update can be replayed for a drag of empties
    empties_seen: tuple = ()  # (Controls' member ids, the bound empties' ids) at their last read
    mesh_image: tuple = ()  # (key, deformer, core.mesh_image.MeshImage) of the replays, see evaluate

    def forget_last_write(self) -> None:
        """The next update recomputes and writes, whatever it wrote last."""
        self.signature, self.showing_rest, self.plan = None, False, None


_entries: dict[str, Entry] = {}
_bound_names: set[str] | None = None  # None: rescan bpy.data.objects


def entry(name: str, bind_id: str) -> Entry:
    """The entry for ``name``, reset if it belongs to another bind."""
    found = _entries.get(name)
    if found is None or found.bind_id != bind_id:
        status = found.status if found is not None else ""
        found = _entries[name] = Entry(bind_id=bind_id, status=status)
    return found


def deformer(item: Entry, key: tuple, build) -> "core.Deformer":
    """The deformer for settings ``key``, built with ``build()`` when missing."""
    found = item.deformers.pop(key, None)
    if found is None:
        found = build()
        while len(item.deformers) >= CACHE_PER_OBJECT:
            item.deformers.pop(next(iter(item.deformers)))
    item.deformers[key] = found  # most recently used last
    return found


def set_status(name: str, message: str) -> bool:
    """Record ``message`` for ``name``; True when it changed (so the UI should redraw)."""
    item = _entries.get(name)
    if item is None:  # (not setdefault: that would build an Entry on every call)
        item = _entries[name] = Entry()
    changed = item.status != message
    item.status = message
    return changed


def status(name: str) -> str:
    item = _entries.get(name)
    return item.status if item is not None else ""


def forget(name: str) -> None:
    _entries.pop(name, None)
    invalidate_registry()


def forget_signatures() -> None:
    """Force the next update to recompute and rewrite every object (after undo)."""
    for item in _entries.values():
        item.forget_last_write()
        item.written = None  # undo restored other positions: they are the deformer's own


def reset() -> None:
    """Drop everything (file load, add-on disable)."""
    _entries.clear()
    invalidate_registry()


def matrix_description(name: str, counts: tuple[int, int, int]) -> str:
    item = _entries.get(name)
    if item is None or not item.deformers:
        return "not built yet" if counts[0] else ""
    built = next(reversed(item.deformers.values()))
    shape = getattr(built, "matrix", np.zeros((0, 0))).shape
    return f"{shape[0]} x {shape[1]}, {built.nbytes / 2**20:.1f} MiB"


# --- which objects are bound ----------------------------------------------

def invalidate_registry() -> None:
    global _bound_names
    _bound_names = None


def bound_names(objects) -> set[str]:
    """Names of bound objects, rescanning ``objects`` only when invalidated."""
    global _bound_names
    if _bound_names is None:
        _bound_names = {o.name for o in objects if o.type == "MESH" and o.complex_deform.is_bound}
        for stale in set(_entries) - _bound_names - {""}:
            del _entries[stale]  # renamed, deleted or unbound: free its matrices
    return _bound_names


def add_bound(name: str) -> None:
    if _bound_names is not None:
        _bound_names.add(name)
