"""Frame cost against Blender's Mesh Deform, interleaved in one process, over sizes an artist meets.

    .venv/bin/python benchmarks/bench_frames.py [--frames 40] [--only artist,paper,planes,sizes] [--vertices 4096]

Each row builds one scene holding both contenders: our plane(s) bound to a
cage curve or to control empties, and a twin plane with a Mesh Deform
modifier bound (precision 5) to the cage's evaluated outline extruded into a
prism.  Frames alternate: move our inputs and let the depsgraph evaluate
(our handler reads, deforms and writes inside it), then move the prism's
points and evaluate.  "playback": every cage point or empty moves;
"edit": one of them moves (an artist dragging).  Medians of ``--frames``
frames per contender; ratio = Mesh Deform's median / ours (above 1: we are
faster).  "handler CPU": the main thread's CPU time inside the depsgraph
handlers during our playback frames (our Python alone, immune to the
scheduling delays a loaded machine adds to the wall-clock medians).
"anim": an animation played (``frame_set``), our inputs keyframed and
the prism's points moved by a keyframed shape key, the Mesh Deform twin
and its prism in a scene of their own so that each scene's frame
evaluates one contender (its handler CPU: our frame-change handler).  Groups
of rows:

- artist: what Add Cage gives (4096 vertices, 24-point cage, 6 controls), every method;
- paper:  12321 vertices, 272-point cage, 26 controls, every method;
- planes: 1, 10 and 20 planes of 4096 vertices sharing one cage and one Controls collection;
- sizes:  1k to 250k vertices, 24/72/272-point Poly and Bézier cages (Cauchy-Green, P2P).
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tools import blender_env  # noqa: E402

blender_env.use_private_user_folder(force=True)  # before the first import of bpy

import bpy  # noqa: E402
import numpy as np  # noqa: E402

PLANE_SIZE = 2.6
GRID_SIDE = {1024: 31, 4096: 63, 12321: 110, 50176: 223, 250000: 499}  # vertices: x_subdivisions


@dataclass
class Case:
    group: str
    method: str
    vertices: int
    cage_points: int
    cage_type: str = "POLY"  # or "BEZIER"
    controls: int = 6
    planes: int = 1


def cage_outline(n: int, radius: float = 2.4) -> np.ndarray:
    t = 2 * np.pi * np.arange(n) / n
    r = radius * (1 + 0.08 * np.sin(5 * t))  # wobbly, around the plane
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


def make_plane(vertices: int, name: str, x: float = 0.0):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=GRID_SIDE[vertices], y_subdivisions=GRID_SIDE[vertices],
                                    size=PLANE_SIZE, location=(x, 0, 0))
    obj = bpy.context.object
    obj.name = name
    assert len(obj.data.vertices) == vertices, len(obj.data.vertices)
    return obj


def make_cage(points: np.ndarray, kind: str):
    curve = bpy.data.curves.new("Cage", "CURVE")
    spline = curve.splines.new(kind)
    n = len(points)
    if kind == "POLY":
        spline.points.add(n - 1)
        spline.points.foreach_set("co", np.column_stack([points, np.zeros(n), np.ones(n)]).ravel())
    else:
        spline.bezier_points.add(n - 1)
        co = np.column_stack([points, np.zeros(n)])
        tangent = np.roll(co, -1, axis=0) - np.roll(co, 1, axis=0)
        spline.bezier_points.foreach_set("co", co.ravel())
        spline.bezier_points.foreach_set("handle_left", (co - tangent / 6).ravel())
        spline.bezier_points.foreach_set("handle_right", (co + tangent / 6).ravel())
    spline.use_cyclic_u = True
    obj = bpy.data.objects.new("Cage", curve)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def evaluated_outline(cage) -> np.ndarray:
    mesh = cage.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
    co = np.array([v.co[:2] for v in mesh.vertices])
    cage.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh_clear()
    return co


def make_prism(points: np.ndarray, x: float, half_height: float = 0.5):
    n = len(points)
    verts = [(px + x, py, -half_height) for px, py in points] + [(px + x, py, half_height) for px, py in points]
    sides = [(i, (i + 1) % n, n + (i + 1) % n, n + i) for i in range(n)]
    mesh = bpy.data.meshes.new("Prism")
    mesh.from_pydata(verts, [], sides + [tuple(reversed(range(n))), tuple(range(n, 2 * n))])
    obj = bpy.data.objects.new("Prism", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def make_controls(count: int):
    collection = bpy.data.collections.new("Controls")
    bpy.context.scene.collection.children.link(collection)
    rng = np.random.default_rng(1)
    empties = []
    for index in range(count):
        angle, radius = 2 * np.pi * index / count, 0.6 + 0.5 * rng.random()
        empty = bpy.data.objects.new(f"E{index:02d}", None)
        empty.location = (radius * np.cos(angle), radius * np.sin(angle), 0)
        collection.objects.link(empty)
        empties.append(empty)
    return collection, empties


def mesh_deform_twin(vertices: int, cage, x: float = 10.0):
    """A plane at ``x`` (far from our cage: not inside it) with a Mesh Deform modifier bound at precision 5
    to the cage's evaluated outline extruded into a prism; returns the prism (what its frames move)."""
    twin = make_plane(vertices, "MeshDeformPlane", x)
    prism = make_prism(evaluated_outline(cage), x)
    modifier = twin.modifiers.new("MeshDeform", "MESH_DEFORM")
    modifier.object, modifier.precision = prism, 5
    bpy.context.view_layer.objects.active = twin
    bpy.ops.object.meshdeform_bind(modifier=modifier.name)
    bpy.context.view_layer.update()
    assert modifier.is_bound
    return prism


