"""Discrete Cauchy–Green coordinates (paper eq. 8), their boundary limits
(Appendix A) and their first and second derivatives (eq. 13).

Per edge ``e`` from ``a = z_e`` to ``b = z_{e+1}`` and a point ``z`` the
edge's log term is ``L_e = Log((b - z) / (a - z))``; the edge adds
``(b - z) / (b - a) * L_e`` to the coordinate of ``a`` and
``-(a - z) / (b - a) * L_e`` to that of ``b``, all over ``2 pi i``.  The
principal log of the *ratio* is right inside and outside the cage, since the
angle an edge subtends lies in (-pi, pi).

Points on the boundary get the limit from inside: on an edge's interior its
angle becomes ``+pi``; at a vertex the two adjacent edges' terms are
replaced by their joint limit ``log|A_next / A_prev| + i (2 pi - theta)``,
``theta`` the interior angle.  Points outside get the value of the same
Cauchy integral, which is holomorphic there but not barycentric (its
coordinates sum to zero).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .geometry import Cage, as_points, boundary_projection, make_cage

TWO_PI_I = 2j * np.pi
# A point this close to a vertex (relative to the cage size) is at the vertex.
VERTEX_TOL = 1e-13
# A point whose edge angle is within this of +-pi is on the edge.
ANGLE_TOL = 1e-12
# Rows per chunk: keeps each complex128 temporary near 16 MB for n = 272.
CHUNK_ENTRIES = 1 << 20


def _edge_logs(cage: Cage, z: np.ndarray):
    """Per-point, per-edge quantities for a chunk of points.

    Returns ``B`` (``z_j - z``), ``B_next`` (``z_{j+1} - z``), ``L`` (edge
    log terms, boundary-patched), the winding number of each point, and
    ``(rows, vertex)`` of the points that sit at a vertex (their two
    adjacent ``L`` are zeroed).  Written to touch each ``(m, n)`` array as
    few times as possible: this is the whole cost of a bind.
    """
    closed = np.append(cage.vertices, cage.vertices[0])
    B_closed = closed[None, :] - z[:, None]
    B, B_next = B_closed[:, :-1], B_closed[:, 1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        log_abs = np.log(np.abs(B_closed))
        prod = B_next * np.conj(B)
        angle = np.arctan2(prod.imag, prod.real)
    del prod
    # On an edge's interior the angle is +-pi; the limit from inside (left of
    # a -> b) is +pi, so only -pi needs mending.
    on_edge = angle < ANGLE_TOL - np.pi
    if on_edge.any():
        angle[on_edge] = np.pi
    L = np.empty(B.shape, dtype=np.complex128)
    np.subtract(log_abs[:, 1:], log_abs[:, :-1], out=L.real)
    L.imag = angle
    winding = angle.sum(axis=1) / (2 * np.pi)
    rows = vertex = np.zeros(0, dtype=np.intp)
    if z.size and log_abs.min() <= np.log(VERTEX_TOL * cage.scale):
        rows, vertex = np.nonzero(np.abs(B) <= VERTEX_TOL * cage.scale)
        L[rows, vertex] = 0.0
        L[rows, vertex - 1] = 0.0
        winding[rows] = 1.0
    return B, B_next, L, winding, rows, vertex


def _vertex_limits(cage: Cage, vertex: np.ndarray) -> np.ndarray:
    """Joint limit of the two adjacent edges' terms at each listed vertex."""
    A = cage.edges
    previous = cage.vertices[vertex - 1] - cage.vertices[vertex]
    following = cage.vertices[(vertex + 1) % cage.n] - cage.vertices[vertex]
    # Interior angle at the vertex, measured counter-clockwise from next to previous.
    theta = np.mod(np.angle(previous / following), 2 * np.pi)
    return np.log(np.abs(A[vertex] / A[vertex - 1])) + 1j * (2 * np.pi - theta)


def _coordinates_chunk(cage: Cage, z: np.ndarray):
    """Cauchy–Green rows (internal vertex order) and winding numbers."""
    B, B_next, L, winding, rows, vertex = _edge_logs(cage, z)
    L *= (1.0 / (cage.edges * TWO_PI_I))[None, :]
    C = B_next * L
    to_next = np.multiply(B, L, out=L)  # edge e's share of vertex e+1, negated
    C[:, 1:] -= to_next[:, :-1]
    C[:, 0] -= to_next[:, -1]
    if rows.size:
        C[rows, vertex] += _vertex_limits(cage, vertex) / TWO_PI_I
    return C, winding


