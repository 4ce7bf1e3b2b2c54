"""core.compressed: the compressed coordinate matrix against the dense matrix it stands for.

The reference is the dense matrix bind stores.  The contract -- for every row,
``||C_i - C~_i||_1 <= tolerance`` -- is checked on the actual row errors,
twice: from the stored factors multiplied out in float64 (``todense``) and,
independently of that, from ``C~`` rebuilt through the frame's own product
(``matvec`` of the identity).  Then what follows from it (rows sum to 1,
``C @ cage = z``) and bind's results with and without compression, against
the exact float64 product of the dense matrix: within ``tolerance`` of the
targets' size, plus float32 product rounding no larger than the dense
path's own (or 1e-6 of the size).
"""

import dataclasses
import functools

import numpy as np
import pytest

from benchmarks.bench_core import controls_inside, lady_cage, points_inside
from benchmarks.bench_p2p_rigid import grid_inside
from complex_deform.core import bind, cauchy_green, compressed, live, methods
from complex_deform.core.errors import InputError
from complex_deform.core.geometry import winding_numbers

TOL = compressed.DEFAULT_TOLERANCE
ROUNDING = 1e-6  # of the targets' size: float32 products, measured 1e-7..9e-7 for the dense path


def c_shape(n_arc: int = 76) -> np.ndarray:
    """A thick C (an annulus with a 69-degree gap): concave, not star-shaped about its middle."""
    t = np.linspace(0.6, 2 * np.pi - 0.6, n_arc)
    caps = np.linspace(1, 0.55, 6)[1:-1]
    return np.concatenate([np.exp(1j * t), caps * np.exp(1j * t[-1]), 0.55 * np.exp(1j * t[::-1]),
                           caps[::-1] * np.exp(1j * t[0])])


def near_boundary(cage: np.ndarray, per_edge: int = 40, seed: int = 0) -> np.ndarray:
    """Points packed against every edge (1e-7 to 0.2 edge lengths inside), the vertices and the
    edge midpoints themselves."""
    rng = np.random.default_rng(seed)
    a, b = cage, np.roll(cage, -1)
    length = np.abs(b - a)[:, None]
    along = rng.uniform(0.02, 0.98, (cage.size, per_edge))
    depth = 10.0 ** rng.uniform(-7, -0.7, (cage.size, per_edge)) * length
    inward = 1j * (b - a)[:, None] / length  # the cage is counter-clockwise
    p = (a[:, None] + along * (b - a)[:, None] + depth * inward).ravel()
    return np.concatenate([p[winding_numbers(cage, p) == 1], cage, (a + b) / 2])


@functools.cache
def case(name: str):
    """(cage, points) of a test case; the 24-point cage has enough points to pass MIN_ENTRIES."""
    if name == "lady":
        cage = lady_cage()
        return cage, points_inside(cage, 12321)
    if name == "24 points":
        cage = lady_cage(24)
        return cage, points_inside(cage, 24000)
    if name == "C shape":
        cage = c_shape()
        return cage, grid_inside(cage, 0.012)
    if name == "near boundary":
        cage = lady_cage()
        return cage, near_boundary(cage)
    raise KeyError(name)


@functools.cache
def dense(method: str, name: str):
    cage, z = case(name)
    return bind(method, cage, z, compress=False)


CASES = ["lady", "24 points", "C shape", "near boundary"]
MATRIX_CASES = [(m, c) for c in CASES for m in ("cauchy_green", "mean_value")] + [
    ("szego", "lady"), ("szego", "C shape")]


def wide(matrix):
    return matrix.astype(np.complex128 if np.iscomplexobj(matrix) else np.float64)


@pytest.mark.parametrize("method, name", MATRIX_CASES)
def test_every_row_is_within_the_tolerance_in_l1(method, name, monkeypatch):
    deformer = dense(method, name)
    C = deformer.matrix
    if (method, name) == ("mean_value", "24 points"):
        # Real and 24 columns: ranks near 12 save too little, so bind keeps it dense; the bound
        # is checked all the same.
        assert compressed.compress(C, case(name)[1]) is None
        monkeypatch.setattr(compressed, "MIN_SAVING", 1.0)
    packed = compressed.compress(C, case(name)[1])
    assert packed is not None and packed.shape == C.shape and packed.nbytes < C.nbytes
    errors = compressed.row_errors(packed, C)
    assert errors.max() <= TOL
    assert packed.max_error == pytest.approx(errors.max(), rel=1e-6)
    # The same through the frame's product, without todense: C~ column by column.
    n = C.shape[1]
    rebuilt = packed.matvec(np.eye(n, dtype=C.dtype))
    assert np.abs(wide(C) - rebuilt).sum(axis=1).max() <= TOL


