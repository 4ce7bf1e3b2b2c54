"""Szegő coordinates (paper §3.1): the Cauchy–Green map whose boundary values
fit the target polygon best in the arc-length L2 sense.

``M`` solves ``min_u sum_k w_k |C(s_k) u - H F|^2`` for every target ``F``
at once: ``M = (W^1/2 C)^+ W^1/2 H``.  The samples ``s_k`` lie on their
edges by construction (the inside branch, rows summing to 1), and the cage
is centred first so that a cage far from the origin loses no digits.

Small problems are solved by QR of the weighted matrix, never through
``C* C``, whose condition number is the square.  Large ones (more than
``QR_ENTRIES`` sample entries) never hold the sample matrix: they stream
blocks of edges into the equilibrated Gram matrix and ``C* W H`` (``H`` has
two entries a row, so that product is cheap), and then restore the two
exact properties the true ``M`` has, ``M 1 = 1`` and ``M z = z``, which
removes the squared-condition error along them.
"""

from __future__ import annotations

import numpy as np

from ._shared import CHUNK_ENTRIES, QR_ENTRIES, add_gram, exact_on, gram_solve, least_squares
from .cauchy_green_coordinates import coordinates_chunk
from .geometry import Cage, make_cage
from .sampling import boundary_samples, samples_count

DEFAULT_SAMPLES_PER_EDGE = 8
# Large cages: fewer nodes per edge, about this many samples in all (never fewer than 2 per edge).
LARGE_CAGE_SAMPLES = 4096
def default_samples_per_edge(n: int) -> int:
    """8 Gauss nodes per edge, fewer on large cages (the fit needs about 2 per vertex, the cost grows with the count)."""
    return int(np.clip(LARGE_CAGE_SAMPLES // max(n, 1), 2, DEFAULT_SAMPLES_PER_EDGE))


def work_bytes(n: int, samples_per_edge=None) -> int:
    """Peak bytes of the correction's intermediates for an ``n``-vertex cage."""
    k = default_samples_per_edge(n) if samples_per_edge is None else samples_count(samples_per_edge)
    entries = n * k * n
    if entries <= QR_ENTRIES:
        return 5 * 16 * entries  # A, the weighted H, [A | H] and its QR workspace
    return 5 * 16 * n * n + 6 * 16 * CHUNK_ENTRIES  # Gram, its Hermitian copy and LU, C* W H, M; block temporaries


def _edge_blocks(cage: Cage, k: int):
    """Slices of edges whose samples make blocks of about ``CHUNK_ENTRIES`` entries."""
    step = max(1, CHUNK_ENTRIES // (k * cage.n))
    return [slice(s, min(s + step, cage.n)) for s in range(0, cage.n, step)]


def _weighted_rows(cage: Cage, k: int, edges=slice(None)):
    samples = boundary_samples(cage, k, edges)
    C, _ = coordinates_chunk(cage, samples.points, samples.edge)
    root_w = np.sqrt(samples.weights)
    return samples, root_w[:, None] * C, root_w


def _exact_qr(cage: Cage, k: int) -> np.ndarray:
    samples, A, root_w = _weighted_rows(cage, k)
    return _exactly_barycentric(cage, least_squares(A, root_w[:, None] * samples.H))


def _exactly_barycentric(cage: Cage, M: np.ndarray) -> np.ndarray:
    """The true M has M 1 = 1 and M z = z; a solve meets them only to its conditioning (2.4e-9 on a
    thin 244-point comb whose fit has condition number 3e9: fuzz case 3937), so they are restored."""
    V = np.stack([np.ones(cage.n, complex), cage.vertices], axis=1)
    return exact_on(M, V, V)


def _streamed(cage: Cage, k: int) -> np.ndarray:
    n = cage.n
    G = np.zeros((n, n), dtype=np.complex128, order="F")
    CWH = np.zeros((n, n), dtype=np.complex128)  # rows: coordinates, columns: vertices of H
    for edges in _edge_blocks(cage, k):
        samples, A, root_w = _weighted_rows(cage, k, edges)
        add_gram(G, A)
        # H's two entries a row: (1 - t) on the edge's start, t on its end.
        per_edge = A.conj().reshape(-1, k, n) * root_w.reshape(-1, k, 1)
        t = samples.t.reshape(-1, k, 1)
        start = np.arange(n)[edges]
        CWH[:, start] += ((1.0 - t) * per_edge).sum(axis=1).T
        CWH[:, (start + 1) % n] += (t * per_edge).sum(axis=1).T
        del A, per_edge
    M = gram_solve(G, CWH)
    del G, CWH
    return _exactly_barycentric(cage, M)  # (the Gram route loses them first)


def szego_correction(cage, samples_per_edge=None, internal_order: bool = False) -> np.ndarray:
    """The ``(n, n)`` Szegő correction matrix ``M``.

    ``cauchy_green(cage, z) @ M`` are the Szegő coordinates; rows and columns
    follow the caller's vertex order (``internal_order=True`` keeps the
    counter-clockwise order used inside the core).  ``samples_per_edge``
    defaults to 8 Gauss nodes per edge, fewer on cages of more than 512 points.
    """
    cage = make_cage(cage)
    k = default_samples_per_edge(cage.n) if samples_per_edge is None else samples_count(samples_per_edge)
    centred = cage.centred()
    M = _exact_qr(centred, k) if cage.n * k * cage.n <= QR_ENTRIES else _streamed(centred, k)
    if internal_order:
        return M
    return M[cage.order][:, cage.order]
