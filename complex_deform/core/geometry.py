"""Input checking and small polygon utilities shared by every method.

Everything here works on complex NumPy arrays; an ``(n, 2)`` real array is
accepted wherever points are expected.  Checks raise ``InputError`` (a ``ValueError``) with a
message that says what is wrong and what to do about it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ._shared import chunk_rows
from .errors import InputError

# Relative tolerances, scaled by the cage's size (its bounding-box diagonal).
EDGE_LENGTH_TOL = 1e-9
COINCIDENT_TOL = 1e-9
AREA_TOL = 1e-12
# The one boundary policy: a point this close (relative) to an edge or vertex is on it, for
# every method and every internal test (mesh vertices carry float32 rounding).
BOUNDARY_TOL = 1e-9


def as_points(values, name: str = "points") -> np.ndarray:
    """Return ``values`` as a 1-D complex128 array, checking shape and finiteness."""
    array = np.asarray(values)
    if array.dtype == object:
        raise InputError(f"{name}: expected numbers, got Python objects")
    if array.ndim == 0:
        array = array.reshape(1)
    if array.ndim == 1:
        # 1-D input is complex numbers (real input lies on the x axis).
        array = array.astype(np.complex128)
    elif array.ndim == 2 and array.shape[1] == 2 and not np.iscomplexobj(array):
        xy = array.astype(np.float64)
        array = xy[:, 0] + 1j * xy[:, 1]
    else:
        raise InputError(
            f"{name}: expected a 1-D array of complex numbers or an (n, 2) "
            f"array of x, y, got shape {array.shape}"
        )
    bad = ~np.isfinite(array)
    if bad.any():
        where = np.flatnonzero(bad)
        raise InputError(
            f"{name}: {where.size} value(s) are NaN or infinite "
            f"(first at index {where[0]}); fix the input before binding"
        )
    return array


def signed_area(polygon: np.ndarray) -> float:
    """Shoelace area: positive for a counter-clockwise polygon."""
    nxt = np.roll(polygon, -1)
    return 0.5 * float(np.sum((np.conj(polygon) * nxt).imag))


def polygon_scale(polygon: np.ndarray) -> float:
    """Bounding-box diagonal: the length that tolerances are relative to."""
    return float(
        np.hypot(np.ptp(polygon.real), np.ptp(polygon.imag))
    ) or 1.0


# Shewchuk's error bound for the float orientation determinant: beyond it the sign is certain.
_ORIENT_BOUND = (3.0 + 16.0 * np.finfo(float).eps) * np.finfo(float).eps


def _exact_orientation(ax, ay, bx, by, cx, cy) -> int:
    """Sign of ``cross(b - a, c - a)`` computed exactly on the doubles given.

    Every double is an integer over a power of two, so the largest of the six denominators makes
    all six integers: Python's integers then give the exact sign without ``Fraction``'s gcd
    reductions (collinear points are common: a comb's or a grid's straight runs).
    """
    ratios = [float(v).as_integer_ratio() for v in (ax, ay, bx, by, cx, cy)]
    common = max(denominator for _, denominator in ratios)
    ax, ay, bx, by, cx, cy = (numerator * (common // denominator) for numerator, denominator in ratios)
    det = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    return (det > 0) - (det < 0)


def _float_orientation(a, b, c):
    """Float sign of ``cross(b - a, c - a)`` and where Shewchuk's bound cannot vouch for it."""
    with np.errstate(over="ignore", invalid="ignore"):  # overflow (coordinates past 1e154): unsure
        left = (a.real - c.real) * (b.imag - c.imag)
        right = (a.imag - c.imag) * (b.real - c.real)
        det = left - right
        unsure = ~(np.abs(det) > _ORIENT_BOUND * (np.abs(left) + np.abs(right)))
        return np.where(unsure, 0, np.sign(det)).astype(np.int8), unsure


def _settle(sign, unsure, a, b, c):
    """Redo the ``unsure`` entries of ``sign`` exactly (arrays broadcast to ``sign``'s shape)."""
    if unsure.any():
        a, b, c = (np.broadcast_to(w, sign.shape)[unsure] for w in (a, b, c))
        settled = _signs_on_axis_lines(a, b, c)
        rest = settled == 2
        if rest.any():
            a, b, c = a[rest], b[rest], c[rest]
            settled[rest] = [_exact_orientation(*triple) for triple in zip(
                a.real.tolist(), a.imag.tolist(), b.real.tolist(), b.imag.tolist(), c.real.tolist(), c.imag.tolist())]
        sign[unsure] = settled
    return sign


def _exact_difference(x, y):
    """``x - y`` and whether it was computed without rounding (Knuth's two-sum error is 0)."""
    s = x - y
    virtual = s - x
    return s, ((x - (s - virtual)) - (y + virtual)) == 0


