"""Point-to-point as-rigid-as-possible harmonic maps in Cauchy–Green space ("p2p_rigid").

A conformal map cannot stretch one way without the other (log|g'| and arg g'
are harmonic conjugates), so P2P inflates a dragged limb.  Here the map is
harmonic, ``f = Phi + conj(Psi)`` with ``Phi = C u`` and ``Psi = C v`` given
by the Cauchy–Green coordinates ``C`` of the cage, so it knows the shape as
P2P does.  Its Jacobian has singular values ``|Phi'| +- |Psi'|`` and it is
locally injective while ``|Psi'| < |Phi'|`` (Chen & Weber 2015).  With
``w = conj(v)``, ``f = C u + conj(C) w`` is complex-linear in ``x = (u, w)``.

Energy, every term scaling as length^2 under ``z -> s z`` (so the parameters
are scale-free; ``L = sqrt(area)``)::

    E =  sum_k |f(r_k) - t_k|^2                                 pins (or exact)
       + rigidity^2 sum_i a_i (|Phi'(s_i) - R_i|^2 + |Psi'(s_i)|^2)  ARAP, interior samples
       + (smoothness L^1.5)^2 int_boundary |Phi''|^2 + |Psi''|^2 ds  as P2P
       + (derivative_weight L)^2 sum_fixed |Phi'(r_k) - d_k|^2       Fixed rotations

``|J - R|_F^2 = 2 (|Phi' - R|^2 + |Psi'|^2)`` for a rotation ``R``: the
anti-conformal part is orthogonal to every rotation, so the closest rotation
(the local step) is ``Phi' / |Phi'|``.  The global step is a fixed linear
least-squares problem, reduced at bind by one QR of the ``Phi`` rows (the
``Psi`` rows are their conjugates) and a second QR of the ``2n``-column
reduced system; a frame iterates local and global steps on ``S`` samples
(products of ``S x 2n`` matrices), warm-started from the previous frame,
until the energy changes by less than ``tolerance`` relative, then evaluates
the mesh positions with two complex64 products by ``C`` (``Phi'``, ``Psi'`` at
the mesh only when asked: ``singular_values``, ``derivative=True``); with
``compress_positions`` those two read ``core.compressed``'s form of ``C``.

Fold-free: ``|Psi'| <= MAX_DILATATION |Phi'|`` holds at every mesh vertex.
Each frame bounds, per vertex, how far ``Phi'`` and ``Psi'`` can have moved
since that vertex was last checked exactly (the row norm of ``C'`` times the
change of the coefficients, over the whole segment to the new state); only
vertices the bound cannot clear get their rows of ``C'`` evaluated.  A pose
that keeps it is shown whatever the segment from the last state passes through
(only frames are shown); one that breaks it is replaced by the furthest state
on the segment from the last accepted one that keeps it all the way (the map is
linear in ``x``, so each vertex gives a quadratic in the step), and ``message``
says so.  Before that, a pose that turns Fixed controls keeps the pins'
positions and holds back the turn (bisected): the pins still follow and only
the turn stops short.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import numpy as np

from . import blas_threads, methods
from . import compressed as compression
from ._shared import check_memory, map_chunks, no_params, positive_number
from .binding import EXACT_PINS, SMOOTHNESS, CallableDeformer
from .cauchy_green_coordinates import TWO_PI_I, coordinates_chunk, derivative_chunk, edge_logs, vertex_limits
from .geometry import BOUNDARY_TOL, boundary_projection, outside_error, winding_numbers
from .p2p import DEFAULT_SAMPLES_PER_EDGE, DEFAULT_SMOOTHNESS, derivative_indices, smoothness_rows
from .errors import InputError

DEFAULT_RIGIDITY = 0.05
DEFAULT_SAMPLES = 400
DEFAULT_TOLERANCE = 1e-3
DEFAULT_MAX_ITERATIONS = 60
# Below this change of the pins' overall angle (radians) the warm start is not also tried turned.
PREDICT_ANGLE = 0.02
# Steps of history in the Anderson extrapolation.
ANDERSON_DEPTH = 5
# The largest |Psi'| / |Phi'| a mesh vertex may reach (1 is a fold).
MAX_DILATATION = 0.95
# The fold certificate's row norms are inflated by this much against rounding (float32 rows).
CERTIFY_SAFETY = 1.001
# Above this fraction of unproved points a frame checks every point with one pass over C' (a
# gather of that many of its column-major rows costs about as much); after this many partial
# checks the references are renewed by one.
OPEN_FRACTION = 0.08
MAX_REFERENCES = 8
FOLD_MESSAGE = ("could not reach this pose without folding; kept the nearest fold-free shape "
                "(move the controls back, or raise Smoothness)")
# A pose that turns a Fixed control so far that it folds: its turn is held back, the pins still land.
TURN_MESSAGE = ("turning a Fixed control this far would fold the map; its turn is held back "
                "(turn it less, or set its Rotation to Auto)")
# Solves that bisect a Fixed turn that would fold (the turn kept is within 1/32 of the fold-free one).
TURN_BISECTIONS = 5
PARAMS = ("rigidity", "smoothness", "samples", "samples_per_edge", "exact", "derivative_targets",
          "derivative_weight", "tolerance", "max_iterations")


def interior_samples(cage, count: int):
    """A square grid of about ``count`` points inside the cage and the area each stands for."""
    h = np.sqrt(cage.area / count)
    v = cage.vertices
    x = np.arange(v.real.min() + h / 2, v.real.max(), h)
    y = np.arange(v.imag.min() + h / 2, v.imag.max(), h)
    grid = (x[None, :] + 1j * y[:, None]).ravel()
    grid = grid[winding_numbers(v, grid) != 0]
    # Off the boundary by a little: the derivative coordinates are singular at vertices.
    grid = grid[boundary_projection(v, grid)[0] > 0.05 * h]
    return grid, np.full(grid.size, h * h)


def _values_and_derivatives(cage, z, C_out, D_out):
    """Fill Cauchy–Green rows and derivative rows of a chunk from one pass of edge logs;
    returns the winding numbers.

    With ``L_e`` scaled by ``1 / (2 pi i A_e)`` the derivative of vertex ``j``
    is ``L_{j-1} - L_j``.  A point on a cage vertex, where the derivative is
    singular, gets the derivative a hair inside along the vertex's bisector.
    """
    B, B_next, L, winding, rows, vertex = edge_logs(cage, z)
    L *= (1.0 / (cage.edges * TWO_PI_I))[None, :]
    np.subtract(L[:, :-1], L[:, 1:], out=D_out[:, 1:])
    D_out[:, 0] = L[:, -1] - L[:, 0]
    C = B_next * L  # (not in place: B and B_next share memory)
    to_next = np.multiply(B, L, out=L)  # edge e's share of vertex e+1, negated
    C[:, 1:] -= to_next[:, :-1]
    C[:, 0] -= to_next[:, -1]
    if rows.size:
        C[rows, vertex] += vertex_limits(cage, vertex) / TWO_PI_I
        previous = cage.vertices[vertex - 1] - cage.vertices[vertex]
        following = cage.vertices[(vertex + 1) % cage.n] - cage.vertices[vertex]
        theta = np.mod(np.angle(previous / following), 2 * np.pi)
        inward = following / np.abs(following) * np.exp(0.5j * theta)
        D_out[rows] = derivative_chunk(cage, z[rows] + 1e-6 * cage.scale * inward, 1)[0]
    C_out[...] = C
    return winding


def _mesh_matrices(cage, z, dtype, allow_outside):
    """``((m, n), (m, n))``: Cauchy–Green rows and derivative rows at the mesh points, and
    which points are inside (the fold check skips the others).

    Both are stored column-major: a frame's products by them (two vectors each) then read
    memory in order, 2.5x as fast at 12000 x 272 as row-major (the fold check's gather of a few
    rows of ``C'`` is slower than from row-major rows, hence its low ``OPEN_FRACTION``)."""
    out = tuple(np.empty((z.size, cage.n), dtype=dtype, order="F") for _ in range(2))

    def work(points, rows):
        return _values_and_derivatives(cage, points, out[0][rows], out[1][rows])

    winding = map_chunks(cage, z, work, np.empty(z.size))
    inside = winding >= 0.5
    outside = np.flatnonzero(~inside)
    if outside.size:
        # A rounding error outside gets the boundary value, as in every method.
        distance, nearest = boundary_projection(cage.vertices, z[outside])
        near = distance <= BOUNDARY_TOL * cage.scale
        if near.any():
            rows = outside[near]
            C, D = np.empty((2, rows.size, cage.n), dtype=dtype)
            _values_and_derivatives(cage, nearest[near], C, D)
            out[0][rows], out[1][rows] = C, D
            inside[rows] = True
        if not allow_outside and not inside.all():
            raise outside_error("points", z, np.flatnonzero(~inside))
    return out, inside


def _whole_number(value, name: str, least: int) -> int:
    number = positive_number(value, name)
    if number != int(number) or number < least:
        raise InputError(f"{name} must be a whole number >= {least}, got {value!r}")
    return int(number)


def _rotations(phi):
    """The local step: the rotation closest to each Jacobian is ``Phi' / |Phi'|`` (1 where it vanishes)."""
    length = np.abs(phi)
    return np.where(length > 0, phi / np.where(length > 0, length, 1.0), 1.0)


def _rotation_change(before, after):
    """The rotation (unit complex number) that best maps the centred ``before`` onto ``after``."""
    turn = np.vdot(before - before.mean(), after - after.mean())
    return turn / abs(turn) if abs(turn) > 0 else 1.0


def _partial_turn(start, end, fraction):
    """``fraction`` of the way from the rotations ``start`` to ``end`` (complex numbers), by
    angle and log-modulus: a turn held back stays a rotation."""
    ratio = end / start
    return start * np.abs(ratio) ** fraction * np.exp(1j * fraction * np.angle(ratio))


def _anderson(starts, images):
    """Anderson's next start from the last steps ``s_j -> G(s_j)``: the combination of the
    images whose combined residual ``G(s) - s`` is least."""
    S, G = np.array(starts), np.array(images)
    F = G - S
    gamma = np.linalg.lstsq(np.diff(F, axis=0).T, F[-1], rcond=None)[0]
    return G[-1] - np.diff(G, axis=0).T @ gamma


@dataclass
class FrameStatus:
    """What the last solve did: iterations, energy per iteration, fold back-off."""

    iterations: int = 0
    energies: list = field(default_factory=list)
    converged: bool = True
    step: float = 1.0  # the fraction of the way to the solution that was kept
    message: str = ""
    turn: float = 1.0  # the fraction of the Fixed controls' turn that was kept

    @property
    def folded(self) -> bool:
        """The pose was not reached: the shape stopped short of it."""
        return self.step < 1.0

    @property
    def held_back(self) -> bool:
        """Something asked for was not done: the pose, or part of a Fixed turn."""
        return self.step < 1.0 or self.turn < 1.0


class Attempt(NamedTuple):
    """One frame's solve, not yet accepted (``RigidP2P._attempt``)."""

    t: np.ndarray  # the right-hand side: targets less their mean, then derivative targets
    shift: complex  # the targets' mean
    x: np.ndarray
    phi_samples: np.ndarray
    energies: list
    converged: bool
    step: float  # the fold-free fraction of the way to ``x`` (``_fold_check``)
    commit: Callable


@dataclass(frozen=True)
class Operators:
    """The global step in the reduced variable ``z`` (``k`` entries), for ``R`` the
    rotations at the samples and ``t = [targets; derivative targets]``::

        z = H R + Zt t                 (the global step)
        x = T z + Xt t                 ((u, w), the map)
        Phi'(samples) = F z + Dx t     (for the next local step)
        E(x, R) = area + |Rest t|^2 + |Py t|^2 - 2 Re((Ht t)^H R) - |z|^2

    ``Py`` and ``Ht`` are zero unless the pins are exact.
    """

    H: np.ndarray
    Zt: np.ndarray
    T: np.ndarray
    Xt: np.ndarray
    F: np.ndarray
    Dx: np.ndarray
    Rest: np.ndarray
    Py: np.ndarray
    Ht: np.ndarray
    area: float

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.H, self.Zt, self.T, self.Xt, self.F, self.Dx, self.Rest,
                                      self.Py, self.Ht))


