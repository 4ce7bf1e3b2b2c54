"""What an image plane's mesh must cover, and how good its triangles are.

Pure NumPy.  Masks are boolean ``(height, width)`` arrays, rows bottom to
top as ``outline.trace_alpha`` reads them; meshes are vertex coordinates
``(m, 2)`` and triangles ``(t, 3)``.

- :func:`visible_mask`: the pixels to mesh: every pixel above a faint alpha,
  with gaps of a few pixels closed (thin strokes join the shape) and grown
  by a few pixels (so simplifying the outline never cuts into them).
- :func:`alpha_on_region`: the share of an image's alpha that falls inside a
  region; the measure of how much of the drawing a mesh shows.
- :func:`slivers`, :func:`thin_triangles`: triangles that are (nearly) flat,
  and triangles with an angle below a bound that the outline does not force.
"""

from __future__ import annotations

import numpy as np

from . import outline
from .errors import InputError

VISIBLE_ALPHA = 0.5 / 255  # below the faintest alpha above zero an 8-bit image stores (1/255)
SLIVER_AREA = 1e-6  # of the mean triangle area
MIN_ANGLE = np.radians(5.0)


# --- masks --------------------------------------------------------------------

def _grow(mask: np.ndarray, steps: int) -> np.ndarray:
    """Dilation by about a disc of radius ``steps`` pixels (alternating square and cross: an octagon)."""
    out = mask.copy()
    for step in range(steps):
        padded = np.pad(out, 1)
        grown = padded[1:-1, 1:-1] | padded[:-2, 1:-1] | padded[2:, 1:-1] | padded[1:-1, :-2] | padded[1:-1, 2:]
        if step % 2 == 0:  # the square step also takes the diagonals
            grown |= padded[:-2, :-2] | padded[:-2, 2:] | padded[2:, :-2] | padded[2:, 2:]
        out = grown
    return out


def _shrink(mask: np.ndarray, steps: int) -> np.ndarray:
    # The image border counts as inside, so a shape touching it is not eaten away there.
    return ~_grow(np.pad(~mask, steps, constant_values=False), steps)[steps:-steps or None, steps:-steps or None]


def visible_mask(alpha: np.ndarray, level: float = VISIBLE_ALPHA, close: int = 3, grow: int = 2) -> np.ndarray:
    """Pixels whose alpha is above ``level``, closed by ``close`` and grown by ``grow`` pixels.

    Closing (grow, then shrink by as much) bridges gaps up to about
    ``2 * close`` pixels, so a line drawing's strokes and a glow's faint
    speckles become one shape; it never removes a visible pixel.
    """
    alpha = np.asarray(alpha)
    if alpha.ndim != 2 or alpha.size == 0:
        raise InputError(f"alpha: expected a non-empty 2D array, got shape {alpha.shape}")
    if close < 0 or grow < 0:
        raise InputError(f"close and grow: must be 0 or more pixels, got {close} and {grow}")
    mask = alpha > level
    if close:
        mask = _shrink(_grow(mask, close), close)
    return _grow(mask, grow)


def alpha_on_region(alpha: np.ndarray, loops: list[np.ndarray], samples: int = 3) -> float:
    """Share of the total alpha that lies inside the region ``loops`` (pixel units, as ``trace_alpha``).

    Each pixel counts with the fraction of its ``samples x samples`` sub-pixel
    points inside the region; 1.0 for an image without alpha.
    """
    alpha = np.asarray(alpha, dtype=np.float64)
    total = alpha.sum()
    if total <= 0:
        return 1.0
    rows, cols = np.nonzero(alpha > 0)
    offsets = (np.arange(samples) + 0.5) / samples
    inside = np.zeros(rows.size)
    for dy in offsets:
        for dx in offsets:
            inside += outline.inside_region(loops, (cols + dx) + 1j * (rows + dy))
    return float((alpha[rows, cols] * inside).sum() / samples ** 2 / total)


# --- triangles ----------------------------------------------------------------

