"""core.outline against shapes whose outline is known exactly (discs, ellipses, stars, squares)."""

import numpy as np
import pytest
from scipy.integrate import trapezoid  # np.trapz is gone in NumPy 2, np.trapezoid new in 2.0

from complex_deform.core import outline
from complex_deform.core.geometry import boundary_distance, find_self_intersection, signed_area, winding_numbers

from polygons import random_simple_polygon


def coverage(width, height, inside, samples=4):
    """Alpha as the fraction of each pixel inside the shape (supersampled): an anti-aliased mask."""
    offsets = (np.arange(samples) + 0.5) / samples
    rows, cols = np.mgrid[0:height, 0:width]
    total = np.zeros((height, width))
    for dy in offsets:
        for dx in offsets:
            total += inside((cols + dx) + 1j * (rows + dy))
    return total / samples ** 2


def curve(points_of, n=4000):
    return points_of(np.linspace(0, 2 * np.pi, n, endpoint=False))


def hausdorff(polygon, exact):
    """Symmetric Hausdorff distance between two closed polylines (both densely sampled)."""
    return max(boundary_distance(exact, polygon).max(), boundary_distance(polygon, exact).max())


def sample_edges(polygon, per_edge=20):
    t = np.linspace(0, 1, per_edge, endpoint=False)
    return np.concatenate([a + (b - a) * t for a, b in zip(polygon, np.roll(polygon, -1))])


ELLIPSE_C, ELLIPSE_A, ELLIPSE_B = 60 + 40j, 45.0, 25.0


def ellipse_inside(z):
    w = z - ELLIPSE_C
    return (w.real / ELLIPSE_A) ** 2 + (w.imag / ELLIPSE_B) ** 2 < 1


def ellipse_points(t):
    return ELLIPSE_C + ELLIPSE_A * np.cos(t) + 1j * ELLIPSE_B * np.sin(t)


def star_points(t, centre=64 + 64j, radius=40.0):
    return centre + radius * (1 + 0.35 * np.cos(5 * t)) * np.exp(1j * t)


def star_inside(z, centre=64 + 64j, radius=40.0):
    w = z - centre
    return np.abs(w) < radius * (1 + 0.35 * np.cos(5 * np.angle(w)))


# --- tracing ----------------------------------------------------------------

def test_traced_ellipse_matches_the_exact_outline():
    alpha = coverage(120, 80, ellipse_inside)
    (loop,) = outline.trace_alpha(alpha, 0.5)
    assert signed_area(loop) > 0  # counter-clockwise around the opaque part
    assert signed_area(loop) == pytest.approx(np.pi * ELLIPSE_A * ELLIPSE_B, rel=2e-3)
    assert hausdorff(loop, curve(ellipse_points)) < 0.15  # pixels
    assert find_self_intersection(loop) is None


def test_traced_star_of_a_hard_mask_is_within_a_pixel():
    alpha = star_inside((np.mgrid[0:128, 0:128][1] + 0.5) + 1j * (np.mgrid[0:128, 0:128][0] + 0.5)).astype(float)
    (loop,) = outline.trace_alpha(alpha)
    assert hausdorff(loop, curve(star_points)) < 0.75  # staircase of a binary mask
    exact_area = 0.5 * trapezoid(np.abs(star_points(np.linspace(0, 2 * np.pi, 20001)) - (64 + 64j)) ** 2,
                                   np.linspace(0, 2 * np.pi, 20001))
    assert signed_area(loop) == pytest.approx(exact_area, rel=5e-3)


