"""MLS against a high-precision reference, budgets checked before the work, InputError for bad input."""

import importlib

import numpy as np
import pytest

import mls_reference as reference
from complex_deform.core import InputError, bind
from complex_deform.core.mls import MAX_ALPHA, mls

harmonic_module = importlib.import_module("complex_deform.core.harmonic")

RNG = np.random.default_rng(8)
CONTROLS = RNG.uniform(0, 1, 7) + 1j * RNG.uniform(0, 1, 7)
TARGETS = CONTROLS + 0.2 * (RNG.standard_normal(7) + 1j * RNG.standard_normal(7))
# Points spread over and beyond the controls, and one a hair from a control.
POINTS = np.concatenate([RNG.uniform(-0.2, 1.2, 12) + 1j * RNG.uniform(-0.2, 1.2, 12), [CONTROLS[4] + 1e-11]])
SIZE = 1.0


@pytest.mark.parametrize("kind", ["similarity", "affine"])
@pytest.mark.parametrize("alpha", [1.0, 10.0, 30.0, 100.0, MAX_ALPHA])
def test_mls_matches_a_high_precision_least_squares_fit_for_any_accepted_alpha(kind, alpha):
    got = mls(CONTROLS, POINTS, kind=kind, alpha=alpha) @ TARGETS
    fit = reference.affine if kind == "affine" else reference.similarity
    want = np.array([fit(CONTROLS, TARGETS, v, alpha) for v in POINTS])
    assert np.max(np.abs(got - want)) <= 1e-12 * SIZE
    on_control = mls(CONTROLS, CONTROLS[2], kind=kind, alpha=alpha) @ TARGETS
    assert abs(on_control[0] - TARGETS[2]) <= 1e-12 * SIZE


@pytest.mark.parametrize("alpha", [1.0, 50.0, MAX_ALPHA])
def test_affine_mls_reproduces_an_affine_map(alpha):
    def affine(z):
        return (0.3 - 1.2j) + 1.7 * z.real + (0.4 + 0.9j) * z.imag

    got = mls(CONTROLS, POINTS, kind="affine", alpha=alpha) @ affine(CONTROLS)
    assert np.max(np.abs(got - affine(POINTS))) <= 1e-12


def test_affine_mls_refuses_nearly_collinear_controls():
    controls = np.linspace(0, 1, 6) + 1j * 1e-8 * RNG.uniform(0, 1, 6)
    with pytest.raises(InputError, match="nearly on one"):
        mls(controls, [0.5], kind="affine")


def test_mls_with_a_cage_refuses_points_outside_it():
    square = [0, 1, 1 + 1j, 1j]
    with pytest.raises(ValueError, match="outside"):
        bind("mls_similarity", square, [0.5 + 0.5j, 3 + 3j], [0.2 + 0.2j, 0.8 + 0.7j])


@pytest.mark.parametrize("limit", [None, "1GB", True, -1, float("nan")])
def test_a_bad_memory_limit_is_an_input_error(limit):
    with pytest.raises(InputError, match="memory_limit"):
        bind("cauchy_green", [0, 1, 1j], [0.2 + 0.2j], memory_limit=limit)


@pytest.mark.parametrize("method", ["cauchy_green", "mean_value", "mls_similarity", "mls_rigid", "mls_affine", "p2p"])
def test_huge_targets_are_refused_not_turned_into_nan(method):
    square = np.array([0, 1, 1 + 1j, 1j])
    controls = [0.2 + 0.2j, 0.8 + 0.3j, 0.5 + 0.8j]
    control = method.startswith("mls") or method == "p2p"
    deformer = bind(method, square, [0.5 + 0.5j], controls if control else None)
    targets = np.full(3 if control else 4, 1e300)
    with pytest.raises(InputError, match="overflow"):
        deformer.deform(targets)
    assert np.isfinite(deformer.deform(np.asarray(controls if control else square) * 1e6)).all()


def test_mean_value_refuses_an_over_budget_bind_before_the_inside_test(monkeypatch):
    binding = importlib.import_module("complex_deform.core.binding")

    def no_inside_test(*_):
        raise AssertionError("the inside test ran before the memory check")

    monkeypatch.setattr(binding, "check_inside", no_inside_test)
    with pytest.raises(InputError, match="over the limit"):
        bind("mean_value", [0, 1, 1j], np.full(1000, 0.2 + 0.2j), memory_limit=1000)


def test_mls_memory_covers_the_coincidence_check_and_temporaries():
    controls = np.arange(5000) * (1 + 0.37j)
    with pytest.raises(InputError, match="over the limit"):
        bind("mls_similarity", None, [0.5], controls, memory_limit=10 * 2**20)


def test_harmonic_refuses_a_mesh_over_the_node_budget_before_triangulating(monkeypatch):
    spatial = pytest.importorskip("scipy.spatial")
    triangulated = []
    real_delaunay = spatial.Delaunay

    def recording(points, *args, **kwargs):
        triangulated.append(len(points))
        return real_delaunay(points, *args, **kwargs)

    monkeypatch.setattr(spatial, "Delaunay", recording)
    # A star squashed to aspect 1e-5: conforming would need ever more boundary nodes.
    angles = np.linspace(0, 2 * np.pi, 30, endpoint=False)
    radii = np.where(np.arange(30) % 2, 1.0, 0.5)
    cage = radii * np.cos(angles) + 1j * 1e-5 * radii * np.sin(angles)
    with pytest.raises(InputError, match="thinner than it is long"):
        bind("harmonic", cage, [0.1])
    assert triangulated and max(triangulated) <= harmonic_module.MAX_NODES


def test_harmonic_respects_a_small_memory_limit():
    pytest.importorskip("scipy")
    angles = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    star = (1 + 0.3 * np.cos(5 * angles)) * np.exp(1j * angles)
    # About 17,000 nodes at resolution 50; 100 MiB leaves room for about 8,700.
    with pytest.raises(InputError, match="over the memory limit"):
        bind("harmonic", star, [0.0], memory_limit=100 * 2**20, resolution=50)


def test_harmonic_barycentric_transforms_match_scipy():
    spatial = pytest.importorskip("scipy.spatial")
    points = np.random.default_rng(3).uniform(0, 1, (500, 2))
    ours = spatial.Delaunay(points)
    harmonic_module._set_barycentric_transforms(ours)
    reference = spatial.Delaunay(points).transform
    assert np.allclose(ours.transform, reference, rtol=1e-10, atol=1e-10 * np.abs(reference).max())
    queries = np.random.default_rng(4).uniform(-0.1, 1.1, (2000, 2))
    assert np.array_equal(ours.find_simplex(queries), spatial.Delaunay(points).find_simplex(queries))


@pytest.mark.parametrize("call", [
    lambda: bind("cauchy_green", [0, 1, 1j], [0.2 + 0.2j], dtype="not a dtype"),
    lambda: bind("cauchy_green", [0, 1, 1j], [0.2 + 0.2j], allow_outside="yes"),
    lambda: bind("cauchy_green", [0, 1, 1j], [0.2 + 0.2j], smoothness=1.0),
    lambda: bind("mls_similarity", None, [0.2], [0.0, 1.0], alpha=True),
    lambda: bind("mls_similarity", None, [0.2], [0.0, 1.0], alpha=MAX_ALPHA * 2),
])
def test_bad_arguments_are_input_errors_not_type_errors(call):
    with pytest.raises(InputError):
        call()
