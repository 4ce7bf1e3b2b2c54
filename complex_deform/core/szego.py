"""Szegő coordinates (paper §3.1): the Cauchy–Green map whose boundary values
fit the target polygon best in the arc-length L2 sense.

``M`` solves ``min_u sum_k w_k |C(s_k) u - H F|^2`` for every target ``F``
at once: ``M = (W^1/2 C)^+ W^1/2 H``.  It is computed by QR of the weighted
matrix, never through ``C* C``, whose condition number is the square.
"""

from __future__ import annotations

import numpy as np

from .cauchy_green import _coordinates_chunk
from .geometry import make_cage
from .sampling import boundary_samples

DEFAULT_SAMPLES_PER_EDGE = 8


def least_squares(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A^+ B`` for a tall, full-column-rank ``A`` by reduced QR."""
    Q, R = np.linalg.qr(A)
    return np.linalg.solve(R, Q.conj().T @ B)


def szego_correction(cage, samples_per_edge: int = DEFAULT_SAMPLES_PER_EDGE,
                     internal_order: bool = False) -> np.ndarray:
    """The ``(n, n)`` Szegő correction matrix ``M``.

    ``cauchy_green(cage, z) @ M`` are the Szegő coordinates; rows and columns
    follow the caller's vertex order (``internal_order=True`` keeps the
    counter-clockwise order used inside the core).
    """
    cage = make_cage(cage)
    samples = boundary_samples(cage, samples_per_edge)
    C, _ = _coordinates_chunk(cage, samples.points)
    root_w = np.sqrt(samples.weights)[:, None]
    M = least_squares(root_w * C, root_w * samples.H)
    if internal_order:
        return M
    return M[cage.order][:, cage.order]
