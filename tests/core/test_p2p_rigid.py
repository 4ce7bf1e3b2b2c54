"""P2P Rigid: a harmonic as-rigid-as-possible map in Cauchy–Green space.

References are independent of the solver: finite differences of the
deformed points, exact rigid motions, the singular values of a 2 x 2
Jacobian by SVD, the energy recomputed from the definition with the public
derivative coordinates, and P2P / MLS as the baselines it must beat.
"""

import numpy as np
import pytest

from benchmarks.bench_p2p_rigid import (PERSON_POSES, POSES, fd_singular_values, figure_arm, mermaid_fin,
                                        person_arm_pulled, person_arm_raised, person_kick, stretched_bar)
from complex_deform.core import bind, cauchy_green, cauchy_green_derivative, live
from complex_deform.core import p2p_rigid
from complex_deform.core.p2p import fixed_rotations
from complex_deform.core.sampling import boundary_samples
from complex_deform.core.geometry import make_cage
from polygons import interior_points, u_shape

RNG = np.random.default_rng(21)
U = u_shape(10)
U_CONTROLS = np.array([0.65 + 1.8j, 0.65 + 0.25j, 1.5 + 0.2j, 2.35 + 0.25j, 2.35 + 1.8j])
U_POINTS = interior_points(RNG, U, 600)
U_SIZE = 3.0


def test_rest_targets_give_the_identity_and_it_is_not_linear():
    deformer = bind("p2p_rigid", U, U_POINTS, U_CONTROLS, dtype=np.complex128)
    assert np.abs(deformer.deform(U_CONTROLS) - U_POINTS).max() < 1e-10
    assert live(deformer) is deformer  # LiveDeformer needs a matrix product; this is a solve
    assert deformer.message == "" and not deformer.status.folded


@pytest.mark.parametrize("exact", [False, True])
def test_an_isometric_pose_gives_back_the_rigid_motion(exact):
    deformer = bind("p2p_rigid", U, U_POINTS, U_CONTROLS, dtype=np.complex128, exact=exact)
    a, b = np.exp(2.1j), 0.7 - 0.4j
    moved = deformer.deform(a * U_CONTROLS + b)
    assert np.abs(moved - (a * U_POINTS + b)).max() < 1e-6 * U_SIZE
    # From there, a second rigid motion is reached by the warm-started iterations too.
    c = np.exp(-0.3j)
    moved = deformer.deform(c * (a * U_CONTROLS + b))
    assert np.abs(moved - c * (a * U_POINTS + b)).max() < 1e-6 * U_SIZE


def test_singular_values_and_derivative_match_finite_differences():
    pose = figure_arm()
    z = pose.points(0.2)
    h = 1e-5
    stencil = np.concatenate([z, z + h, z - h, z + 1j * h, z - 1j * h])
    deformer = bind("p2p_rigid", pose.cage, stencil, pose.controls, dtype=np.complex128)
    f = deformer.deform(pose.targets).reshape(5, z.size)
    assert not deformer.status.folded
    fx, fy = (f[1] - f[2]) / (2 * h), (f[3] - f[4]) / (2 * h)
    J = np.stack([np.stack([fx.real, fy.real], -1), np.stack([fx.imag, fy.imag], -1)], -2)
    expected = np.linalg.svd(J, compute_uv=False)
    got = deformer.singular_values()[:z.size]
    assert np.abs(got - expected).max() < 1e-6 * np.abs(expected).max()
    assert np.ptp(expected) > 0.1  # the pose is far from the identity
    # derivative=True gives the conformal part f_z = (f_x - i f_y) / 2.
    derivative = bind("p2p_rigid", pose.cage, stencil, pose.controls, dtype=np.complex128, derivative=True)
    phi = derivative.deform(pose.targets)[:z.size]
    assert np.abs(phi - (fx - 1j * fy) / 2).max() < 1e-6