def is_control_method(method: str) -> bool:
    return method.startswith(("P2P", "MLS"))


def build(case: Case):
    """Our planes and the Mesh Deform twin in one empty scene; returns the two movers."""
    bpy.ops.wm.read_homefile(use_empty=True)
    cage = make_cage(cage_outline(case.cage_points), case.cage_type)
    collection, empties = make_controls(case.controls)
    for index in range(case.planes):
        plane = make_plane(case.vertices, f"Plane{index:02d}")
        bpy.context.view_layer.objects.active = plane
        settings = plane.complex_deform
        settings.cage, settings.controls, settings.method = cage, collection, case.method
        assert bpy.ops.complex_deform.bind() == {"FINISHED"}, settings.last_error
    prism = mesh_deform_twin(case.vertices, cage)

    if is_control_method(case.method):
        ours_points = [e.location for e in empties]

        def ours_tag():
            pass
    else:
        spline = cage.data.splines[0]
        ours_points = [p.co for p in (spline.points if case.cage_type == "POLY" else spline.bezier_points)]

        def ours_tag():
            cage.data.update_tag()

    prism_vertices = prism.data.vertices

    def move_ours(step: int, all_of_them: bool):
        dx = 0.01 if step % 2 else -0.01
        for point in (ours_points if all_of_them else ours_points[step % len(ours_points):][:1]):
            point.x += dx
        ours_tag()

    def move_prism(step: int, all_of_them: bool):
        dx = 0.01 if step % 2 else -0.01
        if all_of_them:
            co = np.empty(len(prism_vertices) * 3)
            prism_vertices.foreach_get("co", co)
            co[0::3] += dx
            prism_vertices.foreach_set("co", co)
        else:
            prism_vertices[step % len(prism_vertices)].co.x += dx
        prism.data.update_tag()

    return move_ours, move_prism


class HandlerClock:
    """CPU time of the main thread between a probe before and one after the other depsgraph handlers."""

    def __init__(self):
        self.spent = 0.0
        self._started = 0.0

    def __enter__(self):
        handlers = bpy.app.handlers.depsgraph_update_post
        handlers.insert(0, self._start)
        handlers.append(self._stop)
        return self

    def __exit__(self, *_exc):
        handlers = bpy.app.handlers.depsgraph_update_post
        handlers.remove(self._start)
        handlers.remove(self._stop)

    def _start(self, *_args):
        self._started = time.thread_time()

    def _stop(self, *_args):
        self.spent += time.thread_time() - self._started

    def take(self) -> float:
        spent, self.spent = self.spent, 0.0
        return spent


def timed_update() -> float:
    started = time.perf_counter()
    bpy.context.view_layer.update()
    return time.perf_counter() - started


def keyframe(case: Case) -> None:
    """Animation for ``animated``: our inputs keyframed (every empty's location, or every cage point)
    and the prism's points through a shape key whose value is keyframed, from frame 1 to 41."""
    if is_control_method(case.method):
        for index, empty in enumerate(bpy.data.collections["Controls"].objects):
            empty.keyframe_insert("location", frame=1)
            empty.location.x += 0.02 * (1 + index % 3)
            empty.keyframe_insert("location", frame=41)
    else:
        spline = bpy.data.objects["Cage"].data.splines[0]
        for point in spline.points if case.cage_type == "POLY" else spline.bezier_points:
            point.keyframe_insert("co", frame=1)
            point.co.x += 0.02
            point.keyframe_insert("co", frame=41)
    prism = bpy.data.objects["Prism"]
    prism.shape_key_add(name="Basis")
    moved = prism.shape_key_add(name="Moved")
    for block_point in moved.data:
        block_point.co.x += 0.02
    moved.value = 0.0
    moved.keyframe_insert("value", frame=1)
    moved.value = 1.0
    moved.keyframe_insert("value", frame=41)


