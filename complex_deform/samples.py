"""Bundled sample shapes (pure data, no Blender): the demo's and the docs' subjects."""

from __future__ import annotations

import numpy as np


def resample_outline(corners, spacing: float) -> np.ndarray:
    """Split each edge of a closed outline into pieces of about ``spacing``."""
    corners = np.asarray(corners, dtype=complex)
    points = []
    for a, b in zip(corners, np.roll(corners, -1)):
        steps = max(1, int(round(abs(b - a) / spacing)))
        points.extend(a + (b - a) * np.arange(steps) / steps)
    return np.array(points)


def two_legged_figure(spacing: float = 0.1):
    """A figure whose legs are a thin gap apart in the plane but far apart inside
    the shape (the situation of the paper's Fig. 12).

    Returns ``(cage, controls, names)``: a counter-clockwise cage, control
    points at the feet, knees, hips and shoulders, and their names.
    """
    corners = [0, 0.9, 0.9 + 1.6j, 1.0 + 1.6j, 1.0, 1.9, 1.9 + 3.0j, 3.0j]
    cage = resample_outline(corners, spacing)
    controls = np.array([0.45 + 0.3j, 1.45 + 0.3j, 0.45 + 0.9j, 1.45 + 0.9j,
                         0.95 + 2.0j, 0.4 + 2.7j, 1.5 + 2.7j])
    names = ["left foot", "right foot", "left knee", "right knee", "hips",
             "left shoulder", "right shoulder"]
    return cage, controls, names


def grid_inside(cage: np.ndarray, spacing: float) -> np.ndarray:
    """Grid points strictly inside a polygon (for pictures and demos)."""
    from .core.geometry import boundary_distance, winding_numbers

    x = np.arange(cage.real.min(), cage.real.max() + spacing, spacing)
    y = np.arange(cage.imag.min(), cage.imag.max() + spacing, spacing)
    z = (x[None, :] + 1j * y[:, None]).ravel()
    z = z[winding_numbers(cage, z) != 0]
    return z[boundary_distance(cage, z) > 0.25 * spacing]
