"""A seeded sweep over random simple polygons, star-shaped and not: precision,
boundary limits and orientation hold everywhere (issue items 1-3)."""

import numpy as np
import pytest

from complex_deform.core import cauchy_green
from polygons import interior_points, inward_normal, random_simple_polygon

CASES = [(seed, star) for seed in range(12) for star in (True, False)]


@pytest.mark.parametrize("seed, star", CASES, ids=[f"{'star' if s else 'bent'}-{k}" for k, s in CASES])
def test_random_polygon(seed, star):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 200))
    cage = random_simple_polygon(rng, n, star)
    scale = np.abs(cage).max()

    # Interior points plus near-boundary points at 1e-4 .. 1e-11 inside random edges.
    edges = rng.integers(0, cage.size, 40)
    t = rng.uniform(0.01, 0.99, 40)
    depth = 10.0 ** rng.uniform(-11, -4, 40)
    on_edge = cage[edges] + t * (cage[(edges + 1) % cage.size] - cage[edges])
    near = on_edge + depth * np.array([inward_normal(cage, e) for e in edges]) * scale
    z = np.concatenate([interior_points(rng, cage, 200), near, on_edge, cage])

    C = cauchy_green(cage, z)
    assert np.isfinite(C).all()
    assert np.abs(C.sum(axis=1) - 1).max() < 1e-11
    assert np.abs(C @ cage - z).max() < 1e-11 * scale

    # Near-boundary values converge to the boundary values (error ~ depth * log).
    gap = np.abs(C[200:240] - C[240:280]).max(axis=1)
    assert (gap < 100 * depth * (1 + np.abs(np.log(depth)))).all()

    # Reversed orientation: same coordinates, columns in the caller's order.
    reversed_cage = cage[::-1]
    assert np.abs(cauchy_green(reversed_cage, z)[:, ::-1] - C).max() < 1e-12
