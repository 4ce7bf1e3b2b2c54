"""Random cages in Blender (the core fuzz suite's generator): of any size from 1e-3 to 1e4, far from
the origin, clockwise or not, with near-collinear runs.  A plane of random inside points is bound,
its empties (or the cage's points) are dragged, and every frame must equal the source-tree core
on inputs read from the scene with mathutils (``blender_scene.Reference``): the replays, the mesh
image and the full updates on inputs nobody drew."""

import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

import blender_scene as bs

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "core"))
import fuzz_cases  # noqa: E402  (the core suite's certified random cages)

SEEDS = range(8)
METHODS = ("P2P", "P2P_RIGID", "MLS_RIGID", "MLS_SIMILARITY", "MLS_AFFINE", "CAUCHY_GREEN", "SZEGO", "MEAN_VALUE", "HARMONIC")
# Of the cage's size: float32 storage, and Blender's float32 coordinates far from the origin.
TOLERANCE = 2e-4


def _inside(rng, cage: np.ndarray, count: int, clearance: float) -> np.ndarray:
    """Up to ``count`` random points inside ``cage`` at least ``clearance`` (of its size) from its edges."""
    size = np.hypot(np.ptp(cage.real), np.ptp(cage.imag))
    lo, hi = [cage.real.min(), cage.imag.min()], [cage.real.max(), cage.imag.max()]
    xy = rng.uniform(lo, hi, (40 * count, 2))
    z = xy[:, 0] + 1j * xy[:, 1]
    ccw = cage if fuzz_cases._area(cage) > 0 else cage[::-1]
    z = z[fuzz_cases._crossings(ccw, z) != 0]
    return z[fuzz_cases._distance(ccw, z) > clearance * size][:count]


def _random_scene(seed: int):
    """A random cage (not thin: its float32 round-off is a core question), a plane of inside points
    and up to six empties; None when the cage has too little room inside for them."""
    rng = np.random.default_rng(1000 + seed)
    while True:
        kind, cage, details = fuzz_cases.random_cage(rng, max_vertices=40)
        if "thin" not in details:
            break
    points = _inside(rng, cage, 150, 2e-3)
    controls = _inside(rng, cage, 6, 0.05)
    if points.size < 20 or controls.size < 3:
        return None
    size = np.hypot(np.ptp(cage.real), np.ptp(cage.imag))
    curve = bs.poly_cage(list(zip(cage.real, cage.imag)))
    from scipy.spatial import Delaunay

    triangles = Delaunay(np.c_[points.real, points.imag]).simplices
    # Only the triangles inside the cage (Delaunay's also span its concavities): a fold-free map may flip those.
    ccw = cage if fuzz_cases._area(cage) > 0 else cage[::-1]
    corners = points[triangles]
    probes = np.concatenate([corners.mean(1, keepdims=True), (corners + np.roll(corners, 1, 1)) / 2], 1)
    triangles = triangles[(fuzz_cases._crossings(ccw, probes.ravel()) != 0).reshape(-1, 4).all(1)]
    mesh = bpy.data.meshes.new("Plane")
    mesh.from_pydata([(z.real, z.imag, 0.0) for z in points], [], [tuple(map(int, t)) for t in triangles])
    plane = bpy.data.objects.new("Plane", mesh)
    bpy.context.scene.collection.objects.link(plane)
    collection, empties = bs.empties([(z.real, z.imag, 0.0) for z in controls])
    return f"seed {seed}: {kind} {details}, {cage.size} points, size {size:.3g}", plane, curve, collection, empties, size, rng


@pytest.mark.parametrize("seed", SEEDS)
def test_random_cages_deform_as_the_core(scene, seed):
    made = _random_scene(seed)
    if made is None:
        pytest.skip("this cage has no room inside for a plane and its empties")
    label, plane, curve, collection, empties, size, rng = made
    cage_points = curve.data.splines[0].points
    for method in METHODS:
        by_empties = method.startswith(("P2P", "MLS"))
        reference = bs.Reference(plane, curve, method.lower(), cage=curve, controls=empties if by_empties else ())
        assert bs.bind(plane, cage=curve, controls=collection, method=method) == {"FINISHED"}, \
            (label, method, plane.complex_deform.last_error)
        core_deformer = reference.deformer()  # P2P Rigid keeps state: driven through the same frames
        movers = [e.location for e in empties] if by_empties else [p.co for p in cage_points]
        rest = [m.copy() for m in movers]
        shown = bs.positions(plane)
        for step in range(4):  # one input dragged (a replay), then all of them (a frame of playback)
            moved = movers[step % len(movers):][:1] if step < 2 else movers
            for co in moved:
                co.x += rng.normal() * 0.02 * size
                co.y += rng.normal() * 0.02 * size
            curve.data.update_tag()
            bpy.context.view_layer.update()
            if not by_empties:
                expected = reference.expected(bs.cage_points_world(curve))
            else:
                expected = reference.expected([e.matrix_world.translation for e in empties], deformer=core_deformer)
            settings = plane.complex_deform
            assert settings.last_error == "", (label, method, settings.last_error)
            if "between mesh vertices" in settings.notice:  # (P2P Rigid on a coarse mesh) the last shape kept
                expected = shown
            shown = bs.positions(plane)
            error = np.abs(shown - expected).max() / size
            assert error < TOLERANCE, (label, method, step, error)
        for co, original in zip(movers, rest):
            co[:] = original
        assert bpy.ops.complex_deform.unbind() == {"FINISHED"}
