"""Mean-value coordinates for arbitrary simple polygons (a real baseline).

Hormann & Floater, "Mean value coordinates for arbitrary planar polygons",
ACM TOG 2006.  For a point ``v`` and ``s_i = v_i - v``, ``r_i = |s_i|``,
let ``a_i`` be the *signed* angle from ``s_i`` to ``s_{i+1}``; then

    w_i = (tan(a_{i-1} / 2) + tan(a_i / 2)) / r_i,    lambda_i = w_i / sum w.

Signed angles make the coordinates valid for non-convex polygons (they may
be negative there) and well defined in the whole plane, boundary aside.

With ``D_i = s_i . s_{i+1}`` and ``2 A_i = s_i x s_{i+1}``,
``tan(a_i / 2) = 2 A_i / (r_i r_{i+1} + D_i) = (r_i r_{i+1} - D_i) / (2 A_i)``.
The first form is used where ``D_i > 0`` and the second elsewhere, so
neither cancels: a point collinear with an edge but off the segment gets
``tan = 0`` exactly rather than ``0 / 0``.  The boundary is handled
explicitly: at a vertex the unit vector, on an edge the linear interpolation
of its two endpoints (the continuous extension of the coordinates).
"""

from __future__ import annotations

import numpy as np

from ._shared import map_chunks
from .geometry import Cage, as_points, make_cage

# A point this close to a vertex (relative to the cage size) is at the vertex.
VERTEX_TOL = 1e-14
# A point whose |tan(a/2)| would exceed 1 / EDGE_TOL is on the edge.
EDGE_TOL = 1e-14


def mean_value(cage, z) -> np.ndarray:
    """Mean-value coordinates ``(m, n)`` float64 of points ``z``.

    ``cage`` is anything :func:`make_cage` accepts, in either orientation;
    columns follow the caller's vertex order.  Rows sum to one and reproduce
    linear functions.  Points outside the cage are allowed (the coordinates
    are defined there too, but are not a convex combination).
    """
    cage = make_cage(cage)
    z = as_points(z, "points")
    out = np.empty((z.size, cage.n), dtype=np.float64)
    # Reordered chunk by chunk: no (m, n) copy at the end.
    map_chunks(cage, z, lambda points, _: cage.to_caller(coordinates_chunk(cage, points)), out)
    return out


def _half_angle_tangents(s: np.ndarray, r: np.ndarray):
    """``tan(a_i / 2)`` per edge, in the stable form, and the on-edge mask.

    ``s`` are the vectors from the points to the vertices, ``r = |s|``.
    Entries of edges that contain their point are left at 0 and flagged.
    """
    s_next = np.roll(s, -1, axis=1)
    rr = r * np.roll(r, -1, axis=1)
    prod = np.conj(s) * s_next
    dot, cross = prod.real, prod.imag
    obtuse = dot <= 0
    # Where the angle is near +-pi the stable form divides by 2A; a tiny 2A
    # (relative to rr - D, which is ~2 rr there) means the point is on the edge.
    on_edge = obtuse & (np.abs(cross) <= EDGE_TOL * (rr - dot))
    numerator = np.where(obtuse, rr - dot, cross)
    denominator = np.where(obtuse, cross, rr + dot)
    denominator[on_edge] = 1.0
    tangents = numerator / denominator
    tangents[on_edge] = 0.0
    return tangents, on_edge


def coordinates_chunk(cage: Cage, z: np.ndarray) -> np.ndarray:
    """Coordinates of a chunk of points, internal (counter-clockwise) order."""
    s = cage.vertices[None, :] - z[:, None]
    r = np.abs(s)
    at_vertex = r <= VERTEX_TOL * cage.scale
    tangents, on_edge = _half_angle_tangents(s, r)
    special = at_vertex.any(axis=1) | on_edge.any(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        weights = (np.roll(tangents, 1, axis=1) + tangents) / r
        weights /= weights.sum(axis=1, keepdims=True)
    if special.any():
        rows = np.flatnonzero(special)
        weights[rows] = _boundary_rows(at_vertex[rows], on_edge[rows], r[rows])
    return weights


def _boundary_rows(at_vertex: np.ndarray, on_edge: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Rows for points on the boundary: a unit vector or an edge's interpolation.

    A vertex takes precedence over the edges that end there.
    """
    rows, n = r.shape
    out = np.zeros((rows, n))
    vertex_rows = at_vertex.any(axis=1)
    index = np.arange(rows)
    out[index[vertex_rows], np.argmax(at_vertex[vertex_rows], axis=1)] = 1.0
    edge_rows = ~vertex_rows
    if edge_rows.any():
        i = index[edge_rows]
        e = np.argmax(on_edge[edge_rows], axis=1)
        e_next = (e + 1) % n
        r_start, r_end = r[i, e], r[i, e_next]
        out[i, e] = r_end / (r_start + r_end)
        out[i, e_next] = r_start / (r_start + r_end)
    return out
