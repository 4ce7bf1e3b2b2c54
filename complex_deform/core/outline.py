"""Outlines of shapes for the artist's workflow: trace, simplify, mesh, enclose.

Pure NumPy (no ``bpy``, no SciPy).  Polygons are complex arrays; a *region*
is a list of closed loops read with the even-odd rule (so holes and islands
need no particular orientation).

- :func:`contours` / :func:`trace_alpha`: marching squares on a sampled
  field; loops go counter-clockwise around the region above the level and
  clockwise around its holes.
- :func:`simplify`: Visvalingam–Whyatt that refuses any removal that would
  make the polygon cross itself.
- :func:`offset_region`: the outward offset by a margin (the boundary of the
  region grown by a disc), as a level set of the distance to the region.
- :func:`enclosing_cage`: the cage for a region: offset, simplify to N
  points, push each edge out over the part of the offset it replaced, and
  check that every given point lies strictly inside.
- :func:`lattice_points`, :func:`resample`, :func:`boundary_loops`: the
  pieces a mesh of the region is made from (and read back from).
"""

from __future__ import annotations

import heapq

import numpy as np

from .errors import InputError
from .geometry import (
    segments_intersect,
    boundary_distance,
    find_self_intersection,
    polygon_scale,
    project_onto_segments,
    signed_area,
)

# --- marching squares ---------------------------------------------------------

# Per cell case (bit 0 bottom-left, 1 bottom-right, 2 top-right, 3 top-left
# corner above the level): segments (from edge, to edge) with the region on
# the left.  Edges: 0 bottom, 1 right, 2 top, 3 left.  Saddles 5 and 10 have
# two readings, chosen by the cell centre's value.
_B, _R, _T, _L = range(4)
_SEGMENTS = {
    1: [(_B, _L)], 2: [(_R, _B)], 3: [(_R, _L)], 4: [(_T, _R)], 6: [(_T, _B)], 7: [(_T, _L)],
    8: [(_L, _T)], 9: [(_B, _T)], 11: [(_R, _T)], 12: [(_L, _R)], 13: [(_B, _R)], 14: [(_L, _B)],
}
_SADDLES = {  # case: (centre above the level, centre below)
    5: ([(_B, _R), (_T, _L)], [(_B, _L), (_T, _R)]),
    10: ([(_L, _B), (_R, _T)], [(_R, _B), (_L, _T)]),
}


def contours(field: np.ndarray, level: float) -> list[np.ndarray]:
    """Closed loops where the bilinear interpolant of ``field`` equals ``level``.

    ``field[row, col]`` is sampled at ``x = col``, ``y = row``; points count
    as inside when strictly above ``level``.  The border is treated as
    outside, so every loop closes.  Loops run counter-clockwise around the
    inside (clockwise around holes) and have no repeated points.
    """
    f = np.asarray(field, dtype=np.float64)
    low = min(float(f.min()), level) - 1.0
    f = np.pad(f, 1, constant_values=low)  # loops close at the border
    rows, cols = f.shape
    above = f > level
    case = (above[:-1, :-1] * 1 + above[:-1, 1:] * 2 + above[1:, 1:] * 4 + above[1:, :-1] * 8).astype(np.int8)
    centre_above = (f[:-1, :-1] + f[:-1, 1:] + f[1:, 1:] + f[1:, :-1]) / 4 > level

    n_horizontal = rows * (cols - 1)

    def edge_ids(r, c):
        # Horizontal edge (r, c)-(r, c+1) and vertical edge (r, c)-(r+1, c) ids.
        bottom = r * (cols - 1) + c
        top = (r + 1) * (cols - 1) + c
        left = n_horizontal + r * cols + c
        right = left + 1
        return (bottom, right, top, left)

    sources, targets = [], []
    for value in range(1, 15):
        readings = _SADDLES.get(value)
        groups = [(case == value, _SEGMENTS.get(value, []))] if readings is None else [
            ((case == value) & centre_above, readings[0]), ((case == value) & ~centre_above, readings[1])]
        for mask, segments in groups:
            r, c = np.nonzero(mask)
            if r.size == 0:
                continue
            ids = edge_ids(r, c)
            for start, end in segments:
                sources.append(ids[start])
                targets.append(ids[end])
    if not sources:
        return []
    source = np.concatenate(sources)
    target = np.concatenate(targets)
    points = _edge_points(f, level, source, n_horizontal) - (1 + 1j)  # undo the padding

    # Each crossing point starts exactly one segment and ends exactly one.
    segment_at = np.full(n_horizontal + rows * cols, -1, dtype=np.int64)
    segment_at[source] = np.arange(source.size)
    following = segment_at[target]
    loops, seen = [], np.zeros(source.size, bool)
    for first in range(source.size):
        if seen[first]:
            continue
        chain, k = [], first
        while not seen[k]:
            seen[k] = True
            chain.append(k)
            k = following[k]
        loop = _drop_repeats(points[chain])
        if loop.size >= 3:
            loops.append(loop)
    return loops