def test_a_stretched_limb_keeps_its_width_where_p2p_scales_it():
    pose = stretched_bar()
    z = pose.points(0.05)
    middle = z[(z.real > 1.2) & (z.real < 2.8)]
    rigid = bind("p2p_rigid", pose.cage, middle, pose.controls)
    rigid.deform(pose.targets)
    major, minor = rigid.singular_values().T
    assert np.abs(minor - 1).max() < 0.1
    assert np.median(major) > 1.15  # it does stretch along the limb
    p2p = bind("p2p", pose.cage, middle, pose.controls, derivative=True)
    scale = np.abs(p2p.deform(pose.targets))
    assert np.median(scale) > 1.15  # conformal: the width grows with the length


def _landed(pose):
    """The pose's grid points and their singular values by finite differences, once P2P Rigid has
    landed its pins within 1 % of the shape's size without folding."""
    z = pose.points(0.06)
    deformer = bind("p2p_rigid", pose.cage, np.concatenate([z, pose.controls]), pose.controls)
    moved = deformer.deform(pose.targets)
    assert np.abs(moved[z.size:] - pose.targets).max() < 0.01 * pose.size
    assert not deformer.status.folded
    singular = fd_singular_values(lambda w: bind("p2p_rigid", pose.cage, w, pose.controls).deform(pose.targets),
                                  z, 1e-4 * pose.size)
    return z, singular


@pytest.mark.parametrize("make", POSES, ids=lambda make: make.__name__)
def test_poses_keep_sizes_and_land_the_pins(make):
    pose = make()
    z, singular = _landed(pose)
    if make is stretched_bar:
        return  # a stretch is not rigid: its length grows by design (the test above)
    inside = np.mean((singular >= 0.85) & (singular <= 1.2))
    assert inside >= 0.9
    # The conformal baseline does measurably worse on the same pose.
    scale = np.abs(bind("p2p", pose.cage, z, pose.controls, derivative=True).deform(pose.targets))
    assert np.mean((scale >= 0.85) & (scale <= 1.2)) < inside - 0.1


@pytest.mark.parametrize("make", PERSON_POSES, ids=lambda make: make.__name__)
def test_a_standing_figure_keeps_its_sizes_when_a_limb_is_pulled_or_kicked(make):
    pose = make()
    z, singular = _landed(pose)
    assert np.mean((singular >= 0.85) & (singular <= 1.2)) >= 0.9
    if make is person_arm_pulled:
        # The pulled forearm lengthens and keeps its width; conformal P2P widens it as much.
        forearm = (z.real > 1.6) & (z.real < 2.0)
        major, minor = singular[forearm].T
        assert np.median(major) > 1.15 and np.abs(minor - 1).max() < 0.1
        scale = np.abs(bind("p2p", pose.cage, z[forearm], pose.controls, derivative=True).deform(pose.targets))
        assert np.median(scale) > 1.15


def _no_fold_sweep(monkeypatch=None):
    pose = mermaid_fin()
    z = pose.points(0.08)
    h = 1e-5 * pose.size
    stencil = np.concatenate([z + h, z - h, z + 1j * h, z - 1j * h])
    deformer = bind("p2p_rigid", pose.cage, np.concatenate([z, stencil]), pose.controls, dtype=np.complex128)
    rng = np.random.default_rng(7)
    smallest, messages = [], []
    for _ in range(12):
        deformer.reset()
        targets = pose.controls + 0.6 * (rng.normal(size=pose.controls.size) + 1j * rng.normal(size=pose.controls.size))
        f = deformer.deform(targets)
        assert np.isfinite(f).all()
        f = f[z.size:].reshape(4, z.size)
        fx, fy = (f[0] - f[1]) / (2 * h), (f[2] - f[3]) / (2 * h)
        smallest.append((fx.real * fy.imag - fx.imag * fy.real).min())  # Jacobian determinant
        messages.append(deformer.message)
    return np.array(smallest), messages


def test_no_fold_over_random_drags_and_the_status_says_when_it_held_back():
    determinant, messages = _no_fold_sweep()
    assert determinant.min() > 0
    assert p2p_rigid.FOLD_MESSAGE in messages  # the sweep does reach poses that would fold


def test_the_fold_check_is_what_keeps_the_sweep_fold_free(monkeypatch):
    monkeypatch.setattr(p2p_rigid.RigidP2P, "_fold_step", staticmethod(lambda *states: 1.0))
    determinant, _ = _no_fold_sweep()
    assert determinant.min() < 0