def triangle_areas(xy: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Signed areas (positive counter-clockwise)."""
    a, b, c = (xy[triangles[:, k]] for k in range(3))
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def triangle_angles(xy: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The angle at each corner, ``(t, 3)`` radians (column k at vertex ``triangles[:, k]``)."""
    corners = [xy[triangles[:, k]] for k in range(3)]
    angles = np.empty(triangles.shape, dtype=np.float64)
    for k in range(3):
        u = corners[(k + 1) % 3] - corners[k]
        v = corners[(k + 2) % 3] - corners[k]
        cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
        angles[:, k] = np.arctan2(np.abs(cross), (u * v).sum(axis=1))
    return angles


def slivers(xy: np.ndarray, triangles: np.ndarray, relative: float = SLIVER_AREA) -> np.ndarray:
    """Indices of triangles whose area is below ``relative`` times the mean (or not positive)."""
    area = triangle_areas(xy, triangles)
    if area.size == 0:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(area <= relative * np.abs(area).mean())


def thin_triangles(xy: np.ndarray, triangles: np.ndarray, min_angle: float = MIN_ANGLE) -> np.ndarray:
    """Indices of triangles with an angle below ``min_angle`` that the outline does not force.

    An angle is forced when it sits at a vertex whose whole angle in the mesh
    (the sum over its triangles: the outline's inner angle at a boundary
    vertex) is itself below ``min_angle``: no triangulation can do better.
    """
    angles = triangle_angles(xy, triangles)
    whole = np.bincount(triangles.ravel(), weights=angles.ravel(), minlength=len(xy))
    thin = (angles < min_angle) & (whole[triangles] >= min_angle)
    return np.flatnonzero(thin.any(axis=1))


def _edge_keys(triangles: np.ndarray, size: int) -> np.ndarray:
    """``(t, 3)`` undirected keys of each triangle's edges; column k is the edge opposite corner k."""
    a, b = triangles[:, [1, 2, 0]], triangles[:, [2, 0, 1]]
    return np.minimum(a, b) * size + np.maximum(a, b)


def flip_caps(xy: np.ndarray, triangles: np.ndarray, min_angle: float = MIN_ANGLE) -> np.ndarray:
    """Triangles with every *cap* removed: a triangle whose obtuse corner lies (nearly) on its long edge.

    A cap ``(a, m, b)`` with ``m`` near edge ``a-b`` comes from points on a
    straight outline (collinear up to rounding).  Across ``a-b`` the cap's
    neighbour ``(b, a, c)`` and the cap become ``(a, m, c)`` and
    ``(m, b, c)`` (an edge flip: the mesh stays conforming, the covered area
    is the same); a cap on the mesh boundary is dropped (it covers next to
    nothing outside the others).  Repeats until no cap is left or no flip helps.
    """
    triangles = np.array(triangles, dtype=np.int64)
    size = len(xy)
    for _ in range(len(triangles) + 1):
        angles = triangle_angles(xy, triangles)
        cap = (angles.min(axis=1) < min_angle) & (angles.max(axis=1) > np.pi - 2 * min_angle)
        caps = np.flatnonzero(cap)
        if caps.size == 0:
            return triangles
        keys = _edge_keys(triangles, size)
        changed, drop = False, []
        for t in caps.tolist():
            k = int(np.argmax(angles[t]))  # the obtuse corner m, opposite the long edge
            m, a, b = triangles[t, k], triangles[t, (k + 1) % 3], triangles[t, (k + 2) % 3]
            across = np.argwhere(keys == keys[t, k])
            across = across[across[:, 0] != t]
            if across.size == 0:
                drop.append(t)
                keys[t] = -1  # gone: no later flip in this pass may use it
                changed = True
                continue
            u, j = across[0]
            c = triangles[u, j]
            new = np.array([[m, a, c], [m, c, b]])  # the quadrilateral m, a, c, b is counter-clockwise
            area = triangle_areas(xy, new)
            if (area <= 0).any():
                continue  # the quadrilateral is not convex here: leave it
            if t in drop or u in drop:
                continue
            triangles[t], triangles[u] = new[0], new[1]
            keys[[t, u]] = _edge_keys(new, size)
            changed = True
        triangles = np.delete(triangles, drop, axis=0)
        if not changed:
            return triangles
    return triangles


def drop_slivers(xy: np.ndarray, triangles: np.ndarray, relative: float = SLIVER_AREA):
    """The mesh without its sliver triangles and without vertices left unused: ``(xy, triangles)``.

    A flat triangle covers nothing, so removing it leaves the covered area as
    it was; it is what a triangulation filtered by centroids keeps of three
    collinear outline points.
    """
    keep = np.ones(len(triangles), dtype=bool)
    keep[slivers(xy, triangles, relative)] = False
    used, inverse = np.unique(triangles[keep], return_inverse=True)
    return xy[used], inverse.reshape(-1, 3)
