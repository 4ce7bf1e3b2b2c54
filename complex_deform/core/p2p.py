"""Point-to-point Cauchy–Green coordinates (paper §3.2) with hard pins and
derivative constraints.

A virtual cage ``u`` is chosen so that ``g = C u`` meets the control targets
and is smooth on the boundary::

    min_u  sum_k |g(r_k) - f_k|^2  +  mu^2 sum_k |g'(r_k) - tau_k|^2
           + lambda'^2  integral_S |g''|^2 ds

``u = N [f; tau]``.  Scale-free parameters: under ``z -> s z`` the position
term scales by ``s^2``, the smoothness integral by ``1/s`` and the
derivative term not at all, so ``lambda' = smoothness * L^(3/2)`` and
``mu = derivative_weight * L`` with ``L = sqrt(area)``.

``exact=True`` instead minimises the smoothness term subject to meeting every
constraint exactly (null-space method).

The boundary samples lie on their edges by construction and the cage is
centred first.  On large cages (more than ``szego.QR_ENTRIES`` sample
entries) the smoothness rows are never held whole: their Gram matrix is
streamed block by block and the soft problem solved from it (equilibrated),
the exact one from its KKT system with one refinement step.
"""

from __future__ import annotations

import numpy as np

from ._shared import CHUNK_ENTRIES, QR_ENTRIES, add_gram, exact_on, gram_solve, least_squares, positive_number
from .cauchy_green_coordinates import coordinates_chunk, derivative_chunk
from .geometry import Cage, as_points, check_distinct, check_inside, make_cage
from .sampling import boundary_samples, samples_count
from .errors import InputError

DEFAULT_SMOOTHNESS = 3e-5
DEFAULT_SAMPLES_PER_EDGE = 4


def derivative_indices(derivative_targets, p: int) -> np.ndarray:
    if derivative_targets is None:
        return np.zeros(0, dtype=np.int64)
    index = np.asarray(derivative_targets)
    if index.dtype == bool:
        if index.shape != (p,):
            raise InputError(f"derivative_targets: a mask needs {p} entries, got {index.shape}")
        return np.flatnonzero(index)
    if index.size and not np.issubdtype(index.dtype, np.integer):
        raise InputError("derivative_targets: give control-point indices (ints) or a boolean mask")
    index = index.astype(np.int64).ravel()
    if index.size and (index.min() < -p or index.max() >= p):
        raise InputError(f"derivative_targets: indices must lie in 0..{p - 1}, got {index.tolist()}")
    index = np.mod(index, p)
    if np.unique(index).size != index.size:
        raise InputError("derivative_targets: each control point may be listed once")
    return index


def fixed_rotations(fixed_angles):
    """Per-control rotation settings as ``(derivative_targets, derivatives)``.

    ``fixed_angles[k]`` is the angle (radians, about the plane normal) that
    control ``k`` imposes, or NaN for Auto: the map chooses the rotation
    there, so an unrotated control in Auto pins no angle.  Bind with the
    returned boolean mask and pass the unit derivatives to ``deform``.
    """
    angles = np.asarray(fixed_angles, dtype=np.float64).ravel()
    if np.isinf(angles).any():
        raise InputError("fixed_angles: angles must be finite (NaN means Auto, the rotation is free)")
    fixed = ~np.isnan(angles)
    return fixed, np.exp(1j * angles[fixed])


def smoothness_rows(cage, samples_per_edge: int, edges=slice(None)) -> np.ndarray:
    """``W^1/2 D``: second-derivative coordinates at boundary quadrature nodes (on their
    edges by construction)."""
    samples = boundary_samples(cage, samples_per_edge, edges)
    D, _ = derivative_chunk(cage, samples.points, order=2, edge=samples.edge)
    return np.sqrt(samples.weights)[:, None] * D