def _signs_on_axis_lines(a, b, c) -> np.ndarray:
    """The exact sign of ``(a - c) x (b - c)`` where its four differences are exact and each product
    has a zero factor or the other one has (points on one horizontal or vertical line: a comb's
    base, a grid's edges); 2 where this cannot tell."""
    with np.errstate(over="ignore", invalid="ignore"):
        (p, p_exact), (q, q_exact), (r, r_exact), (t, t_exact) = (
            _exact_difference(x, y) for x, y in ((a.real, c.real), (b.imag, c.imag),
                                                 (a.imag, c.imag), (b.real, c.real)))
    first, second = np.sign(p) * np.sign(q), np.sign(r) * np.sign(t)  # exact signs of p q and r t
    known = p_exact & q_exact & r_exact & t_exact & ((first == 0) | (second == 0))
    return np.where(known, first - second, 2).astype(np.int8)


def orientation(a, b, c) -> np.ndarray:
    """Exact sign (-1, 0, 1) of ``cross(b - a, c - a)``: 1 when ``c`` is left of ``a -> b``.

    The float determinant decides wherever Shewchuk's error bound proves its
    sign; the rest (near-collinear triples) are redone in exact rationals on
    the very doubles given, so no rounding can flip a decision.
    """
    a, b, c = np.broadcast_arrays(np.asarray(a, complex), np.asarray(b, complex), np.asarray(c, complex))
    sign, unsure = _float_orientation(a, b, c)
    return _settle(sign, unsure, a, b, c)


def _within_box(a, b, c):
    """``c`` inside the bounding box of segment ``a``-``b`` (exact comparisons)."""
    return ((np.minimum(a.real, b.real) <= c.real) & (c.real <= np.maximum(a.real, b.real))
            & (np.minimum(a.imag, b.imag) <= c.imag) & (c.imag <= np.maximum(a.imag, b.imag)))


def _segments_near(p1, p2, q1, q2, eps):
    """Tolerant proper-or-touching test: touching within ``eps`` (a cross product) counts."""

    def cross(a, b):
        return (np.conj(a) * b).imag

    d1 = cross(q2 - q1, p1 - q1)
    d2 = cross(q2 - q1, p2 - q1)
    d3 = cross(p2 - p1, q1 - p1)
    d4 = cross(p2 - p1, q2 - p1)
    proper = (d1 * d2 < -eps) & (d3 * d4 < -eps)

    def on_segment(a, b, c, d):
        t = ((np.conj(b - a) * (c - a)).real) / np.maximum(np.abs(b - a) ** 2, 1e-300)
        return (np.abs(d) <= eps) & (t >= 0) & (t <= 1)

    return proper | on_segment(q1, q2, p1, d1) | on_segment(q1, q2, p2, d2) \
        | on_segment(p1, p2, q1, d3) | on_segment(p1, p2, q2, d4)


def segments_intersect(p1, p2, q1, q2, eps=None):
    """Exact proper-or-touching intersection test of segments p and q (vectorised over q).

    With ``eps`` (outline simplification keeps a margin) the tolerant test instead.
    """
    if eps is not None:
        return _segments_near(p1, p2, q1, q2, eps)
    d1 = orientation(q1, q2, p1)
    d2 = orientation(q1, q2, p2)
    d3 = orientation(p1, p2, q1)
    d4 = orientation(p1, p2, q2)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)
    touching = (
        ((d1 == 0) & _within_box(q1, q2, p1))
        | ((d2 == 0) & _within_box(q1, q2, p2))
        | ((d3 == 0) & _within_box(p1, p2, q1))
        | ((d4 == 0) & _within_box(p1, p2, q2))
    )
    return proper | touching


def find_self_intersection(polygon: np.ndarray):
    """Return a pair of edge indices that meet, or ``None`` for a simple polygon.

    Exact: non-adjacent edges may not touch at all, adjacent ones may not fold
    back onto each other.
    """
    n = polygon.size
    a = polygon
    b = np.roll(polygon, -1)
    c = np.roll(polygon, -2)
    # Adjacent edges i and i+1 overlap when the turn at b is a full reversal.
    back = (orientation(a, b, c) == 0) & (((np.conj(b - a) * (c - b)).real) < 0)
    if back.any():
        i = int(np.argmax(back))
        return i, (i + 1) % n
    for i in range(n):
        # Non-adjacent edges j > i; edge n-1 is adjacent to edge 0.
        j = np.arange(i + 2, n if i > 0 else n - 1)
        if j.size == 0:
            continue
        hits = segments_intersect(a[i], b[i], a[j], b[j])
        if hits.any():
            return i, int(j[np.argmax(hits)])
    return None


