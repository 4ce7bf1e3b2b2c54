"""A frame's inputs read once per depsgraph update, however many planes share them.

Twenty planes of a layered character share one cage and one Controls
collection: the cage's points, the empties' matrices, the collection's
members and the checks on them are the same for all twenty within one
update.  ``update_scene`` opens a *pass* (``shared_reads``) and every read
below is kept for the rest of that pass; outside a pass (bind, a settings
refresh) each call reads afresh.  Failed reads are not kept: each plane
reports its own problem.

Transforms that depend only on a pose (the binding's rigid frame, its
inverse, the plane's object-to-frame matrix) are kept across updates, keyed
by the matrices' bytes, so a still cage or plane costs a dictionary lookup.

``note_written``/``is_own_echo`` let the handler skip the update that our own
vertex write triggers (it carries only the meshes we wrote).
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from ..core import methods
from ..core.binding import TARGET_LIMIT
from . import rest, scene_io

_pass: dict | None = None  # reads of the current update_scene pass, keyed by what was read
_MISSING = object()


@contextmanager
def shared_reads(depsgraph):
    """Keep this depsgraph's reads until the block ends."""
    global _pass
    outer = _pass
    _pass = {"depsgraph": depsgraph.as_pointer()}
    try:
        yield
    finally:
        _pass = outer


def once_per_pass(key: tuple, depsgraph, read):
    """``read()``, kept under ``key`` for the rest of the pass (``depsgraph`` None: whichever depsgraph
    the pass is of); outside a pass, read afresh."""
    cache = _pass
    if cache is None or (depsgraph is not None and cache["depsgraph"] != depsgraph.as_pointer()):
        return read()
    found = cache.get(key, _MISSING)
    if found is _MISSING:
        found = cache[key] = read()
    return found


# --- the shared inputs ------------------------------------------------------

def method_spec(settings):
    """The settings' method spec without reading Method: the enum's value is the stored method number,
    while reading the enum runs the Method list's function (50 us, most of a frame's settings reads)."""
    spec = methods.by_number(settings.get("method"))
    if spec is not None and (spec.requires is None or
                             once_per_pass(("available", spec.key), None, lambda: spec.available)):
        return spec
    return methods.by_blender_id(settings.method)  # unset, or not offered here: the enum says what it shows


def cage_problem(cage) -> str | None:
    if cage is None:
        return scene_io.cage_problem(cage)
    return once_per_pass(("problem", cage.session_uid), None, lambda: scene_io.cage_problem(cage))


def cage_world(cage, depsgraph) -> np.ndarray:
    """``scene_io.cage_world``, once per pass (do not modify the array)."""
    return once_per_pass(("cage", cage.session_uid), depsgraph, lambda: scene_io.cage_world(cage, depsgraph))


def cage_controls(cage, depsgraph):
    """``scene_io.cage_controls_world``, once per pass (do not modify the array)."""
    return once_per_pass(("controls of", cage.session_uid), depsgraph,
                         lambda: scene_io.cage_controls_world(cage, depsgraph))


def cage_targets(cage, depsgraph, to_frame: np.ndarray, layout: tuple | None, count: int) -> np.ndarray | None:
    """A cage's evaluated points in a binding frame (``to_frame``: from the cage object's space), read
    from its spline; for a Bézier ``layout`` (a linear method's) its controls and handles instead: the
    cage deformer's input vector (checked as ``Deformer.input_vector`` checks it).  None where the
    points must come from the evaluation (``scene_io.points_are_exact``), they are no longer ``count``
    points or that layout, or one is out of range: the full update says why.  Once per pass."""
    def read():
        evaluated = cage.evaluated_get(depsgraph)
        if not evaluated.is_evaluated or not scene_io.points_are_exact(cage, depsgraph):
            return None
        points, found = scene_io.spline_points(evaluated.data.splines[0])
        if layout is None and found is not None:
            points = scene_io.bezier_map(found) @ points
        elif found != layout:
            return None
        if points.shape[0] != count:
            return None
        targets = scene_io.in_plane(to_frame, points)
        return targets if (np.abs(targets) <= TARGET_LIMIT).all() else None  # (False for NaN too)
    return once_per_pass(("cage targets", cage.session_uid, to_frame.tobytes(), layout, count), depsgraph, read)


def control_empties(collection) -> list:
    if collection is None:
        return []
    return once_per_pass(("controls", collection.session_uid), None, lambda: scene_io.control_empties(collection))


def driver_ids(cage, controls) -> frozenset:
    """Session ids of what can move a plane bound to ``cage`` and ``controls`` (either may be None):
    the cage and its curve, the collection and every object in it; once per pass."""
    def read():
        ids = [] if cage is None else [cage.session_uid, cage.data.session_uid]
        if controls is not None:
            ids += [controls.session_uid, *(o.session_uid for o in controls.all_objects)]
        return frozenset(ids)
    key = ("driver ids", None if cage is None else cage.session_uid, None if controls is None else controls.session_uid)
    return once_per_pass(key, None, read)


