"""Budgets and refusals: how long a bind takes to finish or to say no (issue 8, items 4-5).

    .venv/bin/python benchmarks/bench_budgets.py [--repeats 3]

Prints the median seconds of each case and its ratio to a baseline run in
the same process (a Cauchy-Green bind of 10,000 points in a 64-gon), so the
numbers compare across machines and loads.  Cases: harmonic on adversarial
cages (thin, combs, spirals, many vertices), a mean-value bind over the
memory limit (refused before the inside test), and MLS on 100,000 points.
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from complex_deform.core import InputError, bind  # noqa: E402


def comb(teeth, depth=1.0, width=0.5):
    points = []
    for k in range(teeth):
        x = k / teeth
        points += [x, x + 1j * depth, x + width / teeth + 1j * depth, x + width / teeth]
    return np.array(points + [1, 1 - 0.2j, -0.2j])


def spiral(n=120, turns=2, thickness=0.1):
    t = np.linspace(0.3, 1, n)
    outer = t * np.exp(2j * np.pi * turns * t)
    return np.concatenate([outer, (t - thickness)[::-1] * np.exp(2j * np.pi * turns * t[::-1])])


def squashed_star(aspect, n=300):
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    radii = 0.5 + 0.5 * (np.arange(n) % 2)
    return radii * (np.cos(angles) + 1j * aspect * np.sin(angles))


def polygon(n, wobble=0.0):
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return (1 + wobble * (np.arange(n) % 2)) * np.exp(1j * angles)


def timed(call, repeats):
    times, outcome = [], ""
    for _ in range(repeats):
        started = time.perf_counter()
        try:
            call()
            outcome = "bound"
        except InputError as problem:
            outcome = "refused: " + str(problem)[:60]
        times.append(time.perf_counter() - started)
    return statistics.median(times), outcome


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    repeats = parser.parse_args().repeats
    rng = np.random.default_rng(0)
    inner = 0.5 * (rng.uniform(-1, 1, 10_000) + 1j * rng.uniform(-1, 1, 10_000))
    baseline, _ = timed(lambda: bind("cauchy_green", polygon(64), inner), repeats)
    print(f"baseline (Cauchy-Green, 10000 points, 64-gon): {baseline:.3f} s")
    million = 0.5 * (rng.uniform(-1, 1, 1_000_000) + 1j * rng.uniform(-1, 1, 1_000_000))
    controls = rng.uniform(-0.5, 0.5, 12) + 1j * rng.uniform(-0.5, 0.5, 12)
    cases = {
        "harmonic, 300-gon": lambda: bind("harmonic", polygon(300), [0.0]),
        "harmonic, 300-star": lambda: bind("harmonic", polygon(300, 0.5), [0.0]),
        "harmonic, comb of 60 teeth": lambda: bind("harmonic", comb(60), [0.5 - 0.1j]),
        "harmonic, spiral": lambda: bind("harmonic", spiral(), np.zeros(0)),
        "harmonic, star squashed to 1e-5": lambda: bind("harmonic", squashed_star(1e-5), [0.1]),
        "harmonic, rectangle 1 x 1e-4": lambda: bind("harmonic", [0, 1, 1 + 1e-4j, 1e-4j], [0.5 + 0.5e-4j]),
        "mean value, 1e6 points x 272 (over 1 GiB)": lambda: bind("mean_value", polygon(272, 0.1), million),
        "MLS similarity, 100000 points, 12 controls": lambda: bind("mls_similarity", None, million[:100_000], controls),
        "MLS affine, 100000 points, 12 controls": lambda: bind("mls_affine", None, million[:100_000], controls),
    }
    print(f"{'case':48s} {'median s':>9s} {'ratio':>8s}  outcome")
    for name, call in cases.items():
        seconds, outcome = timed(call, repeats)
        print(f"{name:48s} {seconds:9.3f} {seconds / baseline:8.1f}  {outcome}")


if __name__ == "__main__":
    main()