def reduced_operators(cage, controls, index, samples, areas, rigidity, smoothness, samples_per_edge,
                      derivative_weight, exact) -> Operators:
    """Factor the global step once.

    The ``Phi`` rows (ARAP at the samples, smoothness on the boundary) are
    reduced by one QR, ``A0 = Q0 R0``; the ``Psi`` rows are their conjugates
    with a zero right-hand side, so ``conj(R0)`` stands for them.  The
    ``2n``-column system ``[R0 0; 0 conj R0; pins; Fixed rotations; gauge]``
    is then solved by a second QR (exact pins: in the null space of the pin
    rows).  ``|A x - b|^2 = |R x - Q^H b|^2 + |b|^2 - |Q^H b|^2`` gives the
    energy without touching the samples again.
    """
    n, p, q = cage.n, controls.size, index.size
    L = cage.length
    root = rigidity * np.sqrt(areas)
    D, _ = derivative_chunk(cage, samples, 1)
    base = [root[:, None] * D]
    if smoothness > 0:
        base.append(smoothness * L ** 1.5 * smoothness_rows(cage, samples_per_edge))
    Q0, R0 = np.linalg.qr(np.vstack(base))
    W = Q0[:samples.size].conj().T * root[None, :]  # y = W R: the Phi rows' right-hand side

    pins = coordinates_chunk(cage, controls)[0]
    E = np.hstack([pins, pins.conj()])  # f(r_k) = C u + conj(C) w
    mu = derivative_weight * L
    Dr = mu * derivative_chunk(cage, controls[index], 1)[0] if q else np.zeros((0, n))
    zeros = np.zeros((n, n))
    # f is unchanged by (u, w) + c (1, -1); this row picks mean(w) = 0 and costs no energy.
    gauge = np.concatenate([np.zeros(n), np.full(n, 1.0 / np.sqrt(n))])[None, :]
    blocks = [np.hstack([R0, zeros]), np.hstack([zeros, R0.conj()])]
    blocks += [] if exact else [E]
    blocks += [np.hstack([Dr, np.zeros((q, n))]), gauge]
    A = np.vstack(blocks)
    # b = [y; 0; t (soft pins); mu d; 0]: the part fixed by t is rhs @ t.
    rhs = np.zeros((A.shape[0], p + q), complex)
    row = 2 * n
    if not exact:
        rhs[row:row + p, :p] = np.eye(p)
        row += p
    rhs[row:row + q, p:] = mu * np.eye(q)
    Xt = np.zeros((2 * n, p + q), complex)
    if not exact and R0.shape[0] == n:
        # The first 2n rows of A are triangular already: fold the others in (QR of the whole is 5x dearer).
        padded = np.zeros((A.shape[0], W.shape[1]), complex)
        padded[:n] = W
        R, H, Zt = _qr_of_appended_rows(A[:2 * n], A[2 * n:], padded, rhs)
        T = _upper_triangular_inverse(R)
    else:
        if exact:
            if p > 2 * n - 2:
                raise InputError(
                    f"exact pins: {p} controls but the cage has only {n} vertices; use fewer "
                    "controls, a finer cage or turn exact pins off"
                )
            # x = Xp t + Z y meets E x = t for any y; b loses A Xp t.
            Qc, Rc = np.linalg.qr(E.conj().T, mode="complete")
            Xt[:, :p] = Qc[:, :p] @ np.linalg.inv(Rc[:p, :p].conj().T)
            Z = Qc[:, p:]
            rhs -= A @ Xt
            Q, R = np.linalg.qr(A @ Z)
            T = Z @ np.linalg.inv(R)
        else:  # (fewer sample rows than cage points and no smoothness: R0 is not square)
            Q, R = np.linalg.qr(A)
            T = np.linalg.inv(R)
        H, Zt = Q[:n].conj().T @ W, Q.conj().T @ rhs
    Py = rhs[:n]
    return Operators(
        H=H, Zt=Zt, T=T, Xt=Xt, F=D @ T[:n], Dx=D @ Xt[:n],
        Rest=rhs[n:], Py=Py, Ht=-(W.conj().T @ Py), area=float(np.sum(root ** 2)),
    )