class Empties(tuple):
    """Control empties in bind order (None for a deleted one), with the key of what they are read as."""

    def __new__(cls, empties):
        self = super().__new__(cls, empties)
        self.key = ("empties", tuple(None if e is None else e.session_uid for e in self))
        return self


def bound_empties(settings, control_names: list[str], by_name) -> Empties:
    """``rest.bound_empties`` of one object's settings, once per pass (its targets and its depths use it)."""
    key = ("bound", settings.id_data.session_uid)
    return once_per_pass(key, None, lambda: Empties(rest.bound_empties(settings, control_names, by_name)))


def membership_problem(empties: Empties, names: list[str], collection) -> str:
    """What changed in ``collection`` since ``empties`` (bound with ``names``) were bound, or ''; once
    per pass for the planes bound to the same empties."""
    def read():
        now = control_empties(collection)
        removed = [name for empty, name in zip(empties, names) if empty is None or empty not in now]
        added = [empty.name for empty in now if empty not in empties]
        if not (removed or added):
            return ""
        change = "; ".join(part for part in (
            f"{', '.join(removed)} deleted or taken out of Controls" if removed else "",
            f"{', '.join(added)} added to Controls" if added else "") if part)
        return f"the control empties changed since bind ({change}): Rebind"
    key = ("membership", empties.key, tuple(names), None if collection is None else collection.session_uid)
    return once_per_pass(key, None, read)


def member_ids(collection) -> tuple:
    """Session ids of every object in ``collection`` (and its children), in order."""
    return tuple(o.session_uid for o in collection.all_objects)


def planned_empties(collection, members: tuple, ids: tuple) -> Empties | None:
    """The empties with the session ``ids`` if ``collection`` still holds exactly ``members`` (session ids,
    in order), else None (read them by their pointers); once per pass for the planes that share them.
    (Found among the collection's own objects: a name lookup in ``bpy.data`` costs more.)"""
    def read():
        found = list(collection.all_objects)
        if tuple(o.session_uid for o in found) != members:
            return None
        by_id = dict(zip(members, found))
        empties = [by_id.get(uid) for uid in ids]
        return None if None in empties else Empties(empties)
    return once_per_pass(("planned", collection.session_uid, members, ids), None, read)


def empties_key(empties) -> tuple:
    if isinstance(empties, Empties):
        return empties.key
    return "empties", tuple(None if e is None else e.session_uid for e in empties)


def control_inputs_key(empty_ids: tuple, frame_inverse: np.ndarray, fixed, rest_axes: np.ndarray) -> tuple:
    """What ``control_inputs`` depends on besides the scene (a replay's plan keeps it)."""
    return ("control inputs", empty_ids, frame_inverse.tobytes(), () if fixed is None else tuple(fixed.tolist()),
            rest_axes.tobytes())


def fixed_flags(key: tuple) -> tuple[bool, ...]:
    """The Fixed flags a ``control_inputs_key`` was made with (empty for a method without rotations)."""
    return key[3]


def control_inputs(key: tuple, empties: Empties, depsgraph, frame_inverse: np.ndarray, rest_axes: np.ndarray,
                   checked: bool = True):
    """Control empties' targets, derivative targets (None without a Fixed control) and the deformer's
    input vector (both, in that order, as ``Deformer.input_vector`` has them) in a binding's frame.
    ``key``: ``control_inputs_key`` of the ``empties``' ids, ``frame_inverse``, the Fixed flags and
    ``rest_axes``.  Once per pass for planes that share them.

    ``checked`` (a replay, which multiplies the inputs as they are): None when an empty is not
    evaluated here or a value is out of range.  Otherwise (a full update) an empty not evaluated here
    raises the Fault that says so, and values out of range are left to the deformer's checks.

    Python floats, not NumPy: six empties are a few dozen multiplications, where each NumPy call
    costs more than all of them (the matrices hold float32, so float64 here loses nothing)."""
    fixed = fixed_flags(key)

    def read():
        (r00, r01, r02, t0), (r10, r11, r12, t1) = frame_inverse[:2].tolist()
        targets, turns = [], []
        for empty, rest_axis, is_fixed in zip(empties, rest_axes.tolist(), fixed or (False,) * len(empties)):
            evaluated = empty.evaluated_get(depsgraph)
            if not evaluated.is_evaluated:
                if checked:
                    return None
                raise scene_io.not_evaluated(empty, depsgraph, "control empty", "link it back or Rebind")
            matrix = evaluated.matrix_world
            x, y, z = matrix.translation
            targets.append(complex(r00 * x + r01 * y + r02 * z + t0, r10 * x + r11 * y + r12 * z + t1))
            if is_fixed:  # its X axis in the frame, against the one at bind (none: not a number)
                x, y, z, _ = matrix.col[0]
                axis = complex(r00 * x + r01 * y + r02 * z, r10 * x + r11 * y + r12 * z)
                turns.append(axis / rest_axis if rest_axis else complex("nan"))
        values = targets + turns
        if checked and not all(abs(value) <= TARGET_LIMIT for value in values):  # (also False for NaN)
            return None
        inputs = np.array(values, np.complex128)
        return inputs[:len(targets)], inputs[len(targets):] if turns else None, inputs

    return once_per_pass(key if checked else (*key, "unchecked"), depsgraph, read)


