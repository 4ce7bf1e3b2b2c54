"""Overlap order for layered 2D art: each control point has a depth, the points take theirs from it.

A point takes the depth of the controls that move it, weighted by how much
each moves it: inside a cage that is the modulus of its point-to-point
Cauchy–Green coordinate (shape-aware: a control in one leg hardly moves the
other leg, so it hardly lends it its depth); without a cage, inverse-distance
weights.  The weights are sharpened (a power) and normalised per point, so a
part lying around one control takes that control's depth almost exactly and
the change between parts is narrow.  Weights are computed once, at the rest
positions, so a part keeps its depth wherever it is moved.

Where a character is cut into several planes that share the controls, a
plane takes its depth only from the controls that lie on it (``on_mesh``),
so each part keeps its own order wherever the others are.
"""

from __future__ import annotations

import numpy as np

from .binding import bind
from .geometry import as_points
from .errors import InputError

SHARPNESS = 4.0  # the power on each coordinate's modulus
STEP = 1e-3  # the offset along the normal per unit of depth, as a fraction of the shape's size:
# far above depth-buffer and ray-tracing precision, far below anything seen edge-on


def influence(cage, points, control_points, sharpness: float = SHARPNESS, active=None) -> np.ndarray:
    """Weights ``(m, p)``, rows summing to 1: how much each control moves each point.

    ``active`` (a mask over the controls) limits the weights to those controls
    where any is active (the others get 0); by default every control counts.
    """
    z = as_points(points, "points")
    controls = as_points(control_points, "control_points")
    if active is not None and np.any(active):
        active = np.asarray(active, bool)
        weights = np.zeros((z.size, controls.size))
        weights[:, active] = influence(cage, z, controls[active], sharpness)
        return weights
    if controls.size == 0:
        return np.zeros((z.size, 0))
    if controls.size == 1:
        return np.ones((z.size, 1))
    if cage is not None:
        strength = np.abs(bind("p2p", cage, z, controls, dtype=np.complex128).matrix)
    else:
        distance = np.abs(z[:, None] - controls[None, :])
        strength = 1.0 / np.maximum(distance, 1e-12 * max(distance.max(), 1e-300))
    weights = (strength / strength.max(axis=1, keepdims=True)) ** sharpness  # no overflow
    return weights / weights.sum(axis=1, keepdims=True)


def on_mesh(vertices, triangles: np.ndarray, queries) -> np.ndarray:
    """Which ``queries`` lie on the triangulated mesh (in or on one of its triangles), a mask."""
    v = as_points(vertices, "vertices")
    q = as_points(queries, "queries")
    a, b, c = (v[triangles[:, k]][None, :] for k in range(3))
    z = q[:, None]
    s1, s2, s3 = _cross(b - a, z - a), _cross(c - b, z - b), _cross(a - c, z - c)
    inside = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
    return inside.any(axis=1)


def _cross(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    return (u.conjugate() * w).imag


def point_depths(weights: np.ndarray, depths) -> np.ndarray:
    """Each point's depth ``(m,)`` from the controls' ``depths`` ``(p,)``."""
    values = np.asarray(depths, dtype=np.float64).ravel()
    if values.size != weights.shape[1]:
        raise InputError(f"depths: expected {weights.shape[1]} value(s), one per control point, got {values.size}")
    if not np.all(np.isfinite(values)):
        raise InputError("depths must be finite numbers")
    return weights @ values


def normal_offsets(weights: np.ndarray, depths, size: float) -> np.ndarray:
    """Each point's offset along the plane's normal ``(m,)``: its depth times ``STEP * size``."""
    return point_depths(weights, depths) * (STEP * size)
