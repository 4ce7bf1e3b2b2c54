"""Moving least squares deformations (Schaefer, McPhail, Warren 2006), baselines.

At each point ``v`` the weights are ``w_i = |p_i - v|^(-2 alpha)`` for the
control points ``p_i``, with centroids ``p* = sum w_i p_i / sum w_i`` and
``q*`` likewise for the targets, ``p^_i = p_i - p*``.

* Similarity, in complex form: ``f(v) = q* + a (v - p*)`` with
  ``a = sum w_i conj(p^_i) q_i / mu``, ``mu = sum w_i |p^_i|^2`` (the
  ``q*`` in ``q^_i`` drops out since ``sum w_i p^_i = 0``).  It is linear in
  the targets: ``f(v) = sum_j c_j(v) q_j`` with complex
  ``c_j = w_j (1 / sum w + (v - p*) conj(p^_j) / mu)``.
* Affine: ``f(v) = q* + (v - p*) M^-1 sum_j w_j p^_j^T q^_j`` with the real
  2 x 2 ``M = sum w_i p^_i^T p^_i``; linear in the targets with *real*
  scalar weights ``A_j = w_j ((v - p*) M^-1 p^_j^T + 1 / sum w)``.
* Rigid: the similarity's ``a (v - p*)`` rescaled to length ``|v - p*|``;
  not linear in the targets, so :class:`RigidMLS` precomputes two matrices.

The weights are divided by their largest value per point, which changes
nothing (every formula is homogeneous in them) but keeps them finite next to
a control point; a point that coincides with one gets a unit row.  One
control point cannot define a similarity or affine map: ``mls`` then returns
the constant coordinate (a column of ones), and the caller that wants a
translation adds ``v - p_1`` itself; :class:`RigidMLS` translates.
"""

from __future__ import annotations

import numpy as np

from .cauchy_green import _chunk_rows
from .geometry import COINCIDENT_TOL, as_points, check_distinct, polygon_scale

KINDS = ("similarity", "affine")
# A point this close to a control point (relative to the extent of the
# control points and the points) is on it.
SNAP_TOL = 1e-12


def mls(control_points, z, kind: str = "similarity", alpha: float = 1.0) -> np.ndarray:
    """MLS coordinates ``(m, p)``: ``f(v) = coords @ targets``.

    ``kind="similarity"`` gives complex coordinates (targets complex);
    ``kind="affine"`` gives real ones (``coords @ targets`` for complex
    targets, or for their x and y separately).
    """
    if kind not in KINDS:
        hint = "; rigid MLS is not linear in the targets: use RigidMLS" if kind == "rigid" else ""
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}{hint}")
    z = as_points(z, "points")
    controls, scale = _check_controls(control_points, z)
    alpha = _check_alpha(alpha)
    dtype = np.complex128 if kind == "similarity" else np.float64
    if controls.size == 1:
        return np.ones((z.size, 1), dtype=dtype)
    if kind == "affine":
        _check_not_collinear(controls)
    coefficients = _similarity_chunk if kind == "similarity" else _affine_chunk
    out = np.empty((z.size, controls.size), dtype=dtype)
    for rows in _row_chunks(z.size, controls.size):
        fit = _Fit(controls, z[rows], alpha, scale)
        out[rows] = fit.interpolate(coefficients(fit))
    return out


class RigidMLS:
    """Rigid MLS for fixed points and control points, ready for many frames.

    Per point it stores ``R_j = w_j conj(p^_j) (v - p*)``, so that
    ``sum_j R_j q_j = a(v) (v - p*) mu``, the normalised weights
    ``w_j / sum w`` for ``q*``, and ``v - p*``.  A frame is two matrix-vector
    products and ``f = q* + |v - p*| u / |u|`` with ``u = R q``.  Where ``u``
    vanishes (one control point; all targets equal) the rotation is
    undefined and none is applied: ``f = q* + (v - p*)``, so one control
    point gives a pure translation.
    """

    def __init__(self, control_points, z, alpha: float = 1.0, dtype=np.complex64):
        dtype = np.dtype(dtype)
        if dtype not in (np.complex64, np.complex128):
            raise ValueError(f"dtype must be complex64 or complex128, got {dtype}")
        real_dtype = np.float32 if dtype == np.complex64 else np.float64
        z = as_points(z, "points")
        self.control_points, scale = _check_controls(control_points, z)
        alpha = _check_alpha(alpha)
        p = self.control_points.size
        self.dtype = dtype
        self._rotation = np.empty((z.size, p), dtype=dtype)
        self._centroid = np.empty((z.size, p), dtype=real_dtype)
        self._offset = np.empty(z.size, dtype=dtype)
        for rows in _row_chunks(z.size, p):
            fit = _Fit(self.control_points, z[rows], alpha, scale)
            rotation = fit.weights * np.conj(fit.centred) * fit.offset[:, None]
            rotation[fit.snapped] = 0.0
            self._rotation[rows] = rotation
            self._centroid[rows] = fit.interpolate(fit.weights / fit.total[:, None])
            self._offset[rows] = fit.offset

    @property
    def nbytes(self) -> int:
        return self._rotation.nbytes + self._centroid.nbytes + self._offset.nbytes

    def deform(self, targets) -> np.ndarray:
        """Deformed points ``(m,)`` for one target position per control point."""
        q = as_points(targets, "targets")
        if q.size != self.control_points.size:
            raise ValueError(
                f"targets: expected {self.control_points.size} value(s), one per "
                f"control point, got {q.size}"
            )
        # The rotation columns sum to zero and the centroid rows to one, so
        # shifting the targets by their mean is exact and spares float32
        # the cancellation of large coordinates.
        mean = q.mean()
        shifted = q - mean
        u = self._rotation @ shifted.astype(self.dtype)
        xy = self._centroid @ np.stack([shifted.real, shifted.imag], axis=1).astype(self._centroid.dtype)
        centre = xy[:, 0] + 1j * xy[:, 1] + mean
        length = np.abs(u)
        turning = length > 0
        radius = np.abs(self._offset)
        arm = self._offset.astype(np.complex128)
        arm[turning] = u[turning] * (radius[turning] / length[turning])
        return (centre + arm).astype(self.dtype)