@pytest.mark.parametrize("make, angle, frames, spacing", [(person_kick, 75, 10, 0.04), (person_kick, 90, 1, 0.06),
                                                          (person_kick, 90, 1, 0.03), (person_arm_raised, 90, 1, 0.04)],
                         ids=["kick 75 in 10 frames", "kick 90, spacing 0.06", "kick 90, spacing 0.03", "arm raised 90"])
def test_a_pose_whose_straight_path_dips_past_the_bound_is_still_reached(make, angle, frames, spacing):
    """On the straight path from one frame's state to the next, some vertex passes
    |Psi'| > k |Phi'| and recovers: the pose itself is fold-free, so it is shown, not held back
    (checked here by finite differences of the map rebuilt from its public coefficients)."""
    pose = make(np.radians(angle))
    z = pose.points(spacing)
    deformer = bind("p2p_rigid", pose.cage, np.concatenate([z, pose.controls]), pose.controls,
                    dtype=np.complex128)
    for frame in range(1, frames + 1):
        targets = make(np.radians(angle) * frame / frames).targets
        moved = deformer.deform(targets)
        assert not deformer.status.folded
        assert np.abs(moved[z.size:] - targets).max() < 0.01 * pose.size
    u, v = deformer.engine.coefficients()
    vertices = deformer.engine.cage.vertices
    f = lambda w: cauchy_green(vertices, w) @ u + np.conj(cauchy_green(vertices, w) @ v)
    h = 1e-5 * pose.size
    fx, fy = (f(z + h) - f(z - h)) / (2 * h), (f(z + 1j * h) - f(z - 1j * h)) / (2 * h)
    assert (fx.real * fy.imag - fx.imag * fy.real).min() > 0


def _energy(engine, targets, derivatives=()):
    """The energy of the last frame from its definition, with the public coordinates."""
    cage = make_cage(engine.cage)
    u, v = engine.coefficients()
    vertices = cage.vertices
    f = lambda w: cauchy_green(vertices, w) @ u + np.conj(cauchy_green(vertices, w) @ v)
    d1 = lambda w, c: cauchy_green_derivative(vertices, w) @ c
    pins = np.sum(np.abs(f(engine.controls) - targets) ** 2)
    phi, psi = d1(engine.samples, u), d1(engine.samples, v)
    arap = engine.rigidity ** 2 * np.sum(engine.areas * ((np.abs(phi) - 1) ** 2 + np.abs(psi) ** 2))
    samples = boundary_samples(cage, p2p_rigid.DEFAULT_SAMPLES_PER_EDGE)
    second = lambda c: cauchy_green_derivative(vertices, samples.points, order=2) @ c
    smooth = (p2p_rigid.DEFAULT_SMOOTHNESS * cage.length ** 1.5) ** 2 * np.sum(
        samples.weights * (np.abs(second(u)) ** 2 + np.abs(second(v)) ** 2))
    return pins + arap + smooth


@pytest.mark.parametrize("dtype", [np.complex128, np.complex64])
def test_energy_decreases_monotonically_and_is_the_definitions(dtype):
    pose = mermaid_fin()
    deformer = bind("p2p_rigid", pose.cage, pose.points(0.1), pose.controls, dtype=dtype,
                    tolerance=1e-7, max_iterations=1000)
    deformer.deform(pose.targets)
    energies = np.array(deformer.status.energies)
    assert energies.size > 5 and deformer.status.converged
    assert np.all(np.diff(energies) <= 1e-12 * energies[0])
    assert energies[-1] < 0.5 * energies[0]
    # The last recorded E(x_k, R_k) bounds E(x_k) = min_R E(x_k, R), which it nears at convergence.
    true = _energy(deformer.engine, pose.targets)
    assert true <= energies[-1] * (1 + 1e-9)
    assert energies[-1] <= true * (1 + 1e-3)