def test_holes_islands_and_the_image_border():
    rows, cols = np.mgrid[0:60, 0:100]
    z = cols + 0.5 + 1j * (rows + 0.5)
    ring = (np.abs(z - (30 + 30j)) < 20) & (np.abs(z - (30 + 30j)) > 8)
    island = np.abs(z - (80 + 30j)) < 6
    loops = outline.trace_alpha((ring | island).astype(float))
    areas = sorted(signed_area(loop) for loop in loops)
    assert len(loops) == 3 and areas[0] < 0 < areas[1]  # the hole runs clockwise
    assert outline.region_area(loops) == pytest.approx(np.pi * (20 ** 2 - 8 ** 2 + 6 ** 2), rel=0.01)
    inside = outline.inside_region(loops, np.array([30 + 30j, 30 + 44j, 80 + 30j, 60 + 30j]))
    assert inside.tolist() == [False, True, True, False]
    # Opaque up to the border: the outline is the image edge, only the corners are cut.
    (full,) = outline.trace_alpha(np.ones((10, 20)))
    assert full.real.min() == 0 and full.real.max() == 20 and full.imag.min() == 0 and full.imag.max() == 10
    assert signed_area(full) == pytest.approx(200 - 4 * 0.125)


def test_saddles_give_simple_separate_loops():
    checker = (np.indices((6, 6)).sum(axis=0) % 2).astype(float)
    loops = outline.trace_alpha(checker)
    assert len(loops) == 18  # each opaque pixel alone (saddle centres are below the level)
    assert all(find_self_intersection(loop) is None for loop in loops)
    merged = outline.trace_alpha(checker, threshold=0.4)  # saddle centres (0.5) now inside: one shape
    assert len(merged) < len(loops)
    assert all(find_self_intersection(loop) is None for loop in merged)


def test_contours_of_a_field():
    y, x = np.mgrid[0:41, 0:41]
    (loop,) = outline.contours(-np.hypot(x - 20, y - 20), -12.0)  # inside: distance below 12
    assert np.abs(np.abs(loop - (20 + 20j)) - 12).max() < 0.05


# --- simplification ---------------------------------------------------------