def rotations_fixed(empties) -> tuple[bool, ...]:
    """Which controls have a Fixed rotation about the plane's normal (imposed), not Auto (the map's)."""
    return _empty_settings(empties)[1]


def depths(empties) -> np.ndarray | None:
    """The empties' Depth values (0 for a deleted one); None while every one is 0 (no offset at all)."""
    return _empty_settings(empties)[0]


def _empty_settings(empties) -> tuple[np.ndarray | None, tuple[bool, ...]]:
    """``depths`` and ``rotations_fixed`` in one pass over the empties' settings, once per pass."""
    def read():
        values, fixed = [], []
        for empty in empties:
            settings = None if empty is None else empty.complex_deform
            values.append(0.0 if settings is None else settings.depth)
            fixed.append(settings is not None and settings.rotation == "FIXED")
        return (np.array(values) if any(values) else None), tuple(fixed)
    return once_per_pass(("empty settings", *empties_key(empties)[1:]), None, read)


def matrix_world(obj, depsgraph, only_evaluated: bool = False) -> np.ndarray | None:
    """The evaluated object's world matrix as a 4x4 array (``only_evaluated``: None if it is not in
    ``depsgraph``)."""
    def read():
        evaluated = obj.evaluated_get(depsgraph)
        return scene_io.as_array(evaluated.matrix_world), evaluated.is_evaluated
    matrix, evaluated = once_per_pass(("matrix", obj.session_uid), depsgraph, read)
    return None if only_evaluated and not evaluated else matrix


def in_frame(label: tuple, depsgraph, frame_inverse: np.ndarray, points: np.ndarray) -> np.ndarray:
    """World ``points`` (read as ``label`` says) in a binding frame, as plane coordinates, once per pass
    for planes that share the frame (those bound to one cage).  Do not modify the array."""
    key = ("in frame", label, frame_inverse.tobytes())
    return once_per_pass(key, depsgraph, lambda: scene_io.in_plane(frame_inverse, points))


# --- transforms per pose ----------------------------------------------------

_POSES = 256  # kept transforms (a few per bound plane)
_frames: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
_to_local: dict[bytes, np.ndarray] = {}


def _remember(cache: dict, key: bytes, value):
    if len(cache) >= _POSES:
        cache.clear()
    cache[key] = value
    return value


def rigid_frame(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rigid frame (location and rotation) of a world ``matrix`` and its inverse, per pose."""
    key = matrix.tobytes()
    found = _frames.get(key)
    if found is None:
        from mathutils import Matrix

        frame = scene_io.rigid_frame(Matrix(matrix.tolist()))
        found = _remember(_frames, key, (frame, np.linalg.inv(frame)))
    return found


def inverse_frame(frame: np.ndarray) -> np.ndarray:
    """The inverse of a binding frame (a stored one: bind time's), per pose."""
    key = frame.tobytes()
    found = _frames.get(key)
    if found is None:
        found = _remember(_frames, key, (frame, np.linalg.inv(frame)))
    return found[1]


def to_local(object_matrix: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """``inverse(object_matrix) @ frame``: binding frame to the plane's object space, per pose."""
    key = object_matrix.tobytes() + frame.tobytes()
    found = _to_local.get(key)
    if found is None:
        found = _remember(_to_local, key, np.linalg.inv(object_matrix) @ frame)
    return found


_passed: dict[tuple, bytes] = {}  # check -> the pose it last passed at


def per_pose(key: tuple, matrix: np.ndarray, check) -> None:
    """Run ``check()`` (which raises on a problem) unless it passed at this very ``matrix`` last time."""
    pose = matrix.tobytes()
    if _passed.get(key) == pose:
        return
    check()
    if len(_passed) >= _POSES:
        _passed.clear()
    _passed[key] = pose


# --- our own writes ---------------------------------------------------------

_written: dict[int, bool] = {}  # session id -> is an object (else its mesh), of the planes written since the last update


def note_written(obj) -> None:
    _written[obj.data.session_uid] = False
    _written[obj.session_uid] = True


def forget_written() -> None:
    _written.clear()


def is_own_echo(updates) -> bool:
    """True when ``updates`` (a depsgraph's) hold only the geometry of meshes we just wrote.

    That update follows every write of ours; nothing an input could have
    moved is in it.  The record is consumed by the first update after a write.
    """
    if not _written:
        return False
    written = dict(_written)
    _written.clear()
    for update in updates:
        is_object = written.get(update.id.original.session_uid)
        if is_object is None or (is_object and update.is_updated_transform):
            return False  # not ours, or the object of a written mesh moved (its geometry alone changed in an echo)
    return True
