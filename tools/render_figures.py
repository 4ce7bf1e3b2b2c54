"""Render the docs' figures, each the counterpart of a figure of the paper, from the sample
scenes' shapes and poses (pure NumPy, no Blender): ``python tools/render_figures.py --out docs/images``.

| file | paper | shows |
|---|---|---|
| shear.png | Fig. 1 | a giraffe's neck leaning forward: mean-value coordinates shear the texture, Cauchy–Green keeps its squares |
| cauchy_green_vs_szego.png | Fig. 10 | a bent candle cage: Szegő keeps to the cage, Cauchy–Green does not |
| szego_coordinate.png | Fig. 7 | abs, real and imaginary parts of one Szegő coordinate of the bird's cage |
| coordinates.png | Figs. 11, 13 | abs of one coordinate: Cauchy–Green and Szegő (a right-leg cage vertex), P2P and MLS (the right-foot control) |
| p2p_vs_mls.png | Fig. 12 | the right foot and knee dragged: MLS drags the left leg along, P2P does not |
| giraffe_walk.png | Fig. 8 | the giraffe's walk with 16 P2P controls |
| rigid_methods.png | (issue 10) | the right leg swung further out: P2P inflates the hip and shrinks the leg, P2P Rigid keeps every part's size, MLS Rigid keeps sizes but drags the left leg along |

Panels are drawn on rest points (heat maps) or deformed points (deformations); every
panel of one figure shares one view, given by ``view(name)``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from complex_deform.core import bind, cauchy_green, mls, p2p_correction, szego_correction  # noqa: E402
from complex_deform.raster import Canvas, colormap, side_by_side, write_png  # noqa: E402
from complex_deform.samples import grid_inside  # noqa: E402
from sample_scenes import shapes, textures  # noqa: E402

PANEL = 300  # pixels per square panel
GAP = 8  # pixels between panels (``raster.side_by_side``)
CAGE_COLOR, TARGET_COLOR = (0.25, 0.25, 0.25), (0.1, 0.3, 0.9)

# Which sample shape each figure draws.
_SUBJECTS = {
    "shear": "giraffe", "cauchy_green_vs_szego": "candle", "szego_coordinate": "bird",
    "coordinates": "figure", "p2p_vs_mls": "figure", "giraffe_walk": "giraffe", "rigid_methods": "figure",
}
# The rigid comparison swings the right leg further than the scene's kick (0.7 rad), so sizes differ plainly.
RIGID_SWING = 1.2


def neck_lean(shape: shapes.Shape) -> np.ndarray:
    """The giraffe's cage with its neck sheared forward (each point shifted by its height):
    an affine map of the neck, which affine-invariant coordinates copy, shear included."""
    cage = shape.cage
    up = np.clip((cage.imag - 2.8) / 1.9, 0, 1) * (cage.real > 1.7)
    return cage + 1.1 * up


def _poses(name: str, shape: shapes.Shape) -> list[np.ndarray]:
    """Everything a figure's panels draw (rest cage included), to fit the view around."""
    extra = {
        "shear": lambda: [neck_lean(shape)],
        "cauchy_green_vs_szego": lambda: [shapes.candle_bend(shape, 0.25)],
        "p2p_vs_mls": lambda: [shapes.figure_kick(shape, 0.25)],
        "giraffe_walk": lambda: [shapes.giraffe_walk(shape, t) for t in (0.25, 0.75)],
        "rigid_methods": lambda: [_far_kick(shape)],
    }
    return [shape.cage, *extra.get(name, list)()]


def view(name: str) -> Canvas:
    """A blank panel of figure ``name``: its size and world-to-pixel map."""
    shape = shapes.SHAPES[_SUBJECTS[name]]()
    z = np.concatenate(_poses(name, shape))
    pad = 0.06 * max(np.ptp(z.real), np.ptp(z.imag))
    return Canvas(PANEL, PANEL, (z.real.min() - pad, z.real.max() + pad, z.imag.min() - pad, z.imag.max() + pad))


def rest_points(name: str) -> tuple[shapes.Shape, np.ndarray]:
    """The figure's shape and points filling its textured region about one per pixel."""
    shape = shapes.SHAPES[_SUBJECTS[name]]()
    return shape, grid_inside(shape.outline, 1.0 / view(name).scale)


def _panel(name, points, colors, outline=None, dots=None, dot_color=TARGET_COLOR) -> Canvas:
    canvas = view(name)
    canvas.splat(points, colors, radius=2)
    if outline is not None:
        canvas.polyline(outline, color=CAGE_COLOR)
    if dots is not None:
        canvas.dots(dots, color=dot_color, radius=3)
    return canvas


def _deformations(name, runs) -> list[Canvas]:
    """Rest panel, then one panel per ``(method, targets, controls)`` run on the figure's shape."""
    shape, z = rest_points(name)
    colors = textures.colors(_SUBJECTS[name], z)
    cage_mode = shape.controls.size == 0 or name in ("shear", "cauchy_green_vs_szego")
    panels = [_panel(name, z, colors, shape.cage, None if cage_mode else shape.controls)]
    for method, targets in runs:
        controls = None if cage_mode else shape.controls
        moved = bind(method, shape.cage, z, controls).deform(targets)
        panels.append(_panel(name, moved, colors, targets if cage_mode else None,
                             None if cage_mode else targets))
    return panels


