"""How much a 2D map scales each part of a triangulated plane, where it folds, and a colour ramp.

Pure NumPy (the Blender overlay only reads the mesh and writes attributes).
Points are complex; triangles are ``(t, 3)`` vertex indices.

- For a conformal map the local scale is ``|g'|`` (from derivative coordinates).
- For any other map there is no single scale: the square root of each
  triangle's area ratio (deformed / rest), averaged over a vertex's triangles.
- A vertex is folded where the scale collapses (``FOLD_SCALE``) or a triangle
  around it flipped orientation.
- The ramp is diverging on a log scale: white where the size is kept, red
  where it grows, blue where it shrinks, fully saturated at ``1 ± range``
  (default 30 %, the changes an artist notices), green at folds.
"""

from __future__ import annotations

import numpy as np
from .errors import InputError

FOLD_SCALE = 0.05  # a local scale below this (a 20-fold shrink) counts as a fold
DEFAULT_RANGE = 0.3  # the ramp saturates at 1.3x (red) and 1/1.3x (blue)
FOLD_COLOR = (0.0, 1.0, 0.0, 1.0)


def signed_areas(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Twice the signed area of each triangle of complex ``points`` (positive: counter-clockwise)."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    return ((b - a).conjugate() * (c - a)).imag


def flipped(rest_areas: np.ndarray, areas: np.ndarray) -> np.ndarray:
    """The triangles (of non-zero rest area) whose signed area now has the other sign or none: a fold."""
    return (rest_areas != 0) & (areas * np.sign(rest_areas) <= 0)


def per_vertex(values: np.ndarray, triangles: np.ndarray, count: int) -> np.ndarray:
    """Mean over the triangles around each vertex of a per-triangle value (0 for loose vertices)."""
    index = triangles.ravel()
    weights = np.repeat(np.asarray(values, np.float64), 3)
    total = np.bincount(index, weights, minlength=count)
    return total / np.maximum(np.bincount(index, minlength=count), 1)


def area_scale(rest_areas: np.ndarray, areas: np.ndarray, triangles: np.ndarray, count: int) -> np.ndarray:
    """Per-vertex length scale from triangle areas: the mean of sqrt(|deformed| / |rest|)."""
    ratio = np.abs(areas) / np.where(rest_areas == 0, 1, np.abs(rest_areas))
    return per_vertex(np.sqrt(ratio), triangles, count)


def folds(scale: np.ndarray, rest_areas: np.ndarray, areas: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Vertices where the scale collapsed or a triangle around them flipped orientation."""
    folded = scale < FOLD_SCALE
    flipped = np.sign(areas) != np.sign(rest_areas)
    if flipped.any():  # rare: skip the scatter on ordinary frames
        folded |= per_vertex(flipped, triangles, scale.size) > 0
    return folded


def colors(scale: np.ndarray, folded: np.ndarray, range_: float = DEFAULT_RANGE) -> np.ndarray:
    """RGBA ``(m, 4)`` float32: white at scale 1, towards red (grow) or blue (shrink), green at folds.

    The ramp is linear in ``log(scale)``, saturating at ``1 + range_`` and ``1 / (1 + range_)``.
    """
    if not range_ > 0:
        raise InputError(f"the distortion range must be positive, not {range_}")
    t = np.clip(np.log(np.maximum(scale, 1e-30)) / np.log1p(range_), -1.0, 1.0)
    grow, shrink = np.maximum(t, 0.0), np.maximum(-t, 0.0)
    rgba = np.ones((scale.size, 4), np.float32)
    rgba[:, 0] = 1.0 - shrink
    rgba[:, 1] = 1.0 - grow - shrink
    rgba[:, 2] = 1.0 - grow
    rgba[folded] = FOLD_COLOR
    return rgba
