"""Procedural textures of the sample shapes, as colours of rest-plane points (no Blender).

Every texture is a function of world position at rest, so the same call
colours the pixels of a scene's packed image and the points of a NumPy
figure.  A faint checker is laid over each one: its squares show at a glance
whether a map keeps angles (squares stay squares) or shears them.
"""

from __future__ import annotations

import numpy as np

CHECKER_CELL = {"giraffe": 0.2, "bird": 0.15, "candle": 0.12, "figure": 0.19, "lady": 0.12}


def checker(z: np.ndarray, cell: float) -> np.ndarray:
    return (np.floor(z.real / cell) + np.floor(z.imag / cell)) % 2


def _mix(a, b, weight):
    weight = np.asarray(weight, dtype=float)[:, None]
    return np.asarray(a) * (1 - weight) + np.asarray(b) * weight


def _giraffe(z):
    # Patches: cells of jittered seeds, dark inside, light seams where two seeds are about as near.
    rng = np.random.default_rng(7)
    gx, gy = np.meshgrid(np.arange(-0.6, 3.8, 0.28), np.arange(-0.2, 5.2, 0.28))
    seeds = (gx + 1j * gy).ravel() + (rng.random(gx.size) + 1j * rng.random(gx.size) - 0.5 - 0.5j) * 0.2
    nearest = np.empty((z.size, 2))
    for start in range(0, z.size, 8192):
        d = np.abs(z[start:start + 8192, None] - seeds[None, :])
        nearest[start:start + 8192] = np.sort(np.partition(d, 1, axis=1)[:, :2], axis=1)
    seam = np.clip((nearest[:, 1] - nearest[:, 0]) / 0.05, 0, 1)
    return _mix((0.96, 0.86, 0.62), (0.62, 0.35, 0.12), seam)


def _bird(z):
    bands = 0.5 + 0.5 * np.cos(np.abs(z.real) * 14 + z.imag * 4)
    wing = np.clip((np.abs(z.real) - 0.2) / 1.6, 0, 1)
    base = _mix((0.3, 0.45, 0.85), (0.95, 0.95, 1.0), wing)
    return base * (0.75 + 0.25 * bands[:, None])


def _candle(z):
    rings = 0.85 + 0.15 * np.cos(z.imag * 12)
    wax = np.tile((0.85, 0.2, 0.25), (z.size, 1)) * rings[:, None]
    flame = _mix((1.0, 0.95, 0.4), (1.0, 0.45, 0.05), np.clip((z.imag - 2.65) / 0.8, 0, 1))
    holder = np.tile((0.7, 0.6, 0.2), (z.size, 1))
    out = np.where((z.imag > 2.62)[:, None], flame, wax)
    return np.where((z.imag < 0.25)[:, None], holder, out)


def _figure(z):
    u, v = z.real / 1.9, z.imag / 3.0
    return np.stack([0.25 + 0.6 * u, 0.35 + 0.4 * v, 0.85 - 0.5 * u], axis=1)


def _lady(z):
    dress = (z.imag < 2.35) & (z.imag > 0.6)
    left_arm = (z.real < -0.42) & (z.imag > 1.95)
    right_arm = (z.real > 0.42) & (z.real < 1.0) & (z.imag > 3.1)
    skin = (np.abs(z - 3.62j) < 0.26) | left_arm | right_arm
    whip = (z.real > 1.0) | ((z.real > 0.9) & (z.imag > 3.9))
    stripes = 0.8 + 0.2 * np.cos((z.real + z.imag) * 30)
    color = np.tile((0.2, 0.25, 0.4), (z.size, 1))  # bodice and legs
    color[dress] = np.array((0.7, 0.15, 0.3)) * stripes[dress, None]
    color[skin] = (0.95, 0.78, 0.65)
    color[whip] = (0.35, 0.2, 0.1)
    return color


_PATTERNS = {"giraffe": _giraffe, "bird": _bird, "candle": _candle, "figure": _figure, "lady": _lady}


def colors(name: str, z: np.ndarray) -> np.ndarray:
    """RGB ``(k, 3)`` of shape ``name``'s texture at rest points ``z``."""
    z = np.asarray(z, dtype=complex)
    shade = 0.72 + 0.28 * checker(z, CHECKER_CELL[name])
    return np.clip(_PATTERNS[name](z) * shade[:, None], 0, 1)


def image(name: str, extent, pixels_per_unit: float = 128) -> np.ndarray:
    """RGBA ``(h, w, 4)`` image of the texture over ``extent`` (x0, x1, y0, y1), row 0 at the bottom
    (Blender's pixel order)."""
    x0, x1, y0, y1 = extent
    width = max(8, int(round((x1 - x0) * pixels_per_unit)))
    height = max(8, int(round((y1 - y0) * pixels_per_unit)))
    x = x0 + (np.arange(width) + 0.5) * (x1 - x0) / width
    y = y0 + (np.arange(height) + 0.5) * (y1 - y0) / height
    z = (x[None, :] + 1j * y[:, None]).ravel()
    rgba = np.ones((z.size, 4))
    rgba[:, :3] = colors(name, z)
    return rgba.reshape(height, width, 4)