def animated(case: Case, frames: int) -> tuple[float, float, float]:
    """Median ms of ``frame_set`` for ours and for Mesh Deform (its twin and prism moved to a scene of
    their own, so each scene's frame evaluates one contender), interleaved, and our handlers' CPU ms."""
    ours = bpy.context.scene
    theirs = bpy.data.scenes.new("Mesh Deform")
    for name in ("MeshDeformPlane", "Prism"):
        obj = bpy.data.objects[name]
        theirs.collection.objects.link(obj)
        ours.collection.objects.unlink(obj)
    keyframe(case)
    cpu, times = [], {"ours": [], "theirs": []}

    def start(*_args):
        start.at = time.thread_time()

    def stop(scene, *_args):
        if scene == ours:
            cpu.append(time.thread_time() - start.at)

    handlers = bpy.app.handlers.frame_change_post
    handlers.insert(0, start)
    handlers.append(stop)
    try:
        for step in range(frames + 2):  # two warm-up frames
            frame = 1 + step % 40
            for label, scene in (("ours", ours), ("theirs", theirs)):
                started = time.perf_counter()
                scene.frame_set(frame)
                times[label].append(time.perf_counter() - started)
    finally:
        handlers.remove(start)
        handlers.remove(stop)
    return (1e3 * statistics.median(times["ours"][2:]), 1e3 * statistics.median(times["theirs"][2:]),
            1e3 * statistics.median(cpu[2:]))


def measure(case: Case, frames: int) -> dict:
    move_ours, move_prism = build(case)
    result = {}
    with HandlerClock() as clock:
        for kind, all_of_them in (("playback", True), ("edit", False)):
            ours, theirs, cpu = [], [], []
            for step in range(frames + 2):  # two warm-up frames
                move_ours(step, all_of_them)
                clock.take()
                t_ours = timed_update()
                t_cpu = clock.take()
                move_prism(step, all_of_them)
                t_theirs = timed_update()
                if step >= 2:
                    ours.append(t_ours)
                    theirs.append(t_theirs)
                    cpu.append(t_cpu)
            result[kind] = (1e3 * statistics.median(ours), 1e3 * statistics.median(theirs),
                            1e3 * statistics.median(cpu))
    result["animation"] = animated(case, frames)
    errors = [o.complex_deform.last_error for o in bpy.data.objects if o.type == "MESH"
              and o.complex_deform.is_bound and o.complex_deform.last_error]
    assert not errors, errors
    return result


def methods() -> list[str]:
    """Every Method the installed extension offers (its list is built by a function: read that)."""
    properties = importlib.import_module(f"{blender_env.EXTENSION_MODULE}.blender.properties")
    return [item[0] for item in properties.method_items()]


def cases(groups: set[str], vertices_only: set[int] | None = None) -> list[Case]:
    rows = []
    if "artist" in groups:
        rows += [Case("artist", m, 4096, 24, controls=6) for m in methods()]
    if "paper" in groups:
        rows += [Case("paper", m, 12321, 272, controls=26) for m in methods() if m != "HARMONIC"]
    if "planes" in groups:
        rows += [Case("planes", m, 4096, 24, controls=6, planes=p) for m in ("P2P", "CAUCHY_GREEN")
                 for p in (1, 10, 20)]
    if "sizes" in groups:
        for vertices in (v for v in GRID_SIDE if vertices_only is None or v in vertices_only):
            for points in (24, 72, 272):
                for kind in ("POLY", "BEZIER"):
                    if vertices == 250000 and (points != 24 or kind != "POLY"):
                        continue  # Mesh Deform's bind alone takes minutes there
                    rows += [Case("sizes", m, vertices, points, kind, controls=6) for m in ("CAUCHY_GREEN", "P2P")]
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--only", default="artist,paper,planes,sizes", help="comma-separated groups")
    parser.add_argument("--vertices", default="", help="comma-separated vertex counts: limit the sizes group to them")
    args = parser.parse_args()
    blender_env.install_extension()
    print(f"Blender {bpy.app.version_string}; medians of {args.frames} interleaved frames; "
          "ratio = Mesh Deform / ours")
    print(f"{'group':<7}{'method':<15}{'verts':>7}{'cage':>11}{'ctl':>4}{'planes':>7}"
          f"{'play ms':>9}{'MD ms':>8}{'ratio':>7}{'edit ms':>9}{'MD ms':>8}{'ratio':>7}{'handler CPU':>12}"
          f"{'anim ms':>9}{'MD ms':>8}{'ratio':>7}{'handler CPU':>12}")
    vertices_only = {int(v) for v in args.vertices.split(",")} if args.vertices else None
    for case in cases(set(args.only.split(",")), vertices_only):
        (play, md_play, cpu), (edit, md_edit, _), (anim, md_anim, anim_cpu) = measure(case, args.frames).values()
        cage = f"{case.cage_points} {case.cage_type.lower()}"
        print(f"{case.group:<7}{case.method:<15}{case.vertices:>7}{cage:>11}{case.controls:>4}{case.planes:>7}"
              f"{play:>9.3f}{md_play:>8.3f}{md_play / play:>7.2f}{edit:>9.3f}{md_edit:>8.3f}{md_edit / edit:>7.2f}"
              f"{cpu:>12.3f}{anim:>9.3f}{md_anim:>8.3f}{md_anim / anim:>7.2f}{anim_cpu:>12.3f}",
              flush=True)


if __name__ == "__main__":
    main()
    blender_env.leave()  # the exit status is ours on Blender 4.2/4.3 too