@dataclass(frozen=True)
class Cage:
    """A checked simple polygon, held counter-clockwise.

    ``vertices`` are counter-clockwise; ``order`` maps them back to the caller's
    vertex order: caller column ``k`` is internal column ``order[k]``.
    """

    vertices: np.ndarray
    order: np.ndarray
    was_clockwise: bool

    @property
    def n(self) -> int:
        return self.vertices.size

    @property
    def reordered(self) -> bool:
        """Whether the internal vertex order differs from the caller's."""
        return bool(np.any(self.order != np.arange(self.n)))

    @property
    def scale(self) -> float:
        return polygon_scale(self.vertices)

    @property
    def edges(self) -> np.ndarray:
        """``A_e = z_{e+1} - z_e`` for the edge leaving vertex ``e``."""
        return np.roll(self.vertices, -1) - self.vertices

    @property
    def area(self) -> float:
        return signed_area(self.vertices)

    @property
    def length(self) -> float:
        """The cage's characteristic length, sqrt(area), used to make parameters scale-free."""
        return float(np.sqrt(self.area))

    @property
    def centre(self) -> complex:
        """The first (lowest) vertex: what coordinates are computed and stored relative to, so that
        float32 keeps its digits far from the origin.  A vertex, not the bounding box's middle: a
        cage moved exactly has its vertex moved exactly, so its differences to it are the same
        numbers, bit for bit (the middle, (min + max) / 2, rounds differently far away)."""
        return complex(self.vertices[0])

    def centred(self) -> "Cage":
        """The same cage moved so that its centre is the origin (coordinates are unchanged)."""
        return Cage(self.vertices - self.centre, self.order, self.was_clockwise)

    def to_caller(self, columns: np.ndarray) -> np.ndarray:
        """Reorder the last axis from internal (counter-clockwise) to caller order."""
        return columns[..., self.order]

    def from_caller(self, values: np.ndarray) -> np.ndarray:
        """Reorder per-vertex values given in caller order to internal order."""
        internal = np.empty_like(values)
        internal[self.order] = values
        return internal


def _thickness(vertices: np.ndarray) -> float:
    """Extent of the vertices across their principal direction (0 when collinear)."""
    xy = np.stack([vertices.real, vertices.imag], axis=1)
    xy = xy - xy.mean(axis=0)
    minor = np.linalg.svd(xy, full_matrices=False)[2][-1]
    across = xy @ minor
    exactly_flat = not orientation(vertices, np.roll(vertices, -1), np.roll(vertices, -2)).any()
    return 0.0 if exactly_flat else float(np.ptp(across))


def make_cage(cage) -> Cage:
    """Check a polygon and return it counter-clockwise with its column order.

    Raises ``ValueError`` for fewer than three vertices, NaN or infinite
    coordinates, repeated consecutive vertices (zero-length edges, including
    a last vertex that repeats the first), zero area and self-intersections.
    """
    if isinstance(cage, Cage):
        return cage
    vertices = as_points(cage, "cage")
    n = vertices.size
    if n < 3:
        raise InputError(
            f"cage: a polygon needs at least 3 vertices, got {n}; "
            "draw a closed curve around the shape"
        )
    scale = polygon_scale(vertices)
    lengths = np.abs(np.roll(vertices, -1) - vertices)
    short = np.flatnonzero(lengths <= EDGE_LENGTH_TOL * scale)
    if short.size:
        i = int(short[0])
        closing = " (the last vertex repeats the first: leave it out, the cage closes itself)" if i == n - 1 else ""
        raise InputError(
            f"cage: {short.size} zero-length edge(s); vertices {i} and {(i + 1) % n} "
            f"coincide{closing}; remove the duplicate vertices"
        )
    zero_area = InputError(
        "cage: the polygon has zero area (its vertices are collinear: a cage seen edge-on?); "
        "the cage must enclose the shape"
    )
    if _thickness(vertices) <= EDGE_LENGTH_TOL * scale:
        raise zero_area
    crossing = find_self_intersection(vertices)
    if crossing is not None:
        i, j = crossing
        raise InputError(
            f"cage: the polygon intersects itself (edge {i}-{(i + 1) % n} meets "
            f"edge {j}-{(j + 1) % n}); untangle the cage so that it is a simple "
            "closed curve"
        )
    area = signed_area(vertices)
    if abs(area) <= AREA_TOL * scale * scale:
        raise zero_area
    # Internally counter-clockwise from the lowest vertex (least y, then least x): the same polygon
    # given in either orientation or from any first vertex is the same internal cage, bit for bit.
    clockwise = area < 0
    at = np.arange(n)[::-1] if clockwise else np.arange(n)  # caller index of each ccw position
    at = np.roll(at, -int(np.flatnonzero(at == np.lexsort((vertices.real, vertices.imag))[0])[0]))
    order = np.empty(n, dtype=np.intp)
    order[at] = np.arange(n)
    return Cage(vertices[at].copy(), order, clockwise)


