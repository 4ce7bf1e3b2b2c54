"""LiveDeformer: the same result as a full product over long edit sequences."""

import numpy as np
import pytest

from complex_deform.core import bind
from complex_deform.core.live_deformer import LiveDeformer
from polygons import blob, interior_points

RNG = np.random.default_rng(42)
CAGE = blob(64)
POINTS = interior_points(RNG, CAGE, 2000)


def test_sparse_edits_match_the_full_product_and_take_the_partial_path():
    deformer = bind("szego", CAGE, POINTS)
    live = LiveDeformer(deformer, resync_every=1000)
    targets = CAGE.copy()
    assert np.array_equal(live.deform(targets), deformer.deform(targets))
    for step in range(300):
        moved = RNG.integers(0, CAGE.size, RNG.integers(1, 4))
        targets[moved] += 0.01 * (RNG.normal(size=moved.size) + 1j * RNG.normal(size=moved.size))
        got = live.deform(targets)
        assert np.abs(got - deformer.deform(targets)).max() < 2e-6
    assert live.partial_updates == 300  # no full product was needed


def test_many_changes_or_the_resync_count_trigger_a_full_product():
    deformer = bind("cauchy_green", CAGE, POINTS)
    live = LiveDeformer(deformer, resync_every=3)
    targets = CAGE * 1.0
    live.deform(targets)
    targets *= np.exp(0.1j)  # every target moved
    live.deform(targets)
    assert live.partial_updates == 0
    for step in range(5):
        targets[step] += 0.01
        live.deform(targets)
    assert live.partial_updates == 1  # three partial updates, then a full resync, then one more
    assert np.abs(live.deform(targets) - deformer.deform(targets)).max() < 2e-6  # unchanged: the cached result


def test_derivative_targets_and_offsets_are_followed():
    controls = np.array([0.2, -0.3j, 0.1 + 0.4j])
    deformer = bind("p2p", CAGE, POINTS, controls, derivative_targets=[0, 2])
    live = LiveDeformer(deformer)
    live.deform(controls)
    rotation = np.array([1.0, np.exp(0.3j)])
    assert np.abs(live.deform(controls, rotation) - deformer.deform(controls, rotation)).max() < 2e-6
    lone = bind("p2p", CAGE, POINTS, [0.1])
    live = LiveDeformer(lone)
    live.deform([0.1])
    assert np.abs(live.deform([0.3]) - (POINTS + 0.2)).max() < 1e-6
    assert live.n_targets == 1 and live.nbytes == lone.nbytes  # the wrapped deformer's attributes


def test_non_linear_or_real_deformers_are_refused():
    for method in ("mls_rigid", "mean_value"):
        controls = [0.2, -0.3j, 0.1 + 0.4j] if method == "mls_rigid" else None
        with pytest.raises(ValueError, match="only complex matrix deformers"):
            LiveDeformer(bind(method, CAGE, POINTS, controls))
