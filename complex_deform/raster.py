"""A tiny NumPy rasteriser and PNG writer for pictures made without Blender.

Used by the demo and the docs figures: textured points are splatted into an
RGB canvas, polylines drawn as dense dots.  No third-party imaging library.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np


def checkerboard(z: np.ndarray, cells: float = 8.0, extent=(0.0, 1.0, 0.0, 1.0)) -> np.ndarray:
    """RGB colours (k, 3) of a two-tone checker with a colour ramp, sampled at rest points."""
    x0, x1, y0, y1 = extent
    u = (z.real - x0) / (x1 - x0)
    v = (z.imag - y0) / (y1 - y0)
    checker = (np.floor(u * cells) + np.floor(v * cells)) % 2
    base = np.stack([0.25 + 0.6 * u, 0.35 + 0.4 * v, 0.85 - 0.5 * u], axis=1)
    return np.clip(base * (0.55 + 0.45 * checker[:, None]), 0, 1)


class Canvas:
    """An RGB image with a world-to-pixel mapping (y up)."""

    def __init__(self, width: int, height: int, bounds, background=(1.0, 1.0, 1.0)):
        self.width, self.height = width, height
        self.pixels = np.empty((height, width, 3))
        self.pixels[:] = background
        x0, x1, y0, y1 = bounds
        self.scale = min(width / (x1 - x0), height / (y1 - y0))
        self.origin = complex((x0 + x1) / 2, (y0 + y1) / 2)

    def _to_pixel(self, z: np.ndarray):
        w = (np.asarray(z) - self.origin) * self.scale
        col = np.round(w.real + self.width / 2).astype(np.int64)
        row = np.round(self.height / 2 - w.imag).astype(np.int64)
        keep = (col >= 0) & (col < self.width) & (row >= 0) & (row < self.height)
        return row[keep], col[keep], keep

    def splat(self, z: np.ndarray, colors: np.ndarray, radius: int = 1) -> None:
        """Paint each point as a small square of its colour."""
        for dr in range(-radius + 1, radius):
            for dc in range(-radius + 1, radius):
                row, col, keep = self._to_pixel(z + complex(dc, -dr) / self.scale)
                self.pixels[row, col] = colors[keep]

    def polyline(self, z: np.ndarray, color=(0.1, 0.1, 0.1), closed: bool = True, width: int = 1) -> None:
        pts = np.append(z, z[0]) if closed else np.asarray(z)
        steps = max(2, int(np.abs(np.diff(pts)).max() * self.scale * 2) + 2)
        t = np.linspace(0, 1, steps, endpoint=False)
        dense = (pts[:-1, None] + np.diff(pts)[:, None] * t[None, :]).ravel()
        self.splat(dense, np.tile(color, (dense.size, 1)), radius=width)

    def dots(self, z: np.ndarray, color=(0.85, 0.1, 0.1), radius: int = 4) -> None:
        self.splat(np.asarray(z), np.tile(color, (np.size(z), 1)), radius=radius)


def side_by_side(canvases, gap: int = 8) -> np.ndarray:
    height = max(c.height for c in canvases)
    parts = []
    for k, canvas in enumerate(canvases):
        if k:
            parts.append(np.ones((height, gap, 3)))
        parts.append(canvas.pixels)
    return np.concatenate(parts, axis=1)


def write_png(path, pixels: np.ndarray) -> Path:
    """Write an (h, w, 3) float image in [0, 1] as an 8-bit RGB PNG."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = (np.clip(pixels, 0, 1) * 255 + 0.5).astype(np.uint8)
    h, w, _ = data.shape
    raw = b"".join(b"\x00" + data[row].tobytes() for row in range(h))

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
                     + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    return path


# Anchors of a dark-to-bright heat ramp (close to matplotlib's "magma"): luminance rises
# monotonically, so brighter always means a larger value, in colour or in grey.
_HEAT = np.array([[0.0, 0.0, 0.02], [0.23, 0.06, 0.44], [0.55, 0.16, 0.51], [0.87, 0.29, 0.41],
                  [0.99, 0.57, 0.36], [0.99, 0.99, 0.75]])


def colormap(values: np.ndarray, vmin: float = 0.0, vmax: float = 1.0) -> np.ndarray:
    """RGB ``(k, 3)`` heat colours of ``values`` scaled from ``vmin`` (dark) to ``vmax`` (bright)."""
    t = np.clip((np.asarray(values, dtype=float) - vmin) / max(vmax - vmin, 1e-300), 0, 1)
    x = t * (len(_HEAT) - 1)
    low = np.minimum(x.astype(int), len(_HEAT) - 2)
    w = (x - low)[..., None]
    return _HEAT[low] * (1 - w) + _HEAT[low + 1] * w


def luminance(rgb: np.ndarray) -> np.ndarray:
    return np.asarray(rgb)[..., :3] @ np.array([0.2126, 0.7152, 0.0722])


def to_pixel(canvas: Canvas, z) -> tuple[np.ndarray, np.ndarray]:
    """(row, column) of world points ``z`` on ``canvas`` (points off the canvas dropped)."""
    row, col, _keep = canvas._to_pixel(np.asarray(z))
    return row, col


def read_png(path) -> np.ndarray:
    """Read back a PNG written by ``write_png`` (8-bit RGB, filter 0) as ``(h, w, 3)`` in [0, 1]."""
    data = Path(path).read_bytes()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path}: not a PNG file")
    pos, chunks = 8, {}
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        chunks[kind] = chunks.get(kind, b"") + data[pos + 8:pos + 8 + length]
        pos += 12 + length
    w, h, depth, color = struct.unpack(">IIBB", chunks[b"IHDR"][:10])
    rows = np.frombuffer(zlib.decompress(chunks[b"IDAT"]), np.uint8).reshape(h, 1 + 3 * w)
    if (depth, color) != (8, 2) or rows[:, 0].any():
        raise ValueError(f"{path}: only PNGs as write_png makes them (8-bit RGB, no row filters) are read")
    return rows[:, 1:].reshape(h, w, 3) / 255.0