def _derivative_chunk(cage: Cage, z: np.ndarray, order: int):
    """Derivative coordinates (internal vertex order) and winding numbers."""
    B, B_next, L, winding, rows, vertex = _edge_logs(cage, z)
    if rows.size:
        at = z[rows[0]]
        raise ValueError(
            f"derivative coordinates are singular at cage vertices: a point at "
            f"({at.real:.6g}, {at.imag:.6g}) sits on a cage vertex; move it off the vertex"
        )
    if order == 1:
        per_edge = L / cage.edges[None, :]
    else:
        per_edge = 1.0 / (B * B_next)
    return (np.roll(per_edge, 1, axis=1) - per_edge) / TWO_PI_I, winding


def _chunk_rows(n: int) -> int:
    return max(64, CHUNK_ENTRIES // max(n, 1))


def map_chunks(cage: Cage, z: np.ndarray, work, out: np.ndarray):
    """Fill ``out[rows]`` with ``work(z[rows], rows)`` chunk by chunk, on a few threads.

    NumPy releases the GIL inside its loops, so two threads nearly halve the
    time on two cores; each chunk owns its slice of ``out``.
    """
    step = _chunk_rows(cage.n)
    slices = [slice(s, min(s + step, z.size)) for s in range(0, z.size, step)]

    def fill(rows):
        out[rows] = work(z[rows], rows)

    workers = min(len(slices), os.cpu_count() or 1, 4)
    if workers <= 1 or len(slices) == 1:
        for rows in slices:
            fill(rows)
    else:
        with ThreadPoolExecutor(workers) as pool:
            list(pool.map(fill, slices))
    return out


def coordinates_times(cage: Cage, z: np.ndarray, right: np.ndarray | None, out: np.ndarray,
                      order: int = 0, caller_columns: bool = False, boundary_tol: float = 0.0) -> np.ndarray:
    """Fill ``out`` with ``C(z) @ right`` (or ``C(z)``); ``order`` 1 or 2 uses
    the derivative coordinates instead.  Returns each point's winding number.

    ``caller_columns`` puts the columns of ``C`` in the caller's vertex order
    chunk by chunk (no reordered copy of the whole matrix; with ``right`` the
    caller orders ``right``).  Points outside the cage but within
    ``boundary_tol`` of its boundary are moved onto it first, so that a mesh
    vertex a rounding error outside gets the boundary value, as it would
    inside.
    """
    columns = cage.order if caller_columns and right is None and cage.was_clockwise else None

    def evaluate(points):
        if order:
            C, winding = _derivative_chunk(cage, points, order)
        else:
            C, winding = _coordinates_chunk(cage, points)
        if columns is not None:
            C = C[:, columns]
        return (C if right is None else C @ right), winding

    winding = np.empty(z.size)

    def work(points, rows):
        result, winding[rows] = evaluate(points)
        return result

    map_chunks(cage, z, work, out)
    outside = np.flatnonzero(winding < 0.5) if boundary_tol > 0 else ()
    if len(outside):
        distance, nearest = boundary_projection(cage.vertices, z[outside])
        rows = outside[distance <= boundary_tol]
        if rows.size:
            out[rows], winding[rows] = evaluate(nearest[distance <= boundary_tol])
    return winding


def cauchy_green(cage, z, dtype=np.complex128) -> np.ndarray:
    """Discrete Cauchy–Green coordinates ``(m, n)`` of points ``z``.

    Inside the cage they are complex barycentric coordinates (constant and
    linear precision).  On the boundary they are the limit from inside.
    Outside they are the value of the same Cauchy integral, which is *not*
    barycentric there.  Columns follow the caller's vertex order.
    """
    cage = make_cage(cage)
    z = as_points(z, "points")
    out = np.empty((z.size, cage.n), dtype=dtype)
    coordinates_times(cage, z, None, out, caller_columns=True)
    return out


def cauchy_green_derivative(cage, z, order: int = 1, dtype=np.complex128) -> np.ndarray:
    """Coordinates ``(m, n)`` of ``g'`` (``order=1``) or ``g''`` (``order=2``).

    ``g^(order)(z) = cauchy_green_derivative(cage, z, order) @ f``.  On an
    edge's interior the limit from inside is returned; at a vertex both are
    singular and a ``ValueError`` is raised.
    """
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    cage = make_cage(cage)
    z = as_points(z, "points")
    out = np.empty((z.size, cage.n), dtype=dtype)
    coordinates_times(cage, z, None, out, order=order, caller_columns=True)
    return out
