"""MLS against per-point implementations of Schaefer et al.'s formulas with 2 x 2 matrices."""

import numpy as np
import pytest

from complex_deform.core.mls import RigidMLS, mls

RNG = np.random.default_rng(2006)
CONTROLS = np.array([0.1 + 0.2j, 0.9 + 0.1j, 1.1 + 0.8j, 0.4 + 1.0j, 0.55 + 0.5j, -0.2 + 0.6j])
POINTS = RNG.uniform(-0.3, 1.3, 400) + 1j * RNG.uniform(-0.2, 1.2, 400)
TARGETS = CONTROLS + 0.15 * (RNG.standard_normal(6) + 1j * RNG.standard_normal(6))


def xy(z):
    return np.array([z.real, z.imag])


def perp(u):
    """Schaefer's u^perp = (-u_y, u_x)."""
    return np.array([-u[1], u[0]])


def reference_terms(p, q, v, alpha):
    """Weights, centroids and centred controls/targets as row vectors (paper §2)."""
    P, Q, V = xy(p).T, xy(q).T, xy(v)
    w = np.sum((P - V) ** 2, axis=1) ** -alpha
    p_star = w @ P / w.sum()
    q_star = w @ Q / w.sum()
    return w, P - p_star, Q - q_star, V - p_star, q_star


def reference_similarity(p, q, v, alpha=1.0):
    """f_s(v) = sum q^_i (A_i / mu_s) + q* with the paper's 2 x 2 matrices A_i."""
    w, P_hat, Q_hat, u, q_star = reference_terms(p, q, v, alpha)
    mu = np.sum(w * np.sum(P_hat**2, axis=1))
    right = np.array([u, -perp(u)]).T
    f = q_star.copy()
    for wi, ph, qh in zip(w, P_hat, Q_hat):
        A = wi * np.array([ph, -perp(ph)]) @ right
        f += qh @ A / mu
    return f[0] + 1j * f[1]


def reference_affine(p, q, v, alpha=1.0):
    """f_a(v) = (v - p*) (sum w p^T p)^-1 sum w p^T q^ + q*, solved by least squares."""
    w, P_hat, Q_hat, u, q_star = reference_terms(p, q, v, alpha)
    root = np.sqrt(w)[:, None]
    M = np.linalg.lstsq(root * P_hat, root * Q_hat, rcond=None)[0]
    f = u @ M + q_star
    return f[0] + 1j * f[1]


def reference_rigid(p, q, v, alpha=1.0):
    """q* + R (v - p*) with R the weighted Procrustes rotation (SVD, no reflection)."""
    w, P_hat, Q_hat, u, q_star = reference_terms(p, q, v, alpha)
    U, _, Vt = np.linalg.svd((w[:, None] * Q_hat).T @ P_hat)
    R = U @ np.diag([1.0, np.linalg.det(U @ Vt)]) @ Vt
    f = R @ u + q_star
    return f[0] + 1j * f[1]


@pytest.mark.parametrize("alpha", [0.5, 1.0, 2.0])
def test_similarity_agrees_with_the_papers_matrices(alpha):
    expected = [reference_similarity(CONTROLS, TARGETS, v, alpha) for v in POINTS[:60]]
    coords = mls(CONTROLS, POINTS[:60], alpha=alpha)
    assert coords.dtype == np.complex128 and coords.shape == (60, CONTROLS.size)
    assert np.abs(coords @ TARGETS - expected).max() < 1e-12


@pytest.mark.parametrize("alpha", [0.5, 1.0, 2.0])
def test_affine_agrees_with_weighted_least_squares(alpha):
    expected = [reference_affine(CONTROLS, TARGETS, v, alpha) for v in POINTS[:60]]
    coords = mls(CONTROLS, POINTS[:60], kind="affine", alpha=alpha)
    assert coords.dtype == np.float64
    assert np.abs(coords @ TARGETS - expected).max() < 1e-12


@pytest.mark.parametrize("alpha", [0.5, 1.0, 2.0])
def test_rigid_agrees_with_weighted_procrustes(alpha):
    expected = [reference_rigid(CONTROLS, TARGETS, v, alpha) for v in POINTS[:60]]
    rigid = RigidMLS(CONTROLS, POINTS[:60], alpha=alpha, dtype=np.complex128)
    assert np.abs(rigid.deform(TARGETS) - expected).max() < 1e-12


def test_similarity_of_the_controls_is_reproduced():
    a, b = 1.4 * np.exp(0.8j), -0.3 + 2j
    coords = mls(CONTROLS, POINTS)
    assert np.abs(coords @ (a * CONTROLS + b) - (a * POINTS + b)).max() < 1e-12


