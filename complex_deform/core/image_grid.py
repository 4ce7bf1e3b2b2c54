"""The source image's pixel grid on a plane, and the canvases an export renders on.

Pure NumPy.  A plane shows its image through UVs; where the UVs are a
similarity of the rest positions (an image plane: uniform scale, rotation,
shift, no mirror), the image's pixels form a grid in the plane.  Every pose
of the deformed plane is exported on that same grid, so an unmoved pixel
stays where it was, and the rest pose gives the source back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from .errors import InputError


@dataclass(frozen=True)
class Grid:
    """Pixel ``(col, row)`` covers ``origin + (col + [0, 1]) * step + (row + [0, 1]) * 1j * step``."""

    origin: complex  # corner of pixel (0, 0), the image's bottom-left
    step: complex  # one pixel along the image's x axis (its length is the pixel size)
    width: int
    height: int

    @property
    def pixel_size(self) -> float:
        return abs(self.step)

    @property
    def angle(self) -> float:
        """Rotation of the image's x axis in the plane (radians)."""
        return float(np.angle(self.step))

    def pixel_of(self, z: np.ndarray) -> np.ndarray:
        """Plane points as (fractional) pixel coordinates ``col + 1j * row``."""
        return (np.asarray(z) - self.origin) / self.step

    @property
    def centre(self) -> complex:
        return self.origin + self.step * complex(self.width, self.height) / 2


def image_grid(xy: np.ndarray, uv: np.ndarray, width: int, height: int, tolerance: float = 1e-4) -> Grid:
    """The pixel grid of a ``width x height`` image shown by UVs ``uv`` at plane points ``xy`` (complex).

    Fits ``u + i v`` to the points by least squares as a map ``a z + b``
    (square pixels) after scaling ``v`` to pixels; raises ``ValueError`` when
    the UVs are not such a map within ``tolerance`` pixels (a stretched,
    mirrored or hand-unwrapped UV map has no single pixel grid).
    """
    xy = np.asarray(xy, dtype=np.complex128)
    uv = np.asarray(uv, dtype=np.float64)
    if width < 1 or height < 1:
        raise InputError(f"image: needs at least one pixel, got {width} x {height}")
    if xy.size < 3 or uv.shape != (xy.size, 2):
        raise InputError(f"uv: expected ({xy.size}, 2) coordinates for at least 3 points, got {uv.shape}")
    pixels = uv[:, 0] * width + 1j * uv[:, 1] * height
    design = np.column_stack([xy, np.ones_like(xy)])
    (a, b), *_ = np.linalg.lstsq(design, pixels, rcond=None)
    residual = np.abs(design @ np.array([a, b]) - pixels).max()
    if not np.isfinite(residual) or abs(a) == 0 or residual > tolerance * max(width, height):
        raise InputError(f"uv: the UV map is not a plain image projection of the plane (off by {residual:.3g} "
                         "pixels); the export needs the image's pixel grid")
    step = 1 / a  # plane distance of one pixel along x, and its direction
    return Grid(origin=complex(-b / a), step=complex(step), width=int(width), height=int(height))


@dataclass(frozen=True)
class Canvas:
    """The pixels an export renders: ``size`` pixels of ``grid.step / scale``, the first at ``offset``.

    ``offset`` (integers, in the scaled pixels) is where the canvas's
    bottom-left pixel sits relative to the source image's: ``(0, 0)`` for the
    source canvas, negative when it grew to the left or down.
    """

    grid: Grid
    scale: float
    offset: tuple[int, int]
    size: tuple[int, int]

    @property
    def pixel_size(self) -> float:
        return self.grid.pixel_size / self.scale

    @property
    def centre(self) -> complex:
        step = self.grid.step / self.scale
        corner = self.grid.origin + step * complex(*self.offset)
        return corner + step * complex(*self.size) / 2


def canvas(grid: Grid, scale: float = 1.0, contain: np.ndarray | None = None) -> Canvas:
    """The source canvas at ``scale`` pixels per source pixel, grown by whole pixels to hold ``contain``.

    With ``contain`` (plane points, complex) the canvas keeps the source's
    pixels and adds as many rows and columns on each side as the points
    need; it never shrinks below the source canvas.
    """
    if not np.isfinite(scale) or scale <= 0:
        raise InputError(f"scale: must be a positive number, got {scale}")
    width = max(1, int(round(grid.width * scale)))
    height = max(1, int(round(grid.height * scale)))
    low, high = (0, 0), (width, height)
    if contain is not None and np.size(contain):
        pixel = grid.pixel_of(np.asarray(contain, dtype=np.complex128)) * scale
        if not np.all(np.isfinite(pixel)):
            raise InputError("contain: points must be finite")
        low = (min(0, int(np.floor(pixel.real.min()))), min(0, int(np.floor(pixel.imag.min()))))
        high = (max(width, int(np.ceil(pixel.real.max()))), max(height, int(np.ceil(pixel.imag.max()))))
    return Canvas(grid=grid, scale=float(scale), offset=low, size=(high[0] - low[0], high[1] - low[1]))
