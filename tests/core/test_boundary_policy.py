"""Issue 8: one boundary policy, exact predicates, float32 storage far from the origin, and
budgets that bound Szegő's and P2P's work.  References are independent: exact rationals,
limits approached from inside, the paper's vertex limit, the definition of the least squares."""

from fractions import Fraction

import numpy as np
import pytest

from complex_deform.core import bind, cauchy_green, p2p, szego, szego_correction
from complex_deform.core.geometry import BOUNDARY_TOL, find_self_intersection, make_cage, orientation, winding_numbers
from complex_deform.core.sampling import boundary_samples
from polygons import blob, inward_normal

# A square with one corner cut by a short edge, far from the origin (the Szegő case).
CUT = np.array([0, 1, 1 + (1 - 1e-4) * 1j, 1 - 1e-4 + 1j, 1j]) * 3.0 + (4e3 + 2e3j)


def test_points_on_short_edges_far_away_get_the_inside_value():
    samples = boundary_samples(make_cage(CUT), 8).points  # a + t (b - a): rounded off the line
    C = cauchy_green(CUT, samples)
    assert np.abs(C.sum(axis=1) - 1).max() < 1e-9  # the exterior value would sum to 0
    assert np.abs(C @ CUT - samples).max() < 1e-9 * 3


def test_a_point_inside_by_the_policy_is_accepted_by_every_method():
    cage = CUT
    edge = 2  # the short one
    a, b = cage[edge], cage[edge + 1]
    outside = a + 0.5 * (b - a) - 1e-12 * 3 * inward_normal(cage, edge)
    assert winding_numbers(cage, [outside])[0] == 0  # really outside, within the tolerance
    for method in ("cauchy_green", "szego"):
        bound = bind(method, cage, [outside], dtype=np.complex128)
        assert abs(bound.deform(cage)[0] - outside) < 1e-9 * 3
    pinned = bind("p2p", cage, [outside], control_points=[outside, cage.mean()], exact=True, dtype=np.complex128)
    assert abs(pinned.deform([outside + 1, cage.mean()])[0] - (outside + 1)) < 1e-9
    with pytest.raises(ValueError, match="outside the cage"):
        bind("cauchy_green", cage, [a + 0.5 * (b - a) - 10 * BOUNDARY_TOL * 3 * inward_normal(cage, edge)])


def test_the_boundary_value_is_the_limit_from_inside_on_edges_and_at_vertices():
    cage = blob(12, lobes=3)
    edge, t = 4, 0.3
    a, b = cage[edge], cage[edge + 1]
    on = a + t * (b - a)
    steps = 10.0 ** -np.arange(4, 8)
    inside = cauchy_green(cage, on + steps * inward_normal(cage, edge))
    gaps = np.abs(inside - cauchy_green(cage, [on])).max(axis=1)
    assert gaps[-1] < 1e-5 and np.all(np.diff(np.log10(gaps)) < -0.5)  # converges as the step shrinks
    # At a vertex: log|A_j / A_(j-1)| + i (2 pi - theta_j) over 2 pi i on the vertex's own column.
    j = 5
    previous, following = cage[j - 1] - cage[j], cage[j + 1] - cage[j]
    theta = np.mod(np.angle(previous / following), 2 * np.pi)
    expected = (np.log(abs(following / -previous)) + 1j * (2 * np.pi - theta)) / (2j * np.pi)
    at = cauchy_green(cage, [cage[j]])[0]
    assert abs(at[j] - expected) < 1e-12 and abs(at.sum() - 1) < 1e-12
    bisector = inward_normal(cage, j) + inward_normal(cage, j - 1)
    near = cauchy_green(cage, cage[j] + 1e-9 * bisector / abs(bisector))[0]
    assert np.abs(near - at).max() < 1e-6


def test_szego_on_a_cut_square_far_away_translates_rigidly_and_reproduces_the_cage():
    M = szego_correction(CUT)
    assert np.abs(M.sum(axis=1) - 1).max() < 1e-10
    assert np.abs(M @ CUT - CUT).max() < 1e-9 * 3
    z = CUT.mean() + np.array([0.3, -0.5j, 1 + 1j])
    deformer = bind("szego", CUT, z)  # complex64 storage
    assert np.abs(deformer.deform(CUT + 0.25) - (z + 0.25)).max() < 1e-5 * 3


def test_complex64_storage_keeps_its_digits_far_from_the_origin():
    cage = blob(28, lobes=1, depth=0.0) + 1e4 * (3 - 2j)  # a plain convex 28-gon 1e4 sizes away
    controls = cage.mean() + np.array([0.2, -0.3j, 0.1 + 0.4j])
    z = cage.mean() + 0.5 * np.exp(1j * np.linspace(0, 6, 40))
    for method, kwargs in (("cauchy_green", {}), ("szego", {}),
                           ("p2p", dict(control_points=controls, exact=True))):
        deformer = bind(method, cage, np.concatenate([z, controls]), **kwargs)
        assert np.iscomplexobj(deformer.matrix) and deformer.matrix.dtype == np.complex64
        rest = controls if method == "p2p" else cage
        assert np.abs(deformer.deform(rest) - np.concatenate([z, controls])).max() < 1e-5 * 2


def _exact_sign(a, b, c):
    f = [Fraction(float(v)) for v in (a.real, a.imag, b.real, b.imag, c.real, c.imag)]
    det = (f[2] - f[0]) * (f[5] - f[1]) - (f[3] - f[1]) * (f[4] - f[0])
    return (det > 0) - (det < 0)


