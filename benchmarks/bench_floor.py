"""The floor under any handler that writes meshes: Blender's own cost, against Mesh Deform, interleaved.

    .venv/bin/python benchmarks/bench_floor.py [--frames 60] [--planes 1,10,20]

The scene is ``bench_frames``' artist row (4096-vertex planes, 6 control
empties, Mesh Deform bound at precision 5 to the 24-point cage's prism).
Our extension is not loaded: a stand-in ``depsgraph_update_post`` handler,
armed when the empties move, writes precomputed positions into every plane
the way ``scene_io.write_positions`` does (the ``position`` attribute, then
``update_tag``), with no reads and no mathematics.  Its frame is what
Blender spends on moving the empties, calling a handler and re-evaluating
the written meshes; whatever our handler does comes on top.  Ratio = Mesh
Deform's median / the floor's (issue 13 asks for ours to be at least 2).
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_frames as frames_bench  # noqa: E402  (sets up bpy's private user folder first)

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from bpy.app.handlers import persistent  # noqa: E402

VERTICES = 4096


def _scene(planes: int):
    """Planes and empties, and the Mesh Deform twin; returns (planes, empties, prism)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    _collection, empties = frames_bench.make_controls(6)
    ours = [frames_bench.make_plane(VERTICES, f"Plane{index:02d}") for index in range(planes)]
    cage = frames_bench.make_cage(frames_bench.cage_outline(24), "POLY")
    return ours, empties, frames_bench.mesh_deform_twin(VERTICES, cage)


def measure(planes: int, frames: int) -> tuple[float, float]:
    """Median ms of a floor frame and of a Mesh Deform frame, interleaved."""
    ours, empties, prism = _scene(planes)
    rest = np.empty(VERTICES * 3, np.float32)
    ours[0].data.attributes["position"].data.foreach_get("vector", rest)
    poses = (rest, rest + np.float32(1e-3))
    state = {"armed": False, "pose": 0}

    @persistent
    def write_all(_scene, _depsgraph):
        if not state["armed"]:
            return  # the re-evaluation our own write triggers
        state["armed"], state["pose"] = False, 1 - state["pose"]
        for plane in ours:
            plane.data.attributes["position"].data.foreach_set("vector", poses[state["pose"]])
            plane.data.update_tag()

    bpy.app.handlers.depsgraph_update_post.append(write_all)
    prism_vertices = prism.data.vertices
    co = np.empty(len(prism_vertices) * 3)
    floor, mesh_deform = [], []
    try:
        for step in range(frames + 2):  # two warm-up frames
            dx = 0.01 if step % 2 else -0.01
            for empty in empties:
                empty.location.x += dx
            state["armed"] = True
            floor.append(frames_bench.timed_update())
            prism_vertices.foreach_get("co", co)
            co[0::3] += dx
            prism_vertices.foreach_set("co", co)
            prism.data.update_tag()
            mesh_deform.append(frames_bench.timed_update())
    finally:
        bpy.app.handlers.depsgraph_update_post.remove(write_all)
    return 1e3 * statistics.median(floor[2:]), 1e3 * statistics.median(mesh_deform[2:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--planes", default="1,10,20", help="comma-separated plane counts")
    args = parser.parse_args()
    print(f"Blender {bpy.app.version_string}; medians of {args.frames} interleaved frames; "
          f"{VERTICES} vertices per plane, 6 empties moving")
    print(f"{'planes':>6} {'floor ms':>9} {'Mesh Deform ms':>15} {'ratio':>6}")
    for planes in (int(p) for p in args.planes.split(",")):
        floor, mesh_deform = measure(planes, args.frames)
        print(f"{planes:>6} {floor:>9.3f} {mesh_deform:>15.3f} {mesh_deform / floor:>6.2f}", flush=True)


if __name__ == "__main__":
    main()
    frames_bench.blender_env.leave()  # the exit status is ours on Blender 4.2/4.3 too