def _operators_bytes(n: int, samples: int, samples_per_edge: int, controls: int) -> int:
    """About the most bytes ``reduced_operators`` holds for a cage of ``n`` points (complex128): its
    QR's factors and the operators kept (for compression's memory budget)."""
    rows = samples + samples_per_edge * n + 2 * n + 2 * controls
    return 16 * (rows * n + 2 * n * (2 * n + 3 * samples + 4 * controls))


def _qr_of_appended_rows(top: np.ndarray, rows: np.ndarray, *right: np.ndarray):
    """``R`` of the QR factorization ``[top; rows] = Q R`` for an upper-triangular ``top`` (``N x N``)
    and dense ``rows`` (``k x N``), and ``(Q^H M)[:N]`` for each ``M`` in ``right``.

    Column ``j`` has non-zeros below the diagonal in the ``k`` rows only, so its Householder
    reflection acts on row ``j`` and those rows: ``O(k N^2)`` work instead of ``O(N^3)``.
    """
    N = top.shape[0]
    R, tail = top.astype(complex), rows.astype(complex)
    right = [M.astype(complex) for M in right]
    for j in range(N):
        v = tail[:, j].copy()
        tail_norm = np.vdot(v, v).real
        if tail_norm == 0.0:
            continue  # nothing below the diagonal
        head = R[j, j]
        norm = np.sqrt(abs(head) ** 2 + tail_norm)
        alpha = -(head / abs(head) if head != 0 else 1.0) * norm  # R[j, j] becomes alpha
        v0 = head - alpha
        beta = 2.0 / (abs(v0) ** 2 + tail_norm)  # H = I - beta w w^H, w = (v0, v)
        s = np.conj(v0) * R[j, j:] + v.conj() @ tail[:, j:]
        R[j, j:] -= beta * v0 * s
        tail[:, j:] -= beta * np.outer(v, s)
        tail[:, j] = 0.0
        for M in right:
            s = np.conj(v0) * M[j] + v.conj() @ M[N:]
            M[j] -= beta * v0 * s
            M[N:] -= beta * np.outer(v, s)
    return (R, *(M[:N] for M in right))


