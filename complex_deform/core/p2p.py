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
"""

from __future__ import annotations

import numpy as np

from .cauchy_green import _coordinates_chunk, _derivative_chunk
from .geometry import as_points, check_distinct, check_inside, make_cage
from .sampling import boundary_samples
from .szego import least_squares

DEFAULT_SMOOTHNESS = 3e-5
DEFAULT_SAMPLES_PER_EDGE = 4


def _derivative_indices(derivative_targets, p: int) -> np.ndarray:
    if derivative_targets is None:
        return np.zeros(0, dtype=np.int64)
    index = np.asarray(derivative_targets)
    if index.dtype == bool:
        if index.shape != (p,):
            raise ValueError(f"derivative_targets: a mask needs {p} entries, got {index.shape}")
        return np.flatnonzero(index)
    if index.size and not np.issubdtype(index.dtype, np.integer):
        raise ValueError("derivative_targets: give control-point indices (ints) or a boolean mask")
    index = index.astype(np.int64).ravel()
    if index.size and (index.min() < -p or index.max() >= p):
        raise ValueError(f"derivative_targets: indices must lie in 0..{p - 1}, got {index.tolist()}")
    index = np.mod(index, p)
    if np.unique(index).size != index.size:
        raise ValueError("derivative_targets: each control point may be listed once")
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
        raise ValueError("fixed_angles: angles must be finite (NaN means Auto, the rotation is free)")
    fixed = ~np.isnan(angles)
    return fixed, np.exp(1j * angles[fixed])


def _positive_number(value, name: str, allow_zero: bool = False) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")
    return number


def _smoothness_rows(cage, samples_per_edge: int) -> np.ndarray:
    """``W^1/2 D``: second-derivative coordinates at boundary quadrature nodes."""
    samples = boundary_samples(cage, samples_per_edge)
    D, _ = _derivative_chunk(cage, samples.points, order=2)
    return np.sqrt(samples.weights)[:, None] * D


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
    smoothness = _positive_number(smoothness, "smoothness", allow_zero=True)
    derivative_weight = _positive_number(derivative_weight, "derivative_weight")
    p = controls.size
    index = _derivative_indices(derivative_targets, p)
    n = cage.n
    if p <= 1 and index.size == 0:
        N = np.ones((n, p), dtype=np.complex128)
        return N if internal_order else N[cage.order]

    position_rows, _ = _coordinates_chunk(cage, controls)
    derivative_rows, _ = _derivative_chunk(cage, controls[index], order=1)
    smooth = _smoothness_rows(cage, samples_per_edge)
    if exact:
        constraints = np.vstack([position_rows, derivative_rows])
        if constraints.shape[0] > n:
            raise ValueError(
                f"exact pins: {constraints.shape[0]} constraints but only {n} cage "
                "vertices; use fewer controls, a finer cage or turn exact pins off"
            )
        N = _pinned_solution(constraints, smooth)
    else:
        if smoothness <= 0:
            raise ValueError(
                "smoothness must be > 0 for soft constraints; "
                "use exact=True to interpolate the control points exactly"
            )
        length = cage.length
        A = np.vstack([
            position_rows,
            derivative_weight * length * derivative_rows,
            smoothness * length ** 1.5 * smooth,
        ])
        rhs = np.zeros((A.shape[0], p + index.size), dtype=np.complex128)
        rhs[:p, :p] = np.eye(p)
        rhs[p:p + index.size, p:] = derivative_weight * length * np.eye(index.size)
        N = least_squares(A, rhs)
    return N if internal_order else N[cage.order]
