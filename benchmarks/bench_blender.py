"""Frame-update benchmark inside bpy: the installed extension vs Blender's Mesh Deform.

    .venv/bin/python benchmarks/bench_blender.py [--repeats 30]

A plane of 111 x 111 = 12321 vertices, a cage of 272 points and 26 control
empties (the paper's sizes).  A frame is end to end: move the inputs, let
the depsgraph evaluate (our handler reads the targets, deforms and writes
inside it) -- the same measure as Mesh Deform's, whose cage is an extruded
copy of the 272-gon bound at precision 5.  Two kinds of frame: "edit", one
cage point or empty moves (an artist dragging; the live deformer then adds
one column), and "playback", every cage point or empty moves (a full matrix
product).  Then P2P on 250000 vertices.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tools import blender_env  # noqa: E402

blender_env.use_private_user_folder(force=True)  # before the first import of bpy

import bpy  # noqa: E402
import numpy as np  # noqa: E402

N_CAGE, N_CONTROLS = 272, 26


def cage_outline(n=N_CAGE, radius=2.4):
    t = 2 * np.pi * np.arange(n) / n
    r = radius * (1 + 0.08 * np.sin(5 * t))  # a wobbly, non-convex-ish outline
    return np.column_stack([r * np.cos(t), r * np.sin(t)])


def make_plane(subdivisions):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=subdivisions, y_subdivisions=subdivisions, size=2.6)
    return bpy.context.object


def make_curve_cage(points):
    curve = bpy.data.curves.new("Cage", "CURVE")
    spline = curve.splines.new("POLY")
    spline.points.add(len(points) - 1)
    spline.points.foreach_set("co", np.column_stack([points, np.zeros(len(points)), np.ones(len(points))]).ravel())
    spline.use_cyclic_u = True
    obj = bpy.data.objects.new("Cage", curve)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def make_prism_cage(points, half_height=0.5):
    """The 272-gon extruded along the normal: a closed mesh for Mesh Deform."""
    n = len(points)
    verts = [(x, y, -half_height) for x, y in points] + [(x, y, half_height) for x, y in points]
    sides = [(i, (i + 1) % n, n + (i + 1) % n, n + i) for i in range(n)]
    faces = sides + [tuple(reversed(range(n))), tuple(range(n, 2 * n))]
    mesh = bpy.data.meshes.new("Prism")
    mesh.from_pydata(verts, [], faces)
    obj = bpy.data.objects.new("Prism", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def make_controls():
    collection = bpy.data.collections.new("Controls")
    bpy.context.scene.collection.children.link(collection)
    rng = np.random.default_rng(1)
    angles = 2 * np.pi * np.arange(N_CONTROLS) / N_CONTROLS
    empties = []
    for index, angle in enumerate(angles):
        radius = 0.6 + 0.5 * rng.random()
        empty = bpy.data.objects.new(f"E{index:02d}", None)
        empty.location = (radius * np.cos(angle), radius * np.sin(angle), 0)
        collection.objects.link(empty)
        empties.append(empty)
    return collection, empties


def activate(obj):
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)


def median_ms(samples):
    return 1000 * statistics.median(samples)


def time_frames(move, repeats):
    """Median ms of ``move(step)`` followed by a depsgraph evaluation (our handler runs inside)."""
    frames = []
    for step in range(repeats):
        move(step)
        started = time.perf_counter()
        bpy.context.view_layer.update()
        frames.append(time.perf_counter() - started)
    return median_ms(frames)


def timed_bind(plane, cage, collection, method) -> float:
    """Bind ``plane`` to ``cage`` and ``collection`` with ``method`` through the operator; seconds."""
    activate(plane)
    settings = plane.complex_deform
    settings.cage, settings.controls, settings.method = cage, collection, method
    started = time.perf_counter()
    bpy.ops.complex_deform.bind()
    seconds = time.perf_counter() - started
    assert settings.is_bound, settings.last_error
    return seconds


def bench_extension(method, subdivisions, repeats):
    bpy.ops.wm.read_homefile(use_empty=True)
    plane = make_plane(subdivisions)
    cage = make_curve_cage(cage_outline())
    collection, empties = make_controls()
    bind_s = timed_bind(plane, cage, collection, method)

    points = empties if method == "P2P" else cage.data.splines[0].points
    offsets = [0.01 * (1 if step % 2 else -1) for step in range(repeats)]

    def edit(step):  # one input moves
        shift(points[step % len(points)], offsets[step])

    def playback(step):  # every input moves
        for point in points:
            shift(point, offsets[step])

    def shift(point, dx):
        if method == "P2P":
            point.location.x += dx
        else:
            point.co.x += dx
            cage.data.update_tag()

    edit_ms, playback_ms = time_frames(edit, repeats), time_frames(playback, repeats)
    assert plane.complex_deform.last_error == "", plane.complex_deform.last_error
    return len(plane.data.vertices), bind_s, edit_ms, playback_ms


def bench_mesh_deform(subdivisions, repeats, n_cage=N_CAGE, every_point=False):
    """Mesh Deform on the same plane and the cage extruded: bind seconds and the median frame (ms).

    A frame moves one prism vertex (an edit) or, with ``every_point``, all of them (playback).
    """
    bpy.ops.wm.read_homefile(use_empty=True)
    plane = make_plane(subdivisions)
    prism = make_prism_cage(cage_outline(n_cage))
    modifier = plane.modifiers.new("MeshDeform", "MESH_DEFORM")
    modifier.object, modifier.precision = prism, 5
    activate(plane)
    started = time.perf_counter()
    bpy.ops.object.meshdeform_bind(modifier=modifier.name)
    bpy.context.view_layer.update()  # the bind happens on the next evaluation
    bind_s = time.perf_counter() - started
    assert modifier.is_bound
    rest = np.array([v.co[:] for v in prism.data.vertices])
    frames = []
    for step in range(repeats):
        if every_point:
            moved = rest.copy()
            moved[:, 0] += 0.01 * np.sin(0.05 * (step + 1))
            prism.data.vertices.foreach_set("co", moved.astype(np.float32).ravel())
        else:
            prism.data.vertices[step % len(rest)].co.x += 0.01 * (1 if step % 2 else -1)
        prism.data.update_tag()
        started = time.perf_counter()
        bpy.context.view_layer.update()
        frames.append(time.perf_counter() - started)
    return len(plane.data.vertices), bind_s, median_ms(frames)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    blender_env.install_extension()
    rows = []
    for method in ("P2P", "CAUCHY_GREEN", "SZEGO"):
        rows.append((method, *bench_extension(method, 110, args.repeats)))
    m, md_bind, md_frame = bench_mesh_deform(110, args.repeats)
    rows.append(("MESH_DEFORM (Blender)", m, md_bind, md_frame, md_frame))
    rows.append(("P2P 250k", *bench_extension("P2P", 499, max(5, args.repeats // 3))))

    print(f"\n{'method':<22}{'verts':>8}{'bind s':>9}{'edit ms':>9}{'playback ms':>13}"
          f"{'MD / edit':>11}{'MD / playback':>15}{'bind / MD bind':>16}")
    for name, m, bind_s, edit_ms, playback_ms in rows:
        print(f"{name:<22}{m:>8}{bind_s:>9.3f}{edit_ms:>9.3f}{playback_ms:>13.3f}"
              f"{md_frame / edit_ms:>11.1f}{md_frame / playback_ms:>15.1f}{bind_s / md_bind:>16.2f}")
    print("\nframe = move the inputs + depsgraph evaluation (handler inside); edit: one cage point or "
          "empty moves, playback: all of them; MD = Mesh Deform's frame; medians over", args.repeats, "repeats")


if __name__ == "__main__":
    main()
    blender_env.leave()  # the exit status is ours on Blender 4.2/4.3 too