def test_orientation_is_exact_where_floats_get_the_sign_wrong():
    rng = np.random.default_rng(3)
    a, b = 12.0 + 12.0j, 24.0 + 24.0j
    c = 0.5 + 0.5j + (rng.integers(-64, 64, 2000) + 1j * rng.integers(-64, 64, 2000)) * 2.0 ** -53
    naive = np.sign(((np.conj(b - a) * (c - a)).imag))
    exact = np.array([_exact_sign(a, b, w) for w in c])
    assert np.any(naive != exact)  # the float test alone can tell them apart wrongly
    assert np.array_equal(orientation(a, b, c), exact)


def test_orientation_is_exact_over_every_scale_and_on_exactly_collinear_points():
    rng = np.random.default_rng(4)
    scale = 10.0 ** rng.uniform(-300, 300, (3000, 1))
    a, b = (scale * (rng.normal(size=(3000, 1)) + 1j * rng.normal(size=(3000, 1))) for _ in range(2))
    t = rng.choice([0.5, 0.25, 3.0, rng.uniform()], size=(3000, 1))
    c = a + t * (b - a) + scale * 2.0 ** -rng.integers(40, 60, (3000, 1)) * rng.choice([-1, 0, 1], (3000, 1))
    a, b, c = a.ravel(), b.ravel(), c.ravel()
    exact = np.array([_exact_sign(*triple) for triple in zip(a, b, c)])
    assert {-1, 0, 1} <= set(exact)
    assert np.array_equal(orientation(a, b, c), exact)


def test_thin_near_collinear_polygons_are_simple_and_touching_ones_are_not():
    x = np.linspace(0, 1, 40)
    top = x + 1j * 1e-6 * (1 + 1e-7 * np.sin(50 * x))  # nearly collinear, aspect 1e-6
    thin = np.concatenate([[0j], x[1:] + 0j, top[::-1]])
    assert find_self_intersection(thin) is None
    make_cage(thin)
    touching = np.array([0, 2, 2 + 1j, 1 + 0j, 1j])  # vertex 3 lies exactly on edge 0
    assert find_self_intersection(touching) is not None
    with pytest.raises(ValueError, match="intersects itself"):
        make_cage(touching)
    with pytest.raises(ValueError, match="zero area"):
        make_cage(np.array([0, 1, 3, 2]) * (1 + 1j))  # edge-on: collinear, folds back on itself


def test_the_streamed_least_squares_match_the_qr_route(monkeypatch):
    cage = blob(60, lobes=4) * (2 - 1j) + 50
    controls = cage.mean() + np.array([0.3, -0.4j, 0.2 + 0.5j])
    direct = szego_correction(cage)
    soft = p2p.p2p_correction(cage, controls, derivative_targets=[1])
    pinned = p2p.p2p_correction(cage, controls, exact=True)
    monkeypatch.setattr(szego, "QR_ENTRIES", 0)
    monkeypatch.setattr(p2p, "QR_ENTRIES", 0)
    streamed = szego_correction(cage)
    assert np.abs(streamed @ cage - cage).max() < 1e-10
    assert np.abs(streamed - direct).max() < 1e-6 * np.abs(direct).max()
    assert np.abs(p2p.p2p_correction(cage, controls, derivative_targets=[1]) - soft).max() < 1e-6 * np.abs(soft).max()
    again = p2p.p2p_correction(cage, controls, exact=True)
    assert np.abs(again - pinned).max() < 1e-6 * np.abs(pinned).max()
    C = cauchy_green(cage, controls)
    assert np.abs(C @ again - np.eye(3)).max() < 1e-10


def test_szego_and_p2p_refuse_over_budget_binds_before_the_work_in_the_artists_terms():
    cage = blob(2000)
    for method, kwargs in (("szego", {}), ("p2p", dict(control_points=[0.1, 0.2j]))):
        with pytest.raises(ValueError, match="Memory Limit") as error:
            bind(method, cage, [0.0], memory_limit=64 << 20, **kwargs)
        assert "memory_limit=" not in str(error.value)
    assert szego.work_bytes(2000) < 1 << 30  # the default budget covers a 2000-point Szegő bind
    assert p2p.work_bytes(6000, 8) > 1 << 30  # and refuses (not MemoryError) a 6000-point P2P one


def test_a_point_moved_onto_a_short_edge_far_away_keeps_its_digits():
    """Snapped points get their foot on the edge in centred coordinates: at 1e4 of the size from the
    origin the foot a + t (b - a) would be 1e-12 off, which near the vertex of a 1e-4 edge moved the
    coordinates by 7e-9 (fuzz case 279: 1e-8).  Reference: the same numbers moved back to the origin, exactly."""
    far = 3e4 + 1e4j
    cage = CUT - CUT.mean() + far
    edge = 2  # the short one
    a, b = cage[edge], cage[edge + 1]
    points = a + np.array([1e-6, 1e-4, 0.5, 0.99]) * (b - a)  # rounded off the line by about 1e-12
    assert (winding_numbers(cage, points) == 0).any()  # some are outside: they are moved onto the edge
    near_origin = cauchy_green(cage - far, points - far)  # exact (Sterbenz): the very same numbers
    assert np.abs(cauchy_green(cage, points) - near_origin).max() < 1e-12


@pytest.mark.parametrize("method", ["cauchy_green", "szego", "mean_value"])
def test_the_same_polygon_from_any_first_vertex_or_orientation_is_bound_bit_for_bit(method):
    cage, z = blob(17, lobes=3), np.array([0.1 + 0.2j, -0.3j, 0.5, 0.2 - 0.1j])
    reference = bind(method, cage, z, dtype=np.complex128).matrix
    for shift in (1, 5, 16):
        assert np.array_equal(bind(method, np.roll(cage, shift), z, dtype=np.complex128).matrix,
                              np.roll(reference, shift, axis=1))
    assert np.array_equal(bind(method, cage[::-1], z, dtype=np.complex128).matrix, reference[:, ::-1])
