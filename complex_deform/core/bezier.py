"""A cubic Bézier spline's evaluated points as one linear map of its control points and handles.

A host that samples each segment at ``resolution`` equal steps of the
parameter (Blender's curve evaluation) produces points that are fixed
Bernstein combinations of the segment's four control values, so the whole
polyline is ``points = M @ controls`` with a real matrix ``M`` that depends
only on the point count, the resolution and which segments are straight.
Reading the controls and applying ``M`` replaces evaluating the curve; the
same ``M`` composed into a cage's coordinate matrix would let a frame read
the controls directly.

Controls are ordered per Bézier point: left handle, point, right handle
(``3 n`` rows).  Segment ``i`` runs from point ``i`` (its right handle) to
point ``i + 1`` (its left handle); a *straight* segment (both handles of type
Vector in Blender) contributes only its start point.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .binding import Deformer


def bernstein(t: np.ndarray) -> np.ndarray:
    """Cubic Bernstein weights ``(len(t), 4)`` at parameters ``t``."""
    s = 1.0 - t
    return np.stack([s**3, 3 * s**2 * t, 3 * s * t**2, t**3], axis=1)


def segment_counts(n_points: int, resolution: int, cyclic: bool = True, straight=None) -> np.ndarray:
    """Evaluated points each segment contributes: ``resolution``, or 1 where it is straight."""
    n_segments = n_points if cyclic else n_points - 1
    if n_segments < 1 or resolution < 1:
        raise ValueError(f"bezier: need at least one segment and resolution >= 1 "
                         f"(got {n_points} points, resolution {resolution})")
    counts = np.full(n_segments, resolution, dtype=np.int64)
    if straight is not None:
        straight = np.asarray(straight, dtype=bool)
        if straight.shape != (n_segments,):
            raise ValueError(f"bezier: straight needs one flag per segment ({n_segments}), got {straight.shape}")
        counts[straight] = 1
    return counts


def evaluation_matrix(n_points: int, resolution: int, cyclic: bool = True, straight=None) -> np.ndarray:
    """The real ``(k, 3 n)`` matrix from controls (left handle, point, right handle per point) to the
    ``k`` evaluated points: ``resolution`` per curved segment at ``t = j / resolution``, ``j < resolution``,
    one per straight segment, and for an open spline its last point."""
    counts = segment_counts(n_points, resolution, cyclic, straight)
    rows = int(counts.sum()) + (0 if cyclic else 1)
    matrix = np.zeros((rows, 3 * n_points))
    row = 0
    for segment, count in enumerate(counts):
        start, end = segment, (segment + 1) % n_points
        columns = [3 * start + 1, 3 * start + 2, 3 * end, 3 * end + 1]  # point, right handle, left handle, point
        weights = bernstein(np.arange(count) / resolution) if count > 1 else np.array([[1.0, 0, 0, 0]])
        for column, weight in zip(columns, weights.T):
            matrix[row:row + count, column] += weight
        row += count
    if not cyclic:
        matrix[row, 3 * (n_points - 1) + 1] = 1.0
    return matrix


def stack_controls(left: np.ndarray, points: np.ndarray, right: np.ndarray) -> np.ndarray:
    """``(n, d)`` left handles, points and right handles interleaved into the ``(3 n, d)`` controls."""
    controls = np.empty((3 * len(points),) + np.shape(points)[1:], dtype=np.result_type(left, points, right))
    controls[0::3], controls[1::3], controls[2::3] = left, points, right
    return controls


def compose(deformer, evaluation: np.ndarray, rest_outline: np.ndarray, rows_per_block: int = 2048):
    """``deformer`` (bound to the evaluated outline) driven by the Bézier controls instead.

    ``deform(controls) == deformer.deform(evaluation @ controls)`` up to float32 rounding, with
    ``3 n`` columns instead of one per evaluated point.  The product is formed in double precision,
    a block of rows at a time.  ``rest_targets`` become the least-norm controls that evaluate to
    ``rest_outline`` (the deformer's rest cage).
    """
    matrix = deformer.matrix
    if type(deformer) is not Deformer or deformer.n_derivatives or matrix.shape[1] != evaluation.shape[0]:
        raise ValueError(f"bezier: cannot compose a {type(deformer).__name__} with {matrix.shape[1]} targets "
                         f"and derivative targets {deformer.n_derivatives} with a {evaluation.shape} map")
    wide = np.complex128 if np.iscomplexobj(matrix) else np.float64
    composed = np.empty((matrix.shape[0], evaluation.shape[1]), dtype=matrix.dtype)
    for start in range(0, matrix.shape[0], rows_per_block):
        rows = slice(start, start + rows_per_block)
        composed[rows] = matrix[rows].astype(wide) @ evaluation
    rest_controls = np.linalg.lstsq(evaluation, np.asarray(rest_outline, complex), rcond=None)[0]
    return replace(deformer, matrix=composed, rest_targets=rest_controls)
