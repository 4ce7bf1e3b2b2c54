"""Arc-length quadrature on a polygon's boundary (Gauss–Legendre per edge).

Gauss–Legendre nodes never fall on a vertex, which matters for the second
derivative coordinates: they are singular there.  Every sample knows its
edge and parameter, so the coordinates evaluate it on that edge by
construction (``cauchy_green.edge_logs(..., edge)``), never by testing a
rounded point against the line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import Cage
from .errors import InputError


@dataclass(frozen=True)
class BoundarySamples:
    points: np.ndarray  # (K,) complex sample points on the edges
    weights: np.ndarray  # (K,) arc-length quadrature weights
    edge: np.ndarray  # (K,) the edge each sample lies on (edge e runs from vertex e to e+1)
    t: np.ndarray  # (K,) its parameter on that edge, in (0, 1)
    n: int  # the cage's vertex count

    @property
    def H(self) -> np.ndarray:
        """(K, n) sampling matrix: piecewise-linear ``f(points) = H @ f_vertices`` (dense)."""
        n = self.n
        H = np.zeros((self.edge.size, n))
        rows = np.arange(self.edge.size)
        H[rows, self.edge] = 1.0 - self.t
        H[rows, (self.edge + 1) % n] = self.t
        return H


def samples_count(samples_per_edge) -> int:
    try:
        k = int(samples_per_edge)
    except (TypeError, ValueError):
        k = -1
    if k < 1 or k != samples_per_edge:
        raise InputError(f"samples_per_edge must be a positive whole number, got {samples_per_edge!r}")
    return k


def boundary_samples(cage: Cage, samples_per_edge: int, edges: slice = slice(None)) -> BoundarySamples:
    """Gauss–Legendre samples of every edge (or of ``edges``), in the cage's internal order."""
    k = samples_count(samples_per_edge)
    nodes, node_weights = np.polynomial.legendre.leggauss(k)
    t = 0.5 * (nodes + 1.0)  # on (0, 1)
    index = np.arange(cage.n)[edges]
    start = cage.vertices[index, None]
    edge = cage.edges[index, None]
    points = (start + t[None, :] * edge).ravel()
    weights = (np.abs(edge) * 0.5 * node_weights[None, :]).ravel()
    return BoundarySamples(points, weights, np.repeat(index, k), np.tile(t, index.size), cage.n)