def test_affine_map_of_the_controls_is_reproduced():
    M, t = np.array([[1.3, 0.4], [-0.2, 0.7]]), np.array([0.5, -1.0])

    def affine(z):
        moved = M @ xy(z) + t[:, None]
        return moved[0] + 1j * moved[1]

    coords = mls(CONTROLS, POINTS, kind="affine")
    assert np.abs(coords @ affine(CONTROLS) - affine(POINTS)).max() < 1e-12


@pytest.mark.parametrize("dtype, tolerance", [(np.complex128, 1e-12), (np.complex64, 2e-6)])
def test_rigid_motion_of_the_controls_is_reproduced(dtype, tolerance):
    rotation, shift = np.exp(2.1j), 40.0 - 25.0j
    rigid = RigidMLS(CONTROLS, POINTS, dtype=dtype)
    moved = rigid.deform(rotation * CONTROLS + shift)
    assert moved.dtype == dtype
    assert np.abs(moved - (rotation * POINTS + shift)).max() < tolerance * abs(shift)


def test_every_kind_interpolates_at_and_next_to_the_control_points():
    z = np.concatenate([CONTROLS, CONTROLS + 1e-17, CONTROLS * (1 + 1e-15)])
    unit = np.tile(np.eye(CONTROLS.size), (3, 1))
    for kind in ("similarity", "affine"):
        coords = mls(CONTROLS, z, kind=kind)
        assert np.isfinite(coords).all()
        assert np.abs(coords - unit).max() < 1e-12, kind
    rigid = RigidMLS(CONTROLS, z, dtype=np.complex128).deform(TARGETS)
    assert np.abs(rigid - np.tile(TARGETS, 3)).max() < 1e-12


def test_heavy_falloff_next_to_a_control_point_stays_finite():
    z = CONTROLS[:1] + np.array([1e-11, 1e-9, 1e-6])
    for kind in ("similarity", "affine"):
        coords = mls(CONTROLS, z, kind=kind, alpha=8.0)
        assert np.isfinite(coords).all()
        assert np.abs(coords.sum(axis=1) - 1).max() < 1e-9
    assert np.isfinite(RigidMLS(CONTROLS, z, alpha=8.0).deform(TARGETS)).all()


def test_one_control_point():
    z = POINTS[:50]
    assert np.array_equal(mls(CONTROLS[:1], z), np.ones((50, 1)))
    assert np.array_equal(mls(CONTROLS[:1], z, kind="affine"), np.ones((50, 1)))
    # Rigid MLS is not linear, so it can translate by itself.
    moved = RigidMLS(CONTROLS[:1], z, dtype=np.complex128).deform([CONTROLS[0] + 0.5 - 0.25j])
    assert np.abs(moved - (z + 0.5 - 0.25j)).max() < 1e-15


def test_two_control_points_give_the_similarity_through_them():
    p, q = CONTROLS[:2], np.array([1 + 1j, 3 + 2j])
    a = (q[1] - q[0]) / (p[1] - p[0])
    assert np.abs(mls(p, POINTS) @ q - (q[0] + a * (POINTS - p[0]))).max() < 1e-12


def test_rigid_stores_what_a_frame_needs():
    rigid = RigidMLS(CONTROLS, POINTS)
    m, p = POINTS.size, CONTROLS.size
    assert rigid.nbytes == m * p * (8 + 4) + m * 8  # complex64 R, float32 weights, v - p*
    assert rigid.nbytes <= 2 * m * p * 8  # what bind budgets for it


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: mls(np.array([0, 1, 1e-12]), POINTS), "coincide"),
        (lambda: mls(np.array([0.5, 0.5 + 1e-12]), POINTS), "coincide"),
        (lambda: mls([], POINTS), "at least one control point"),
        (lambda: mls(CONTROLS, POINTS, kind="rigid"), "RigidMLS"),
        (lambda: mls(CONTROLS, POINTS, kind="projective"), "kind must be one of"),
        (lambda: mls(CONTROLS, POINTS, alpha=0), "alpha must be a number"),
        (lambda: mls(CONTROLS, POINTS, alpha=np.nan), "alpha must be a number"),
        (lambda: mls(np.array([0, 1 + 1j, 2 + 2j]), POINTS, kind="affine"), "not on one line"),
        (lambda: mls(CONTROLS[:2], POINTS, kind="affine"), "not on one line"),
        (lambda: RigidMLS(np.array([0, 1, 1]), POINTS), "coincide"),
        (lambda: RigidMLS(CONTROLS, POINTS).deform(TARGETS[:3]), "expected 6 value"),
        (lambda: RigidMLS(CONTROLS, POINTS, dtype=np.float32), "complex64 or complex128"),
    ],
)
def test_bad_input_is_refused_with_a_clear_message(call, message):
    with pytest.raises(ValueError, match=message):
        call()