def _upper_triangular_inverse(R: np.ndarray) -> np.ndarray:
    """``R^-1`` for an upper-triangular ``R``, by halves (matrix products: about a third of ``inv``'s work)."""
    n = R.shape[0]
    if n <= 64:
        return np.linalg.inv(R)
    h = n // 2
    top, bottom = _upper_triangular_inverse(R[:h, :h]), _upper_triangular_inverse(R[h:, h:])
    inverse = np.zeros_like(R)
    inverse[:h, :h], inverse[h:, h:] = top, bottom
    inverse[:h, h:] = -(top @ R[:h, h:]) @ bottom
    return inverse


class RigidP2P:
    """The bound solver: reduced operators at bind, local–global iterations per frame.

    Everything is in the cage's internal (counter-clockwise) order;
    ``x = (u, w)`` holds ``Phi = C u`` and ``Psi = C conj(w)``.
    """

    def __init__(self, cage, controls, z, *, rigidity=DEFAULT_RIGIDITY, smoothness=DEFAULT_SMOOTHNESS,
                 samples=DEFAULT_SAMPLES, samples_per_edge=DEFAULT_SAMPLES_PER_EDGE, exact=False,
                 derivative_targets=None, derivative_weight=1.0, tolerance=DEFAULT_TOLERANCE,
                 max_iterations=DEFAULT_MAX_ITERATIONS, dtype=np.complex64, allow_outside=False,
                 compress_bytes=None):
        self.rigidity = positive_number(rigidity, "rigidity")
        smoothness = positive_number(smoothness, "smoothness", allow_zero=True)
        derivative_weight = positive_number(derivative_weight, "derivative_weight")
        self.tolerance = positive_number(tolerance, "tolerance")
        count = _whole_number(samples, "samples", 16)
        self.max_iterations = _whole_number(max_iterations, "max_iterations", 1)
        self.cage, self.controls, self.z = cage, controls, z
        self.index = derivative_indices(derivative_targets, controls.size)
        self.dtype = np.dtype(dtype)
        self.status = FrameStatus()
        self._mesh, self._checked = _mesh_matrices(cage, z, self.dtype, allow_outside)
        self._m = z.size
        # |D_i d| <= |D_i| |d|: bounds the change of Phi', Psi' at every vertex without D (certify).
        self._row_norms = CERTIFY_SAFETY * np.linalg.norm(self._mesh[1], axis=1)[self._checked].astype(float)
        self.samples, self.areas = interior_samples(cage, count) if controls.size else (np.zeros(0, complex),) * 2
        self.ops = None
        self._compressed = None  # C in fewer bytes for the positions (compress_positions)
        self._row_sums = None  # C 1 where it is not 1 (points outside the cage)
        if controls.size:
            def factor():
                return reduced_operators(cage, controls, self.index, self.samples, self.areas, self.rigidity,
                                         smoothness, samples_per_edge, derivative_weight, bool(exact))
            if compress_bytes is None:
                self.ops = factor()
            else:  # (independent work: the factorization on the second core while the positions compress)
                with blas_threads.single_threaded(), ThreadPoolExecutor(1) as pool:
                    factored = pool.submit(factor)
                    self.compress_positions(max_bytes=compress_bytes)
                    self.ops = factored.result()
        self._reset_state()

    @property
    def nbytes(self) -> int:
        extra = 0 if self._compressed is None else self._compressed.nbytes
        extra += 0 if self._row_sums is None else self._row_sums.nbytes
        return int(sum(matrix.nbytes for matrix in self._mesh) + (self.ops.nbytes if self.ops is not None else 0) + extra)

    @property
    def compressed(self):
        """The compressed ``C`` the positions are evaluated with (None: the dense one)."""
        return self._compressed

    def compress_positions(self, max_bytes=None) -> bool:
        """Evaluate the frames' positions with a compressed ``C`` (``core.compressed``) when that
        pays; the derivative rows ``C'`` of the fold check stay dense.  Returns whether it did."""
        C = self._mesh[0]
        self._compressed = compression.compress(C, self.z, max_bytes=max_bytes)
        self._row_sums = None
        if self._compressed is not None:
            # The positions are taken relative to the mean of u (as Deformer.product): C 1 = 1
            # inside the cage, 0 outside it (allow_outside), so the rows' own sums are kept there.
            sums = C.sum(axis=1, dtype=np.complex128)
            if np.abs(sums - 1).max(initial=0.0) > self._compressed.tolerance:
                self._row_sums = sums
        return self._compressed is not None

    def _reset_state(self):
        """Back to the rest pose (the identity)."""
        n = self.cage.n
        self._x = np.concatenate([self.cage.vertices, np.zeros(n)])
        self._phi_samples = np.ones(self.samples.size, complex)
        self._positions = self.z.astype(np.complex128)
        self._targets = self.controls - self.controls.mean() if self.controls.size else self.controls
        self._t = None  # the last frame's right-hand side, to skip a repeated frame
        # Phi', Psi' at every mesh point for the state _reference (an x), exact; the fold
        # check bounds the accepted state's distance from it instead of evaluating D each frame.
        self._set_reference(self._x, np.ones(self._m, complex), np.zeros(self._m, complex))
        self._shift = 0.0

    reset = _reset_state

    def _iterate(self, t):
        """Local–global iterations from the current state, Anderson-accelerated.

        ``G(s) = H rot(F s + phi_t) + z_t`` is one local and one global step
        in the reduced variable ``z``.  Anderson's extrapolation of the last
        few steps (Peng et al. 2018, "Anderson acceleration for geometry
        optimization") is kept only when its step lowers the energy, so the
        recorded energies ``E(x_k, R_k)`` decrease monotonically; otherwise
        a plain step is taken.  Returns ``x``, ``Phi'`` at the samples, the
        energies and whether the relative change fell below ``tolerance``.
        """
        ops = self.ops
        zt, phi_t, h = ops.Zt @ t, ops.Dx @ t, ops.Ht @ t
        rest, pinned = ops.Rest @ t, ops.Py @ t
        constant = ops.area + float(np.vdot(rest, rest).real + np.vdot(pinned, pinned).real)

        def global_step(phi):
            R = _rotations(phi)
            z = ops.H @ R + zt
            energy = constant - float(np.vdot(z, z).real) - 2.0 * float(np.vdot(h, R).real)
            return z, max(energy, 0.0)

        # Warm start from the last frame, or from it turned by the pins' best-fitting
        # rotation change (exact for a rigid motion), whichever has the lower energy.
        z, energy = global_step(self._phi_samples)
        turn = _rotation_change(self._targets, t[:self.controls.size])
        if abs(np.angle(turn)) > PREDICT_ANGLE:
            turned, value = global_step(self._phi_samples * turn)
            if value < energy:
                z, energy = turned, value
        energies = [energy]
        floor = 1e-15 * constant
        starts, images = [], []  # Anderson history: s_j and G(s_j)
        converged = energy <= floor
        evaluations = 1
        while not converged and evaluations < self.max_iterations:
            start = _anderson(starts, images) if len(starts) >= 2 else z
            image, value = global_step(ops.F @ start + phi_t)
            evaluations += 1
            if value > energy and start is not z:
                starts, images = [], []  # the extrapolation overshot: take the plain step
                start = z
                image, value = global_step(ops.F @ start + phi_t)
                evaluations += 1
            starts.append(start)
            images.append(image)
            del starts[:-ANDERSON_DEPTH], images[:-ANDERSON_DEPTH]
            converged = value <= floor or energy - value <= self.tolerance * value
            z, energy = image, value
            energies.append(energy)
        x = ops.T @ z + ops.Xt @ t
        return x, ops.F @ z + phi_t, energies, converged

    def _derivatives_at(self, x, D=None):
        """``Phi'`` and ``Psi'`` for the state ``x`` at the mesh points (``D``: some rows of ``C'``)."""
        n = self.cage.n
        D = self._mesh[1] if D is None else D
        u, v = x[:n].astype(self.dtype), np.conj(x[n:]).astype(self.dtype)
        return (D @ u).astype(np.complex128), (D @ v).astype(np.complex128)

    def _set_reference(self, x, phi, psi):
        """Every mesh point's ``Phi'``, ``Psi'`` is now known exactly at the state ``x``."""
        self._phi, self._psi = phi, psi
        self._references = [x]  # the states at which checked points were last evaluated
        self._reference_of = np.zeros(np.count_nonzero(self._checked), np.intp)
        rows = self._checked
        self._reference_moduli = np.abs(phi[rows]), np.abs(psi[rows])

    def derivatives(self):
        """``Phi'`` and ``Psi'`` at the mesh points for the accepted state (evaluated when asked)."""
        if len(self._references) > 1 or self._references[0] is not self._x:
            self._set_reference(self._x, *self._derivatives_at(self._x))
        return self._phi, self._psi

    def _certified(self, start, end):
        """Which checked points are proved fold-free on the whole segment from ``start`` to
        ``end`` without the products by ``D`` (a point not proved: check it exactly).

        From its reference state (``Phi'_0``, ``Psi'_0`` known exactly), Cauchy–Schwarz on the
        point's row gives ``|Phi'| >= |Phi'_0| - |D_i| |du|`` and ``|Psi'| <= |Psi'_0| + |D_i| |dv|``.
        ``D_i 1 = 0`` (``C 1 = 1``), so ``du``, ``dv`` are taken without their means (a
        translation costs nothing), and the distance to a segment is at most that to an end.
        """
        n = self.cage.n
        far = np.zeros((2, len(self._references)))
        for j, reference in enumerate(self._references):
            for x in (start, end):
                d = x - reference
                du, dv = d[:n] - d[:n].mean(), d[n:] - d[n:].mean()
                far[:, j] = np.maximum(far[:, j], np.sqrt([np.vdot(du, du).real, np.vdot(dv, dv).real]))
        du, dv = far[:, self._reference_of] if far.shape[1] > 1 else far[:, :1]
        phi0, psi0 = self._reference_moduli
        r = self._row_norms
        return psi0 + r * dv <= MAX_DILATATION * (phi0 - r * du)

    @staticmethod
    def _fold_step(a0, b0, phi, psi) -> float:
        """How far to go from the state with ``Phi' = a0``, ``Psi' = b0`` towards ``phi``,
        ``psi``: all the way when every vertex's ``|Psi'| <= MAX_DILATATION |Phi'|`` there,
        else the largest step in [0, 1] that keeps it on the whole way (each vertex: a
        quadratic in the step).

        Only the frames are shown, not the straight path between their states, so a vertex
        that dips past the bound on the way and recovers does not hold the pose back: a
        reachable pose is reached even from a state that was held back short of a fold.
        """
        k2 = MAX_DILATATION ** 2
        if not (k2 * (phi.real ** 2 + phi.imag ** 2) < psi.real ** 2 + psi.imag ** 2).any():
            return 1.0
        da, db = phi - a0, psi - b0
        gamma = k2 * np.abs(a0) ** 2 - np.abs(b0) ** 2
        beta = k2 * (np.conj(a0) * da).real - (np.conj(b0) * db).real
        alpha = k2 * np.abs(da) ** 2 - np.abs(db) ** 2
        gamma = np.maximum(gamma, 0.0)
        # q(s) = alpha s^2 + 2 beta s + gamma >= 0 at s = 0.  Only a vertex with q(1) < 0, or
        # whose minimum lies in (0, 1) below zero (a dip that recovers), has a root in (0, 1].
        ends = alpha + 2 * beta + gamma < 0
        dips = (alpha > 0) & (beta < 0) & (-beta < alpha) & (beta * beta > alpha * gamma)
        near = ends | dips
        if not near.any():
            return 1.0
        alpha, beta, gamma = alpha[near], beta[near], gamma[near]
        disc = np.sqrt(np.maximum(beta * beta - alpha * gamma, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            big = -(beta + np.copysign(disc, beta))
            roots = np.stack([big / alpha, gamma / big])
        roots = np.where((roots >= 0) & (roots <= 1) & np.isfinite(roots), roots, np.inf)
        first = roots.min()
        if not np.isfinite(first):
            return 1.0
        return float(max(0.0, 0.99 * first))

    def _toward(self, x, step):
        """The state ``step`` of the way from the accepted one to ``x`` (that one itself at 0)."""
        return x if step == 1.0 else self._x if step == 0.0 else self._x + step * (x - self._x)

    def _fold_check(self, x):
        """How far to go from the accepted state towards ``x`` (``_fold_step``), and
        a function ``commit(x_step, step)`` that records the checked points' ``Phi'``, ``Psi'``
        at the state taken (so that the next frame's certificate starts from there).

        The certificate proves most points without products by ``D``; only the rest are
        evaluated, and when they are many, one pass over ``D`` is cheaper than gathering rows.
        """
        checked = np.flatnonzero(self._checked)
        open_ = np.flatnonzero(~self._certified(self._x, x))
        # The proved points are safe on the whole segment, so the step is the open ones' alone.
        rows = checked[open_]
        if open_.size > OPEN_FRACTION * checked.size or len(self._references) >= MAX_REFERENCES:
            phi0, psi0 = self.derivatives()
            phi, psi = self._derivatives_at(x)
            step = self._fold_step(phi0[rows], psi0[rows], phi[rows], psi[rows])

            def commit(x_step, step):
                self._set_reference(x_step, phi0 + step * (phi - phi0), psi0 + step * (psi - psi0))
            return step, commit
        if not open_.size:
            return 1.0, lambda x_step, step: None
        D = self._mesh[1][rows]
        a0, b0 = self._derivatives_at(self._x, D)
        a1, b1 = self._derivatives_at(x, D)

        def commit(x_step, step):
            a, b = a0 + step * (a1 - a0), b0 + step * (b1 - b0)
            self._phi[rows], self._psi[rows] = a, b  # copies: _set_reference's arrays are our own
            self._reference_moduli[0][open_], self._reference_moduli[1][open_] = np.abs(a), np.abs(b)
            self._reference_of[open_] = len(self._references)
            self._references.append(x_step)
        return self._fold_step(a0, b0, a1, b1), commit

    @staticmethod
    def _right_hand_side(targets, derivatives):
        """The targets less their mean (the map is translation-equivariant), then the derivative
        targets; and that mean."""
        shift = targets.mean()
        return np.concatenate([targets - shift, derivatives]).astype(complex), shift

    def _attempt(self, targets, derivatives) -> Attempt:
        """One frame's solve for these inputs, not yet accepted."""
        t, shift = self._right_hand_side(targets, derivatives)
        x, phi_samples, energies, converged = self._iterate(t)
        x[:self.cage.n] += shift  # solved relative to the targets' mean (C 1 = 1), stored absolute
        return Attempt(t, shift, x, phi_samples, energies, converged, *self._fold_check(x))

    def _held_turn(self, targets, derivatives):
        """When turning the Fixed controls folds the map: the largest fraction of their turn
        (from the rest rotation) that reaches the pins' positions fold-free, bisected from
        the fraction the last frame kept, and that attempt; None when even no turn folds."""
        rest = np.ones(derivatives.size, complex)
        low, high = 0.0, 1.0
        found = None
        trial = self.status.turn if self.status.turn < 1.0 else 0.5
        for _ in range(TURN_BISECTIONS):
            attempt = self._attempt(targets, _partial_turn(rest, derivatives, trial))
            if attempt.step == 1.0:
                low, found = trial, (trial, attempt)
            elif trial == 0.0:
                return None  # (the last frame kept no turn: halving it again solves the same)
            else:
                high = trial
            trial = 0.5 * (low + high)
        if found is None:
            attempt = self._attempt(targets, rest)
            found = (0.0, attempt) if attempt.step == 1.0 else None
        return found

    def solve(self, targets, derivatives):
        """Solve one frame; returns the positions at the mesh points.

        Per frame: the iterations (on the samples), the fold certificate (O(m), no
        product by ``D``) and the positions (two products by ``C``).  Only when the
        certificate fails are ``Phi'``, ``Psi'`` evaluated where it failed and the exact
        step taken.  A pose that would fold first holds back the Fixed controls' turn
        (the pins still land); only if that is not enough does the whole state stop short.
        A frame whose inputs equal the last one's is not solved again.
        """
        if self.controls.size == 0:
            self.status = FrameStatus()
            return self._positions
        t, shift = self._right_hand_side(targets, derivatives)
        if (self._t is not None and self.status.converged and not self.status.held_back
                and shift == self._shift and np.array_equal(t, self._t)):
            return self._positions  # the same frame again (a redraw, a paused playback)
        attempt = self._attempt(targets, derivatives)
        turn = 1.0
        if attempt.step < 1.0 and np.any(np.angle(derivatives) != 0.0):
            held = self._held_turn(targets, derivatives)
            if held is not None:
                turn, attempt = held
        step, phi_samples, energies = attempt.step, attempt.phi_samples, attempt.energies
        x = self._toward(attempt.x, step)
        attempt.commit(x, step)
        if step < 1.0:
            phi_samples = self._phi_samples + step * (phi_samples - self._phi_samples)
        if step > 0.0:  # (at 0 the shape is the last one: nothing to evaluate)
            self._positions = self._evaluate_positions(x)
        self._x, self._phi_samples = x, phi_samples
        self._targets = self._targets + step * (attempt.t[:targets.size] - self._targets)
        self._t, self._shift = t, shift
        message = FOLD_MESSAGE if step < 1.0 else TURN_MESSAGE if turn < 1.0 else ""
        self.status = FrameStatus(len(energies), energies, attempt.converged, step, message, turn)
        return self._positions

    def _evaluate_positions(self, x):
        """``C u + conj(C v)`` at the mesh points for the state ``x``."""
        n = self.cage.n
        if self._compressed is None:
            u, v = x[:n].astype(self.dtype), np.conj(x[n:]).astype(self.dtype)
            C = self._mesh[0]
            # Two matrix-vector products: BLAS runs them faster than one product by two columns
            # (4x, measured), or than the same work as real products on C viewed as floats.
            return (C @ u).astype(np.complex128) + np.conj(C @ v)
        # Relative to the coefficients' means, where the compressed form's bound holds
        # (a point moves by at most tolerance * max |u - mean u|).
        u, v = x[:n], np.conj(x[n:])
        cu, cv = u.mean(), v.mean()
        sums = 1.0 if self._row_sums is None else self._row_sums
        phi = self._compressed.matvec(u - cu) + cu * sums
        psi = self._compressed.matvec(v - cv) + cv * sums
        return phi + np.conj(psi)

    def coefficients(self):
        """``(u, v)`` of the last frame, internal order: ``f = C u + conj(C v)``."""
        n = self.cage.n
        return self._x[:n].copy(), np.conj(self._x[n:])


@dataclass
class RigidDeformer(CallableDeformer):
    """A bound P2P Rigid map; ``deform`` solves a frame (not linear in the targets).

    ``singular_values`` gives ``|Phi'| + |Psi'|`` and ``|Phi'| - |Psi'|`` per
    point (the second is negative where a map folds); ``status`` and
    ``message`` say how the last frame went.
    """

    derivative: bool = False
    # Fold-free at its points (the mesh vertices); a host with the mesh's triangles checks between them.
    fold_free = True

    @property
    def status(self) -> FrameStatus:
        return self.engine.status

    @property
    def message(self) -> str:
        return self.engine.status.message

    def reset(self) -> None:
        """Forget the previous frame (the next solve starts from the rest pose)."""
        self.engine.reset()

    def _solve(self, targets, derivatives):
        values = self._check_targets(targets, self.n_targets, "targets")
        if self.n_derivatives:
            d = self.rest_derivatives if derivatives is None else derivatives
            d = self._check_targets(d, self.n_derivatives, "derivatives")
        else:
            if derivatives is not None:
                raise InputError(
                    "derivatives: this deformer was bound without derivative_targets; "
                    "rebind with derivative_targets (Fixed rotation) to constrain rotation"
                )
            d = np.zeros(0, complex)
        return self.engine.solve(values, d)

    def deform(self, targets, derivatives=None) -> np.ndarray:
        """Deformed points, or ``Phi'`` (the conformal part ``f_z``) when bound with ``derivative=True``."""
        positions = self._solve(targets, derivatives)
        return (self.engine.derivatives()[0] if self.derivative else positions).astype(self.engine.dtype)

    def singular_values(self, targets=None, derivatives=None) -> np.ndarray:
        """``(m, 2)``: the Jacobian's singular values per point, larger first; solves a frame
        for ``targets`` if given, else reports the last one."""
        if targets is not None:
            self._solve(targets, derivatives)
        phi, psi = (np.abs(d) for d in self.engine.derivatives())
        return np.stack([phi + psi, phi - psi], axis=1)


def bind_p2p_rigid(*, cage, z, controls, complex_dtype, memory_limit, allow_outside, derivative,
                   params, compress=False, **_):
    """The ``bind`` builder for ``"p2p_rigid"``."""
    no_params("p2p_rigid", params, PARAMS)
    check_memory(z.size, 2 * cage.n, complex_dtype.itemsize, memory_limit, "P2P Rigid")
    spare = None  # (no controls: the identity, no products at all)
    if compress and controls.size:  # what the dense rows, the factorization and the compression's work leave
        factors = _operators_bytes(cage.n, params.get("samples", DEFAULT_SAMPLES),
                                   params.get("samples_per_edge", DEFAULT_SAMPLES_PER_EDGE), controls.size)
        spare = memory_limit - 2 * z.size * cage.n * complex_dtype.itemsize - factors - \
            compression.work_bytes(z.size, cage.n)
    engine = RigidP2P(cage, controls, z, dtype=complex_dtype, allow_outside=allow_outside, compress_bytes=spare,
                      **params)
    q = engine.index.size
    return RigidDeformer(
        "p2p_rigid", np.zeros((z.size, 0), complex_dtype), controls, n_derivatives=q,
        rest_derivatives=np.ones(q, complex), engine=engine, derivative=derivative,
    )


RIGIDITY = methods.Parameter(
    "rigidity", "Rigidity", default=DEFAULT_RIGIDITY, minimum=0.0, soft_maximum=1.0, animatable=True,
    description="How strongly every part keeps its size and shape against the pins (scale-free; higher "
    "is stiffer)",
)

methods.register(methods.MethodSpec(
    "p2p_rigid", "Point to Point \u2014 Rigid",
    "Control empties inside a cage: keeps each part's size (as rigid as possible), knows the shape, no folds",
    8, methods.CONTROLS, bind_p2p_rigid, linear=False, has_derivative=True, takes_control_rotation=True,
    parameters=(SMOOTHNESS, EXACT_PINS, RIGIDITY),
))