def shear() -> list[Canvas]:
    target = neck_lean(shapes.giraffe())
    return _deformations("shear", [("mean_value", target), ("cauchy_green", target)])


def cauchy_green_vs_szego() -> list[Canvas]:
    target = shapes.candle_bend(shapes.candle(), 0.25)
    return _deformations("cauchy_green_vs_szego", [("cauchy_green", target), ("szego", target)])


def p2p_vs_mls() -> list[Canvas]:
    targets = shapes.figure_kick(shapes.figure(), 0.25)
    return _deformations("p2p_vs_mls", [("p2p", targets), ("mls_similarity", targets)])


def _far_kick(shape: shapes.Shape) -> np.ndarray:
    """The figure's right foot and knee swung ``RIGID_SWING`` about the hip (the scene's kick, further)."""
    targets = shape.controls.copy()
    targets[shapes.FIGURE_RIGHT_LEG] = shapes.rotate_about(targets[shapes.FIGURE_RIGHT_LEG], shapes.FIGURE_HIP,
                                                           RIGID_SWING)
    return targets


def rigid_methods() -> list[Canvas]:
    targets = _far_kick(shapes.figure())
    return _deformations("rigid_methods", [(m, targets) for m in ("p2p", "p2p_rigid", "mls_rigid")])


def giraffe_walk() -> list[Canvas]:
    shape = shapes.giraffe()
    return _deformations("giraffe_walk", [("p2p", shapes.giraffe_walk(shape, t)) for t in (0.25, 0.75)])


# --- coordinate functions as heat maps -----------------------------------------------

FIGURE_CAGE_VERTEX = 1.0 + 0.4j  # on the right leg's inner side, a gap away from the left leg
FIGURE_CONTROL = 1  # the right foot
BIRD_VERTEX = 3  # under the right wing


def figure_coordinates() -> tuple[np.ndarray, dict[str, np.ndarray], int]:
    """Rest points of the figure and |coordinate| for the four methods, and the marked cage vertex."""
    shape, z = rest_points("coordinates")
    j = int(np.argmin(np.abs(shape.cage - FIGURE_CAGE_VERTEX)))
    cg = cauchy_green(shape.cage, z)
    p2p = cg @ p2p_correction(shape.cage, shape.controls)
    values = {
        "cauchy_green": np.abs(cg[:, j]),
        "szego": np.abs(cg @ szego_correction(shape.cage)[:, j]),
        "p2p": np.abs(p2p[:, FIGURE_CONTROL]),
        "mls_similarity": np.abs(mls(shape.controls, z)[:, FIGURE_CONTROL]),
    }
    return z, values, j


def _heat(name, z, values, vmax, mark, signed=False) -> Canvas:
    """A heat map of ``values`` on rest points: magnitudes on a square-root scale (so small
    spills show), signed values linear from -vmax to vmax."""
    colors = colormap(values, -vmax, vmax) if signed else colormap(np.sqrt(values / vmax))
    shape = shapes.SHAPES[_SUBJECTS[name]]()
    return _panel(name, z, colors, shape.cage, np.atleast_1d(mark), dot_color=(0.1, 0.8, 0.2))


def coordinates() -> list[Canvas]:
    z, values, j = figure_coordinates()
    shape = shapes.figure()
    marks = {"cauchy_green": shape.cage[j], "szego": shape.cage[j],
             "p2p": shape.controls[FIGURE_CONTROL], "mls_similarity": shape.controls[FIGURE_CONTROL]}
    # One scale per pair, so each pair's brightness compares directly.
    scale = {"cage": max(np.percentile(values[m], 99.5) for m in ("cauchy_green", "szego")),
             "controls": max(np.percentile(values[m], 99.5) for m in ("p2p", "mls_similarity"))}
    return [_heat("coordinates", z, v, scale["cage" if m in ("cauchy_green", "szego") else "controls"], marks[m])
            for m, v in values.items()]


def szego_coordinate() -> list[Canvas]:
    shape, z = rest_points("szego_coordinate")
    s = cauchy_green(shape.cage, z) @ szego_correction(shape.cage)[:, BIRD_VERTEX]
    top = np.percentile(np.abs(s), 99.5)
    mark = shape.cage[BIRD_VERTEX]
    return [_heat("szego_coordinate", z, np.abs(s), top, mark),
            _heat("szego_coordinate", z, s.real, top, mark, signed=True),
            _heat("szego_coordinate", z, s.imag, top, mark, signed=True)]


FIGURES = {
    "shear": shear,
    "cauchy_green_vs_szego": cauchy_green_vs_szego,
    "szego_coordinate": szego_coordinate,
    "coordinates": coordinates,
    "p2p_vs_mls": p2p_vs_mls,
    "giraffe_walk": giraffe_walk,
    "rigid_methods": rigid_methods,
}


def main(argv=None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "images")
    parser.add_argument("names", nargs="*", help=f"figures to render (default: all of {', '.join(FIGURES)})")
    args = parser.parse_args(argv)
    written = []
    for name in args.names or FIGURES:
        started = time.perf_counter()
        path = write_png(args.out / f"{name}.png", side_by_side(FIGURES[name](), gap=GAP))
        print(f"{path}  {path.stat().st_size // 1024} KB  {time.perf_counter() - started:.1f} s")
        written.append(path)
    return written


if __name__ == "__main__":
    main()