def test_parameters_are_scale_free():
    pose = figure_arm()
    z = pose.points(0.2)
    small = bind("p2p_rigid", pose.cage, z, pose.controls, dtype=np.complex128).deform(pose.targets)
    s = 1000.0
    large = bind("p2p_rigid", s * pose.cage, s * z, s * pose.controls, dtype=np.complex128).deform(s * pose.targets)
    assert np.abs(large / s - small).max() < 1e-6 * pose.size


def test_auto_rotation_is_free_and_fixed_rotation_is_imposed():
    """The arm swings 90 degrees with its controls unrotated: in Auto the hand turns with it;
    Fixed at 0 keeps the hand level (P2P the same way, through the same mask)."""
    pose = figure_arm()
    hand = pose.controls[-1]
    angles = np.full(pose.controls.size, np.nan)
    angles[-1] = 0.0
    mask, derivatives = fixed_rotations(angles)
    for method in ("p2p_rigid", "p2p"):
        auto = bind(method, pose.cage, [hand], pose.controls, derivative=True, dtype=np.complex128)
        fixed = bind(method, pose.cage, [hand], pose.controls, derivative=True, dtype=np.complex128,
                     derivative_targets=mask)
        free_turn = np.angle(auto.deform(pose.targets)[0])
        kept = fixed.deform(pose.targets, derivatives)[0]
        assert abs(free_turn - np.pi / 2) < 0.2, method
        assert abs(np.angle(kept)) < 0.05, method
    # A fixed angle turns the map there by that angle.
    rigid = bind("p2p_rigid", pose.cage, [hand], pose.controls, derivative=True, derivative_targets=mask)
    turned = rigid.deform(pose.targets, np.exp([1.2j]))[0]
    assert abs(np.angle(turned) - 1.2) < 0.05
    with pytest.raises(ValueError, match="finite"):
        fixed_rotations([np.inf, 0])


def test_no_control_is_the_identity_and_one_is_a_translation():
    none = bind("p2p_rigid", U, U_POINTS, [])
    assert np.abs(none.deform([]) - U_POINTS).max() < 1e-6
    one = bind("p2p_rigid", U, U_POINTS, [1.5 + 0.2j], dtype=np.complex128)
    assert np.abs(one.deform([1.9 + 0.1j]) - (U_POINTS + 0.4 - 0.1j)).max() < 1e-9


def test_bad_input_is_refused_with_a_message_and_changes_nothing():
    deformer = bind("p2p_rigid", U, U_POINTS, U_CONTROLS)
    before = deformer.deform(U_CONTROLS + 0.1)
    with pytest.raises(ValueError, match="expected 5"):
        deformer.deform(U_CONTROLS[:3])
    with pytest.raises(ValueError, match="NaN"):
        deformer.deform(np.full(5, np.nan))
    with pytest.raises(ValueError, match="derivative_targets"):
        deformer.deform(U_CONTROLS, derivatives=[1])
    assert np.abs(deformer.deform(U_CONTROLS + 0.1) - before).max() < 1e-5
    with pytest.raises(ValueError, match="unknown parameter"):
        bind("p2p_rigid", U, U_POINTS, U_CONTROLS, alpha=1)
    with pytest.raises(ValueError, match="rigidity"):
        bind("p2p_rigid", U, U_POINTS, U_CONTROLS, rigidity=-1)
    with pytest.raises(ValueError, match="samples"):
        bind("p2p_rigid", U, U_POINTS, U_CONTROLS, samples=2.5)
    with pytest.raises(ValueError, match="outside"):
        bind("p2p_rigid", U, [10.0], U_CONTROLS)


def test_mesh_points_on_the_cage_get_finite_values_and_follow_the_map():
    """A vertex of the mesh on a cage vertex (derivative coordinates singular there) or a
    rounding error outside gets finite singular values and the boundary position."""
    pose = figure_arm()
    on_boundary = np.array([pose.cage[3], pose.cage[10] * (1 + 1e-13), 0.5 * (pose.cage[20] + pose.cage[21])])
    inner = pose.points(0.2)
    deformer = bind("p2p_rigid", pose.cage, np.concatenate([inner, on_boundary]), pose.controls,
                    dtype=np.complex128)
    moved = deformer.deform(pose.targets)
    assert np.isfinite(moved).all() and np.isfinite(deformer.singular_values()).all()
    u, v = deformer.engine.coefficients()
    cage = make_cage(pose.cage).vertices
    expected = cauchy_green(cage, on_boundary) @ u + np.conj(cauchy_green(cage, on_boundary) @ v)
    assert np.abs(moved[inner.size:] - expected).max() < 1e-9


