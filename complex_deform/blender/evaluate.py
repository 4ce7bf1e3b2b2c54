"""Bind, unbind and the per-frame update of one object: read targets, one matvec, write.

The mathematics is the core's (``core.bind`` and ``Deformer.deform``); this
module only moves data between the scene, the rest state and the runtime
cache, in the binding's frame (see ``scene_io``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .. import core
from ..core import bezier, depth, distortion, mesh_image, methods
from . import frame_inputs, guards, overlay, preferences, rest, runtime, scene_io
from ..core.methods import CAGE, CONTROLS
from .messages import ARTIST_ERRORS, FOLD_BETWEEN_VERTICES, Fault, artist_message, internal_error

# What alone moved a plane in an update (``_inputs_moved``): a replay can then follow.
EMPTIES_MOVED, CAGE_MOVED = "empties", "cage points"


def settings_key(settings, empties=None, spec=None) -> tuple:
    """The settings a deformer depends on (other than the rest data): the method, its parameters'
    values and, where the method takes it, which control ``empties`` have a Fixed rotation
    (default: the empties in Controls now).  ``spec``: the settings' method spec, if the caller
    has read it (reading Method runs the Method list's function)."""
    spec = spec or methods.by_blender_id(settings.method)
    values = tuple(getattr(settings, parameter.setting) for parameter in spec.parameters)
    if not spec.takes_control_rotation:
        return (spec.blender_id, *values)
    if empties is None:
        empties = scene_io.control_empties(settings.controls)
    return (spec.blender_id, *values, frame_inputs.rotations_fixed(empties))


def _bezier_layout(key: tuple):
    """The Bézier layout a frame's key ends with (see ``_targets``), or None."""
    last = key[-1] if key else None
    return last if isinstance(last, tuple) and last[:1] == ("BEZIER",) else None


def _frame_deformer(item, data: rest.Rest, key: tuple):
    """``build_deformer`` for a frame: a Bézier-composed deformer reuses the deformer already bound for
    the outline (the one Bind built) instead of binding again."""
    layout = _bezier_layout(key)
    base = item.deformers.get(key[:-1]) if layout is not None else None
    if base is None:
        return build_deformer(data, key)
    return bezier.compose(getattr(base, "deformer", base), scene_io.bezier_map(layout), data.cage)


def build_deformer(data: rest.Rest, key: tuple, derivative: bool = False):
    """``core.bind`` on the rest data for settings ``key`` (a Fault or InputError says what is wrong).

    ``derivative`` binds the map's derivative ``g'`` instead (conformal methods; the distortion overlay).
    A key ending in a Bézier layout gives that deformer composed with the cage's evaluation map.
    """
    layout = _bezier_layout(key)
    if layout is not None:
        return bezier.compose(build_deformer(data, key[:-1], derivative), scene_io.bezier_map(layout), data.cage)
    spec = methods.by_blender_id(key[0])
    xy = data.xy
    if not spec.available:
        raise Fault(f"the {spec.label} method needs {spec.requires}, which this Blender does not include; "
                         "pick another Method")
    if spec.driven_by == CONTROLS and data.controls.size == 0:
        raise Fault(f"the {spec.label} method needs control empties: "
                         "put empties in the Controls collection and rebind")
    if spec.needs_cage and data.cage.size == 0:
        raise Fault(f"the {spec.label} method needs a cage curve: set Cage and rebind")
    budget = preferences.memory_limit_bytes()
    if spec.driven_by == CAGE:
        return core.bind(spec.key, data.cage, xy, derivative=derivative, memory_limit=budget)
    values = key[1:1 + len(spec.parameters)]
    params = {parameter.name: value for parameter, value in zip(spec.parameters, values)}
    if spec.takes_control_rotation and any(key[-1]):
        params["derivative_targets"] = np.array(key[-1], bool)
    cage = data.cage if data.cage.size else None
    return core.bind(spec.key, cage, xy, data.controls, derivative=derivative, memory_limit=budget, **params)


# --- bind -------------------------------------------------------------------

def capture(obj, depsgraph) -> tuple[rest.Rest, object]:
    """Rest data and a deformer for ``obj`` as the scene is now; changes nothing.

    On a bound object (rebind) the stored rest positions are reused, so the
    deformed shape never becomes the new rest.
    """
    _check_bindable(obj)
    settings = obj.complex_deform
    spec = methods.by_blender_id(settings.method)
    cage = settings.cage
    if spec.needs_cage or cage is not None:
        problem = scene_io.cage_problem(cage)
        if problem:
            raise Fault(problem)
    empties = scene_io.control_empties(settings.controls)
    if spec.driven_by == CONTROLS and not empties:
        where = "no Controls collection is set" if settings.controls is None else \
            f"the collection '{settings.controls.name}' holds no empties"
        raise Fault(f"{where}: the {spec.label} method is driven by empties; "
                    "add empties inside the cage to a collection and pick it in Controls")

    frame_source = cage if cage is not None else obj
    frame = scene_io.rigid_frame(frame_source.evaluated_get(depsgraph).matrix_world)
    frame_inverse = np.linalg.inv(frame)
    positions, keys, source = _rest_positions(obj, settings)
    xyz = scene_io.transform(frame_inverse @ scene_io.as_array(obj.matrix_world), source.astype(np.float64))
    cage_xy, controls, axes = _rest_inputs(cage, empties, depsgraph, frame_inverse)
    data = rest.Rest(
        bind_id="", positions=positions, xyz=xyz, frame=frame, cage=cage_xy, controls=controls,
        axes=axes, control_names=[e.name for e in empties], keys=keys,
    )
    started = time.perf_counter()
    deformer = build_deformer(data, settings_key(settings, empties))
    data.seconds = time.perf_counter() - started
    return data, deformer


def _check_bindable(obj) -> None:
    """A Fault unless ``obj`` is a mesh of this file, in Object Mode, with a mesh of its own."""
    if obj is None or obj.type != "MESH":
        kind = "nothing" if obj is None else f"'{obj.name}' ({obj.type.lower()})"
        raise Fault(f"the active object is {kind}: select the mesh to deform (a plane) and make it active")
    if obj.mode == "EDIT":
        raise Fault(f"'{obj.name}' is in Edit Mode: switch to Object Mode, then bind")
    problem = guards.linked_problem(obj) or _shared_mesh_problem(obj)
    if problem:
        raise Fault(problem)


def _rest_positions(obj, settings):
    """(positions, shape keys, what the deformation reads) at rest: a rebind keeps the stored ones."""
    mesh = obj.data
    if not rest.is_bound(settings):
        return scene_io.mesh_positions(mesh), scene_io.shape_key_positions(mesh), scene_io.deformation_input(mesh)
    old = rest.load(settings)
    if old.positions.shape[0] != len(mesh.vertices):
        raise Fault(f"the mesh now has {len(mesh.vertices)} vertices but was bound with "
                    f"{old.positions.shape[0]}: Unbind, then Bind")
    return old.positions, old.keys, _deformation_input(mesh, old.positions, old.keys)


def _rest_inputs(cage, empties, depsgraph, frame_inverse):
    """The rest cage polyline, control positions and control X axes in the binding's plane."""
    cage_xy = np.zeros(0, complex)
    if cage is not None:
        _check_cage_scale(cage, depsgraph)
        world = scene_io.cage_world(cage, depsgraph)
        cage_xy = scene_io.in_plane(frame_inverse, world)
        _check_cage_area(cage, world, cage_xy)
    controls = axes = np.zeros(0, complex)
    if empties:
        locations, matrices = scene_io.empties_world(empties, depsgraph)
        controls = scene_io.in_plane(frame_inverse, locations)
        axes = scene_io.plane_axes(frame_inverse, matrices)
        if np.any(np.abs(axes) < 1e-9):
            raise Fault("a control empty is scaled to zero along its X axis: give every empty a non-zero scale")
    return cage_xy, controls, axes


def _check_cage_scale(cage, depsgraph) -> None:
    """A cage object scaled to zero in its plane would collapse the mesh onto a point or a line."""
    matrix = scene_io.as_array(cage.evaluated_get(depsgraph).matrix_world)[:3, :2]
    if np.linalg.svd(matrix, compute_uv=False)[-1] <= 1e-9 * max(np.abs(matrix).max(), 1e-300):
        raise Fault(f"the cage '{cage.name}' is scaled to zero (its Scale in X or Y is 0): "
                    "give it a non-zero Scale")


def _check_cage_area(cage, world: np.ndarray, in_plane: np.ndarray) -> None:
    """A cage whose points lie on a line of its XY plane (seen edge-on) encloses no area."""
    extent = np.ptp(world, axis=0).max() if world.size else 0.0
    doubled = np.sum((np.conj(in_plane) * np.roll(in_plane, -1)).imag) if in_plane.size else 0.0
    if abs(doubled) <= 1e-9 * extent * extent:
        raise Fault(f"cage curve: the cage '{cage.name}' has zero area in its own XY plane (it is seen "
                    "edge-on, or its points are on a line): draw it in the curve's XY plane around the mesh")


def bind(obj, depsgraph) -> rest.Rest:
    """Bind (or rebind) ``obj``; on any error nothing in the scene has changed."""
    data, deformer = capture(obj, depsgraph)
    settings = obj.complex_deform
    was_bound = rest.is_bound(settings)
    data.bind_id = rest.store(settings, data, scene_io.control_empties(settings.controls))
    if was_bound:  # show the rest shape: the current cage and controls are the new rest
        scene_io.restore_positions(obj.data, data.positions, data.keys)
    item = runtime.entry(obj.name, data.bind_id)
    item.rest = data
    runtime.deformer(item, settings_key(settings, scene_io.control_empties(settings.controls)),
                     lambda: core.live(deformer))
    # The mesh shows its rest shape, which is what the current targets give:
    # remember that, so the update that follows the bind does not rewrite it.
    item.signature = _frame_state(obj, settings, item, depsgraph).signature
    item.written = scene_io.mesh_positions(obj.data)
    runtime.set_status(obj.name, "")
    runtime.add_bound(obj.name)
    return data


def unbind(obj) -> str:
    """Restore the rest shape bit for bit and forget the binding; returns a warning or ''.

    Always succeeds: what cannot be restored (a linked mesh, damaged rest
    data, changed topology) is left as it is and named in the warning.
    """
    settings = obj.complex_deform
    warning = ""
    linked = guards.linked_problem(obj)
    if linked:
        warning = f"its rest shape was not restored: {linked[0].lower() + linked[1:]}"
    elif rest.is_bound(settings):
        try:
            data = rest.load(settings)
        except (KeyError, ValueError, TypeError) as problem:
            data = None
            warning = (f"its stored rest data is damaged ({type(problem).__name__}: {problem}); the mesh was "
                       "left as it is (the rest shape could not be restored)")
        if data is None:
            pass
        elif data.n_vertices == len(obj.data.vertices):
            untouched = scene_io.restore_positions(obj.data, data.positions, data.keys)
            if untouched:
                warning = (f"the shape keys {', '.join(untouched)} were added after bind and were left as "
                           "they are (they may hold the deformed shape)")
        else:
            warning = (f"the mesh has {len(obj.data.vertices)} vertices but was bound with {data.n_vertices}; "
                       "its rest positions could not be restored")
    rest.clear(settings)
    if not linked:
        overlay.remove(obj.data)  # an unbound mesh has no map to show
    runtime.forget(obj.name)
    runtime.set_status(obj.name, "")
    return warning


# --- every frame --------------------------------------------------------------

def _deformation_input(mesh, positions, keys):
    shape_keys = mesh.shape_keys
    if shape_keys is None or shape_keys.reference_key is None:
        if keys:
            raise Fault("the mesh's shape keys were removed after bind: Unbind, then Bind")
        return positions
    names = {block.name for block in shape_keys.key_blocks}
    if names != set(keys):
        raise Fault("the mesh's shape keys were added, removed or renamed after bind: Unbind, then Bind")
    return keys[shape_keys.reference_key.name]


def _targets(settings, data: rest.Rest, depsgraph, frame_inverse, empties, fixed, spec=None):
    """Current targets (and derivative targets) in the rest frame, and the targets' layout.

    The layout is None (targets are the cage's evaluated points or the
    controls), or a plain Bézier cage's layout: the targets are then its
    control points and handles, for a deformer composed with its evaluation map.
    """
    spec = spec or methods.by_blender_id(settings.method)
    if spec.driven_by == CAGE:
        cage = settings.cage
        if cage is None:
            raise Fault("the cage curve is gone (deleted or cleared): set Cage again and Rebind")
        problem = frame_inputs.cage_problem(cage)
        if problem:
            raise Fault(f"{problem}, then Rebind")
        frame_inputs.per_pose(("scale", cage.session_uid), frame_inputs.matrix_world(cage, depsgraph),
                              lambda: _check_cage_scale(cage, depsgraph))
        controls = frame_inputs.cage_controls(cage, depsgraph) if spec.linear else None
        if controls is not None and scene_io.bezier_map(controls[1]).shape[0] == data.cage.size:
            return frame_inputs.in_frame(("controls of", cage.session_uid), depsgraph, frame_inverse, controls[0]), None, controls[1]
        points = frame_inputs.cage_world(cage, depsgraph)
        if points.shape[0] != data.cage.size:
            raise Fault(f"the cage '{cage.name}' now has {points.shape[0]} points but was bound with "
                        f"{data.cage.size} (points added/removed or resolution changed): Rebind")
        return frame_inputs.in_frame(("cage", cage.session_uid), depsgraph, frame_inverse, points), None, None
    key = frame_inputs.control_inputs_key(frame_inputs.empties_key(empties)[1], frame_inverse, fixed, data.axes)
    targets, derivatives, _inputs = frame_inputs.control_inputs(key, empties, depsgraph, frame_inverse, data.axes,
                                                                checked=False)
    return targets, derivatives, None


def _bound_empties(settings, item: runtime.Entry) -> frame_inputs.Empties:
    """The control empties as bound (matched by pointer: renames change nothing), or a Fault that says
    which were removed from Controls or added to it since.

    The empties of the plane's last frame are looked up by session id among Controls' objects first
    (once per pass for the planes that share them): reading the bound pointers costs more, per plane.
    """
    import bpy

    empties = _planned_empties(settings, item)
    if empties is not None:
        return empties
    controls, names = settings.controls, item.rest.control_names
    empties = frame_inputs.bound_empties(settings, names, bpy.data.objects.get)
    problem = frame_inputs.membership_problem(empties, names, controls)
    if problem:
        raise Fault(problem)
    if controls is not None:  # (none with no empties bound: the method's bind says what to do)
        item.empties_seen = (frame_inputs.member_ids(controls), tuple(e.session_uid for e in empties))
    return empties


def _rest_for(obj, settings) -> tuple[runtime.Entry, rest.Rest]:
    item = runtime.entry(obj.name, rest.bind_id(settings))
    if item.rest is None:
        item.rest = rest.load(settings)
    return item, item.rest


def update(obj, depsgraph, edit: bool = False, moved_by: str | None = None) -> bool:
    """Deform ``obj`` for the current scene state; True if its vertices were written.

    ``edit``: a full update leaves a plan (on an edit, or playback in the viewport);
    ``moved_by``: of what can move ``obj``, the depsgraph updated only control empties'
    transforms (``EMPTIES_MOVED``: a drag of controls, or a frame of their animation) or also the
    cage's points (``CAGE_MOVED``), so the plan can replay the frame (``_inputs_moved``).  Never
    raises: scene problems become the object's status (shown in the panel), and the mesh
    keeps its last valid shape.
    """
    name = obj.name
    try:
        written = _replay(obj, depsgraph, moved_by == CAGE_MOVED) if moved_by else None
        if written is None:
            written = _update(obj, depsgraph, edit)
        changed = runtime.set_status(name, "")
    except ARTIST_ERRORS as problem:
        written, changed = False, runtime.set_status(name, artist_message(problem))
        if changed and depsgraph.mode == "RENDER":
            print(f"complex_deform: '{name}' keeps its last shape in this render: {runtime.status(name)}")
        runtime.entry(name, rest.bind_id(obj.complex_deform)).forget_last_write()
    except Exception as problem:  # noqa: BLE001 - a handler must never raise per frame
        written, changed = False, runtime.set_status(name, internal_error(problem))
    if changed:
        _redraw()
    return written


def refresh(obj, context, force: bool = False) -> bool:
    """Re-deform a bound ``obj`` now, after one of its settings changed.

    A setting on the group is an ID property: changing it does not tag the
    depsgraph, so no handler would run until the next frame change.
    ``force`` rewrites even when the inputs look unchanged.
    """
    settings = obj.complex_deform
    if obj.type != "MESH" or not rest.is_bound(settings):
        return False
    if force:
        runtime.entry(obj.name, rest.bind_id(settings)).forget_last_write()
    return update(obj, context.evaluated_depsgraph_get())


def _frame_now(settings, data: rest.Rest, depsgraph) -> tuple[np.ndarray, np.ndarray]:
    """The binding's frame now and its inverse: the cage object's current location and rotation.

    The plane is carried with the cage object (also when it tilts out of its
    plane); without a cage it stays in the frame it was bound in.
    """
    cage = settings.cage
    matrix = None
    if cage is not None and data.cage.size:
        matrix = frame_inputs.matrix_world(cage, depsgraph, only_evaluated=True)
    if matrix is None:  # no cage, or it is not evaluated here (reading the cage reports why)
        return data.frame, frame_inputs.inverse_frame(data.frame)
    return frame_inputs.rigid_frame(matrix)


class FrameState(NamedTuple):
    """Everything the next write depends on (``_frame_state``), and a signature of it to skip repeats."""

    key: tuple
    targets: np.ndarray
    derivatives: np.ndarray | None
    to_local: np.ndarray
    depths: np.ndarray | None
    signature: tuple
    empties: frame_inputs.Empties | None  # the bound control empties (None for a cage method)
    frame_inverse: np.ndarray
    fixed: np.ndarray | None  # which empties' rotation is Fixed (None: the method takes no rotation)


def _frame_state(obj, settings, item, depsgraph) -> FrameState:
    spec = frame_inputs.method_spec(settings)
    empties = _bound_empties(settings, item) if spec.driven_by == CONTROLS else None
    key = settings_key(settings, empties, spec)
    fixed = np.array(key[-1], bool) if spec.takes_control_rotation else None
    frame, frame_inverse = _frame_now(settings, item.rest, depsgraph)
    targets, derivatives, layout = _targets(settings, item.rest, depsgraph, frame_inverse, empties, fixed, spec)
    if layout is not None:  # a Bézier cage: 3 columns per Bézier point, not one per evaluated point
        key = (*key, layout)
    to_local = frame_inputs.to_local(frame_inputs.matrix_world(obj, depsgraph), frame)
    depths = _control_depths(settings, item)
    signature = (key, targets.tobytes(), None if derivatives is None else derivatives.tobytes(), to_local.tobytes(),
                 None if depths is None else depths.tobytes())
    return FrameState(key, targets, derivatives, to_local, depths, signature, empties, frame_inverse, fixed)


def _control_depths(settings, item: runtime.Entry) -> np.ndarray | None:
    """The bound control empties' Depth values now; None while every one is 0 (no offset at all)."""
    if not item.rest.controls.size:
        return None
    return frame_inputs.depths(_bound_empties(settings, item))


def _depth_offsets(mesh, item, depths: np.ndarray) -> np.ndarray:
    """Offsets along the plane's normal that put parts with a higher Depth in front (core.depth).

    A plane with controls on it takes its depth from those only (a character cut into planes).
    """
    data = item.rest
    if item.depth_weights is None:
        triangles, _areas = overlay.triangles_of(mesh, item.bind_id, data.xy)
        on_this_plane = depth.on_mesh(data.xy, triangles, data.controls)
        item.depth_weights = depth.influence(data.cage if data.cage.size else None, data.xy, data.controls,
                                             active=on_this_plane)
    # One size for every plane that shares the cage (or the controls): their depths stack alike.
    outline = data.cage if data.cage.size else data.controls
    size = max(np.ptp(outline.real), np.ptp(outline.imag), 1e-12)
    return depth.normal_offsets(item.depth_weights, depths, size).astype(np.float32)


def refresh_users_of(empty, context) -> None:
    """Re-deform the bound planes that ``empty`` is a control of (its Depth changed)."""
    import bpy

    for obj in bpy.data.objects:
        if obj.type == "MESH" and rest.is_bound(obj.complex_deform) and \
                any(ref.object == empty for ref in obj.complex_deform.bound_controls):
            refresh(obj, context)


def _plane_to_mesh(data: rest.Rest, to_local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The plane -> object-space map as ``(2, 3)`` rows for x and y, and the ``(m, 3)`` part that
    does not move (each point's offset along the normal, and the translation)."""
    return to_local[:3, :2].T, data.xyz[:, 2:3] * to_local[:3, 2] + to_local[:3, 3]


def _mesh_local(item, to_local: np.ndarray, moved: np.ndarray) -> np.ndarray:
    """Deformed plane points -> float32 object-local positions.

    Only x and y move; the normal offset's share of the transform is fixed
    until the plane or the cage object moves, so it is cached, and the frame
    adds the points, turned, onto its x, y (a plane flat in its binding's
    plane, ``core.mesh_image.turn_of``), or costs one (m, 2) x (2, 3) float32
    product on a view of the points.
    """
    key = to_local.tobytes()
    if not item.to_local or item.to_local[0] != key:
        linear, fixed = _plane_to_mesh(item.rest, to_local)
        item.to_local = (key, linear.astype(np.float32), fixed.astype(np.float32), mesh_image.turn_of(linear))
    _, xy_part, fixed, turn = item.to_local
    if turn is not None:
        return mesh_image.add_in_plane(fixed.copy(), moved if turn == 1 else moved * turn)
    xy = np.ascontiguousarray(moved, dtype=np.complex64).view(np.float32).reshape(-1, 2)
    return np.dot(xy, xy_part) + fixed


def _shared_mesh_problem(obj) -> str | None:
    """Each bound object writes its own vertices: a mesh shared by objects cannot follow two cages."""
    mesh = obj.data
    if mesh.users - int(mesh.use_fake_user) <= 1:
        return None
    return (f"the mesh '{mesh.name}' of '{obj.name}' is shared with other objects (a linked duplicate): "
            "make it single-user (Object > Relations > Make Single User > Object & Data)")


def _update(obj, depsgraph, make_plan: bool = False) -> bool:
    settings = obj.complex_deform
    item, data = _rest_for(obj, settings)
    item.plan = None  # remade below after a write; a problem or a rest shape leaves none
    mesh = obj.data
    if obj.mode == "EDIT":
        raise Fault(f"paused while '{obj.name}' is in Edit Mode; the rest shape was stored at bind, so vertex "
                    "edits made now keep the plane paused afterwards: to reshape the mesh, Unbind, edit, then Bind")
    linked = guards.linked_problem(obj)
    if linked:
        raise Fault(linked)
    shared = _shared_mesh_problem(obj)
    if shared:
        raise Fault(shared + ", then Rebind")
    if len(mesh.vertices) != data.n_vertices:
        raise Fault(f"the mesh now has {len(mesh.vertices)} vertices but was bound with {data.n_vertices}: "
                    "Unbind (restores the rest shape as far as possible), then Bind")
    source = _deformation_input(mesh, data.positions, data.keys)
    if item.written is None:
        item.written = scene_io.mesh_positions(mesh)  # after a reload or undo the mesh shows the deformer's last write
    elif not scene_io.shows(mesh, item.written):
        raise Fault(f"paused: the vertices of '{obj.name}' were changed outside Complex Deform (an applied "
                    "modifier or a script); they are kept as they are. Unbind (restores the rest shape) "
                    "or Rebind to deform again")
    # Settings come from the original: the animation system writes animated
    # values back to it for the active depsgraph, while the evaluated copy can
    # be stale (it is not re-evaluated when only ID properties change).
    if not settings.enabled:
        if item.showing_rest:
            return False
        scene_io.restore_positions(mesh, data.positions, data.keys)
        item.written = scene_io.mesh_positions(mesh)
        overlay.refresh(obj, item, key=None)
        item.signature, item.showing_rest = None, True
        return True
    item.showing_rest = False
    state = _frame_state(obj, settings, item, depsgraph)
    if state.signature == item.signature:
        return False
    if not _write_frame(obj, item, state.key, state.targets, state.derivatives, state.to_local, state.signature,
                        depths=state.depths, source=source):
        return False
    if make_plan:  # (not for renders: they update in full, a plan would go unused)
        item.plan = _plan(settings, item, state, depsgraph)
    return True


# --- a drag of control empties or cage points (or their animation): the frame replayed ----------

@dataclass(frozen=True)
class Plan:
    """What a full update found, for the updates that only move this plane's control empties
    (a control plan) or its cage's points (a cage plan).

    While nothing else changes (the depsgraph's updates, of a drag or of a frame of
    playback, are empties' transforms, or the cage curve's geometry), the plane, its settings,
    its binding frame and the Controls collection are as they were: a replay reads the empties
    or the curve's points, multiplies and writes.  Session ids, not Blender data, are kept (data
    goes stale on undo); a replay that finds them or the empties (the entry's ``empties_seen``)
    changed, a Depth or Rotation changed (animated values are not transforms), a cage that no
    longer reads exactly or has other points, the plane in Edit Mode or its vertices changed
    outside, goes the full way.
    """

    key: tuple
    inputs_ids: tuple  # the Controls collection's and the cage's (None without one)
    frame_inverse: np.ndarray
    to_local: np.ndarray
    to_local_bytes: bytes
    inputs_key: tuple | None  # a control plan's frame_inputs.control_inputs_key (with the Fixed flags)
    cage_to_frame: np.ndarray | None = None  # a cage plan's map from the cage object's space to the frame
    cage_layout: tuple | None = None  # a cage plan's Bézier layout where the targets are its controls
    reads: tuple = ()  # what its replay's inputs depend on besides the scene (the planes with equal ones share them)


def _plan(settings, item: runtime.Entry, state: FrameState, depsgraph) -> Plan | None:
    """A plan for this plane's drags, or None where a replay could miss an input: a Depth
    (animated values), shape keys, a cage read through its evaluation (hooks, modifiers), a render."""
    data = item.rest
    if state.depths is not None or data.keys or depsgraph.mode != "VIEWPORT":
        return None
    common = (state.key, _inputs_ids(settings), state.frame_inverse, state.to_local, state.to_local.tobytes())
    if state.empties is not None:
        if settings.controls is None:
            return None
        inputs_key = frame_inputs.control_inputs_key(state.empties.key[1], state.frame_inverse, state.fixed, data.axes)
        return Plan(*common, inputs_key, reads=inputs_key)
    cage = settings.cage
    if cage is None or not scene_io.points_are_exact(cage, depsgraph):
        return None
    cage_to_frame, layout = state.frame_inverse @ frame_inputs.matrix_world(cage, depsgraph), _bezier_layout(state.key)
    return Plan(*common, None, cage_to_frame, layout,
                ("cage targets", cage_to_frame.tobytes(), layout, _cage_target_count(data, layout)))


def _cage_target_count(data: rest.Rest, layout: tuple | None) -> int:
    """How many targets a cage plan reads: the bound points, or a Bézier layout's controls and handles."""
    return data.cage.size if layout is None else 3 * layout[1]


def _inputs_ids(settings) -> tuple:
    controls, cage = settings.controls, settings.cage
    return None if controls is None else controls.session_uid, None if cage is None else cage.session_uid


def _planned_empties(settings, item: runtime.Entry):
    """The plan's empties, or None when one was deleted or Controls' members changed."""
    if settings.controls is None or not item.empties_seen:
        return None
    return frame_inputs.planned_empties(settings.controls, *item.empties_seen)


def _replay(obj, depsgraph, cage_changed: bool = False) -> bool | None:
    """The update of a plane whose control empties (or, ``cage_changed``, also its cage's points) alone
    moved, by its plan; True if written, False if nothing changed, None when the full update must run."""
    settings = obj.complex_deform
    item = runtime.entry(obj.name, rest.bind_id(settings))
    plan = item.plan
    if plan is None or item.written is None or obj.mode == "EDIT" or depsgraph.mode != "VIEWPORT":
        return None
    if _inputs_ids(settings) != plan.inputs_ids:
        return None  # Controls or Cage set to something else (a script may do it without telling the depsgraph)
    if cage_changed and plan.inputs_key is not None:
        return None  # a control plan's cage changed: the full update checks it
    read = _replay_inputs(settings, item, plan, depsgraph)
    if read is None or not scene_io.shows(obj.data, item.written):
        return None  # (changed outside: a script need not tell the depsgraph; the full update says so)
    targets, derivatives, inputs = read
    signature = (plan.key, targets.tobytes(), None if derivatives is None else derivatives.tobytes(),
                 plan.to_local_bytes, None)
    if signature == item.signature:
        return False
    return _write_frame(obj, item, plan.key, targets, derivatives, plan.to_local, signature, plan=plan, inputs=inputs)


def _replay_inputs(settings, item: runtime.Entry, plan: Plan, depsgraph):
    """A replay's targets, derivative targets and input vector, or None (the full update says why);
    once per pass for the planes whose plans read the same inputs (the parts of a layered character)."""
    read = _cage_inputs if plan.inputs_key is None else _control_inputs
    if not item.empties_seen and item.rest.controls.size:
        return read(settings, item, plan, depsgraph)  # (its empties are found by their pointers, per plane)
    return frame_inputs.once_per_pass(("replay inputs", plan.inputs_ids, plan.reads, item.empties_seen), depsgraph,
                                      lambda: read(settings, item, plan, depsgraph))


def _control_inputs(settings, item: runtime.Entry, plan: Plan, depsgraph):
    """A control plan's targets, derivative targets and input vector, or None (the full update says why)."""
    empties = _planned_empties(settings, item)
    if empties is None:
        return None
    fixed = frame_inputs.fixed_flags(plan.inputs_key)
    if frame_inputs.depths(empties) is not None or (fixed and frame_inputs.rotations_fixed(empties) != fixed):
        return None  # an animated (or driven) Depth or Rotation: not in the transforms
    # None where an empty is not evaluated here, or a value is out of range.
    return frame_inputs.control_inputs(plan.inputs_key, empties, depsgraph, plan.frame_inverse, item.rest.axes)


def _cage_inputs(settings, item: runtime.Entry, plan: Plan, depsgraph):
    """A cage plan's targets (the cage's points, or a Bézier cage's controls), or None where the cage
    is no longer one the replay can read (the full update says why)."""
    cage = settings.cage
    if frame_inputs.cage_problem(cage) or _control_depths(settings, item) is not None:
        return None  # (a Depth on the plane's empties, animated or driven: not in the curve's points)
    targets = frame_inputs.cage_targets(cage, depsgraph, plan.cage_to_frame, plan.cage_layout,
                                        _cage_target_count(item.rest, plan.cage_layout))
    return None if targets is None else (targets, None, targets)


def _write_frame(obj, item, key, targets, derivatives, to_local, signature, depths=None, source=None,
                 plan=None, inputs=None) -> bool:
    """Deform, write the mesh and its overlay, and remember the frame: the end of a full update
    and of a replay (``plan``: a replay's, which builds a mesh image if none is kept).  ``inputs``:
    the deformer's input vector of ``targets`` and ``derivatives``, if the caller has it.  False
    (nothing written) where a fold-free method's frame would fold between the mesh's vertices."""
    data, mesh = item.rest, obj.data
    # Live: an edit that moves a few cage points or empties costs a few columns.
    deformer = runtime.deformer(item, key, lambda: core.live(_frame_deformer(item, data, key)))
    image = None
    if not obj.complex_deform.show_distortion:
        # Made for a drag, a first frame, or a full update that meets the settings and the plane's pose
        # of the last frame again (playback); not while those change every frame (a build costs many
        # frames).  (Its float32 rounding differs from the other path's, by 1e-7 of the size.)
        last = item.signature
        steady = last is None or (last[0] == key and last[3] == signature[3])
        image = _mesh_image(item, key, to_local, signature[3], deformer, build=plan is not None or steady)
    if image is not None:  # a matrix product: straight to the mesh's positions, nothing to say
        if inputs is None or inputs.size != deformer.n_targets + deformer.n_derivatives:
            inputs = deformer.input_vector(targets, derivatives)
        positions, item.note = image.positions(inputs), ""
    else:
        moved = deformer.deform(targets, derivatives)
        if getattr(deformer, "fold_free", False) and _folds_between_vertices(mesh, item, moved):
            item.note, item.signature = FOLD_BETWEEN_VERTICES[:1].upper() + FOLD_BETWEEN_VERTICES[1:], None
            return False  # the mesh keeps its last shape; the next frame tries again
        note = getattr(deformer, "message", "")
        item.note = note[:1].upper() + note[1:]
        positions = _mesh_local(item, to_local, moved)
    if depths is not None:
        positions += _depth_offsets(mesh, item, depths)[:, None] * to_local[:3, 2].astype(np.float32)
    item.written = scene_io.write_positions(mesh, positions, data.keys, data.positions, source)
    if image is None:  # (with an image the overlay is off)
        overlay.refresh(obj, item, key, targets, derivatives, moved, deformer,
                        lambda: build_deformer(data, key, derivative=True))
    item.signature = signature
    return True


def _folds_between_vertices(mesh, item, moved: np.ndarray) -> bool:
    """True when a triangle of the mesh flips under ``moved`` (plane positions of its vertices)."""
    triangles, rest_areas = overlay.triangles_of(mesh, item.bind_id, item.rest.xy)
    return bool(distortion.flipped(rest_areas, distortion.signed_areas(moved, triangles)).any())


def _mesh_image(item, key: tuple, to_local: np.ndarray, to_local_bytes: bytes, deformer, build: bool):
    """A matrix deformer composed with the plane -> mesh map (``core.mesh_image``) for settings ``key``
    and the plane's pose ``to_local``: the kept one, else (``build``) a new one; None for the deformers
    that are not one uncompressed matrix product."""
    matrix_deformer = deformer.deformer if isinstance(deformer, core.LiveDeformer) else deformer
    if not mesh_image.supports(matrix_deformer):  # (also a real matrix: the MLS Affine baseline)
        return None
    key = (key, to_local_bytes)
    cached = item.mesh_image
    if cached and cached[0] == key and cached[1] is matrix_deformer:
        return cached[2]
    if not build:
        return None
    linear, fixed = _plane_to_mesh(item.rest, to_local)
    rest_inputs = matrix_deformer.input_vector(matrix_deformer.rest_targets)  # drags stay near the rest
    image = mesh_image.MeshImage(matrix_deformer, linear, fixed, rest_inputs)
    item.mesh_image = (key, matrix_deformer, image)
    return image


def _redraw() -> None:
    import bpy

    try:
        for window in bpy.context.window_manager.windows:
            for area in window.screen.areas:
                if area.type in {"PROPERTIES", "VIEW_3D"}:
                    area.tag_redraw()
    except (AttributeError, ReferenceError, RuntimeError):
        pass  # no UI (background) or a restricted context


# --- which objects to update ------------------------------------------------

def is_touched(obj, changed: set[int]) -> bool:
    """True when a datablock in ``changed`` (session ids) can move ``obj``'s vertices."""
    if obj.session_uid in changed or obj.data.session_uid in changed:
        return True
    settings = obj.complex_deform
    return not changed.isdisjoint(frame_inputs.driver_ids(settings.cage, settings.controls))


def _inputs_moved(obj, others: set[int], moved: set[int]) -> str | None:
    """What of ``obj``'s inputs alone an update changed: ``EMPTIES_MOVED`` when none of ``others`` (what the
    depsgraph changed besides empties' transforms, collections and actions) is ``obj``, its mesh or its
    cage (what else changed, a camera or another plane, cannot move it); ``CAGE_MOVED`` when the cage's curve
    changed too but the cage object did not move (``moved``: objects whose transform changed); else None.
    A replay checks the empties or the curve themselves."""
    if not others:
        return EMPTIES_MOVED
    if obj.session_uid in others or obj.data.session_uid in others:
        return None
    cage = obj.complex_deform.cage
    if cage is None or (cage.session_uid not in others and cage.data.session_uid not in others):
        return EMPTIES_MOVED
    return None if cage.session_uid in moved else CAGE_MOVED


def update_scene(depsgraph, changed: set[int] | None = None, others: set[int] | None = None,
                 moved: frozenset[int] = frozenset(), plan: bool | None = None) -> int:
    """Update bound objects of the depsgraph's scene (only those touched by ``changed``); count written.
    ``others``: what the depsgraph changed besides empties' transforms, collections and actions, and
    ``moved``: the objects whose transform it changed (``others`` None: unknown, every plane updates in
    full); ``plan``: leave plans for replays (default: on an edit, where ``changed`` is given)."""
    import bpy

    written = 0
    with frame_inputs.shared_reads(depsgraph):  # planes sharing a cage or Controls read them once
        bound = _bound_objects(bpy.data.objects)
        in_scene = _scene_membership(depsgraph.scene.objects, len(bound))
        for obj in bound:
            if not in_scene(obj.name):
                continue
            if changed is not None and not is_touched(obj, changed):
                continue
            moved_by = None if others is None else _inputs_moved(obj, others, moved)
            if update(obj, depsgraph, changed is not None if plan is None else plan, moved_by):
                frame_inputs.note_written(obj)
                written += 1
    return written


def _scene_membership(scene_objects, count: int):
    """Whether a name is one of the scene's objects, for ``count`` lookups: a search of the scene's
    objects each, or, for more than a few (a layered character), one set of all their names."""
    if count <= 3:
        return lambda name: scene_objects.get(name) is not None
    return set(scene_objects.keys()).__contains__


def _bound_objects(objects) -> list:
    """The bound meshes, by the registry; rescanned when a name in it is gone (renamed, deleted, unbound)."""
    def lookup():
        found = [objects.get(name) for name in sorted(runtime.bound_names(objects))]
        return [o for o in found if o is not None and o.type == "MESH" and rest.is_bound(o.complex_deform)], found

    bound, found = lookup()
    if len(bound) < len(found):
        runtime.invalidate_registry()
        bound, _ = lookup()
    return bound
