"""Random simple cages (issue 8): every invariant of every method on a few hundred of them.

The generator and the checks live in ``fuzz_cases.py``; ``tools/fuzz.py`` runs thousands and
prints the table.  A failure names the case, so ``run_case(Tally(), SEED, index)`` replays it.
"""

import numpy as np
import pytest

import fuzz_cases as fc

SEED = 8
CASES = 150
# Smaller cages than tools/fuzz.py (3..300) keep the run near a minute; same shapes otherwise.
MAX_VERTICES = 40


@pytest.fixture(scope="module")
def tally():
    tally = fc.Tally()
    for index in range(CASES):
        fc.run_case(tally, SEED, index, max_vertices=MAX_VERTICES)
    return tally


def test_every_invariant_holds_on_every_case(tally):
    failures = {k: (v, tally.examples[k]) for k, v in tally.failures.items()}
    assert not failures, fc.table(tally)


def test_the_generator_covers_what_the_issue_lists(tally):
    kinds, details, sizes = set(), set(), []
    for index in range(CASES):
        kind, cage, extra = fc.random_cage(np.random.default_rng([SEED, index]), MAX_VERTICES)
        kinds.add(kind)
        details.update(extra)
        sizes.append(np.hypot(np.ptp(cage.real), np.ptp(cage.imag)))
    assert kinds == set(fc.KINDS)
    assert {"near-collinear", "thin", "clockwise"} <= details
    assert min(sizes) < 1e-2 and max(sizes) > 1e3
    assert tally.cases == CASES and len(tally.checks) > 40


def test_the_checks_can_fail():
    # A deformer that is off by 1e-8 of the size must be caught by the complex128 checks.
    tally = fc.Tally()
    tally.record(("x", "complex128", "rest identity"), 1e-8, fc.TOLERANCE[np.complex128], "here")
    assert tally.failures
    # The covariance allowance is the problem's own sensitivity: none when the perturbed binds agree.
    tally = fc.Tally()
    z = np.array([0.5 + 0.5j])
    fc._covariance(tally, ("x", "complex128"), "here", 1e-8, 1e-9, lambda c, w: z, z, z, z, 1.0, 1e-16)
    assert ("x", "complex128", "covariance") in tally.failures
    fc._covariance(tally, ("y", "complex128"), "there", 1e-8, 1e-9, lambda c, w: z + 1e-8, z, z, z, 1.0, 1e-16)
    assert ("y", "complex128", "covariance") not in tally.failures
    fc._covariance(tally, ("w", "complex128"), "far", 2e-6, 1e-9, lambda c, w: z + 1e-5, z, z, z, 1.0, 1e-16)
    assert ("w", "complex128", "covariance") in tally.failures  # never above the cap
    # ... unless an independently built condition number says a backward-stable solve cannot do better.
    fc._covariance(tally, ("v", "complex128"), "far", 2e-6, 1e-9, lambda c, w: z, z, z, z, 1.0, 1e-16,
                   lambda: 1e10)
    assert ("v", "complex128", "covariance") not in tally.failures
    fc._covariance(tally, ("u", "complex128"), "far", 2e-6, 1e-9, lambda c, w: z, z, z, z, 1.0, 1e-16,
                   lambda: 1e9)
    assert ("u", "complex128", "covariance") in tally.failures
    cage = np.array([0, 1, 1 + 1j, 1j])
    assert fc.certified_simple(cage) and not fc.certified_simple(np.array([0, 1, 1j, 1 + 1j]))


# Cases of tools/fuzz.py's seed-0 run that failed before their fix: far from the origin (279, 524: a
# point moved onto a short edge; 1023, 2209: P2P on thin cages, centred on the bounding box's middle),
# cyclic shifts (1015, 1098), covariance within the problem's own sensitivity (704, 2305), P2P's rest identity
# on a thin spiral (503: its solve kept constants and the identity only to 1.2e-9), P2P's covariance
# within what its least squares' condition allows (2692: 3.2e8), Szegő's rows summing to 1 on a thin
# comb whose fit has condition number 3e9 (3937), exact pins' rest identity on a 149-gon (9730), and
# on a thin 242-point comb (condition number 7.8e9) Szegő's bound rows summing to 1 (their product
# with M, whose entries reach 2.6e5, met it to 1.2e-9) and its covariance within eps x that (4281).
FIXED_CASES = (279, 503, 524, 704, 1015, 1023, 1098, 2209, 2305, 2692, 3937, 4281, 9730)


@pytest.mark.parametrize("index", FIXED_CASES)
def test_the_cases_the_long_run_met_stay_exact(index):
    tally = fc.Tally()
    fc.run_case(tally, 0, index)
    assert not tally.failures, fc.table(tally)


def test_the_least_squares_condition_is_that_of_the_cage():
    rng = np.random.default_rng([0, 2692])
    _, thin, _ = fc.random_cage(rng, 300)  # a thin convex 291-gon
    square = np.array([0, 1, 1 + 1j, 1j])
    assert fc.p2p_condition(square, np.array([0.3 + 0.3j, 0.6 + 0.5j]), None) < 1e5  # 1 / smoothness
    assert fc.p2p_condition(thin, thin[:2] * 0.999 + thin.mean() * 0.001, None) > 1e7
    _, comb, _ = fc.random_cage(np.random.default_rng([0, 4281]), 300)  # a thin 242-point comb
    assert fc.szego_condition(square) < 10 and fc.szego_condition(comb) > 1e9