def test_the_fold_certificate_implies_the_dense_check_and_spares_it_on_small_steps(monkeypatch):
    """The O(m) certificate (no product by C') may only pass points that the dense check finds
    fold-free all along the segment; on a slow drag it must spare most of the dense work."""
    pose = mermaid_fin()
    z = pose.points(0.05)
    deformer = bind("p2p_rigid", pose.cage, z, pose.controls, dtype=np.complex128)
    engine = deformer.engine
    vertices = make_cage(pose.cage).vertices
    D = cauchy_green_derivative(vertices, z)  # the public coordinates, not the engine's matrix
    n = vertices.size
    rng = np.random.default_rng(3)
    proved = unproved = 0
    for _ in range(30):
        deformer.deform(pose.controls + 0.06 * pose.size * (
            rng.normal(size=pose.controls.size) + 1j * rng.normal(size=pose.controls.size)))
        for scale in (1e-3, 1e-2, 0.1):  # candidate states at several distances
            end = engine._x + scale * pose.size / np.sqrt(n) * (rng.normal(size=2 * n) + 1j * rng.normal(size=2 * n))
            ok = engine._certified(engine._x, end)
            proved, unproved = proved + ok.sum(), unproved + (~ok).sum()
            for s in (0.0, 0.5, 1.0):
                x = engine._x + s * (end - engine._x)
                phi, psi = D[ok] @ x[:n], D[ok] @ np.conj(x[n:])
                assert np.all(np.abs(psi) <= p2p_rigid.MAX_DILATATION * np.abs(phi) * (1 + 1e-9))
    assert proved > 0.2 * (proved + unproved) and unproved > 0.01 * (proved + unproved)
    # A slow drag of the fin: few points need the dense check, and no frame folds.
    evaluated = []
    original = p2p_rigid.RigidP2P._derivatives_at
    monkeypatch.setattr(p2p_rigid.RigidP2P, "_derivatives_at",
                        lambda self, x, rows=None: evaluated.append(z.size if rows is None else len(rows))
                        or original(self, x, rows))
    deformer.reset()
    targets = pose.controls.copy()
    for k in range(30):
        targets[-1] = pose.controls[-1] + 0.002j * pose.size * k
        deformer.deform(targets)
        assert not deformer.status.folded
    print(sum(evaluated) / (2 * 30 * z.size))
    assert sum(evaluated) < 0.25 * (2 * 30 * z.size)  # the dense check would be 2 per frame
    phi = D @ engine._x[:n]
    assert np.abs(engine.derivatives()[0] - phi).max() < 1e-6 * np.abs(phi).max()  # on demand, exact


@pytest.mark.parametrize("make", [figure_arm, mermaid_fin], ids=lambda make: make.__name__)
def test_a_fixed_control_at_a_free_end_turns_its_part_by_45_degrees_without_folding(make):
    """A Fixed empty at the end of a limb (hand, fin), the other pins where they were: the part
    around it turns by the empty's angle, every vertex fold-free (finite-difference Jacobians)."""
    pose = make()
    z = pose.points(0.06)
    end = pose.controls[-1]
    part = z[np.abs(z - end) < 0.25]
    h = 1e-5 * pose.size
    stencil = np.concatenate([z + h, z - h, z + 1j * h, z - 1j * h])
    angles = np.full(pose.controls.size, np.nan)
    angles[-1] = 0.0
    mask, _ = fixed_rotations(angles)
    deformer = bind("p2p_rigid", pose.cage, np.concatenate([part, stencil]), pose.controls,
                    dtype=np.complex128, derivative_targets=mask)
    for angle in (0.2, 0.6, np.pi / 4):
        deformer.reset()
        moved = deformer.deform(pose.controls, np.exp([1j * angle]))
        assert not deformer.status.folded, angle
        f = moved[part.size:].reshape(4, z.size)
        fx, fy = (f[0] - f[1]) / (2 * h), (f[2] - f[3]) / (2 * h)
        assert (fx.real * fy.imag - fx.imag * fy.real).min() > 0, angle
        # The part's best-fitting rotation (exact geometry, not the solver's Phi') is the angle.
        assert abs(np.angle(p2p_rigid._rotation_change(part, moved[:part.size])) - angle) < 0.05 * angle