@pytest.mark.parametrize("name", CASES)
def test_rows_sum_to_one_and_linear_precision_hold_to_the_tolerance(name):
    cage, z = case(name)
    deformer = dense("cauchy_green", name)
    C = wide(deformer.matrix)
    approx = compressed.compress(deformer.matrix, z).todense()
    assert np.abs(approx.sum(axis=1) - C.sum(axis=1)).max() <= TOL
    assert np.abs(approx.sum(axis=1) - 1).max() <= TOL + np.abs(C.sum(axis=1) - 1).max()
    rest = deformer.rest_targets
    c = rest.mean()
    size = np.abs(rest - c).max()
    exact = np.abs(C @ (rest - c) + c - z).max()
    assert exact < 1e-5 * size  # (the reference itself reproduces z)
    assert np.abs(approx @ (rest - c) + c - z).max() <= TOL * size + exact


@pytest.mark.parametrize("method", ["cauchy_green", "szego", "mean_value", "harmonic"])
def test_bind_results_with_and_without_compression_agree(method):
    if not methods.get(method).available:
        pytest.skip(f"{method} needs {methods.get(method).requires}")
    cage, z = case("lady")
    on, off = bind(method, cage, z), dense(method, "lady")
    assert on.compressed is not None and off.compressed is None
    assert np.array_equal(on.matrix, off.matrix)
    assert on.nbytes == on.matrix.nbytes + on.compressed.nbytes
    rng = np.random.default_rng(5)
    for targets in (on.rest_targets * (1 + 0.2j) + 0.3,
                    on.rest_targets + 0.1 * (rng.normal(size=cage.size) + 1j * rng.normal(size=cage.size)),
                    100 + on.rest_targets):  # far from the origin: the product is relative to the centre
        c = targets.mean()
        size = np.abs(targets - c).max()
        exact = wide(off.matrix) @ (targets - c) + c
        off_error = np.abs(off.deform(targets) - exact).max()
        assert np.abs(on.deform(targets) - exact).max() <= TOL * size + max(off_error, ROUNDING * size)


def test_p2p_rigid_positions_with_and_without_compression_agree():
    cage, z = case("lady")
    controls = controls_inside(cage, 26)
    on, off = bind("p2p_rigid", cage, z, controls), bind("p2p_rigid", cage, z, controls, compress=False)
    assert on.engine.compressed is not None and off.engine.compressed is None
    assert on.nbytes > off.nbytes
    # float64, independent of the stored complex64 C; the engine's internal vertex order (ccw from the
    # lowest vertex) is its own caller order, as coefficients() are
    reference = cauchy_green(on.engine.cage.vertices, z)
    for pose in (controls * 1.1 + 0.05j, controls + 0.2 * np.exp(1j * np.arange(26)), controls + 50):
        moved_on, moved_off = on.deform(pose), off.deform(pose)
        u, v = on.engine.coefficients()
        assert all(np.array_equal(a, b) for a, b in zip((u, v), off.engine.coefficients()))
        size = np.abs(u - u.mean()).max() + np.abs(v - v.mean()).max()
        exact = reference @ u + np.conj(reference @ v)
        off_error = np.abs(moved_off - exact).max()
        assert np.abs(moved_on - exact).max() <= TOL * size + max(off_error, ROUNDING * size)


def test_products_of_several_columns_and_real_matrices():
    cage, z = case("lady")
    for method in ("cauchy_green", "mean_value"):
        C = dense(method, "lady").matrix
        packed = compressed.compress(C, z)
        X = np.random.default_rng(2).normal(size=(C.shape[1], 3)).astype(C.dtype)
        both = packed.matvec(X)
        assert both.shape == (C.shape[0], 3) and both.dtype == packed.wide_dtype
        for j in range(3):
            assert np.array_equal(both[:, j], packed.matvec(X[:, j]))
        assert np.abs(both - wide(C) @ X).max() <= (TOL + ROUNDING) * np.abs(X).max()


