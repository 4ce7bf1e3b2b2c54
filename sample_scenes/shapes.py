"""The sample scenes' shapes and poses as pure data (no Blender).

Each shape is a counter-clockwise cage, control points and the outline of
the textured region (the cage inset by a small margin, so every mesh vertex
is strictly inside).  Poses are functions of a phase in [0, 1]; the scenes
keyframe them and the docs' figures draw them, so both show the same thing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from complex_deform.samples import two_legged_figure


@dataclass
class Shape:
    cage: np.ndarray  # (n,) complex, counter-clockwise
    controls: np.ndarray  # (p,) complex, inside the cage
    spacing: float  # mesh vertex spacing giving the intended density
    margin: float  # inset of the textured region from the cage

    @property
    def outline(self) -> np.ndarray:
        return inset(self.cage, self.margin)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        c = self.cage
        return c.real.min(), c.real.max(), c.imag.min(), c.imag.max()


# --- polygon helpers ----------------------------------------------------------

def resample_closed(corners, n: int) -> np.ndarray:
    """Exactly ``n`` points on a closed polygon: every corner kept, the rest spread by edge length."""
    corners = np.asarray(corners, dtype=complex)
    lengths = np.abs(np.roll(corners, -1) - corners)
    extra = n - corners.size
    if extra < 0:
        raise ValueError(f"resample_closed: {corners.size} corners do not fit in {n} points")
    # Largest-remainder apportionment of the extra points among the edges.
    share = extra * lengths / lengths.sum()
    pieces = np.floor(share).astype(int)
    pieces[np.argsort(pieces - share)[: extra - pieces.sum()]] += 1
    points = []
    for a, b, k in zip(corners, np.roll(corners, -1), pieces):
        points.extend(a + (b - a) * np.arange(k + 1) / (k + 1))
    return np.array(points)


def inset(polygon: np.ndarray, margin: float) -> np.ndarray:
    """Move each vertex of a counter-clockwise polygon inward by about ``margin`` (miter, clamped)."""
    prev_dir = polygon - np.roll(polygon, 1)
    next_dir = np.roll(polygon, -1) - polygon
    n1 = 1j * prev_dir / np.abs(prev_dir)  # inward normals (left of the direction of travel)
    n2 = 1j * next_dir / np.abs(next_dir)
    bisector = n1 + n2
    cos_half = np.maximum(np.abs(bisector) / 2, 1 / 3)  # clamp spikes to 3 * margin
    return polygon + margin * bisector / np.abs(bisector) / cos_half


def rotate_about(points: np.ndarray, pivot: complex, angle) -> np.ndarray:
    return pivot + (points - pivot) * np.exp(1j * np.asarray(angle))


def blend(t: float, keys) -> float:
    """Piecewise-linear value at phase ``t`` of ``keys`` spread evenly over [0, 1]."""
    return float(np.interp(t, np.linspace(0, 1, len(keys)), keys))


def swing(t: float, amplitude: float) -> float:
    """One walk cycle: 0, +a, 0, -a, 0."""
    return amplitude * np.sin(2 * np.pi * t)


# --- (a) giraffe: P2P with 16 controls, a 113-point cage (paper Fig. 8) ------------

GIRAFFE_LEGS = [(0.10, 0.32), (0.55, 0.77), (1.50, 1.72), (1.95, 2.17)]  # back far, back near, front far, front near


def giraffe() -> Shape:
    bottom = []
    for left, right in GIRAFFE_LEGS:
        bottom += [left + 2.0j, left, right, right + 2.0j]
    bottom[0] = 0.10 + 1.95j
    corners = bottom + [
        2.25 + 2.6j, 2.75 + 4.3j, 3.35 + 4.25j, 3.45 + 4.45j, 2.98 + 4.68j,
        2.9 + 4.95j, 2.82 + 4.95j, 2.78 + 4.72j, 2.55 + 4.55j, 1.75 + 2.85j,
        0.05 + 2.8j, -0.05 + 2.76j, -0.38 + 2.1j, -0.3 + 2.05j, 0.0 + 2.5j,
    ]
    cage = resample_closed(corners, 113)
    legs = [(a + b) / 2 for a, b in GIRAFFE_LEGS]
    controls = np.array(
        [x + 0.15j for x in legs] + [x + 1.0j for x in legs]
        + [0.44 + 2.4j, 1.84 + 2.4j, 1.1 + 2.4j, 0.8 + 2.65j, 2.0 + 2.9j,
           2.35 + 3.6j, 3.0 + 4.45j, -0.27 + 2.2j]
    )
    return Shape(cage, controls, spacing=0.04, margin=0.012)


def giraffe_walk(shape: Shape, t: float) -> np.ndarray:
    """Control targets at walk phase ``t``: diagonal leg pairs swing in opposition, the head bobs."""
    targets = shape.controls.copy()
    angle = swing(t, 0.28)
    for leg, (left, right) in enumerate(GIRAFFE_LEGS):
        hip = (left + right) / 2 + 2.1j
        sign = 1 if leg in (0, 3) else -1
        for index in (leg, leg + 4):  # hoof, knee
            targets[index] = rotate_about(targets[index], hip, sign * angle)
    targets[13:15] += 0.08j * np.sin(4 * np.pi * t)  # neck and head bob twice per cycle
    return targets


# --- (b) bird: Szegő on a 21-point cage, bent by cage keyframes (Fig. 6) ------------

def bird() -> Shape:
    right = [0.35 - 1.0j, 0.2 - 0.4j, 0.25 + 0.1j, 0.9 + 0.2j, 1.4 + 0.35j, 1.8 + 0.55j,
             2.0 + 0.9j, 1.1 + 0.85j, 0.25 + 0.6j, 0.15 + 1.0j]
    left = [-np.conj(z) for z in reversed(right)]
    cage = np.array(right + [0.0 + 1.25j] + left)
    return Shape(cage, np.zeros(0, complex), spacing=0.025, margin=0.01)


def bird_flap(shape: Shape, t: float) -> np.ndarray:
    """Cage at flap phase ``t``: the wings turn about the shoulders, more towards the tips."""
    cage = shape.cage
    angle = swing(t, 0.45)
    reach = np.clip((np.abs(cage.real) - 0.25) / 1.75, 0, 1)
    side = np.sign(cage.real)
    shoulder = side * 0.25 + 0.45j
    return rotate_about(cage, shoulder, side * angle * reach)


# --- (c) candle: Cauchy–Green against Szegő on a bent cage (Fig. 10) ----------------

def candle() -> Shape:
    corners = [-0.45 + 0j, 0.45 + 0j, 0.45 + 0.15j, 0.3 + 0.25j, 0.3 + 2.6j, 0.05 + 2.65j,
               0.18 + 2.9j, 0.12 + 3.2j, 0.0 + 3.45j, -0.12 + 3.2j, -0.18 + 2.9j, -0.05 + 2.65j,
               -0.3 + 2.6j, -0.3 + 0.25j, -0.45 + 0.15j]
    return Shape(resample_closed(corners, 48), np.zeros(0, complex), spacing=0.02, margin=0.008)


def candle_bend(shape: Shape, t: float) -> np.ndarray:
    """Cage at phase ``t``: points above the holder turn about its top, by an angle growing with height."""
    cage = shape.cage
    height = np.clip((cage.imag - 0.25) / 3.2, 0, 1)
    return rotate_about(cage, 0.25j, -swing(t, 0.75) * height)


# --- (d) two legs close in the plane, far apart inside: P2P against MLS (Fig. 12) ---------

FIGURE_HIP = 1.45 + 1.6j
FIGURE_RIGHT_LEG = [1, 3]  # right foot and knee in ``two_legged_figure``


def figure() -> Shape:
    cage, controls, _names = two_legged_figure()
    return Shape(cage, controls, spacing=0.035, margin=0.008)


def figure_kick(shape: Shape, t: float) -> np.ndarray:
    """Control targets at phase ``t``: the right foot and knee swing out about the hip."""
    targets = shape.controls.copy()
    targets[FIGURE_RIGHT_LEG] = rotate_about(targets[FIGURE_RIGHT_LEG], FIGURE_HIP, blend(t, [0, 0.7, 0, 0.5, 0]))
    return targets


# --- (e) "lady with whip" scale: ~12000 vertices, 272-point cage, 26 controls ----------

WHIP_HAND = 1.02 + 3.9j
LADY_SHOULDER = 0.3 + 3.15j


def _strip(centre, widths) -> tuple[list, list]:
    """Left and right sides of a strip of ``widths`` along a polyline, both in its direction."""
    centre = np.asarray(centre, dtype=complex)
    direction = np.gradient(centre)
    offset = 0.5 * np.asarray(widths) * 1j * direction / np.abs(direction)
    return list(centre + offset), list(centre - offset)


def lady() -> Shape:
    whip = WHIP_HAND + np.array([0, 0.45 + 0.35j, 0.95 + 0.4j, 1.35 + 0.05j, 1.5 - 0.55j, 1.4 - 1.2j])
    whip_left, whip_right = _strip(whip, np.linspace(0.09, 0.035, whip.size))
    corners = (
        [-0.35 + 0j, -0.15 + 0j, -0.15 + 0.6j, 0.15 + 0.6j, 0.15 + 0j, 0.35 + 0j, 0.35 + 0.6j,
         0.9 + 0.6j, 0.25 + 2.3j, 0.4 + 3.1j, 0.92 + 3.82j]
        + whip_right + whip_left[::-1]  # out along the whip's lower side, back along its upper side
        + [0.38 + 3.3j, 0.08 + 3.35j, 0.08 + 3.4j]
        + list(0.0 + 3.62j + 0.24 * np.exp(1j * np.linspace(-0.25 * np.pi, 1.25 * np.pi, 9)))
        + [-0.08 + 3.4j, -0.08 + 3.35j, -0.4 + 3.25j, -0.82 + 2.05j, -0.7 + 1.98j,
           -0.4 + 2.85j, -0.25 + 2.3j, -0.9 + 0.6j, -0.35 + 0.6j]
    )
    cage = resample_closed(corners, 272)
    body = [0.0 + 3.62j, 0.0 + 3.3j, 0.3 + 3.15j, -0.3 + 3.15j, 0.63 + 3.48j, -0.52 + 2.7j,
            0.88 + 3.79j, -0.74 + 2.05j, 0.0 + 2.8j, 0.0 + 2.3j, -0.15 + 1.8j, 0.15 + 1.8j,
            -0.5 + 0.9j, 0.0 + 0.9j, 0.5 + 0.9j, -0.25 + 0.2j, 0.25 + 0.2j, -0.7 + 0.7j, 0.7 + 0.7j]
    whip_controls = list(np.interp(np.linspace(0.6, whip.size - 1.15, 7), np.arange(whip.size), whip.real)
                         + 1j * np.interp(np.linspace(0.6, whip.size - 1.15, 7), np.arange(whip.size), whip.imag))
    spacing = 0.0173  # about 12000 vertices
    return Shape(cage, np.array(body + whip_controls), spacing=spacing, margin=0.005)


def lady_crack(shape: Shape, t: float) -> np.ndarray:
    """Control targets at phase ``t``: the whip arm lifts about the shoulder, carrying the whip,
    which swings about the hand, more towards its tip."""
    targets = shape.controls.copy()
    lift = blend(t, [0, 0.25, -0.1, 0])
    carried = [4, 6] + list(range(19, 26))  # elbow, hand and the whip
    targets[carried] = rotate_about(targets[carried], LADY_SHOULDER, lift)
    whip = np.arange(19, 26)
    bend = blend(t, [0, -0.3, 0.45, 0]) * np.linspace(0.4, 1.0, whip.size)
    targets[whip] = rotate_about(targets[whip], targets[6], bend)
    return targets


SHAPES = {"giraffe": giraffe, "bird": bird, "candle": candle, "figure": figure, "lady": lady}
