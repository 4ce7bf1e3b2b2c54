"""Bind once, deform every frame: the layer between the coordinates and a host.

``bind`` precomputes the one matrix a frame needs (``m x n`` for cage
methods, ``m x p`` for control-point methods) and returns a deformer whose
``deform(targets)`` is one matrix-vector product.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import cauchy_green as cg
from .geometry import (
    BOUNDARY_TOL,
    Cage,
    as_points,
    check_distinct,
    check_inside,
    make_cage,
    outside_error,
    polygon_scale,
)

CAGE_METHODS = ("cauchy_green", "szego", "mean_value", "harmonic")
CONTROL_METHODS = ("p2p", "mls_similarity", "mls_rigid", "mls_affine")
METHODS = CAGE_METHODS + CONTROL_METHODS
DERIVATIVE_METHODS = ("cauchy_green", "szego", "p2p")

# complex64 storage is refused where its rounding alone could move a point this far (of the size).
STORAGE_TOL = 1e-6
# The largest matrix a bind may store unless the caller raises the limit.
DEFAULT_MEMORY_LIMIT = 1 << 30


@dataclass
class Deformer:
    """A bound deformation: ``deform(targets) = matrix @ targets (+ offset)``.

    ``matrix`` is complex for conformal methods and real for the real
    barycentric baselines (mean-value, harmonic, affine MLS), whose targets
    are then multiplied as an ``(k, 2)`` real array.  ``offset`` is only set
    where the map is affine rather than linear in the targets (one control
    point: a pure translation; none: the identity).

    ``row_sum`` says what the rows of the target columns sum to (1 for a
    map of positions, 0 for its derivative; ``None``: unknown).  Where it
    is known the product is taken relative to the targets' centre ``c``:
    ``matrix @ (targets - c) + row_sum * c``, equal in exact arithmetic,
    but a float32 matrix then keeps its digits however far from the origin
    the cage sits; the result is complex128.
    """

    method: str
    matrix: np.ndarray
    rest_targets: np.ndarray
    offset: np.ndarray | None = None
    n_derivatives: int = 0
    rest_derivatives: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    bind_seconds: float = 0.0
    params: dict = field(default_factory=dict)
    row_sum: float | None = None

    @property
    def n_points(self) -> int:
        return self.matrix.shape[0]

    @property
    def n_targets(self) -> int:
        return self.rest_targets.size

    @property
    def nbytes(self) -> int:
        extra = 0 if self.offset is None else self.offset.nbytes
        return self.matrix.nbytes + extra

    def _check_targets(self, targets, count, name):
        values = as_points(targets, name)
        if values.size != count:
            raise ValueError(
                f"{name}: expected {count} value(s), one per "
                f"{'cage vertex' if self.method in CAGE_METHODS else 'control point'}"
                f", got {values.size}"
            )
        return values

    def inputs(self, targets, derivatives=None) -> np.ndarray:
        """The checked vector the matrix multiplies: targets, then derivative targets."""
        values = self._check_targets(targets, self.n_targets, "targets")
        if self.n_derivatives:
            if derivatives is None:
                derivatives = self.rest_derivatives
            values = np.concatenate(
                [values, self._check_targets(derivatives, self.n_derivatives, "derivatives")]
            )
        elif derivatives is not None:
            raise ValueError(
                "derivatives: this deformer was bound without derivative_targets; "
                "rebind with derivative_targets to constrain rotation and scale"
            )
        return values

    def product(self, values: np.ndarray) -> np.ndarray:
        """``matrix @ values (+ offset)`` in complex128 for checked ``values`` (see ``row_sum``)."""
        centre = 0j
        if self.row_sum is not None and self.n_targets:
            centre = values[:self.n_targets].mean()
            values = values.copy()
            values[:self.n_targets] -= centre
        if np.iscomplexobj(self.matrix):
            result = (self.matrix @ values.astype(self.matrix.dtype)).astype(np.complex128)
        else:
            xy = np.stack([values.real, values.imag], axis=1).astype(self.matrix.dtype)
            moved = (self.matrix @ xy).astype(np.float64)
            result = moved[:, 0] + 1j * moved[:, 1]
        if centre:
            result += self.row_sum * centre
        if self.offset is not None:
            result += self.offset
        return result

    def deform(self, targets, derivatives=None) -> np.ndarray:
        """Deformed points ``(m,)`` (complex128) for target cage vertices or control positions.

        ``derivatives`` (P2P bound with ``derivative_targets``) are the
        target values of ``g'`` at the constrained control points,
        ``s * exp(i * theta)``; they default to 1 (no rotation, no scale).
        """
        return self.product(self.inputs(targets, derivatives))


@dataclass
class CallableDeformer(Deformer):
    """A deformer that is not one matrix product (rigid MLS): ``engine.deform``."""

    engine: object = None

    @property
    def nbytes(self) -> int:
        return int(self.engine.nbytes)

    def deform(self, targets, derivatives=None) -> np.ndarray:
        if derivatives is not None:
            raise ValueError("derivatives: rigid MLS takes no derivative targets")
        values = self._check_targets(targets, self.n_targets, "targets")
        return self.engine.deform(values)


def _storage_dtypes(dtype):
    complex_dtype = np.dtype(dtype)
    if complex_dtype not in (np.complex64, np.complex128):
        raise ValueError(f"dtype must be complex64 or complex128, got {complex_dtype}")
    real_dtype = np.float32 if complex_dtype == np.complex64 else np.float64
    return complex_dtype, np.dtype(real_dtype)


def _check_memory(m: int, k: int, itemsize: int, limit: int, method: str) -> None:
    need = m * k * itemsize
    if need > limit:
        raise ValueError(
            f"bind: the {method} matrix for {m} points x {k} columns needs "
            f"{need / 2**20:.0f} MiB, over the limit of {limit / 2**20:.0f} MiB; "
            "use fewer mesh vertices, a cage with fewer points, a control-point "
            "method (P2P stores one column per control point), or raise memory_limit"
        )


def _narrowed(matrix: np.ndarray, dtype, centred_rest: np.ndarray, scale: float) -> np.ndarray:
    """``matrix`` as ``dtype``, unless float32 rounding of its entries could move a point by more
    than ``STORAGE_TOL`` of ``scale`` at rest (large cancelling coefficients: exact pins on thin
    cages); then it stays complex128, whose memory the limit was checked for."""
    if dtype == matrix.dtype:
        return matrix
    bound = np.finfo(np.float32).eps * float((np.abs(matrix) @ np.abs(centred_rest)).max(initial=0.0))
    return matrix if bound > STORAGE_TOL * scale else matrix.astype(dtype)


def _check_work_memory(need: int, limit: int, method: str, n: int) -> None:
    """Refuse, before any work, a bind whose intermediates exceed the limit."""
    if need > limit:
        raise ValueError(
            f"bind: {method} on a {n}-point cage needs about {need / 2**20:.0f} MiB while it "
            f"binds, over the Memory Limit of {limit / 2**20:.0f} MiB; use a cage with fewer "
            "points or raise the Memory Limit in the extension's preferences"
        )


def _cauchy_green_times(cage: Cage, z: np.ndarray, right, out: np.ndarray, allow_outside: bool,
                        derivative: bool = False):
    """Fill ``out`` with ``C(z) @ right`` (``C'(z) @ right`` for the derivative), columns in
    the caller's order; refuse points outside the cage and its ``BOUNDARY_TOL`` band (unless allowed)."""
    winding = cg.coordinates_times(cage, z, right, out, order=int(derivative), caller_columns=True)
    if not allow_outside:
        outside = np.flatnonzero(winding < 0.5)
        if outside.size:
            raise outside_error("points", z, outside)
    return out


def bind(
    method: str,
    cage,
    points,
    control_points=None,
    *,
    dtype=np.complex64,
    memory_limit: int = DEFAULT_MEMORY_LIMIT,
    allow_outside: bool = False,
    derivative: bool = False,
    **params,
) -> Deformer:
    """Precompute a deformer for ``points`` inside ``cage``.

    ``method`` is one of ``METHODS``.  Cage methods take targets for the
    cage vertices (in the caller's order); control methods take targets for
    ``control_points``.  Extra ``params`` go to the method: ``smoothness``,
    ``samples_per_edge``, ``exact`` and ``derivative_targets`` for P2P,
    ``samples_per_edge`` for Szegő, ``alpha`` for MLS, ``resolution`` for
    harmonic.  Points outside the cage are refused unless ``allow_outside``
    (harmonic coordinates, defined only inside, refuse them always).

    ``derivative=True`` (conformal cage-based methods: Cauchy–Green, Szegő,
    P2P) binds the map's complex derivative instead: ``deform(targets)``
    then returns ``g'`` at the points, whose modulus is the local scale and
    whose argument the local rotation (zero where the map folds).
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
    started = time.perf_counter()
    complex_dtype, real_dtype = _storage_dtypes(dtype)
    z = as_points(points, "points")
    needs_cage = method in CAGE_METHODS or method == "p2p"
    cage = make_cage(cage) if (needs_cage or cage is not None) else None
    if method == "mean_value" and not allow_outside:
        check_inside(cage, z, "points")  # Cauchy–Green methods check on the way, harmonic itself
    controls = None
    if method in CONTROL_METHODS:
        controls = as_points([] if control_points is None else control_points, "control_points")
        scale = cage.scale if cage is not None else _points_scale(controls, z)
        check_distinct(controls, scale, "control_points")
        if cage is not None:
            check_inside(cage, controls, "control_points")
    elif control_points is not None:
        raise ValueError(f"control_points: the {method} method is driven by the cage alone")

    if derivative and method not in DERIVATIVE_METHODS:
        raise ValueError(
            f"derivative: only {', '.join(DERIVATIVE_METHODS)} are holomorphic maps "
            f"with derivative coordinates, not {method}"
        )
    builder = _BUILDERS[method]
    deformer = builder(
        cage=cage, z=z, controls=controls, complex_dtype=complex_dtype,
        real_dtype=real_dtype, memory_limit=memory_limit, allow_outside=allow_outside,
        derivative=derivative, params=params,
    )
    deformer.bind_seconds = time.perf_counter() - started
    deformer.params = dict(params)
    return deformer


def _points_scale(controls: np.ndarray, z: np.ndarray) -> float:
    """Without a cage, tolerances are relative to the extent of the controls and points."""
    everything = np.concatenate([controls, z])
    return polygon_scale(everything) if everything.size else 1.0


def _no_params(method: str, params: dict, allowed=()):
    unknown = set(params) - set(allowed)
    if unknown:
        raise ValueError(
            f"{method}: unknown parameter(s) {', '.join(sorted(unknown))}; "
            f"it accepts {', '.join(allowed) or 'none'}"
        )


def _bind_cauchy_green(*, cage, z, complex_dtype, memory_limit, allow_outside, derivative, params, **_):
    _no_params("cauchy_green", params)
    _check_memory(z.size, cage.n, complex_dtype.itemsize, memory_limit, "Cauchy-Green")
    matrix = np.empty((z.size, cage.n), dtype=complex_dtype)
    _cauchy_green_times(cage, z, None, matrix, allow_outside, derivative)
    return Deformer("cauchy_green", matrix, cage.to_caller(cage.vertices), row_sum=float(not derivative))


def _bind_szego(*, cage, z, complex_dtype, memory_limit, allow_outside, derivative, params, **_):
    from .szego import szego_correction, work_bytes

    _no_params("szego", params, ("samples_per_edge",))
    _check_memory(z.size, cage.n, complex_dtype.itemsize, memory_limit, "Szegő")
    _check_work_memory(work_bytes(cage.n, params.get("samples_per_edge"))
                       + z.size * cage.n * complex_dtype.itemsize, memory_limit, "Szegő", cage.n)
    M = szego_correction(cage, internal_order=True, **params)
    matrix = np.empty((z.size, cage.n), dtype=complex_dtype)
    _cauchy_green_times(cage, z, M[:, cage.order], matrix, allow_outside, derivative)
    return Deformer("szego", matrix, cage.to_caller(cage.vertices), row_sum=float(not derivative))


def _bind_p2p(*, cage, z, controls, complex_dtype, memory_limit, allow_outside, derivative, params, **_):
    from .p2p import DEFAULT_SAMPLES_PER_EDGE, _derivative_indices, p2p_correction, work_bytes

    _no_params("p2p", params, ("smoothness", "samples_per_edge", "exact", "derivative_targets", "derivative_weight"))
    constraints = controls.size + _derivative_indices(params.get("derivative_targets"), controls.size).size
    _check_work_memory(work_bytes(cage.n, constraints, params.get("samples_per_edge", DEFAULT_SAMPLES_PER_EDGE))
                       + z.size * constraints * complex_dtype.itemsize, memory_limit, "P2P", cage.n)
    N = p2p_correction(cage, controls, internal_order=True, **params)
    p, k = controls.size, N.shape[1]
    _check_memory(z.size, k, 16, memory_limit, "P2P")  # built in complex128, kept so where float32 would lose the pins
    matrix = np.empty((z.size, k), dtype=np.complex128)
    _cauchy_green_times(cage, z, N, matrix, allow_outside, derivative)
    centred_rest = np.append(controls - (controls.mean() if p else 0), np.ones(k - p))
    matrix = _narrowed(matrix, complex_dtype, centred_rest, 1.0 if derivative else cage.scale)
    offset = None
    if k <= 1 and p == k:
        # No control: the identity; one: its coordinate is the constant 1, so
        # adding the rest offset turns "everything onto the target" into a
        # translation (whose derivative is 1).
        rest_offset = np.ones(z.size) if derivative else z - controls.sum()
        offset = rest_offset.astype(np.complex128)
    return Deformer(
        "p2p", matrix, controls, offset=offset, n_derivatives=k - p,
        rest_derivatives=np.ones(k - p, complex), row_sum=float(not derivative),
    )


def _bind_mls(kind):
    def build(*, z, controls, complex_dtype, real_dtype, memory_limit, params, **_):
        from .mls import RigidMLS, mls

        _no_params(f"mls_{kind}", params, ("alpha",))
        if controls.size == 0:
            raise ValueError(f"control_points: MLS {kind} needs at least one control point")
        itemsize = real_dtype.itemsize if kind == "affine" else complex_dtype.itemsize
        _check_memory(z.size, 2 * controls.size if kind == "rigid" else controls.size,
                      itemsize, memory_limit, f"MLS {kind}")
        if kind == "rigid":
            engine = RigidMLS(controls, z, dtype=complex_dtype, **params)
            return CallableDeformer("mls_rigid", np.zeros((z.size, 0), complex_dtype), controls, engine=engine)
        weights = mls(controls, z, kind=kind, **params)
        dtype = real_dtype if kind == "affine" else complex_dtype
        # One control: its coordinate is the constant 1; the rest offset makes it a translation.
        offset = (z - controls[0]) if controls.size == 1 else None
        return Deformer(f"mls_{kind}", weights.astype(dtype, copy=False), controls, offset=offset, row_sum=1.0)

    return build


def _bind_real(name):
    def build(*, cage, z, real_dtype, memory_limit, params, **_):
        # Modules, not the package attributes: the package re-exports these
        # functions under the modules' own names.
        from .harmonic import harmonic
        from .mean_value import mean_value

        # The baselines compute in float64; a float32 store is a second copy.
        itemsize = 8 if real_dtype.itemsize == 8 else 8 + real_dtype.itemsize
        _check_memory(z.size, cage.n, itemsize, memory_limit, name)
        if name == "mean_value":
            _no_params(name, params)
            weights = mean_value(cage, z)
        else:
            _no_params(name, params, ("resolution",))
            weights = harmonic(cage, z, **params)
        # The baselines return caller order already (they take the Cage).
        return Deformer(name, weights.astype(real_dtype, copy=False), cage.to_caller(cage.vertices), row_sum=1.0)

    return build


_BUILDERS = {
    "cauchy_green": _bind_cauchy_green,
    "szego": _bind_szego,
    "p2p": _bind_p2p,
    "mls_similarity": _bind_mls("similarity"),
    "mls_rigid": _bind_mls("rigid"),
    "mls_affine": _bind_mls("affine"),
    "mean_value": _bind_real("mean_value"),
    "harmonic": _bind_real("harmonic"),
}