def test_small_or_incompressible_matrices_are_left_dense():
    cage = lady_cage(24)
    z = points_inside(cage, 4096)
    deformer = bind("cauchy_green", cage, z)  # 98 k entries: the dense product is already fast
    assert deformer.compressed is None
    assert compressed.compress(deformer.matrix, z) is None
    # Full rank (noise): no saving, no compressed form.
    rng = np.random.default_rng(0)
    noise = rng.normal(size=(4096, 300)).astype(np.float32)
    assert compressed.compress(noise, rng.normal(size=4096) + 1j * rng.normal(size=4096)) is None
    # More bytes than allowed: none either.
    lady, points = case("lady")
    assert compressed.compress(dense("cauchy_green", "lady").matrix, points, max_bytes=10**5) is None


def test_what_is_not_compressed():
    cage, z = case("lady")
    controls = controls_inside(cage, 26)
    # A memory limit that holds the dense matrix but not the compression's work and result.
    tight = z.size * cage.size * 8 + compressed.work_bytes(z.size, cage.size) // 2
    assert bind("cauchy_green", cage, z, memory_limit=tight).compressed is None
    rigid = bind("p2p_rigid", cage, z, controls, compress=False).nbytes
    tight = rigid + compressed.work_bytes(z.size, cage.size) // 2
    assert bind("p2p_rigid", cage, z, controls, memory_limit=tight).engine.compressed is None
    assert bind("cauchy_green", cage, z, derivative=True).compressed is None  # rows scale as 1 / length
    assert bind("p2p", cage, z, controls).compressed is None  # a column per control
    deformer = bind("cauchy_green", cage, z)
    # A deformer copied with another matrix drops the compressed form rather than keep a stale one.
    assert dataclasses.replace(deformer, matrix=deformer.matrix[:, ::-1].copy()).compressed is None


def test_live_deformer_on_a_compressed_deformer():
    cage, z = case("lady")
    deformer = bind("cauchy_green", cage, z)
    assert deformer.compressed is not None
    wrapped = live(deformer)
    targets = deformer.rest_targets.copy()
    C = wide(deformer.matrix)
    size = np.abs(targets - targets.mean()).max()
    for step in range(4):  # a full product, then partial updates (dense columns) on top of it
        targets[7 * step] += 0.05
        exact = C @ (targets - targets.mean()) + targets.mean()
        assert np.abs(wrapped.deform(targets) - exact).max() <= (TOL + ROUNDING) * size
    assert wrapped.partial_updates == 3


def test_a_non_finite_entry_keeps_its_leaf_dense():
    cage, z = case("lady")
    C = dense("cauchy_green", "lady").matrix.copy()
    C[100, 5] = np.nan
    packed = compressed.compress(C, z)
    assert packed is not None and np.flatnonzero(np.isnan(packed.todense()).any(axis=1)).tolist() == [100]
    f = np.ones(C.shape[1], np.complex64)
    result = packed.matvec(f)
    assert np.isnan(result[100]) and np.isfinite(np.delete(result, 100)).all()


@pytest.mark.parametrize("call, words", [
    (lambda C, z: compressed.compress(C[None], z), "2-D"),
    (lambda C, z: compressed.compress(C.real.astype(int), z), "float or complex"),
    (lambda C, z: compressed.compress(C, z[:-1]), "one per row"),
    (lambda C, z: compressed.compress(C, np.where(np.arange(z.size) == 3, np.nan, z)), "finite"),
    (lambda C, z: compressed.compress(C, z, tolerance=0), "> 0"),
    (lambda C, z: compressed.compress(C, z, tolerance=-1e-6), "> 0"),
    (lambda C, z: compressed.compress(C, z, tolerance=float("nan")), "> 0"),
    (lambda C, z: compressed.compress(C, z, tolerance="tight"), "number"),
    (lambda C, z: compressed.compress(C, z).matvec(np.ones(5)), "expected 272 rows"),
    (lambda C, z: bind("cauchy_green", lady_cage(), z, compress="yes"), "compress must be True or False"),
])
def test_bad_input_is_refused(call, words):
    _, z = case("lady")
    with pytest.raises(InputError, match=words):
        call(dense("cauchy_green", "lady").matrix, z)


def test_points_as_an_xy_array_give_the_same_leaves():
    _, z = case("lady")
    C = dense("cauchy_green", "lady").matrix
    a = compressed.compress(C, z)
    b = compressed.compress(C, np.stack([z.real, z.imag], axis=1))
    assert np.array_equal(a.todense(), b.todense())
