"""Core benchmark: medians of bind and deform at the paper's sizes.

    python -m benchmarks.bench_core [--quick]

Each row is timed beside a baseline in the same process (the textbook form
of eq. 8 in one complex128 shot; a complex128 matvec) so that ratios mean
something on a shared, noisy machine.  Targets are issue #2's.
"""

from __future__ import annotations

import argparse
import statistics
import time
import tracemalloc

import numpy as np

from complex_deform.core import bind
from complex_deform.core.geometry import winding_numbers


def lady_cage(n: int = 272) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.exp(1j * t) * (1 + 0.3 * np.cos(5 * t) + 0.05 * np.sin(17 * t))


def points_inside(cage: np.ndarray, m: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    found, total = [], 0
    while total < m:
        z = rng.uniform(-1.4, 1.4, m) + 1j * rng.uniform(-1.4, 1.4, m)
        z = z[winding_numbers(cage, z) == 1]
        found.append(z)
        total += z.size
    return np.concatenate(found)[:m]


def controls_inside(cage: np.ndarray, p: int) -> np.ndarray:
    k = np.arange(p)
    return 0.6 * np.sqrt((k + 0.5) / p) * np.exp(2.39996j * k)  # a sunflower spiral


def textbook_cauchy_green(cage: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Eq. 8 written directly: one (m, n) complex128 pass, no chunks, no threads."""
    B = cage[None, :] - z[:, None]
    B_next = np.roll(B, -1, axis=1)
    A_next = np.roll(cage, -1) - cage
    L = np.log(B_next / B)
    term = B_next / A_next * L
    return (term - np.roll(B / A_next * L, 1, axis=1)) / (2j * np.pi)


def median_seconds(func, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def peak_bytes(func) -> int:
    tracemalloc.start()
    try:
        func()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


class Table:
    def __init__(self):
        self.rows = []

    def add(self, what, seconds, target=None, baseline=None):
        self.rows.append((what, seconds, target, baseline))

    def print(self):
        print(f"{'what':<44} {'median':>11} {'target':>10} {'vs target':>9} {'baseline':>11} {'speed-up':>8}")
        for what, seconds, target, baseline in self.rows:
            t = f"{target * 1e3:.2f} ms" if target else ""
            r = f"{seconds / target:.2f}" if target else ""
            b = f"{baseline * 1e3:.2f} ms" if baseline else ""
            s = f"{baseline / seconds:.1f}x" if baseline else ""
            print(f"{what:<44} {seconds * 1e3:>8.3f} ms {t:>10} {r:>9} {b:>11} {s:>8}")


def run(quick: bool) -> None:
    repeat = 3 if quick else 7
    cage = lady_cage()
    z = points_inside(cage, 12000)
    controls = controls_inside(cage, 26)
    table = Table()

    textbook = median_seconds(lambda: textbook_cauchy_green(cage, z), repeat)
    cg_bind = median_seconds(lambda: bind("cauchy_green", cage, z), repeat)
    table.add("bind cauchy_green 12000 x 272", cg_bind, 0.3, textbook)
    szego_bind = median_seconds(lambda: bind("szego", cage, z), repeat)
    table.add("bind szego 12000 x 272 (minus CG bind)", szego_bind - cg_bind, 0.2)
    p2p_bind = median_seconds(lambda: bind("p2p", cage, z, controls), repeat)
    table.add("bind p2p 12000 x 272, p=26 (minus CG bind)", p2p_bind - cg_bind, 0.2)

    deformers = {m: bind(m, cage, z, controls if m == "p2p" else None) for m in ("cauchy_green", "p2p")}
    double = bind("cauchy_green", cage, z, dtype=np.complex128)
    rng = np.random.default_rng(1)
    frames = 50 * repeat

    def deform_median(deformer):
        targets = deformer.rest_targets + 0.01 * rng.normal(size=deformer.n_targets)
        return median_seconds(lambda: deformer.deform(targets), frames)

    baseline = deform_median(double)
    table.add("deform cauchy_green 12000 x 272 (complex64)", deform_median(deformers["cauchy_green"]), 1e-3, baseline)
    table.add("deform p2p 12000 x 26 (complex64)", deform_median(deformers["p2p"]), 1e-4, baseline)

    big = points_inside(cage, 60000 if quick else 250000)
    label = f"{big.size // 1000}k"
    big_bind = median_seconds(lambda: bind("cauchy_green", cage, big), 1)
    table.add(f"bind cauchy_green {label} x 272", big_bind, 5.0 * big.size / 250000)
    peak = peak_bytes(lambda: bind("cauchy_green", cage, big))
    deformer = bind("cauchy_green", cage, big)
    table.add(f"deform cauchy_green {label} x 272", deform_median(deformer))
    del deformer

    huge = points_inside(cage, 200000 if quick else 1000000)
    label = f"{huge.size // 1000}k"
    huge_bind = median_seconds(lambda: bind("p2p", cage, huge, controls), 1)
    table.add(f"bind p2p {label}, p=26", huge_bind)
    deformer = bind("p2p", cage, huge, controls)
    table.add(f"deform p2p {label}, p=26", deform_median(deformer))

    table.print()
    print(f"peak traced memory during the {big.size}-point bind: {peak / 2**20:.0f} MiB "
          f"(matrix itself {big.size * 272 * 8 / 2**20:.0f} MiB; target: extra < 1536 MiB)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes, fewer repeats")
    run(parser.parse_args().quick)


if __name__ == "__main__":
    main()