class _Fit:
    """Per-point weights and centred positions for a chunk of points.

    ``weights`` are divided by their row maximum; ``centred`` holds
    ``p_i - p*`` and ``offset`` ``v - p*``; ``snapped`` marks points on a
    control point, ``nearest`` the closest control point of each.
    """

    def __init__(self, controls: np.ndarray, z: np.ndarray, alpha: float, scale: float):
        distance = np.abs(controls[None, :] - z[:, None])
        self.nearest = np.argmin(distance, axis=1)
        closest = distance[np.arange(z.size), self.nearest]
        self.snapped = closest <= SNAP_TOL * scale
        with np.errstate(divide="ignore", invalid="ignore"):
            weights = (closest[:, None] / distance) ** (2 * alpha)
        weights[self.snapped] = 0.0
        weights[self.snapped, self.nearest[self.snapped]] = 1.0
        self.weights = weights
        self.total = weights.sum(axis=1)
        # Measure from the nearest control point: next to it the centroid is
        # within rounding of it, and p^ = p - p* would lose all its digits.
        anchor = controls[self.nearest]
        relative = controls[None, :] - anchor[:, None]
        shift = np.sum(weights * relative, axis=1) / self.total
        self.centred = relative - shift[:, None]
        self.offset = (z - anchor) - shift

    def interpolate(self, coefficients: np.ndarray) -> np.ndarray:
        """Give snapped points, and any whose fit under- or overflowed, a unit row."""
        bad = self.snapped | ~np.isfinite(coefficients).all(axis=1)
        if bad.any():
            coefficients[bad] = 0.0
            coefficients[bad, self.nearest[bad]] = 1.0
        return coefficients


def _similarity_chunk(fit: _Fit) -> np.ndarray:
    """``c_j = w_j (1 / sum w + (v - p*) conj(p^_j) / mu)``."""
    mu = np.sum(fit.weights * np.abs(fit.centred) ** 2, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return fit.weights * (
            1.0 / fit.total[:, None] + (fit.offset / mu)[:, None] * np.conj(fit.centred)
        )


def _affine_chunk(fit: _Fit) -> np.ndarray:
    """``A_j = w_j ((v - p*) M^-1 p^_j^T + 1 / sum w)`` with the 2 x 2 inverse written out."""
    x, y = fit.centred.real, fit.centred.imag
    w = fit.weights
    mxx, mxy, myy = np.sum(w * x * x, 1), np.sum(w * x * y, 1), np.sum(w * y * y, 1)
    det = mxx * myy - mxy * mxy
    ux, uy = fit.offset.real, fit.offset.imag
    with np.errstate(divide="ignore", invalid="ignore"):
        gx = (ux * myy - uy * mxy) / det
        gy = (uy * mxx - ux * mxy) / det
        return w * (gx[:, None] * x + gy[:, None] * y + 1.0 / fit.total[:, None])


def _check_controls(control_points, z: np.ndarray):
    """The control points, checked, and the length tolerances are relative to.

    The length is the extent of the control points and the points together,
    as in ``bind``, so that two control points cannot pass for distinct just
    because they are the only two.
    """
    controls = as_points(control_points, "control_points")
    if controls.size == 0:
        raise ValueError("control_points: MLS needs at least one control point")
    scale = polygon_scale(np.concatenate([controls, z]))
    check_distinct(controls, scale, "control_points")
    return controls, scale


def _check_alpha(alpha) -> float:
    try:
        value = float(alpha)
    except (TypeError, ValueError):
        raise ValueError(f"alpha must be a positive number, got {alpha!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise ValueError(
            f"alpha must be a positive number (the weight falloff; 1 is usual), got {alpha!r}"
        )
    return value


def _check_not_collinear(controls: np.ndarray) -> None:
    """Affine MLS needs the weighted 2 x 2 moment matrix to be invertible."""
    centred = controls - controls.mean()
    singular = np.linalg.svd(np.column_stack([centred.real, centred.imag]), compute_uv=False)
    if singular[-1] <= COINCIDENT_TOL * singular[0]:
        raise ValueError(
            f"control_points: affine MLS needs at least three control points that "
            f"are not on one line, got {controls.size} collinear ones; add a point "
            "off the line or use the similarity or rigid kind"
        )


def _row_chunks(m: int, width: int):
    step = _chunk_rows(width)
    for start in range(0, m, step):
        yield slice(start, min(start + step, m))