def winding_numbers(polygon: np.ndarray, z: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """Winding number of the polygon around each point (crossing-number test, exact
    orientation).

    Points exactly on the boundary get an arbitrary answer here; callers that
    care use :func:`boundary_distance` as well.
    """
    z = np.asarray(z, dtype=np.complex128)
    a = polygon[None, :]
    b = np.roll(polygon, -1)[None, :]
    out = np.empty(z.size, dtype=np.int64)
    for start in range(0, z.size, chunk):
        p = z[start:start + chunk, None]
        upward = (a.imag <= p.imag) & (b.imag > p.imag)
        downward = (a.imag > p.imag) & (b.imag <= p.imag)
        side, unsure = _float_orientation(a, b, p)
        side = _settle(side, unsure & (upward | downward), a, b, p)
        out[start:start + chunk] = (
            np.sum(upward & (side > 0), axis=1) - np.sum(downward & (side < 0), axis=1)
        )
    return out


def project_onto_segments(p: np.ndarray, a: np.ndarray, b: np.ndarray):
    """Parameter ``t`` in [0, 1] and foot point of the projection of ``p`` onto
    segments ``a -> b`` (arrays broadcast together)."""
    edge = b - a
    t = np.clip((np.conj(edge) * (p - a)).real / np.maximum(np.abs(edge) ** 2, 1e-300), 0.0, 1.0)
    return t, a + t * edge


def boundary_projection(polygon: np.ndarray, z: np.ndarray, chunk: int = 4096):
    """Distance from each point to the polygon's boundary, and the nearest boundary point."""
    z = np.asarray(z, dtype=np.complex128)
    a, b = polygon[None, :], np.roll(polygon, -1)[None, :]
    distance = np.empty(z.size, dtype=np.float64)
    nearest = np.empty(z.size, dtype=np.complex128)
    for start in range(0, z.size, chunk):
        p = z[start:start + chunk, None]
        _, foot = project_onto_segments(p, a, b)
        gap = np.abs(p - foot)
        best = gap.argmin(axis=1)
        rows = np.arange(best.size)
        distance[start:start + chunk] = gap[rows, best]
        nearest[start:start + chunk] = foot[rows, best]
    return distance, nearest


def boundary_distance(polygon: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Euclidean distance from each point to the polygon's boundary."""
    return boundary_projection(polygon, z)[0]


def inside_mask(polygon: np.ndarray, z: np.ndarray, boundary_tol: float = 0.0) -> np.ndarray:
    """True for points inside the polygon or within ``boundary_tol`` of its boundary."""
    inside = winding_numbers(polygon, z) != 0
    if boundary_tol > 0 and not inside.all():
        outside = np.flatnonzero(~inside)
        inside[outside] = boundary_distance(polygon, z[outside]) <= boundary_tol
    return inside


def outside_error(name: str, z: np.ndarray, bad: np.ndarray) -> InputError:
    """The error for points ``z[bad]`` that lie outside the cage."""
    first = z[bad[0]]
    return InputError(
        f"{name}: {bad.size} of {z.size} point(s) lie outside the cage "
        f"(first: index {bad[0]} at ({first.real:.6g}, {first.imag:.6g})); "
        "enlarge the cage so that it encloses them"
    )


def check_inside(cage: Cage, z: np.ndarray, name: str) -> None:
    """Raise ``ValueError`` naming how many points of ``z`` lie outside the cage and where.

    Points within ``BOUNDARY_TOL`` (relative) of the boundary count as on it.
    """
    inside = inside_mask(cage.vertices, z, BOUNDARY_TOL * cage.scale)
    if not inside.all():
        raise outside_error(name, z, np.flatnonzero(~inside))


def check_distinct(z: np.ndarray, scale: float, name: str) -> None:
    """Raise ``InputError`` if two points coincide (relative to ``scale``).

    Pairwise gaps chunk by chunk, so the check holds at most one chunk of
    the ``(p, p)`` gaps (never the whole ``(p, p)`` matrix).
    """
    step = chunk_rows(z.size)
    for start in range(0, z.size, step):
        block = z[start:start + step]
        gaps = np.abs(block[:, None] - z[None, :])
        rows = np.arange(block.size)
        gaps[rows, start + rows] = np.inf
        i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
        if gaps[i, j] <= COINCIDENT_TOL * scale:
            a, b = sorted((start + int(i), int(j)))
            raise InputError(
                f"{name}: points {a} and {b} coincide at ({z[a].real:.6g}, {z[a].imag:.6g}); "
                "move or delete one of them"
            )


