"""Exact orientation predicates (``core.geometry``): a cage's simplicity check as it was (every triple
the float filter cannot vouch for redone in ``Fraction``s) against now (exact signs on axis lines,
integers for the rest), interleaved in one process.

    python -m benchmarks.bench_predicates

Rows: polygons with many exactly collinear triples (a comb's straight base and tips, a grid-like
outline), where the float filter cannot vouch for the sign and the exact fallback decides.
Columns: triples left to the exact fallback before and now, median seconds of ``make_cage`` both
ways and their ratio.
"""

from __future__ import annotations

import statistics
from fractions import Fraction
from unittest import mock

import numpy as np

from benchmarks.bench_core import median_seconds
from complex_deform.core import geometry


def fraction_orientation(ax, ay, bx, by, cx, cy) -> int:
    """The baseline: the same determinant in ``Fraction``s."""
    ax, ay, bx, by, cx, cy = (Fraction(float(v)) for v in (ax, ay, bx, by, cx, cy))
    det = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    return (det > 0) - (det < 0)


def comb(teeth: int) -> np.ndarray:
    """Teeth on a straight base: every base and tip point is exactly collinear with many others."""
    outline = [0j, 1 + 0j]
    width = 1.0 / teeth
    for k in range(teeth - 1, -1, -1):
        outline += [(k + 1) * width + 1j, k * width + 0.5 * width + 1j, k * width + 0.5 * width + 0.3j]
        if k:
            outline.append(k * width + 0.3j)
    outline.append(0.3j)
    return np.array(outline)


def staircase(steps: int) -> np.ndarray:
    """An axis-aligned staircase closed by its top-left corner: a pixel-art outline."""
    points = [0j]
    for k in range(steps):
        points += [complex(k + 1, k), complex(k + 1, k + 1)]
    return np.array(points + [complex(0, steps)])


def no_shortcut(a, b, c) -> np.ndarray:
    """No sign known without the exact fallback (the predicates before the axis-line shortcut)."""
    return np.full(a.shape, 2, np.int8)


def baseline():
    """The predicates as they were: no axis-line shortcut, ``Fraction`` for every unsure triple."""
    return mock.patch.multiple(geometry, _exact_orientation=fraction_orientation, _signs_on_axis_lines=no_shortcut)


def exact_calls(polygon: np.ndarray) -> int:
    calls = [0]
    counted = geometry._exact_orientation

    def counting(*args):
        calls[0] += 1
        return counted(*args)
    with mock.patch.object(geometry, "_exact_orientation", counting):
        geometry.make_cage(polygon)
    return calls[0]


def main() -> None:
    print(f"{'polygon':<22}{'vertices':>9}{'exact before/now':>18}{'before s':>10}{'now s':>8}{'ratio':>7}")
    for name, polygon in (("comb, 30 teeth", comb(30)), ("comb, 60 teeth", comb(60)),
                          ("staircase, 100 steps", staircase(100))):
        with mock.patch.object(geometry, "_signs_on_axis_lines", no_shortcut):
            before_calls = exact_calls(polygon)
        now_calls = exact_calls(polygon)
        timings = {"before": [], "now": []}
        for _ in range(5):  # interleaved
            with baseline():
                timings["before"].append(median_seconds(lambda: geometry.make_cage(polygon), 1))
            timings["now"].append(median_seconds(lambda: geometry.make_cage(polygon), 1))
        old, new = (statistics.median(timings[k]) for k in ("before", "now"))
        calls = f"{before_calls}/{now_calls}"
        print(f"{name:<22}{polygon.size:>9}{calls:>18}{old:>10.3f}{new:>8.3f}{old / new:>7.1f}")


if __name__ == "__main__":
    main()