def test_a_fixed_turn_that_would_fold_is_held_back_while_the_pins_keep_following():
    """Control 1 of the figure is a body pin about 1 from three others: turning it Fixed folds
    the map from about 0.3 rad.  The turn is held back, not the pose: every frame of a drag
    that also turns it lands the pins, stays fold-free (finite-difference Jacobians) and says
    so; the turn kept is what the map shows around the control."""
    pose = figure_arm()
    z = pose.points(0.06)
    h = 1e-5 * pose.size
    stencil = np.concatenate([z + h, z - h, z + 1j * h, z - 1j * h])
    angles = np.full(pose.controls.size, np.nan)
    angles[1] = 0.0
    mask, _ = fixed_rotations(angles)
    deformer = bind("p2p_rigid", pose.cage, np.concatenate([pose.controls, stencil]), pose.controls,
                    dtype=np.complex128, derivative_targets=mask)
    p = pose.controls.size
    held = []
    for k in range(0, 41, 4):
        angle = 0.02 * k
        targets = pose.controls + np.r_[0, 0, 0, 0, 1, 1] * 0.005j * k  # the arm is lifted meanwhile
        moved = deformer.deform(targets, np.exp([1j * angle]))
        status = deformer.status
        assert not status.folded and status.step == 1.0, k
        assert np.abs(moved[:p] - targets).max() < 1e-3 * pose.size, k
        f = moved[p:].reshape(4, z.size)
        fx, fy = (f[0] - f[1]) / (2 * h), (f[2] - f[3]) / (2 * h)
        assert (fx.real * fy.imag - fx.imag * fy.real).min() > 0, k
        kept = np.angle(deformer.engine.derivatives()[0][1])  # Phi' at the control: its turn
        if status.turn < 1.0:
            assert status.message == p2p_rigid.TURN_MESSAGE
            held.append(status.turn)
        else:
            assert status.message == ""
        assert abs(kept - status.turn * angle) < 0.2 * angle + 1e-9, k  # the term is soft
    assert held and min(held) < 0.5  # the drag does reach turns that would fold
    # The whole turn asked for at the end does fold: solved alone, the state stops short.
    whole = bind("p2p_rigid", pose.cage, z, pose.controls, dtype=np.complex128,
                 derivative_targets=mask).engine
    whole._held_turn = lambda targets, derivatives: None  # (the back-off of the whole state)
    whole.solve(targets, np.exp([1j * angle]))
    assert whole.status.folded


def test_the_global_steps_factorization_solves_its_least_squares_problem():
    """The QR of a triangular block with rows appended (the bind's shortcut) against NumPy's least
    squares on the whole stack, and the triangular inverse against the identity."""
    rng = np.random.default_rng(5)
    N, k = 90, 7
    top = np.triu(rng.normal(size=(N, N)) + 1j * rng.normal(size=(N, N))) + 4 * np.eye(N)
    rows = rng.normal(size=(k, N)) + 1j * rng.normal(size=(k, N))
    b = rng.normal(size=(N + k, 3)) + 1j * rng.normal(size=(N + k, 3))
    R, qhb = p2p_rigid._qr_of_appended_rows(top, rows, b)
    A = np.vstack([top, rows])
    assert np.allclose(np.tril(R, -1), 0)
    np.testing.assert_allclose(R.conj().T @ R, A.conj().T @ A, atol=1e-9 * np.abs(A).max() ** 2)
    inverse = p2p_rigid._upper_triangular_inverse(R)
    np.testing.assert_allclose(R @ inverse, np.eye(N), atol=1e-10)
    np.testing.assert_allclose(inverse @ qhb, np.linalg.lstsq(A, b, rcond=None)[0], atol=1e-10)
