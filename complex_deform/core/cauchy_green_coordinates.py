"""Discrete Cauchy–Green coordinates (paper eq. 8), their boundary limits
(Appendix A) and their first and second derivatives (eq. 13).

Per edge ``e`` from ``a = z_e`` to ``b = z_{e+1}`` and a point ``z`` the
edge's log term is ``L_e = Log((b - z) / (a - z))``; the edge adds
``(b - z) / (b - a) * L_e`` to the coordinate of ``a`` and
``-(a - z) / (b - a) * L_e`` to that of ``b``, all over ``2 pi i``.  The
principal log of the *ratio* is right inside and outside the cage, since the
angle an edge subtends lies in (-pi, pi).

Points on the boundary get the limit from inside.  One policy decides who is
on it: a point within ``geometry.BOUNDARY_TOL`` times the cage size of an
edge.  Such a point that the angle sum puts outside gets the inside branch
continued across its nearest edge (that edge's angle plus ``2 pi``), so its
angles total ``2 pi`` and it keeps constant and linear precision exactly;
boundary samples (Szegő, P2P) name their edge and get that branch by
construction.  Exactly at a vertex the two adjacent edges' terms are
replaced by their joint limit ``log|A_next / A_prev| + i (2 pi - theta)``,
``theta`` the interior angle.  Points outside get the value of the same
Cauchy integral, which is holomorphic there but not barycentric (its
coordinates sum to zero).
"""

from __future__ import annotations

import numpy as np

from .geometry import BOUNDARY_TOL, Cage, as_points, make_cage, project_onto_segments
from ._shared import map_chunks
from .errors import InputError

