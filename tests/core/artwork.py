"""Test images an artist might bring, made here from formulas (RGBA float arrays, rows bottom to top).

Each has a known kind of alpha: a soft radial glow that fades to nothing, a
1-pixel line drawing, a filled shape with an anti-aliased edge, an opaque
photo-like texture, and a shape with holes.  Colours vary smoothly with the
position so a misplaced pixel shows in an export.
"""

import numpy as np

WIDTH, HEIGHT = 120, 90


def _grid(width=WIDTH, height=HEIGHT):
    rows, cols = np.mgrid[0:height, 0:width]
    return cols + 0.5 + 1j * (rows + 0.5)


def _coverage(inside, width=WIDTH, height=HEIGHT, samples=4):
    """Alpha as the fraction of each pixel inside the shape (supersampled): an anti-aliased mask."""
    offsets = (np.arange(samples) + 0.5) / samples - 0.5
    z = _grid(width, height)
    total = np.zeros(z.shape)
    for dy in offsets:
        for dx in offsets:
            total += inside(z + dx + 1j * dy)
    return total / samples ** 2


def _rgba(alpha):
    z = _grid(alpha.shape[1], alpha.shape[0])
    u, v = z.real / alpha.shape[1], z.imag / alpha.shape[0]
    colour = [0.15 + 0.7 * u, 0.15 + 0.7 * v, 0.5 + 0.3 * np.sin(6 * u) * np.cos(5 * v)]
    return np.stack(colour + [alpha], axis=-1).astype(np.float32)


def glow():
    """A soft radial glow: alpha falls off as a Gaussian and reaches 1/255 far from the centre."""
    r = np.abs(_grid() - complex(WIDTH * 0.45, HEIGHT * 0.5))
    alpha = np.exp(-(r / 16.0) ** 2)
    return _rgba(np.where(alpha > 0.5 / 255, alpha, 0.0))


def line_drawing():
    """1-pixel strokes: a circle, a spiral tail and a separate stick (anti-aliased, 1 px wide)."""
    z = _grid()
    c = complex(50, 45)
    circle = np.abs(np.abs(z - c) - 25.0)
    t = np.linspace(0, 1, 400)
    tail = c + 25 + (np.exp(4j * t) * (5 + 30 * t))  # a spiral stroke leaving the circle
    tail_distance = np.min(np.abs(z[..., None] - tail), axis=-1)
    a, b = complex(95, 10), complex(110, 80)  # a stick that touches nothing else
    s = np.clip(((z - a) * np.conj(b - a)).real / abs(b - a) ** 2, 0, 1)
    stick = np.abs(z - (a + s * (b - a)))
    distance = np.minimum(np.minimum(circle, tail_distance), stick)
    return _rgba(np.clip(1.0 - distance, 0.0, 1.0))  # about one pixel wide


def antialiased_shape():
    """A filled five-pointed star with a 1-pixel anti-aliased fringe."""
    c = complex(60, 45)

    def inside(z):
        w = z - c
        angle = np.angle(w)
        radius = 20 + 18 * np.cos(5 * angle) ** 2
        return np.abs(w) < radius

    return _rgba(_coverage(inside))


def opaque_photo():
    """Fully opaque, with a texture of fine detail (no alpha at all)."""
    z = _grid()
    rgba = _rgba(np.ones(z.shape))
    rgba[..., 2] = 0.5 + 0.4 * np.sin(z.real * 0.9) * np.sin(z.imag * 0.7)
    return rgba


def with_holes():
    """A rounded slab with two round holes and a half-transparent band (alpha 0.5)."""
    c = complex(60, 45)

    def inside(z):
        w = z - c
        slab = (np.abs(w.real) < 48) & (np.abs(w.imag) < 34)
        holes = (np.abs(w - (-22 + 5j)) < 11) | (np.abs(w - (20 - 8j)) < 8)
        return slab & ~holes

    alpha = _coverage(inside)
    z = _grid()
    band = (np.abs((z - c).imag - 24) < 6) & (alpha > 0.99)
    alpha[band] = 0.5
    return _rgba(alpha)


IMAGES = {
    "glow": glow,
    "line_drawing": line_drawing,
    "antialiased_shape": antialiased_shape,
    "opaque_photo": opaque_photo,
    "with_holes": with_holes,
}