def _edge_points(f, level, edge, n_horizontal):
    """The level crossing on each grid edge, by linear interpolation along it."""
    cols = f.shape[1]
    horizontal = edge < n_horizontal
    r = np.where(horizontal, edge // (cols - 1), (edge - n_horizontal) // cols)
    c = np.where(horizontal, edge % (cols - 1), (edge - n_horizontal) % cols)
    r2 = np.where(horizontal, r, r + 1)
    c2 = np.where(horizontal, c + 1, c)
    a, b = f[r, c], f[r2, c2]
    t = (level - a) / (b - a)  # a and b lie on either side of the level
    return (c + t * (c2 - c)) + 1j * (r + t * (r2 - r))


def _drop_repeats(loop: np.ndarray) -> np.ndarray:
    scale = max(polygon_scale(loop), 1e-300)
    keep = np.abs(loop - np.roll(loop, 1)) > 1e-9 * scale
    return loop[keep] if keep.any() else loop[:1]


def trace_alpha(alpha: np.ndarray, threshold: float = 0.5) -> list[np.ndarray]:
    """Outline of the pixels of ``alpha`` (rows bottom to top) above ``threshold``.

    In pixel units: pixel ``(row, col)`` covers ``[col, col+1] x [row, row+1]``,
    so the image is ``[0, width] x [0, height]``.  Opaque pixels on the image
    border give an outline on the border itself (not half a pixel in).
    """
    alpha = np.asarray(alpha, dtype=np.float64)
    # A ring that mirrors the border about the threshold puts the crossing on
    # the image edge; kept strictly below it so the ring is never inside.
    edge = np.pad(alpha, 1, mode="edge")
    ring = np.minimum(2 * threshold - edge, threshold - 1e-6)
    padded = ring.copy()
    padded[1:-1, 1:-1] = alpha
    return [loop - 0.5 - 0.5j for loop in contours(padded, threshold)]


# --- regions --------------------------------------------------------------

def inside_region(loops: list[np.ndarray], z: np.ndarray) -> np.ndarray:
    """Even-odd inside test of points ``z`` against all ``loops`` together."""
    a, b = _edges(loops)
    return _banded(np.asarray(z, dtype=np.complex128), a, b, 0.0, _odd_crossings, False)


def region_distance(loops: list[np.ndarray], z: np.ndarray, reach: float = np.inf) -> np.ndarray:
    """Distance from each point to the nearest loop edge, capped at ``reach``."""
    z = np.asarray(z, dtype=np.complex128)
    if not np.isfinite(reach):
        return np.min([boundary_distance(loop, z) for loop in loops], axis=0)
    a, b = _edges(loops)
    return np.minimum(_banded(z, a, b, reach, _segment_distance, reach), reach)


def _edges(loops):
    return np.concatenate(loops), np.concatenate([np.roll(loop, -1) for loop in loops])


def _banded(z, a, b, reach, kernel, fill, budget=2_000_000):
    """``kernel(points, a, b)`` per horizontal band of points, given only the edges within ``reach`` of the band.

    Cuts the points-by-edges work by about the number of bands (the square
    root of the edge count) for outlines, whose edges spread over the height.
    """
    out = np.full(z.size, fill)
    if z.size == 0 or a.size == 0:
        return out
    count = max(1, int(np.sqrt(a.size)))
    bounds = np.linspace(z.imag.min(), z.imag.max(), count + 1)
    band = np.clip(np.searchsorted(bounds, z.imag, side="right") - 1, 0, count - 1)
    order = np.argsort(band, kind="stable")
    starts = np.searchsorted(band[order], np.arange(count + 1))
    low = np.minimum(a.imag, b.imag) - reach
    high = np.maximum(a.imag, b.imag) + reach
    for k in range(count):
        members = order[starts[k]:starts[k + 1]]
        near = (high >= bounds[k]) & (low <= bounds[k + 1])
        if members.size == 0 or not near.any():
            continue
        step = max(1, budget // int(near.sum()))
        for first in range(0, members.size, step):
            chunk = members[first:first + step]
            out[chunk] = kernel(z[chunk], a[near], b[near])
    return out


def _odd_crossings(p, a, b):
    """True where a ray from ``p`` towards +x crosses the edges an odd number of times."""
    p = p[:, None]
    straddle = (a.imag <= p.imag) != (b.imag <= p.imag)
    rise = np.where(b.imag != a.imag, b.imag - a.imag, 1.0)
    x = a.real + (p.imag - a.imag) * (b.real - a.real) / rise
    return (np.sum(straddle & (x > p.real), axis=1) % 2).astype(bool)


def _segment_distance(p, a, b):
    p = p[:, None]
    return np.abs(p - project_onto_segments(p, a, b)[1]).min(axis=1)


def region_area(loops: list[np.ndarray]) -> float:
    """Area of the region, for loops oriented as :func:`contours` gives them
    (outlines counter-clockwise, holes clockwise)."""
    return abs(sum(signed_area(loop) for loop in loops))


def perimeter(loop: np.ndarray) -> float:
    return float(np.abs(np.roll(loop, -1) - loop).sum())


# --- simplification ---------------------------------------------------------

def simplify(polygon: np.ndarray, count: int | None = None, tolerance: float = np.inf) -> np.ndarray:
    """Indices of the vertices a simplified ``polygon`` keeps (in order).

    Visvalingam–Whyatt: repeatedly remove the vertex whose triangle with its
    neighbours has the least area, until ``count`` vertices remain or the
    least area exceeds ``tolerance``.  A removal whose new edge would touch
    or cross another edge is refused, so a simple polygon stays simple (it
    may then keep more than ``count`` vertices).
    """
    polygon = np.asarray(polygon, dtype=np.complex128)
    n = polygon.size
    count = 3 if count is None else max(3, int(count))
    if n <= count:
        return np.arange(n)
    before = np.roll(np.arange(n), 1)
    after = np.roll(np.arange(n), -1)
    end = polygon[after].copy()  # end point of the edge leaving each vertex
    alive = np.ones(n, dtype=bool)
    version = np.zeros(n, dtype=np.int64)
    eps = polygon_scale(polygon) ** 2 * 1e-12

    def area(i):
        a, b, c = polygon[before[i]], polygon[i], polygon[after[i]]
        return abs(((np.conj(c - a) * (b - a)).imag)) / 2

    heap = [(area(i), i, 0) for i in range(n)]
    heapq.heapify(heap)
    remaining = n
    while heap and remaining > count:
        least, i, seen_version = heapq.heappop(heap)
        if not alive[i] or seen_version != version[i]:
            continue
        if least > tolerance:
            break
        a, c = before[i], after[i]
        if not _can_join(polygon, end, alive, before, a, i, c, eps):
            continue  # blocked until a neighbour changes
        alive[i] = False
        remaining -= 1
        after[a], before[c] = c, a
        end[a] = polygon[c]
        for j in (a, c):
            version[j] += 1
            heapq.heappush(heap, (area(j), j, version[j]))
    return np.flatnonzero(alive)


def _can_join(polygon, end, alive, before, a, i, c, eps) -> bool:
    """Whether edge a-c (replacing a-i-c) stays clear of every other edge."""
    others = alive.copy()
    others[[before[a], a, i, c]] = False  # edges that share a or c, and the two replaced
    starts = np.flatnonzero(others)
    if starts.size == 0:
        return True
    return not segments_intersect(polygon[a], polygon[c], polygon[starts], end[starts], eps).any()


def resample(polygon: np.ndarray, spacing: float) -> np.ndarray:
    """Insert points so no edge is longer than ``spacing`` (original points kept)."""
    nxt = np.roll(polygon, -1)
    pieces = np.maximum(1, np.ceil(np.abs(nxt - polygon) / spacing).astype(int))
    out = [a + (b - a) * np.arange(k) / k for a, b, k in zip(polygon, nxt, pieces)]
    return np.concatenate(out)


# --- offset and cage --------------------------------------------------------

def offset_region(loops: list[np.ndarray], margin: float, cells: int = 100) -> np.ndarray:
    """The outer boundary of the region grown by ``margin`` (counter-clockwise).

    A level set of the distance to the region's boundary, sampled on a grid
    of about ``cells`` cells along the longer side (up to twice as fine when
    the margin is small): islands closer than twice the margin merge and
    holes narrower than that close.  If parts stay apart, the largest one is
    returned.
    """
    if margin <= 0:
        raise InputError(f"margin: must be positive, got {margin}")
    every = np.concatenate(loops)
    lo = complex(every.real.min(), every.imag.min())
    hi = complex(every.real.max(), every.imag.max())
    size = max(hi.real - lo.real, hi.imag - lo.imag)
    step = max(min(size / cells, margin / 3), size / (2 * cells))
    pad = margin + 3 * step
    xs = np.arange(lo.real - pad, hi.real + pad + step, step)
    ys = np.arange(lo.imag - pad, hi.imag + pad + step, step)
    grid = (xs[None, :] + 1j * ys[:, None]).ravel()
    # Fewer edges make the field cheaper; they move the boundary well under a cell.
    coarse = [loop[simplify(loop, tolerance=0.05 * step * step)] for loop in loops]
    # Unsigned distance is enough: the outer boundary of {distance < margin}
    # is the grown region's; deep inside points only make holes, dropped here.
    # Capped: only the neighbourhood of the level matters.
    distance = region_distance(coarse, grid, reach=margin + 3 * step).reshape(ys.size, xs.size)
    # Half a cell more: the grid cuts the offset's inward corners (where arcs
    # from two parts of the boundary meet) by up to about that much.
    found = [loop for loop in contours(-distance, -(margin + step / 2)) if signed_area(loop) > 0]
    if not found:
        raise InputError("offset: the region is empty")
    best = max(found, key=signed_area)
    return lo.real - pad + best.real * step + 1j * (lo.imag - pad + best.imag * step)


def push_out(dense: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """Move each edge of ``dense[kept]`` outward until the stretch of ``dense`` it replaced is inside.

    ``dense`` is counter-clockwise.  New corners are where neighbouring moved
    edges meet (near-parallel neighbours keep the corner, moved by the larger
    shift along its normal).
    """
    corners = dense[kept]
    k = kept.size
    direction = np.roll(corners, -1) - corners
    direction = direction / np.abs(direction)
    shift = np.zeros(k)
    for e in range(k):
        start, stop = kept[e], kept[(e + 1) % k]
        stretch = dense[start:stop + 1] if stop > start else np.concatenate([dense[start:], dense[:stop + 1]])
        outward = -((np.conj(direction[e]) * (stretch - corners[e])).imag)  # right of a CCW edge
        shift[e] = max(0.0, float(outward.max()))
    normal = -1j * direction  # outward normal of a CCW edge
    base = corners + shift * normal  # a point on each moved edge
    previous = np.roll(np.arange(k), 1)
    d1, d2 = direction[previous], direction
    p1, p2 = base[previous], base
    denominator = (np.conj(d1) * d2).imag
    t = np.divide((np.conj(p2 - p1) * d2).imag, denominator, out=np.zeros(k), where=np.abs(denominator) > 1e-3)
    meet = p1 + t * d1
    fallback = corners + np.maximum(shift, shift[previous]) * (normal + normal[previous]) / np.maximum(
        np.abs(normal + normal[previous]), 1e-9)
    # Spikes: a miter further than a few shifts would balloon the cage.
    far = (np.abs(denominator) <= 1e-3) | (np.abs(meet - corners) > 4 * (shift + shift[previous]) + 1e-12)
    return np.where(far, fallback, meet)


def clearance(polygon: np.ndarray, z: np.ndarray, reach: float = np.inf) -> np.ndarray:
    """Signed distance of each point to ``polygon``'s boundary (capped at ``reach``): positive inside."""
    distance = region_distance([polygon], z, reach)
    return np.where(inside_region([polygon], z), distance, -distance)


def enclosing_cage(loops: list[np.ndarray], points: np.ndarray, count: int, margin: float,
                   grow: float = 1.5, attempts: int = 6) -> tuple[np.ndarray, float]:
    """A simple counter-clockwise ``count``-gon around the region, and the margin it used.

    The region grown by ``margin`` is simplified to ``count`` corners and its
    edges pushed out over what they cut off, so the cage stays about
    ``margin`` from the region.  Every one of ``points`` must end up at least
    half the margin inside; if not, the margin grows by ``grow`` and it is
    tried again.  Raises ``ValueError`` saying why when no attempt works.
    """
    if count < 3:
        raise InputError(f"count: a cage needs at least 3 points, got {count}")
    points = np.asarray(points, dtype=np.complex128)
    problem = ""
    for _ in range(attempts):
        dense = offset_region(loops, margin)
        kept = simplify(dense, count)
        cage = push_out(dense, kept)
        if find_self_intersection(cage) is not None or signed_area(cage) <= 0:
            cage = dense[kept]  # pushing folded a narrow part: keep the plain simplification
        if kept.size > count:
            problem = (f"the outline cannot be simplified to {count} points without crossing itself "
                       f"(it keeps {kept.size}); ask for more points")
        else:
            room = clearance(cage, points, reach=margin) if points.size else np.full(1, margin)
            if room.min() > margin / 2:
                return cage, margin
            problem = (f"{int(np.sum(room <= margin / 2))} of {points.size} points lie outside or within "
                       f"{margin / 2:.4g} of a {count}-point cage even with a margin of {margin:.4g}; "
                       "ask for more points or a larger margin")
        margin *= grow
    raise InputError(f"cage: {problem}")


# --- meshes -----------------------------------------------------------------

def lattice_points(loops: list[np.ndarray], spacing: float) -> np.ndarray:
    """A triangular lattice of the given spacing inside the region, kept ``spacing/2`` from its boundary."""
    every = np.concatenate(loops)
    row = spacing * np.sqrt(3) / 2
    ys = np.arange(every.imag.min() + row / 2, every.imag.max(), row)
    xs = np.arange(every.real.min() + spacing / 2, every.real.max(), spacing)
    offsets = (np.arange(ys.size) % 2) * spacing / 2
    z = ((xs[None, :] + offsets[:, None]) + 1j * ys[:, None]).ravel()
    z = z[inside_region(loops, z)]
    return z[region_distance(loops, z, reach=spacing) > spacing / 2] if z.size else z


def spacing_for(loops: list[np.ndarray], vertex_count: int) -> float:
    """The lattice spacing that gives about ``vertex_count`` mesh vertices.

    Interior points have density 2/(sqrt(3) h^2); boundary points add P/h
    and the band kept clear of the boundary removes about P/(sqrt(3) h).
    """
    area = region_area(loops)
    boundary = sum(perimeter(loop) for loop in loops) * (1 - 1 / np.sqrt(3))
    a = 2 * area / np.sqrt(3)
    n = max(int(vertex_count), 4)
    return (boundary + np.sqrt(boundary ** 2 + 4 * n * a)) / (2 * n)


def boundary_loops(triangles: np.ndarray) -> list[np.ndarray]:
    """Boundary loops of a triangle mesh, as vertex-index arrays.

    Boundary edges are those used by one triangle, taken in that triangle's
    direction; a vertex where two boundary loops touch is followed greedily.
    """
    triangles = np.asarray(triangles, dtype=np.int64)
    directed = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    undirected = np.sort(directed, axis=1)
    _, inverse, counts = np.unique(undirected, axis=0, return_inverse=True, return_counts=True)
    edges = directed[counts[inverse.ravel()] == 1]
    following: dict[int, list[int]] = {}
    for a, b in edges.tolist():
        following.setdefault(a, []).append(b)
    loops = []
    while following:
        start = next(iter(following))
        loop, vertex = [], start
        while vertex in following:
            loop.append(vertex)
            nxt = following[vertex].pop()
            if not following[vertex]:
                del following[vertex]
            vertex = nxt
            if vertex == start:
                break
        if len(loop) >= 3:
            loops.append(np.array(loop))
    return loops