def spiral(turns=3.0, n=1600, width=0.08):
    """A thin band wound in a spiral: corner-cutting would make it cross itself."""
    t = np.linspace(np.pi, 2 * np.pi * turns, n // 2)
    r = t / (2 * np.pi)
    outer = (r + width) * np.exp(1j * t)
    inner = (r - width) * np.exp(1j * t)
    return np.concatenate([outer, inner[::-1]])


@pytest.mark.parametrize("count", [12, 30, 80])
def test_simplify_never_crosses_itself(count):
    polygon = spiral()
    assert find_self_intersection(polygon) is None
    kept = outline.simplify(polygon, count)
    assert np.all(np.diff(kept) > 0)
    simplified = polygon[kept]
    assert find_self_intersection(simplified) is None
    assert kept.size >= count


def test_simplify_random_polygons_stay_simple():
    rng = np.random.default_rng(7)
    for trial in range(6):
        polygon = random_simple_polygon(rng, 120, star=trial % 2 == 0)
        for count in (5, 20, 60):
            kept = outline.simplify(polygon, count)
            assert find_self_intersection(polygon[kept]) is None
            assert kept.size == count or count < 8  # may stop early only when very coarse


def test_simplify_keeps_the_shape_and_drops_collinear_points():
    dense = curve(star_points, 4000)
    kept = outline.simplify(dense, 200)
    assert kept.size == 200
    assert hausdorff(dense[kept], dense) < 0.5
    square = outline.resample(np.array([0, 4, 4 + 4j, 4j]), 0.5)
    assert square[outline.simplify(square, tolerance=1e-9)].tolist() == [0, 4, 4 + 4j, 4j]


# --- offset and cage --------------------------------------------------------

def test_offset_of_a_disc_and_a_square():
    disc = [curve(lambda t: 10 * np.exp(1j * t), 400)]
    grown = outline.offset_region(disc, 2.0)
    # At least the margin, and at most one sampling cell (here 0.2) more.
    assert np.abs(grown).min() > 12.0 and np.abs(grown).max() < 12.0 + 0.2
    square = [np.array([0, 10, 10 + 10j, 10j])]
    grown = outline.offset_region(square, 1.5)
    assert find_self_intersection(grown) is None and signed_area(grown) > 0
    gap = boundary_distance(square[0], grown)
    assert np.all(winding_numbers(square[0], grown) == 0)
    assert gap.min() > 1.5 - 0.01 and gap.max() < 1.5 + 0.1  # rounded corners: the margin all round


def test_offset_merges_close_islands():
    a = curve(lambda t: -3 + np.exp(1j * t), 200)
    b = curve(lambda t: 3 + np.exp(1j * t), 200)
    apart = outline.offset_region([a, b], 1.0)  # gap 4 > 2 * margin: the largest alone
    assert apart.real.max() < 0 or apart.real.min() > 0
    merged = outline.offset_region([a, b], 2.5)
    assert merged.real.min() < -4 and merged.real.max() > 4


@pytest.mark.parametrize("count", [8, 20, 60])
def test_enclosing_cage_of_a_star(count):
    alpha = coverage(128, 128, star_inside, samples=2)
    loops = outline.trace_alpha(alpha)
    inner = np.concatenate([loops[0], (64 + 64j) + 0.3 * (loops[0] - (64 + 64j))])
    margin = 4.0
    cage, used = outline.enclosing_cage(loops, inner, count, margin)
    assert cage.size == count and used == margin
    assert find_self_intersection(cage) is None and signed_area(cage) > 0
    assert outline.clearance(cage, inner).min() > margin / 2  # strictly inside, with room
    # The cage is at least the margin from the shape everywhere (within the offset's sampling),
    # and close to it where the shape is convex enough for `count` points.
    along = sample_edges(cage)
    exact = curve(star_points)
    assert np.all(winding_numbers(exact, along) == 0)
    assert boundary_distance(exact, along).min() > margin - 0.05
    if count >= 60:
        assert boundary_distance(exact, along).max() < 2.5 * margin


def test_enclosing_cage_grows_the_margin_or_explains():
    disc = [curve(lambda t: 10 * np.exp(1j * t), 300)]
    points = np.append(disc[0], 13.0)  # 3 outside the disc: a 1-margin cage leaves it out
    cage, used = outline.enclosing_cage(disc, points, 16, 1.0)
    assert used > 1.0 and outline.clearance(cage, points).min() > 0
    with pytest.raises(ValueError, match="outside"):
        outline.enclosing_cage(disc, np.append(disc[0], 500.0), 16, 1.0)
    with pytest.raises(ValueError, match="at least 3"):
        outline.enclosing_cage(disc, disc[0], 2, 1.0)
    with pytest.raises(ValueError, match="positive"):
        outline.offset_region(disc, 0.0)


# --- mesh pieces ------------------------------------------------------------

def test_lattice_and_spacing_give_about_the_vertex_count():
    loops = outline.trace_alpha(coverage(128, 128, star_inside, samples=2))
    for target in (300, 3000):
        spacing = outline.spacing_for(loops, target)
        boundary = [outline.resample(loop[outline.simplify(loop, tolerance=0.05 * spacing ** 2)], spacing)
                    for loop in loops]
        inner = outline.lattice_points(boundary, spacing)
        total = inner.size + sum(b.size for b in boundary)
        assert 0.85 * target < total < 1.15 * target
        assert outline.inside_region(boundary, inner).all()
        assert outline.region_distance(boundary, inner).min() > spacing / 2


def test_boundary_loops_of_a_grid_with_a_hole():
    n = 6  # vertices per side; vertex (i, j) is i + n * j
    quads = [(i + n * j, i + 1 + n * j, i + 1 + n * (j + 1), i + n * (j + 1))
             for j in range(n - 1) for i in range(n - 1) if (i, j) != (2, 2)]
    triangles = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    loops = outline.boundary_loops(triangles)
    sizes = sorted(loop.size for loop in loops)
    assert sizes == [4, 4 * (n - 1)]
    xy = np.array([complex(i, j) for j in range(n) for i in range(n)])
    outer = max(loops, key=len)
    assert signed_area(xy[outer]) > 0 and signed_area(xy[min(loops, key=len)]) < 0
