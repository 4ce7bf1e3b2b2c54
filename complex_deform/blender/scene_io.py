"""Scene data in and out as NumPy arrays: cage polylines, empties, mesh positions.

Only coordinate-frame transforms happen here.  The *frame* of a binding is
the cage object's location and rotation at bind (scale dropped, so lengths
in the plane are world lengths and the map stays conformal in the world):
the plane is its local XY, the normal its local Z.
"""

from __future__ import annotations

import numpy as np
from mathutils import Matrix

from ..core import bezier
from .messages import Fault


def as_array(matrix) -> np.ndarray:
    return np.array(matrix, dtype=np.float64)


def rigid_frame(matrix_world) -> np.ndarray:
    """Location and rotation of ``matrix_world`` (no scale or shear) as a 4x4 array."""
    location, rotation, _scale = matrix_world.decompose()
    return as_array(Matrix.LocRotScale(location, rotation, None))


def transform(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 affine ``matrix`` to ``(k, 3)`` points."""
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def to_plane(points_xyz: np.ndarray) -> np.ndarray:
    return points_xyz[:, 0] + 1j * points_xyz[:, 1]


def in_plane(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``to_plane(transform(matrix, points))`` with x and y alone, viewed as complex: x + i y of the mapped
    points."""
    xy = np.dot(points, matrix[:2, :3].T).astype(np.float64, copy=False)
    xy += matrix[:2, 3]
    return xy.view(np.complex128).ravel()


# --- cage -----------------------------------------------------------------

def cage_problem(cage) -> str | None:
    """Why ``cage`` cannot be a cage (checked on the original data), or None."""
    if cage is None:
        return "no cage curve is set: pick a closed curve in Cage"
    if cage.type != "CURVE":
        return f"the cage '{cage.name}' is a {cage.type.lower()}, not a curve: pick a closed curve"
    curve = cage.data
    splines = curve.splines
    if len(splines) != 1:
        return (f"the cage '{cage.name}' has {len(splines)} splines; it needs exactly one closed spline "
                "(separate or delete the others in Edit Mode)")
    spline = splines[0]
    count = len(spline.bezier_points) if spline.type == "BEZIER" else len(spline.points)
    if count < (2 if spline.type == "BEZIER" else 3):
        return f"the cage '{cage.name}' has only {count} point(s): a cage needs at least 3 corners"
    if spline.type not in {"BEZIER", "POLY"}:
        return f"the cage '{cage.name}' is a {spline.type.title()} spline; use a Bézier or Poly spline"
    if not spline.use_cyclic_u:
        return (f"the cage '{cage.name}' is an open curve: close it "
                "(Edit Mode > Curve > Toggle Cyclic, Alt+C)")
    if curve.dimensions == "2D" and curve.fill_mode != "NONE":
        return (f"the cage '{cage.name}' is a filled 2D curve (Fill Mode {curve.fill_mode.title()}): "
                "set Fill Mode to None in its Shape settings")
    if curve.extrude or curve.bevel_depth or curve.bevel_object is not None:
        return (f"the cage '{cage.name}' has Extrude or Bevel geometry: set Extrude and Bevel Depth to 0 "
                "and clear Bevel Object")
    return None


def hidden_from_render(obj) -> bool:
    """Disabled in renders itself or through a collection: render depsgraphs leave it out."""
    return obj.hide_render or _in_collection_with(obj, "hide_render")


def not_evaluated(obj, depsgraph, role: str, fix: str) -> Fault:
    """Why ``obj`` is missing from ``depsgraph``, and what to do."""
    if depsgraph.mode == "RENDER" and hidden_from_render(obj):
        return Fault(f"the {role} '{obj.name}' is disabled in renders (the camera icon in the Outliner, on it "
                     "or its collection), so a render cannot follow it: enable it in renders (an unbevelled "
                     "curve or an empty draws nothing in a render)")
    return Fault(f"the {role} '{obj.name}' is not in this scene's view layer: {fix}")


def cage_world(cage, depsgraph) -> np.ndarray:
    """The evaluated cage (hooks, shape keys, animation applied) as a world-space polyline ``(n, 3)``."""
    evaluated = cage.evaluated_get(depsgraph)
    if evaluated.is_evaluated and points_are_exact(cage, depsgraph):
        return transform(as_array(evaluated.matrix_world), _spline_polyline(evaluated.data.splines[0]))
    mesh = evaluated.to_mesh() if evaluated.is_evaluated else None
    if mesh is None:
        raise not_evaluated(cage, depsgraph, "cage", "link it back, or pick another cage and Rebind")
    try:
        n = len(mesh.vertices)
        co = np.empty(n * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
        if len(mesh.edges) != n:
            raise Fault(f"the cage '{cage.name}' does not evaluate to one closed polyline "
                        f"({n} points, {len(mesh.edges)} edges): remove extra splines or generating modifiers, "
                        "then Rebind")
    finally:
        evaluated.to_mesh_clear()
    return transform(as_array(evaluated.matrix_world), co.reshape(-1, 3).astype(np.float64))


def points_are_exact(cage, depsgraph) -> bool:
    """True when the evaluated curve's own points, with a Poly curve's relative shape keys mixed in
    (``spline_points``), give what ``to_mesh`` would (no evaluation needed).

    Anything else that moves points during evaluation takes the evaluated path:
    modifiers (hooks, Geometry Nodes), other shape keys, a deforming
    parent (armature or lattice: a virtual modifier), Edit Mode (the edit points
    are not in the spline data yet), an Offset, a separate render resolution.
    """
    if cage.type != "CURVE" or not _geometry_evaluated(cage, depsgraph):
        return False  # to_mesh says what is wrong
    curve = cage.data
    if cage.mode == "EDIT" or len(cage.modifiers) or curve.offset:
        return False
    splines = curve.splines
    if len(splines) != 1 or not splines[0].use_cyclic_u or splines[0].type not in {"POLY", "BEZIER"}:
        return False  # to_mesh says what is wrong
    keys = curve.shape_keys
    if keys is not None and (splines[0].type != "POLY" or not keys.use_relative or cage.show_only_shape_key
                             or keys.reference_key is None):
        return False  # (a Poly cage's relative shape keys are mixed as Blender does: spline_points; a
        # Bézier cage's handles are recomputed from the keyed points, by their handle types)
    if cage.parent is not None and cage.parent_type in {"ARMATURE", "LATTICE"}:
        return False
    return not (depsgraph.mode == "RENDER" and curve.render_resolution_u
                and splines[0].type == "BEZIER")


def _geometry_evaluated(obj, depsgraph) -> bool:
    """Whether ``depsgraph`` evaluates ``obj``'s geometry (``to_mesh`` gives None where it does not).

    An object only referenced by a setting (unlinked, in an excluded collection) or disabled in
    viewports (renders) is in the depsgraph without geometry.
    """
    if depsgraph.view_layer_eval.objects.get(obj.name) is None:
        return False
    if depsgraph.mode == "RENDER":
        return not hidden_from_render(obj)
    return not (obj.hide_viewport or _in_collection_with(obj, "hide_viewport"))


def _in_collection_with(obj, flag: str) -> bool:
    """Whether a collection holding ``obj`` has ``flag`` set: only the flagged collections are searched, by
    name (``users_collection`` lists every collection's objects, most of a replay's read of a cage)."""
    import bpy

    name = obj.name
    collections = (*bpy.data.collections, *(scene.collection for scene in bpy.data.scenes))
    return any(getattr(collection, flag) and collection.objects.get(name) == obj for collection in collections)


_VECTOR = None  # the Vector handle type's enum value, looked up once
_BEZIER_MAPS: dict[tuple, np.ndarray] = {}  # (points, resolution, straight segments) -> bezier.evaluation_matrix


def _spline_polyline(spline) -> np.ndarray:
    """The points Blender evaluates a Poly or cyclic Bézier spline to, ``(k, 3)`` in the object's space."""
    points, layout = spline_points(spline)
    return points if layout is None else bezier_map(layout) @ points


def spline_points(spline) -> tuple[np.ndarray, tuple | None]:
    """A Poly spline's points ``(k, 3)`` (with the curve's relative shape keys mixed in: an evaluated
    spline's own points are the unkeyed ones) and None, or a cyclic Bézier spline's controls and layout
    (``_bezier_controls``), in the object's space."""
    if spline.type != "POLY":
        return _bezier_controls(spline)
    key = spline.id_data.shape_keys
    if key is not None:
        return _shape_key_mix(key, "co", len(spline.points)), None
    co = np.empty(len(spline.points) * 4, dtype=np.float32)
    spline.points.foreach_get("co", co)
    return co.reshape(-1, 4)[:, :3].astype(np.float64), None


def _shape_key_mix(key, attribute: str, count: int) -> np.ndarray:
    """``attribute`` of a one-spline curve's ``count`` points as its relative shape keys mix it, as Blender
    does: the reference key's, plus each unmuted key's value times its difference from its own relative key."""
    def read(block) -> np.ndarray:
        flat = np.empty(count * 3, dtype=np.float32)
        block.data.foreach_get(attribute, flat)
        return flat.reshape(-1, 3).astype(np.float64)

    reference = key.reference_key
    mixed = read(reference)
    for block in key.key_blocks:
        if block != reference and not block.mute and block.value:
            mixed += block.value * (read(block) - read(block.relative_key))
    return mixed


def _bezier_controls(spline) -> tuple[np.ndarray, tuple]:
    """A cyclic Bézier spline's controls ``(3 n, 3)`` (left handle, point, right handle per point) and its
    layout ``("BEZIER", n, resolution, straight segments)``, which fixes the map to its evaluated points."""
    points = spline.bezier_points
    n = len(points)
    controls = np.empty((n, 3, 3), dtype=np.float64)
    for index, attribute in enumerate(("handle_left", "co", "handle_right")):
        flat = np.empty(n * 3, dtype=np.float32)
        points.foreach_get(attribute, flat)
        controls[:, index] = flat.reshape(-1, 3)
    left, right = np.empty(n, dtype=np.int32), np.empty(n, dtype=np.int32)
    points.foreach_get("handle_left_type", left)
    points.foreach_get("handle_right_type", right)
    vector = _vector_handle_value()
    straight = (right == vector) & (np.roll(left, -1) == vector)  # segment i: point i to point i + 1
    return controls.reshape(-1, 3), ("BEZIER", n, spline.resolution_u, straight.tobytes())


def bezier_map(layout: tuple) -> np.ndarray:
    """``core.bezier.evaluation_matrix`` of a layout from ``cage_controls_world`` (kept per layout)."""
    matrix = _BEZIER_MAPS.get(layout)
    if matrix is None:
        if len(_BEZIER_MAPS) > 32:
            _BEZIER_MAPS.clear()
        _, n, resolution, straight = layout
        matrix = _BEZIER_MAPS[layout] = bezier.evaluation_matrix(n, resolution, True, np.frombuffer(straight, bool))
    return matrix


def cage_controls_world(cage, depsgraph) -> tuple[np.ndarray, tuple] | None:
    """A plain Bézier cage's world-space controls and layout (see ``_bezier_controls``); None where its
    points must come from the evaluation (``cage_world``) or it is a Poly cage."""
    if cage.type != "CURVE" or len(cage.data.splines) != 1 or cage.data.splines[0].type != "BEZIER":
        return None  # first: a Poly cage is read by cage_world, which checks exactness itself
    evaluated = cage.evaluated_get(depsgraph)
    if not evaluated.is_evaluated or not points_are_exact(cage, depsgraph):
        return None
    controls, layout = _bezier_controls(evaluated.data.splines[0])
    return transform(as_array(evaluated.matrix_world), controls), layout


def _vector_handle_value() -> int:
    global _VECTOR
    if _VECTOR is None:
        import bpy

        items = bpy.types.BezierSplinePoint.bl_rna.properties["handle_right_type"].enum_items
        _VECTOR = items["VECTOR"].value
    return _VECTOR


# --- control empties ------------------------------------------------------

def control_empties(collection) -> list:
    """Empties of ``collection`` (and its children), ordered by name."""
    if collection is None:
        return []
    return sorted((o for o in collection.all_objects if o.type == "EMPTY"), key=lambda o: o.name)


def driving_objects(settings) -> list:
    """The cage and control empties that drive an object (those set)."""
    cage = [settings.cage] if settings.cage is not None else []
    return cage + control_empties(settings.controls)


def empties_world(empties, depsgraph) -> tuple[np.ndarray, np.ndarray]:
    """World locations ``(p, 3)`` and world matrices ``(p, 4, 4)`` of evaluated empties."""
    matrices = np.empty((len(empties), 4, 4))
    for index, empty in enumerate(empties):
        evaluated = empty.evaluated_get(depsgraph)
        if not evaluated.is_evaluated:
            raise not_evaluated(empty, depsgraph, "control empty", "link it back or Rebind")
        matrices[index] = evaluated.matrix_world
    return matrices[:, :3, 3].copy(), matrices


def plane_axes(frame_inverse: np.ndarray, matrices: np.ndarray) -> np.ndarray:
    """Each empty's local X axis in the frame, as a complex number (its rotation and scale in the plane)."""
    axes = np.einsum("ij,pj->pi", frame_inverse[:3, :3], matrices[:, :3, 0])
    return axes[:, 0] + 1j * axes[:, 1]


# --- mesh positions -------------------------------------------------------

def mesh_positions(mesh) -> np.ndarray:
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.attributes["position"].data.foreach_get("vector", co)
    return co.reshape(-1, 3)


def shows(mesh, positions: np.ndarray) -> bool:
    """True when ``mesh`` holds exactly ``positions`` (``(m, 3)`` float32): read into a kept buffer and
    compared in place, a third of ``mesh_positions`` and ``np.array_equal``."""
    if len(mesh.vertices) != positions.shape[0]:
        return False
    buffer = _read_buffer(positions.size)
    mesh.attributes["position"].data.foreach_get("vector", buffer)
    return bool((buffer == positions.reshape(-1)).all())  # (a NaN never matches: taken as changed)


_buffers: dict[int, np.ndarray] = {}


def _read_buffer(size: int) -> np.ndarray:
    found = _buffers.get(size)
    if found is None:
        if len(_buffers) >= 64:
            _buffers.clear()
        found = _buffers[size] = np.empty(size, np.float32)
    return found


def shape_key_positions(mesh) -> dict[str, np.ndarray]:
    keys = mesh.shape_keys
    if keys is None:
        return {}
    out = {}
    for block in keys.key_blocks:
        co = np.empty(len(block.data) * 3, dtype=np.float32)
        block.data.foreach_get("co", co)
        out[block.name] = co.reshape(-1, 3)
    return out


def deformation_input(mesh) -> np.ndarray:
    """The shape the deformer moves: the reference (basis) key if there are shape keys."""
    keys = mesh.shape_keys
    if keys is None or keys.reference_key is None:
        return mesh_positions(mesh)
    block = keys.reference_key
    co = np.empty(len(block.data) * 3, dtype=np.float32)
    block.data.foreach_get("co", co)
    return co.reshape(-1, 3)


def write_positions(mesh, positions: np.ndarray, rest_keys: dict, rest_positions: np.ndarray,
                    rest_input: np.ndarray) -> np.ndarray:
    """Write deformed positions (``(m, 3)`` float32) to the mesh and its shape keys; returns the ``(m, 3)``
    float32 positions now in the mesh (what ``mesh_positions`` would read back: the caller keeps it
    instead of reading the mesh again).

    With shape keys Blender shows the key mix, not the positions, so every
    key is moved by the same displacement as the basis: the keys' offsets
    are kept in object space and add to the deformed shape.
    """
    keys = mesh.shape_keys
    if keys is not None and len(keys.key_blocks):
        displacement = positions - rest_input
        for block in keys.key_blocks:
            moved = (rest_keys[block.name] + displacement).astype(np.float32)
            block.data.foreach_set("co", moved.ravel())
        keys.update_tag()
        positions = (rest_positions + displacement).astype(np.float32)
    positions = np.ascontiguousarray(positions, np.float32)
    mesh.attributes["position"].data.foreach_set("vector", positions.ravel())
    mesh.update_tag()
    return positions


def restore_positions(mesh, rest_positions: np.ndarray, rest_keys: dict) -> list[str]:
    """Put back exactly what bind captured (bit for bit).

    Returns the names of shape keys added after bind that were left as they
    are; a basis key added to a mesh bound without keys took the deformed
    shape, so it gets the rest positions.
    """
    untouched = []
    keys = mesh.shape_keys
    if keys is not None:
        for block in keys.key_blocks:
            stored = rest_keys.get(block.name)
            if stored is None and not rest_keys and block == keys.reference_key:
                stored = rest_positions
            if stored is not None and len(block.data) * 3 == stored.size:
                block.data.foreach_set("co", np.ascontiguousarray(stored, np.float32).ravel())
            else:
                untouched.append(block.name)
        keys.update_tag()
    mesh.attributes["position"].data.foreach_set("vector", np.ascontiguousarray(rest_positions, np.float32).ravel())
    mesh.update_tag()
    return untouched