def _smoothness_gram(cage: Cage, samples_per_edge: int) -> np.ndarray:
    """``D* W D`` streamed over blocks of edges (lower triangle), never the whole ``D``."""
    n = cage.n
    G = np.zeros((n, n), dtype=np.complex128, order="F")
    step = max(1, CHUNK_ENTRIES // (samples_per_edge * n))
    for start in range(0, n, step):
        add_gram(G, smoothness_rows(cage, samples_per_edge, slice(start, start + step)))
    return G


def work_bytes(n: int, constraints: int, samples_per_edge: int = DEFAULT_SAMPLES_PER_EDGE) -> int:
    """Peak bytes of the correction's intermediates for an ``n``-vertex cage."""
    k = samples_count(samples_per_edge)
    if n * k * n <= QR_ENTRIES:
        return 4 * 16 * (n * k + constraints) * (n + constraints) + 2 * 16 * n * n
    return 4 * 16 * (n + constraints) ** 2 + 6 * 16 * CHUNK_ENTRIES  # Gram, system, its LU; blocks


def _pinned_solution(E: np.ndarray, S: np.ndarray) -> np.ndarray:
    """``N`` with ``E N = I`` that minimises ``|S N|`` column by column."""
    c, n = E.shape
    Q, R = np.linalg.qr(E.conj().T, mode="complete")
    Q1, Q2 = Q[:, :c], Q[:, c:]
    particular = Q1 @ np.linalg.inv(R[:c, :c].conj().T)
    if Q2.shape[1] == 0:
        return particular
    correction = least_squares(S @ Q2, S @ particular)
    return particular - Q2 @ correction


def p2p_correction(
    cage,
    control_points,
    smoothness: float = DEFAULT_SMOOTHNESS,
    samples_per_edge: int = DEFAULT_SAMPLES_PER_EDGE,
    exact: bool = False,
    derivative_targets=None,
    derivative_weight: float = 1.0,
    internal_order: bool = False,
) -> np.ndarray:
    """The ``(n, p + q)`` P2P correction matrix ``N``.

    ``cauchy_green(cage, z) @ N`` are the P2P coordinates: the first ``p``
    columns weigh the control targets, the last ``q`` the derivative targets
    ``g'(r_k) = s exp(i theta)`` of the control points listed in
    ``derivative_targets`` (indices or a boolean mask), in that order.

    With no control point ``N`` is empty; with one and no derivative target
    the only linear answer is the constant coordinate (``N`` = ones), so a
    lone control point moves everything onto its target: ``bind`` adds the
    rest offset that turns this into the translation a user expects.
    """
    cage = make_cage(cage)
    controls = as_points(control_points, "control_points")
    check_distinct(controls, cage.scale, "control_points")
    check_inside(cage, controls, "control_points")
    smoothness = positive_number(smoothness, "smoothness", allow_zero=True)
    derivative_weight = positive_number(derivative_weight, "derivative_weight")
    samples_per_edge = samples_count(samples_per_edge)
    p = controls.size
    index = derivative_indices(derivative_targets, p)
    n = cage.n
    if p <= 1 and index.size == 0:
        N = np.ones((n, p), dtype=np.complex128)
        return N if internal_order else N[cage.order]

    # The coordinates only see differences: centred, a cage far from the origin loses no digits.
    centre = cage.centre
    cage, controls = cage.centred(), controls - centre
    position_rows, _ = coordinates_chunk(cage, controls)
    derivative_rows, _ = derivative_chunk(cage, controls[index], order=1)
    streamed = n * samples_per_edge * n > QR_ENTRIES
    if exact:
        N = _exact_correction(cage, controls, position_rows, derivative_rows, samples_per_edge, streamed)
    else:
        N = _soft_correction(cage, controls, position_rows, derivative_rows, smoothness, derivative_weight,
                             samples_per_edge, streamed)
    return N if internal_order else N[cage.order]


def _exact_correction(cage: Cage, controls, position_rows, derivative_rows, samples_per_edge: int, streamed: bool):
    """Exact pins: the smoothest map that meets every position and derivative target."""
    constraints = np.vstack([position_rows, derivative_rows])
    if constraints.shape[0] > cage.n:
        raise InputError(
            f"exact pins: {constraints.shape[0]} constraints but only {cage.n} cage "
            "vertices; use fewer controls, a finer cage or turn Exact Pins off"
        )
    if streamed:
        N = _pinned_gram(constraints, _smoothness_gram(cage, samples_per_edge))
    else:
        N = _pinned_solution(constraints, smoothness_rows(cage, samples_per_edge))
    return _keeps_the_identity(N, cage, controls)


def _soft_correction(cage: Cage, controls, position_rows, derivative_rows, smoothness: float,
                     derivative_weight: float, samples_per_edge: int, streamed: bool):
    """Soft pins: the least squares of the position, derivative and (scale-free) smoothness terms."""
    if smoothness <= 0:
        raise InputError(
            "smoothness must be > 0 for soft constraints; "
            "use exact=True to interpolate the control points exactly"
        )
    p, q, n = position_rows.shape[0], derivative_rows.shape[0], cage.n
    length = cage.length
    mu, lam = derivative_weight * length, smoothness * length ** 1.5
    if streamed:
        G = lam ** 2 * _smoothness_gram(cage, samples_per_edge)
        G += np.tril(position_rows.conj().T @ position_rows)
        G += np.tril(mu ** 2 * (derivative_rows.conj().T @ derivative_rows))
        rhs = np.hstack([position_rows.conj().T, mu ** 2 * derivative_rows.conj().T])
        N = gram_solve(G, rhs)
    else:
        A = np.vstack([position_rows, mu * derivative_rows, lam * smoothness_rows(cage, samples_per_edge)])
        rhs = np.zeros((A.shape[0], p + q), dtype=np.complex128)
        rhs[:p, :p] = np.eye(p)
        rhs[p:p + q, p:] = mu * np.eye(q)
        N = least_squares(A, rhs)
    return _keeps_the_identity(N, cage, controls)


def _keeps_the_identity(N, cage: Cage, controls):
    """Constants and the identity map cost no smoothness and meet every position target: the true N
    keeps them exactly, a solve only to its conditioning (1.2e-9 on a thin spiral, 1.7e-9 with exact
    pins on a 149-gon: fuzz cases 503, 9730), so they are restored by the least change.  One control:
    only the constant (its identity condition is on the derivative column)."""
    p = controls.size
    kept = 2 if p > 1 else 1
    moved = np.stack([np.ones(p, complex), controls], axis=1)[:, :kept]
    still = np.stack([np.ones(cage.n, complex), cage.vertices - N[:, p:].sum(axis=1)], axis=1)[:, :kept]
    N[:, :p] = exact_on(N[:, :p], moved, still)
    return N


def _pinned_gram(E: np.ndarray, G: np.ndarray) -> np.ndarray:
    """``N`` with ``E N = I`` minimising ``N* G N`` (``G``'s lower triangle filled): the
    equilibrated KKT system, with one step of refinement on its true residual."""
    c, n = E.shape
    kkt = np.zeros((n + c, n + c), dtype=np.complex128)
    kkt[:n, :n] = np.tril(G) + np.tril(G, -1).conj().T
    kkt[:n, n:] = E.conj().T
    kkt[n:, :n] = E
    scale = np.ones(n + c)
    scale[:n] = 1.0 / np.sqrt(np.maximum(kkt.diagonal()[:n].real, np.abs(E).max(axis=0) ** 2))
    scale[n:] = 1.0 / np.abs(E * scale[None, :n]).max(axis=1)
    kkt *= scale[:, None]
    kkt *= scale[None, :]
    rhs = np.zeros((n + c, c), dtype=np.complex128)
    rhs[n:] = scale[n:, None] * np.eye(c)
    x = np.linalg.solve(kkt, rhs)
    x += np.linalg.solve(kkt, rhs - kkt @ x)
    return (scale[:, None] * x)[:n]
