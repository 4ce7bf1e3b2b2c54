"""P2P Rigid's frame inside bpy, beside P2P and Blender's Mesh Deform in one run.

    python benchmarks/bench_rigid_blender.py [--frames 60]

Issue 10's sizes: 12100 vertices, a 272-point cage and 26 control empties
(the paper's), and 3969 vertices, 24 points and 6 empties (Add Cage's
default).  A frame is end to end: the empties move (a smooth playback, each
circling ``--amplitude`` of the outline's radius, 8 % by default), then the depsgraph evaluates -- our
handler reads the empties, solves, deforms and writes inside it.  P2P Rigid
is warm-started from the previous frame, as in playback.  Mesh Deform's
frame moves every vertex of its cage (an extruded copy of the outline,
precision 5) by the same small amount.  Medians; ratios against P2P's frame.

On a shared machine run it with ``OPENBLAS_NUM_THREADS=1``: NumPy's threaded
BLAS waits for busy cores and makes every method's frame 10-20x slower.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.bench_blender import (bench_mesh_deform, blender_env, cage_outline,  # noqa: E402
                                      make_curve_cage, make_plane, median_ms, timed_bind)

import bpy  # noqa: E402
import numpy as np  # noqa: E402

RADIUS = 2.4  # cage_outline's
SIZES = ((110, 272, 26, 5.0), (62, 24, 6, 1.5))  # grid subdivisions, cage points, controls, target ms


def make_controls(count):
    """Empties on a sunflower spiral inside the outline (bench_core.controls_inside, scaled)."""
    collection = bpy.data.collections.new("Controls")
    bpy.context.scene.collection.children.link(collection)
    k = np.arange(count)
    spots = 0.6 * RADIUS * np.sqrt((k + 0.5) / count) * np.exp(2.39996j * k)
    empties = []
    for index, spot in enumerate(spots):
        empty = bpy.data.objects.new(f"E{index:02d}", None)
        empty.location = (spot.real, spot.imag, 0)
        collection.objects.link(empty)
        empties.append(empty)
    return collection, spots, empties


def dense_check(engine):
    """Turn the fold certificate off: every frame checks every vertex with the products by C'
    (the frame before the certificate), a baseline in the same run."""
    engine._certified = lambda start, end: np.zeros(np.count_nonzero(engine._checked), bool)


def bench_method(ext, method, subdivisions, n_cage, n_controls, frames, amplitude, dense=False):
    bpy.ops.wm.read_homefile(use_empty=True)
    plane = make_plane(subdivisions)
    cage = make_curve_cage(cage_outline(n_cage))
    collection, spots, empties = make_controls(n_controls)
    bind_s = timed_bind(plane, cage, collection, method)
    settings = plane.complex_deform
    phase = np.random.default_rng(0).uniform(0, 2 * np.pi, n_controls)
    times, iterations, converged, folded = [], [], [], 0
    item = ext.blender.runtime.entry(plane.name, plane.complex_deform["cd_bind_id"])
    for frame in range(1, frames + 1):
        targets = spots + amplitude * RADIUS * (np.exp(1j * (phase + 0.05 * frame)) - np.exp(1j * phase))
        for empty, target in zip(empties, targets):
            empty.location = (target.real, target.imag, 0)
        started = time.perf_counter()
        bpy.context.view_layer.update()
        times.append(time.perf_counter() - started)
        deformer = next(reversed(item.deformers.values()))
        if dense and frame == 1:
            dense_check(deformer.engine)
        status = getattr(deformer, "status", None)
        if status is not None:
            iterations.append(status.iterations)
            converged.append(status.converged)
            folded += status.folded  # a frame backed off towards the last fold-free one
        elif settings.last_error:
            raise RuntimeError(settings.last_error)
    return len(plane.data.vertices), bind_s, median_ms(times), iterations, converged, folded


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--amplitude", type=float, default=0.08,
                        help="each empty circles this fraction of the outline's radius (0.08: as bench_p2p_rigid)")
    args = parser.parse_args()
    ext = blender_env.install_extension()
    print(f"{'size':<24}{'method':<17}{'bind s':>8}{'frame ms':>10}{'/ P2P':>8}{'target':>9}  iterations")
    for subdivisions, n_cage, n_controls, target_ms in SIZES:
        rows = {}
        for method in ("P2P", "P2P_RIGID"):
            rows[method] = bench_method(ext, method, subdivisions, n_cage, n_controls, args.frames, args.amplitude)
        rows["P2P_RIGID dense"] = bench_method(ext, "P2P_RIGID", subdivisions, n_cage, n_controls, args.frames,
                                               args.amplitude, dense=True)
        m, md_bind, md_ms = bench_mesh_deform(subdivisions, args.frames, n_cage, every_point=True)
        label = f"{m} x {n_cage}, p={n_controls}"
        p2p_ms = rows["P2P"][2]
        for method, (_m, bind_s, frame_ms, iterations, converged, folded) in rows.items():
            note = ""
            if iterations:
                note = (f"median {statistics.median(iterations):.0f}, max {max(iterations)}; "
                        f"converged {sum(converged)}/{len(converged)}; backed off from a fold {folded}")
            target = f"{target_ms:.1f} ms" if method.startswith("P2P_RIGID") else ""
            print(f"{label:<24}{method:<17}{bind_s:>8.3f}{frame_ms:>10.3f}{frame_ms / p2p_ms:>8.1f}{target:>9}  {note}")
        print(f"{label:<24}{'Mesh Deform':<17}{md_bind:>8.3f}{md_ms:>10.3f}{md_ms / p2p_ms:>8.1f}")
    print(f"\nframe = move every empty (or Mesh Deform's cage) + depsgraph evaluation; medians over {args.frames} "
          "frames of one playback; 'P2P_RIGID dense': the fold check at every vertex each frame (before the certificate)")


if __name__ == "__main__":
    main()
    blender_env.leave()  # the exit status is ours on Blender 4.2/4.3 too
