"""Arc-length quadrature on a polygon's boundary (Gauss–Legendre per edge).

Gauss–Legendre nodes never fall on a vertex, which matters for the second
derivative coordinates: they are singular there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import Cage


@dataclass(frozen=True)
class BoundarySamples:
    points: np.ndarray  # (K,) complex sample points on the edges
    weights: np.ndarray  # (K,) arc-length quadrature weights
    H: np.ndarray  # (K, n) sampling matrix: piecewise-linear f(points) = H @ f_vertices


def boundary_samples(cage: Cage, samples_per_edge: int) -> BoundarySamples:
    """Gauss–Legendre samples of every edge, in the cage's internal order."""
    k = int(samples_per_edge)
    if k < 1 or k != samples_per_edge:
        raise ValueError(f"samples_per_edge must be a positive whole number, got {samples_per_edge!r}")
    nodes, node_weights = np.polynomial.legendre.leggauss(k)
    t = 0.5 * (nodes + 1.0)  # on (0, 1)
    n = cage.n
    start = cage.vertices[:, None]
    edge = cage.edges[:, None]
    points = (start + t[None, :] * edge).ravel()
    weights = (np.abs(edge) * 0.5 * node_weights[None, :]).ravel()
    rows = np.arange(n * k)
    edge_index = np.repeat(np.arange(n), k)
    tt = np.tile(t, n)
    H = np.zeros((n * k, n))
    H[rows, edge_index] = 1.0 - tt
    H[rows, (edge_index + 1) % n] = tt
    return BoundarySamples(points, weights, H)
