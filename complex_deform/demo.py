"""The main demo: bend a two-legged figure with every method and save a picture.

    python -m complex_deform.demo --out out

Writes ``out/demo.png`` (rest | Cauchy–Green | Szegő | P2P | MLS similarity)
and prints what each method cost and how well it did.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from .core import bind, cauchy_green, szego_correction
from .core.geometry import make_cage
from .core.sampling import boundary_samples
from .raster import Canvas, checkerboard, side_by_side, write_png
from .samples import grid_inside, two_legged_figure

HIP = 1.45 + 1.6j
ANGLE = np.radians(40)
RIGHT_LEG = [1, 3]  # right foot and right knee in ``two_legged_figure``


def bend_right_leg(cage: np.ndarray) -> np.ndarray:
    """Swing the right leg's cage points outward about the hip, fading in below it."""
    below = np.clip((HIP.imag - cage.imag) / 0.4, 0, 1) * (cage.real >= 1.0)
    return HIP + (cage - HIP) * np.exp(1j * ANGLE * below)


def swing_right_leg_controls(controls: np.ndarray) -> np.ndarray:
    """The right foot and knee controls swung like the cage in ``bend_right_leg``."""
    dragged = controls.copy()
    dragged[RIGHT_LEG] = HIP + (controls[RIGHT_LEG] - HIP) * np.exp(1j * ANGLE)
    return dragged


def boundary_misfit(cage, u, target) -> float:
    samples = boundary_samples(make_cage(cage), 16)
    gap = cauchy_green(cage, samples.points) @ u - samples.H @ target
    return float(np.sqrt(np.sum(samples.weights * np.abs(gap) ** 2)))


def panel(points, colors, outline=None, dots=None, size=300):
    canvas = Canvas(size, size, (-1.2, 3.4, -1.0, 3.3))
    canvas.splat(points, colors, radius=2)
    if outline is not None:
        canvas.polyline(outline, color=(0.2, 0.2, 0.2))
    if dots is not None:
        canvas.dots(dots)
    return canvas


def run(out_dir: str) -> None:
    cage, controls, _ = two_legged_figure()
    points = grid_inside(cage, 0.012)
    colors = checkerboard(points, cells=10, extent=(0, 1.9, 0, 3.0))
    left_leg = (points.real < 0.9) & (points.imag < 1.2)

    bent_cage = bend_right_leg(cage)
    dragged = swing_right_leg_controls(controls)

    rows = []
    panels = [panel(points, colors, cage, controls)]
    for method, targets, outline, dots in [
        ("cauchy_green", bent_cage, bent_cage, None),
        ("szego", bent_cage, bent_cage, None),
        ("p2p", dragged, None, dragged),
        ("mls_similarity", dragged, None, dragged),
    ]:
        start = time.perf_counter()
        deformer = bind(method, cage, points, controls if outline is None else None)
        bound = time.perf_counter() - start
        start = time.perf_counter()
        moved = deformer.deform(targets)
        frame = time.perf_counter() - start
        spill = float(np.abs(moved - points)[left_leg].mean())
        rows.append((method, points.size, bound, frame, spill))
        panels.append(panel(moved, colors, outline, dots))

    path = write_png(f"{out_dir}/demo.png", side_by_side(panels))
    cg = boundary_misfit(cage, bent_cage, bent_cage)
    sz = boundary_misfit(cage, szego_correction(cage) @ bent_cage, bent_cage)
    print(f"{'method':<16}{'points':>8}{'bind ms':>10}{'frame ms':>10}{'left leg moved':>16}")
    for method, m, bound, frame, spill in rows:
        print(f"{method:<16}{m:>8}{bound * 1e3:>10.1f}{frame * 1e3:>10.2f}{spill:>16.4f}")
    print(f"boundary misfit (L2) against the bent cage: Cauchy-Green {cg:.4f}, Szegő {sz:.4f}")
    print(f"wrote {path}  (rest | Cauchy-Green | Szegő | P2P | MLS similarity)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out", help="folder for demo.png")
    run(parser.parse_args().out)


if __name__ == "__main__":
    main()