TWO_PI_I = 2j * np.pi
def _raw_angles(cage: Cage, z: np.ndarray):
    """``z_j - z`` over the closed vertex list, their log moduli, and each edge's angle."""
    closed = np.append(cage.vertices, cage.vertices[0])
    B_closed = closed[None, :] - z[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        log_abs = np.log(np.abs(B_closed))
        prod = B_closed[:, 1:] * np.conj(B_closed[:, :-1])
        angle = np.arctan2(prod.imag, prod.real)
    return B_closed, log_abs, angle


def _on_the_boundary(cage: Cage, z: np.ndarray, rows: np.ndarray):
    """Of ``z[rows]``, those within ``BOUNDARY_TOL`` of an edge: their rows, nearest
    edge, and foot point on it (``a + t (b - a)``, on that edge by construction)."""
    a, b = cage.vertices[None, :], np.roll(cage.vertices, -1)[None, :]
    found = [(rows[:0], rows[:0], z[:0])]
    for start in range(0, rows.size, 4096):
        chunk = rows[start:start + 4096]
        _, foot = project_onto_segments(z[chunk, None], a, b)
        gap = np.abs(z[chunk, None] - foot)
        nearest = gap.argmin(axis=1)
        pick = np.arange(chunk.size), nearest
        near = gap[pick] <= BOUNDARY_TOL * cage.scale
        found.append((chunk[near], nearest[near], foot[pick][near]))
    return (np.concatenate(parts) for parts in zip(*found))


def edge_logs(cage: Cage, z: np.ndarray, edge: np.ndarray | None = None):
    """Per-point, per-edge quantities for a chunk of points.

    Returns ``B`` (``z_j - z``), ``B_next`` (``z_{j+1} - z``), ``L`` (edge
    log terms, boundary-patched), the winding number of each point, and
    ``(rows, vertex)`` of the points that sit exactly on a vertex (their two
    adjacent ``L`` are zeroed).

    ``edge`` says that point ``k`` lies on edge ``edge[k]`` by construction
    (boundary samples): that edge's angle is then the one that makes the
    total ``2 pi``, the limit from inside, with no floating-point test.
    Without it, points the angle sum puts outside but within
    ``BOUNDARY_TOL`` of the boundary are moved to their foot point on the
    nearest edge and evaluated the same way.  Written to touch each
    ``(m, n)`` array as few times as possible: this is the whole cost of a
    bind.
    """
    # Only differences enter, so centring changes no value, but a point moved onto its edge
    # (the foot a + t (b - a)) then keeps its digits on a cage far from the origin.
    centre = cage.centre
    if centre:
        cage, z = cage.centred(), z - centre
    if edge is not None:
        B_closed, log_abs, angle = _sample_logs(cage, z, edge)
        winding = np.ones(z.size)
    else:
        B_closed, log_abs, angle = _raw_angles(cage, z)
        winding = angle.sum(axis=1) / (2 * np.pi)
        vertex_rows = np.isneginf(log_abs).any(axis=1)
        rows, nearest, foot = _on_the_boundary(cage, z, np.flatnonzero((winding < 0.5) & ~vertex_rows))
        if rows.size:
            B_closed[rows], log_abs[rows], angle[rows] = _sample_logs(cage, foot, nearest)
            winding[rows] = 1.0
        winding[vertex_rows] = 1.0  # exactly at a vertex: the joint limit below
    B, B_next = B_closed[:, :-1], B_closed[:, 1:]
    L = np.empty(B.shape, dtype=np.complex128)
    np.subtract(log_abs[:, 1:], log_abs[:, :-1], out=L.real)
    L.imag = angle
    rows = vertex = np.zeros(0, dtype=np.intp)
    if z.size and np.isneginf(log_abs.min()):
        rows, vertex = np.nonzero(B == 0)
        L[rows, vertex] = 0.0
        L[rows, vertex - 1] = 0.0
    return B, B_next, L, winding, rows, vertex


def _sample_logs(cage: Cage, z: np.ndarray, edge: np.ndarray):
    """``_raw_angles`` of points on ``edge`` by construction, with the inside branch."""
    B_closed, log_abs, angle = _raw_angles(cage, z)
    winding = angle.sum(axis=1) / (2 * np.pi)
    angle[np.arange(z.size), edge] += 2 * np.pi * (1.0 - winding)
    return B_closed, log_abs, angle


def vertex_limits(cage: Cage, vertex: np.ndarray) -> np.ndarray:
    """Joint limit of the two adjacent edges' terms at each listed vertex."""
    A = cage.edges
    previous = cage.vertices[vertex - 1] - cage.vertices[vertex]
    following = cage.vertices[(vertex + 1) % cage.n] - cage.vertices[vertex]
    # Interior angle at the vertex, measured counter-clockwise from next to previous.
    theta = np.mod(np.angle(previous / following), 2 * np.pi)
    return np.log(np.abs(A[vertex] / A[vertex - 1])) + 1j * (2 * np.pi - theta)


def coordinates_chunk(cage: Cage, z: np.ndarray, edge: np.ndarray | None = None):
    """Cauchy–Green rows (internal vertex order) and winding numbers (``edge``: see edge_logs)."""
    B, B_next, L, winding, rows, vertex = edge_logs(cage, z, edge)
    L *= (1.0 / (cage.edges * TWO_PI_I))[None, :]
    C = B_next * L
    to_next = np.multiply(B, L, out=L)  # edge e's share of vertex e+1, negated
    C[:, 1:] -= to_next[:, :-1]
    C[:, 0] -= to_next[:, -1]
    if rows.size:
        C[rows, vertex] += vertex_limits(cage, vertex) / TWO_PI_I
    return C, winding


def derivative_chunk(cage: Cage, z: np.ndarray, order: int, edge: np.ndarray | None = None):
    """Derivative coordinates (internal vertex order) and winding numbers."""
    near = np.abs(cage.vertices[None, :] - z[:, None]) <= BOUNDARY_TOL * cage.scale
    if near.any():
        at = z[np.nonzero(near)[0][0]]
        raise InputError(
            f"derivative coordinates are singular at cage vertices: a point at "
            f"({at.real:.6g}, {at.imag:.6g}) sits on a cage vertex; move it off the vertex"
        )
    B, B_next, L, winding, rows, vertex = edge_logs(cage, z, edge)
    if order == 1:
        per_edge = L / cage.edges[None, :]
    else:
        per_edge = 1.0 / (B * B_next)
    return (np.roll(per_edge, 1, axis=1) - per_edge) / TWO_PI_I, winding


def coordinates_times(cage: Cage, z: np.ndarray, right: np.ndarray | None, out: np.ndarray,
                      order: int = 0, caller_columns: bool = False, finish=None) -> np.ndarray:
    """Fill ``out`` with ``C(z) @ right`` (or ``C(z)``); ``order`` 1 or 2 uses
    the derivative coordinates instead.  Returns each point's winding number
    (1 inside and on the boundary by the ``BOUNDARY_TOL`` policy, 0 outside).

    ``caller_columns`` puts the columns of ``C`` in the caller's vertex order
    chunk by chunk (no reordered copy of the whole matrix; with ``right`` the
    caller orders ``right``, or ``finish`` does).  ``finish(C, product)``, if
    given, returns each chunk's product as it is to be stored.
    """
    columns = cage.order if caller_columns and right is None and cage.reordered else None
    winding = np.empty(z.size)

    def work(points, rows):
        if order:
            C, winding[rows] = derivative_chunk(cage, points, order)
        else:
            C, winding[rows] = coordinates_chunk(cage, points)
        if columns is not None:
            C = C[:, columns]
        product = C if right is None else C @ right
        return product if finish is None else finish(C, product)

    map_chunks(cage, z, work, out)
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
        raise InputError(f"order must be 1 or 2, got {order!r}")
    cage = make_cage(cage)
    z = as_points(z, "points")
    out = np.empty((z.size, cage.n), dtype=dtype)
    coordinates_times(cage, z, None, out, order=order, caller_columns=True)
    return out
