"""Random cages in Blender (the core fuzz suite's generator): of any size from 1e-3 to 1e4, far from
the origin, clockwise or not, with near-collinear runs, as Poly curves and as Bézier curves with
vector handles (the same polygon through the Bézier path).  A plane of random inside points is
bound, its empties (one of them Fixed and turning, for the methods that take rotations) or the
cage's points are dragged, and every frame must equal the source-tree core on inputs read from
the scene with mathutils (``blender_scene.Reference``): the replays, the mesh image and the full
updates on inputs nobody drew."""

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


def _curve(cage: np.ndarray, kind: str):
    if kind == "POLY":
        return bs.poly_cage(list(zip(cage.real, cage.imag)))
    curve = bpy.data.curves.new("Cage", "CURVE")
    curve.dimensions = "2D"
    spline = curve.splines.new("BEZIER")
    spline.bezier_points.add(cage.size - 1)
    for point, z in zip(spline.bezier_points, cage):
        point.co = point.handle_left = point.handle_right = (z.real, z.imag, 0.0)
        point.handle_left_type = point.handle_right_type = "VECTOR"
    spline.use_cyclic_u = True
    obj = bpy.data.objects.new("Cage", curve)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _random_scene(seed: int, kind: str):
    """A random cage (not thin: its float32 round-off is a core question), a plane of inside points
    and up to six empties; None when the cage has too little room inside for them."""
    rng = np.random.default_rng(1000 + seed)
    while True:
        shape, cage, details = fuzz_cases.random_cage(rng, max_vertices=40)
        if "thin" not in details:
            break
    points = _inside(rng, cage, 150, 2e-3)
    controls = _inside(rng, cage, 6, 0.05)
    if points.size < 20 or controls.size < 3:
        return None
    size = np.hypot(np.ptp(cage.real), np.ptp(cage.imag))
    curve = _curve(cage, kind)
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
    return f"seed {seed}: {kind} {shape} {details}, {cage.size} points, size {size:.3g}", plane, curve, collection, empties, size, rng


def _moved_inputs(cage_points, empties, by_empties: bool):
    if by_empties:
        return [e.location for e in empties]
    if hasattr(cage_points[0], "handle_left"):  # a Bézier point moves with its handles
        return [(p.co, p.handle_left, p.handle_right) for p in cage_points]
    return [(p.co,) for p in cage_points]


@pytest.mark.parametrize("kind", ["POLY", "BEZIER"])
@pytest.mark.parametrize("seed", SEEDS)
def test_random_cages_deform_as_the_core(scene, seed, kind):
    made = _random_scene(seed, kind)
    if made is None:
        pytest.skip("this cage has no room inside for a plane and its empties")
    label, plane, curve, collection, empties, size, rng = made
    spline = curve.data.splines[0]
    cage_points = list(spline.points if kind == "POLY" else spline.bezier_points)
    turning = empties[0]
    for method in METHODS:
        by_empties = method.startswith(("P2P", "MLS"))
        fixed = method.startswith("P2P")  # (the methods that take an empty's rotation)
        turning.complex_deform.rotation = "FIXED" if fixed else "AUTO"
        flags = np.arange(len(empties)) == 0
        params = {"derivative_targets": flags} if fixed else {}
        reference = bs.Reference(plane, curve, method.lower(), cage=curve,
                                 controls=empties if by_empties else (), **params)
        assert bs.bind(plane, cage=curve, controls=collection, method=method) == {"FINISHED"}, \
            (label, method, plane.complex_deform.last_error)
        core_deformer = reference.deformer()  # P2P Rigid keeps state: driven through the same frames
        movers = _moved_inputs(cage_points, empties, by_empties)
        rest = [tuple(v.copy() for v in (m if isinstance(m, tuple) else (m,))) for m in movers]
        shown = bs.positions(plane)
        for step in range(4):  # one input dragged (a replay), then all of them (a frame of playback)
            for moved in (movers[step % len(movers):][:1] if step < 2 else movers):
                dx, dy = rng.normal(size=2) * 0.02 * size
                for co in (moved if isinstance(moved, tuple) else (moved,)):
                    co.x += dx
                    co.y += dy
            if fixed:
                turning.rotation_euler.z += rng.normal() * 0.1
            curve.data.update_tag()
            bpy.context.view_layer.update()
            if not by_empties:
                expected = reference.expected(bs.cage_points_world(curve))
            else:
                axis = turning.matrix_world.col[0]  # the frame is the world's: the cage object is not moved
                turns = np.array([complex(axis.x, axis.y)]) if fixed else None
                expected = reference.expected([e.matrix_world.translation for e in empties], turns,
                                              deformer=core_deformer)
            settings = plane.complex_deform
            assert settings.last_error == "", (label, method, settings.last_error)
            if "between mesh vertices" in settings.notice:  # (P2P Rigid on a coarse mesh) the last shape kept
                expected = shown
            shown = bs.positions(plane)
            error = np.abs(shown - expected).max() / size
            assert error < TOLERANCE, (label, method, step, error)
        for moved, original in zip(movers, rest):
            for co, value in zip(moved if isinstance(moved, tuple) else (moved,), original):
                co[:] = value
        turning.rotation_euler.z = 0.0
        assert bpy.ops.complex_deform.unbind() == {"FINISHED"}
