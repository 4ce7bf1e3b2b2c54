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

The weights are computed from logarithms and normalised by the ``r``-th
largest (``r`` = 2 for similarity and rigid, 3 for affine: the fewest
controls that determine the map), then clipped to ``e^(+-WEIGHT_RANGE)``
around it.  Every formula is homogeneous in the weights, so the
normalisation changes nothing; the clipping changes the result by about
``e^-WEIGHT_RANGE`` relative, and in exchange no weight under- or overflows
for any ``alpha`` up to ``MAX_ALPHA``, at any distance from the controls
(a point on a control point gets the largest weight, ``e^WEIGHT_RANGE``,
and so that control's target up to the same rounding).  The affine fit is
solved as a weighted least-squares problem in homogeneous coordinates by
Householder QR with its rows sorted by weight, which is accurate row by row
however graded the weights are (Cox & Higham 1998); the 2 x 2 normal
equations would square the weight range's condition number.  One control
point cannot define a similarity or affine map: ``mls`` then returns the
constant coordinate (a column of ones), and the caller that wants a
translation adds ``v - p_1`` itself; :class:`RigidMLS` translates.
"""

from __future__ import annotations

import numpy as np

from ._shared import chunk_rows, real_product, row_chunks
from .errors import InputError
from .geometry import COINCIDENT_TOL, as_points, check_distinct, polygon_scale

KINDS = ("similarity", "affine")
# The largest alpha accepted (weights fall off like distance**(-2 alpha);
# the usual value is 1, and beyond a few dozen the map is nearest-control).
MAX_ALPHA = 1000.0
# Weights are clipped to e^(+-WEIGHT_RANGE) around the r-th largest: their
# squares and products stay far inside float64, and what is cut is e^-300.
WEIGHT_RANGE = 300.0
# Affine MLS refuses controls whose spread across their best-fit line is
# below this fraction of their spread along it: the fit across the line
# would amplify a rounding error of the positions by more than 1e6.
COLLINEAR_TOL = 1e-6
# Bytes of float64 temporaries per (point, control) entry of one chunk.
WORK_BYTES_PER_ENTRY = 160


def mls(control_points, z, kind: str = "similarity", alpha: float = 1.0, dtype=None) -> np.ndarray:
    """MLS coordinates ``(m, p)``: ``f(v) = coords @ targets``.

    ``kind="similarity"`` gives complex coordinates (targets complex);
    ``kind="affine"`` gives real ones (``coords @ targets`` for complex
    targets, or for their x and y separately).  ``alpha`` is in
    ``(0, MAX_ALPHA]``.  ``dtype`` (complex128 / float64 by default) is the
    stored precision; the work is float64 either way, chunk by chunk.
    """
    if kind not in KINDS:
        hint = "; rigid MLS is not linear in the targets: use RigidMLS" if kind == "rigid" else ""
        raise InputError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}{hint}")
    z = as_points(z, "points")
    controls, _ = _check_controls(control_points, z)
    alpha = _check_alpha(alpha)
    if dtype is None:
        dtype = np.complex128 if kind == "similarity" else np.float64
    if controls.size == 1:
        return np.ones((z.size, 1), dtype=dtype)
    if kind == "affine":
        _check_not_collinear(controls)
    coefficients = _similarity_chunk if kind == "similarity" else _affine_chunk
    out = np.empty((z.size, controls.size), dtype=dtype)
    for rows in row_chunks(z.size, controls.size):
        fit = _Fit(controls, z[rows], alpha, rank=3 if kind == "affine" else 2)
        out[rows] = _finite(coefficients(fit), kind)
    return out


def working_bytes(n_controls: int) -> int:
    """Bytes of temporaries ``mls`` and :class:`RigidMLS` hold at once (one chunk)."""
    return chunk_rows(n_controls) * n_controls * WORK_BYTES_PER_ENTRY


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
            raise InputError(f"dtype must be complex64 or complex128, got {dtype}")
        real_dtype = np.float32 if dtype == np.complex64 else np.float64
        z = as_points(z, "points")
        self.control_points, _ = _check_controls(control_points, z)
        alpha = _check_alpha(alpha)
        p = self.control_points.size
        self.dtype = dtype
        # Column-major, as Deformer's matrices: a product by one column then reads memory in order
        # (12321 x 26 at the paper's size: 150 -> 65 us, and the centroids' two products 169 -> 66 us).
        self._rotation = np.empty((z.size, p), dtype=dtype, order="F")
        self._centroid = np.empty((z.size, p), dtype=real_dtype, order="F")
        self._offset = np.empty(z.size, dtype=dtype)
        for rows in row_chunks(z.size, p):
            fit = _Fit(self.control_points, z[rows], alpha, rank=2)
            self._rotation[rows] = _finite(fit.weights * np.conj(fit.centred) * fit.offset[:, None], "rigid")
            self._centroid[rows] = _finite(fit.weights / fit.total[:, None], "rigid")
            self._offset[rows] = fit.offset

    @property
    def nbytes(self) -> int:
        return self._rotation.nbytes + self._centroid.nbytes + self._offset.nbytes

    def deform(self, targets) -> np.ndarray:
        """Deformed points ``(m,)`` for one target position per control point."""
        q = as_points(targets, "targets")
        if q.size != self.control_points.size:
            raise InputError(
                f"targets: expected {self.control_points.size} value(s), one per "
                f"control point, got {q.size}"
            )
        # The rotation columns sum to zero and the centroid rows to one, so
        # shifting the targets by their mean is exact and spares float32
        # the cancellation of large coordinates.
        mean = q.mean()
        shifted = q - mean
        u = np.dot(self._rotation, shifted.astype(self.dtype))
        centre = real_product(self._centroid, shifted).astype(np.complex128)  # (the mean may be far out)
        centre += mean
        length = np.abs(u)
        turning = length > 0
        arm = u * (np.abs(self._offset) / np.where(turning, length, 1))
        if not turning.all():
            arm[~turning] = self._offset[~turning]
        centre += arm
        return centre.astype(self.dtype, copy=False)


class _Fit:
    """Per-point weights and centred positions for a chunk of points.

    ``weights`` are normalised by the ``rank``-th largest per point and
    clipped (module notes); ``relative`` holds ``p_i - anchor`` with the
    anchor the nearest control point, ``centred`` ``p_i - p*`` and ``offset``
    ``v - p*``.
    """

    def __init__(self, controls: np.ndarray, z: np.ndarray, alpha: float, rank: int):
        distance = np.abs(controls[None, :] - z[:, None])
        with np.errstate(divide="ignore"):
            log_weights = -2.0 * alpha * np.log(distance)  # +inf on a control point
        rank = min(rank, controls.size)
        pivot = -np.partition(-log_weights, rank - 1, axis=1)[:, rank - 1:rank]
        self.log_weights = np.clip(log_weights - pivot, -WEIGHT_RANGE, WEIGHT_RANGE)
        weights = np.exp(self.log_weights)
        self.weights = weights
        self.total = weights.sum(axis=1)
        # Measure from the nearest control point: next to it the centroid is
        # within rounding of it, and p^ = p - p* would lose all its digits.
        anchor = controls[np.argmin(distance, axis=1)]
        self.relative = controls[None, :] - anchor[:, None]
        self.position = z - anchor
        shift = np.sum(weights * self.relative, axis=1) / self.total
        self.centred = self.relative - shift[:, None]
        self.offset = self.position - shift


def _finite(coefficients: np.ndarray, kind: str) -> np.ndarray:
    """The coefficients, or an error: a fit that failed is never silently replaced."""
    if not np.isfinite(coefficients).all():
        raise InputError(
            f"MLS {kind}: the fit failed (non-finite coefficients) at some points; "
            "please report this with the control points"
        )
    return coefficients


def _similarity_chunk(fit: _Fit) -> np.ndarray:
    """``c_j = w_j (1 / sum w + (v - p*) conj(p^_j) / mu)``: every sum is of like-signed terms."""
    mu = np.sum(fit.weights * np.abs(fit.centred) ** 2, axis=1)
    return fit.weights * (1.0 / fit.total[:, None] + (fit.offset / mu)[:, None] * np.conj(fit.centred))


def _affine_chunk(fit: _Fit) -> np.ndarray:
    """``A_j``: the weighted fit ``[1, x, y] T ~ q`` solved by row-sorted Householder QR.

    With ``B = sqrt(W) [1, x, y]`` (positions relative to the anchor) and
    ``B = Q R``, ``f(v) = [1, v] R^-1 Q^T sqrt(W) q``, so
    ``A_j = sqrt(w_j) ([1, v] R^-1) . Q_j``.  Columns are scaled to unit
    size first (that leaves the solution unchanged) and rows are sorted by
    weight, as row-wise stability needs.
    """
    rows, p = fit.weights.shape
    order = np.argsort(-fit.log_weights, axis=1, kind="stable")
    root = np.sqrt(np.take_along_axis(fit.weights, order, axis=1))
    relative = np.take_along_axis(fit.relative, order, axis=1)
    size = np.max(np.abs(relative), axis=1)[:, None]
    # The constant column first: next to a control point its row dominates that column alone.
    design = np.stack([np.ones((rows, p)), relative.real / size, relative.imag / size], axis=2)
    q, r = np.linalg.qr(root[:, :, None] * design)
    point = np.stack([np.ones(rows), fit.position.real / size[:, 0], fit.position.imag / size[:, 0]], axis=1)
    # Solve u R = [1, v] (R upper triangular) by substitution: three unknowns.
    u = np.empty((rows, 3))
    for k in range(3):
        u[:, k] = (point[:, k] - np.einsum("ij,ij->i", u[:, :k], r[:, :k, k])) / r[:, k, k]
    sorted_coefficients = root * np.einsum("ik,ijk->ij", u, q)
    out = np.empty_like(sorted_coefficients)
    np.put_along_axis(out, order, sorted_coefficients, axis=1)
    return out


def _check_controls(control_points, z: np.ndarray):
    """The control points, checked, and the length tolerances are relative to.

    The length is the extent of the control points and the points together,
    as in ``bind``, so that two control points cannot pass for distinct just
    because they are the only two.
    """
    controls = as_points(control_points, "control_points")
    if controls.size == 0:
        raise InputError("control_points: MLS needs at least one control point")
    scale = polygon_scale(np.concatenate([controls, z]))
    check_distinct(controls, scale, "control_points")
    return controls, scale


def _check_alpha(alpha) -> float:
    if isinstance(alpha, (bool, np.bool_, str, bytes)):
        raise InputError(f"alpha must be a number in (0, {MAX_ALPHA:g}], got {alpha!r}")
    try:
        value = float(alpha)
    except (TypeError, ValueError):
        raise InputError(f"alpha must be a number in (0, {MAX_ALPHA:g}], got {alpha!r}") from None
    if not np.isfinite(value) or not 0 < value <= MAX_ALPHA:
        raise InputError(
            f"alpha must be a number in (0, {MAX_ALPHA:g}] (the weight falloff; 1 is usual), got {alpha!r}"
        )
    return value


def _check_not_collinear(controls: np.ndarray) -> None:
    """Affine MLS needs the weighted 2 x 2 moment matrix to be invertible."""
    centred = controls - controls.mean()
    singular = np.linalg.svd(np.column_stack([centred.real, centred.imag]), compute_uv=False)
    if singular[-1] <= COINCIDENT_TOL * singular[0]:
        raise InputError(
            f"control_points: affine MLS needs at least three control points that "
            f"are not on one line, got {controls.size} collinear ones; add a point "
            "off the line or use the similarity or rigid kind"
        )
    if singular[-1] <= COLLINEAR_TOL * singular[0]:
        raise InputError(
            f"control_points: affine MLS needs control points spread across a line, but these "
            f"{controls.size} are nearly on one (spread across it {singular[-1] / singular[0]:.1e} "
            "of that along it), so the fit across the line is ill-conditioned; move a point off "
            "the line or use the similarity or rigid kind"
        )


