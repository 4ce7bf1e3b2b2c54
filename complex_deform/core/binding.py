"""Bind once, deform every frame: the layer between the coordinates and a host.

``bind`` precomputes the one matrix a frame needs (``m x n`` for cage
methods, ``m x p`` for control-point methods) and returns a deformer whose
``deform(targets)`` is one matrix-vector product.  Which methods exist, and
what each needs, is ``core.methods``' registry; the built-in methods'
builders are here and registered at the end of this module.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import cauchy_green_coordinates as cg
from . import compressed as compression
from . import methods, p2p, szego
from .errors import InputError
from .harmonic_coordinates import harmonic
from .mean_value_coordinates import mean_value
from .methods import CAGE, CONTROLS, MethodSpec, Parameter
from ._shared import CHUNK_ENTRIES, check_memory, check_work_memory, exact_on, no_params, real_product
from .moving_least_squares import RigidMLS, mls, working_bytes
from .geometry import (
    check_distinct,
    Cage,
    as_points,
    check_inside,
    make_cage,
    outside_error,
    polygon_scale,
)

# complex64 storage is refused where its rounding alone could move a point this far (of the size).
STORAGE_TOL = 1e-6
# The largest matrix a bind may store unless the caller raises the limit.
DEFAULT_MEMORY_LIMIT = 1 << 30
# Complex matrices up to this size are stored column-major (see Deformer).
COLUMN_MAJOR_BYTES = 256 << 20


@dataclass
class Deformer:
    """A bound deformation: ``deform(targets) = matrix @ targets (+ offset)``.

    ``matrix`` is complex for conformal methods and real for the real
    barycentric baselines (mean-value, harmonic, affine MLS), whose targets
    are then multiplied as an ``(k, 2)`` real array.  ``offset`` is only set
    where the map is affine rather than linear in the targets (one control
    point: a pure translation; none: the identity).

    ``row_sum`` says what the rows of the target columns sum to (1 for a
    map of positions, 0 for its derivative, per row when points outside
    the cage are allowed: 0 there; ``None``: unknown).  Where it
    is known the product is taken relative to the targets' centre ``c``:
    ``matrix @ (targets - c) + row_sum * c``, equal in exact arithmetic,
    but a float32 matrix then keeps its digits however far from the origin
    the cage sits; the result is complex128.

    ``compressed`` (set at bind for the large dense cage methods, see
    ``core.compressed``) stands in for ``matrix`` in the full product: within
    ``compressed.tolerance`` per row in l1, it reads several times fewer
    bytes.  ``matrix`` stays (the live deformer adds its columns on small
    edits).  It is not an ``__init__`` field, so ``dataclasses.replace`` with
    a new matrix drops it rather than keep a stale one.
    """

    method: str
    matrix: np.ndarray
    rest_targets: np.ndarray
    offset: np.ndarray | None = None
    n_derivatives: int = 0
    rest_derivatives: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    bind_seconds: float = 0.0
    row_sum: float | np.ndarray | None = None
    compressed: compression.CompressedMatrix | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        # Column-major: a product by one or two long columns, and the live deformer's gather of
        # the moved columns, read memory in order (2-10x faster here).  A very large matrix
        # keeps its layout rather than be copied (its full frames go compressed).
        matrix = self.matrix
        if matrix.ndim == 2 and matrix.nbytes <= COLUMN_MAJOR_BYTES:
            self.matrix = np.asfortranarray(matrix)

    @property
    def n_points(self) -> int:
        return self.matrix.shape[0]

    @property
    def n_targets(self) -> int:
        return self.rest_targets.size

    @property
    def nbytes(self) -> int:
        extra = 0 if self.offset is None else self.offset.nbytes
        extra += 0 if self.compressed is None else self.compressed.nbytes
        return self.matrix.nbytes + extra

    def _check_targets(self, targets, count, name):
        values = _bounded(as_points(targets, name), name)
        if values.size != count:
            raise InputError(
                f"{name}: expected {count} value(s), one per "
                f"{'cage vertex' if methods.get(self.method).driven_by == CAGE else 'control point'}"
                f", got {values.size}"
            )
        return values

    def input_vector(self, targets, derivatives=None) -> np.ndarray:
        """The checked vector the matrix multiplies: targets, then derivative targets."""
        values = self._check_targets(targets, self.n_targets, "targets")
        if self.n_derivatives:
            if derivatives is None:
                derivatives = self.rest_derivatives
            values = np.concatenate(
                [values, self._check_targets(derivatives, self.n_derivatives, "derivatives")]
            )
        elif derivatives is not None:
            raise InputError(
                "derivatives: this deformer was bound without derivative_targets; "
                "rebind with derivative_targets to constrain rotation and scale"
            )
        return values

    def product(self, values: np.ndarray) -> np.ndarray:
        """``matrix @ values (+ offset)`` in complex128 for checked ``values`` (see ``row_sum``)."""
        centre = 0j
        if self.row_sum is not None and self.n_targets:
            centre = values[:self.n_targets].sum() / self.n_targets  # the mean, without its Python wrapper
            values = values.copy()
            values[:self.n_targets] -= centre
        if np.iscomplexobj(self.matrix):
            if self.compressed is not None:
                result = self.compressed.matvec(values)
            else:
                result = np.dot(self.matrix, values.astype(self.matrix.dtype)).astype(np.complex128)
        elif self.compressed is not None:
            moved = self.compressed.matvec(np.stack([values.real, values.imag], axis=1).astype(self.matrix.dtype))
            result = moved[:, 0] + 1j * moved[:, 1]
        else:
            result = real_product(self.matrix, values).astype(np.complex128)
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
        return self.product(self.input_vector(targets, derivatives))


@dataclass
class CallableDeformer(Deformer):
    """A deformer that is not one matrix product (rigid MLS): ``engine.deform``."""

    engine: object = None

    @property
    def nbytes(self) -> int:
        return int(self.engine.nbytes)

    def deform(self, targets, derivatives=None) -> np.ndarray:
        if derivatives is not None:
            raise InputError("derivatives: rigid MLS takes no derivative targets")
        values = self._check_targets(targets, self.n_targets, "targets")
        return self.engine.deform(values)


# Targets larger than this are refused: the product of a coordinate row with
# them must stay finite in float32 (sqrt of its largest value, 1.8e19).
TARGET_LIMIT = float(np.sqrt(np.finfo(np.float32).max))


def _bounded(values: np.ndarray, name: str) -> np.ndarray:
    """``values``, refused if any is so large that the deformed points could overflow."""
    too_big = np.abs(values) > TARGET_LIMIT
    if not too_big.any():  # every frame: the cheap test first
        return values
    big = np.flatnonzero(too_big)
    raise InputError(
        f"{name}: {big.size} value(s) are larger than {TARGET_LIMIT:.1e} in size "
        f"(first at index {big[0]}: {values[big[0]]:.3g}), which would overflow; "
        "move the cage or controls back near the mesh"
    )


def _check_memory_limit(limit) -> int:
    """A positive number of bytes (an int or a finite float), else an ``InputError``."""
    if isinstance(limit, (bool, np.bool_)) or not isinstance(limit, (int, float, np.integer, np.floating)):
        raise InputError(f"memory_limit must be a number of bytes, got {limit!r}")
    if not np.isfinite(limit) or limit <= 0:
        raise InputError(f"memory_limit must be a positive number of bytes, got {limit!r}")
    return int(limit)


def _check_flag(value, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _storage_dtypes(dtype):
    try:
        complex_dtype = np.dtype(dtype)
    except TypeError:
        raise InputError(f"dtype must be complex64 or complex128, got {dtype!r}") from None
    if complex_dtype not in (np.complex64, np.complex128):
        raise InputError(f"dtype must be complex64 or complex128, got {complex_dtype}")
    real_dtype = np.float32 if complex_dtype == np.complex64 else np.float64
    return complex_dtype, np.dtype(real_dtype)


def _narrowed(matrix: np.ndarray, dtype, centred_rest: np.ndarray, scale: float) -> np.ndarray:
    """``matrix`` as ``dtype``, unless float32 rounding of its entries could move a point by more
    than ``STORAGE_TOL`` of ``scale`` at rest (large cancelling coefficients: exact pins on thin
    cages); then it stays complex128, whose memory the limit was checked for."""
    if dtype == matrix.dtype:
        return matrix
    bound = np.finfo(np.float32).eps * float((np.abs(matrix) @ np.abs(centred_rest)).max(initial=0.0))
    return matrix if bound > STORAGE_TOL * scale else matrix.astype(dtype)


def _cauchy_green_times(cage: Cage, z: np.ndarray, right, out: np.ndarray, allow_outside: bool,
                        derivative: bool = False, finish=None):
    """Fill ``out`` with ``C(z) @ right`` (``C'(z) @ right`` for the derivative), columns in
    the caller's order; refuse points outside the cage and its ``BOUNDARY_TOL`` band (unless allowed)."""
    winding = cg.coordinates_times(cage, z, right, out, order=int(derivative), caller_columns=True,
                                   finish=finish)
    outside = np.flatnonzero(winding < 0.5)
    if outside.size and not allow_outside:
        raise outside_error("points", z, outside)
    return _row_sum(outside, z.size, derivative)


def _row_sum(outside: np.ndarray, m: int, derivative: bool):
    """What the target columns' rows sum to: 1 inside the cage, 0 outside it (the Cauchy integral
    is not barycentric there; allow_outside) and for a derivative."""
    if derivative:
        return 0.0
    if not outside.size:
        return 1.0
    sums = np.ones(m)
    sums[outside] = 0.0
    return sums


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
    compress: bool = True,
    **params,
) -> Deformer:
    """Precompute a deformer for ``points`` inside ``cage``.

    ``method`` is a key of ``core.methods`` (``methods.keys()``).  Cage methods take targets for the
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

    ``compress`` (default on): methods that store a large dense cage matrix
    (Cauchy–Green, Szegő, mean value, harmonic; P2P Rigid's ``C``) also keep a
    compressed copy for their frames when it pays, within
    ``compressed.DEFAULT_TOLERANCE`` of the matrix (l1 per row); off, every
    frame reads the dense matrix.
    """
    spec = methods.get(method)
    memory_limit = _check_memory_limit(memory_limit)
    allow_outside = _check_flag(allow_outside, "allow_outside")
    derivative = _check_flag(derivative, "derivative")
    compress = _check_flag(compress, "compress")
    started = time.perf_counter()
    complex_dtype, real_dtype = _storage_dtypes(dtype)
    z = as_points(points, "points")
    cage = make_cage(cage) if (spec.needs_cage or cage is not None) else None
    controls = None
    if spec.driven_by == CONTROLS:
        controls = as_points([] if control_points is None else control_points, "control_points")
        scale = cage.scale if cage is not None else _points_scale(controls, z)
        check_distinct(controls, scale, "control_points")
        if cage is not None:
            check_inside(cage, controls, "control_points")
    elif control_points is not None:
        raise InputError(f"control_points: the {method} method is driven by the cage alone")

    if derivative and not spec.has_derivative:
        with_derivative = ", ".join(s.key for s in methods.specs() if s.has_derivative)
        raise InputError(
            f"derivative: only {with_derivative} bind their derivative (holomorphic maps; for P2P Rigid "
            f"the holomorphic part Phi'), not {method}"
        )
    deformer = spec.build(
        cage=cage, z=z, controls=controls, complex_dtype=complex_dtype,
        real_dtype=real_dtype, memory_limit=memory_limit, allow_outside=allow_outside,
        derivative=derivative, compress=compress, params=params,
    )
    deformer.bind_seconds = time.perf_counter() - started
    return deformer


def _compressed(deformer: Deformer, z: np.ndarray, compress: bool, memory_limit: int) -> Deformer:
    """``deformer`` with a compressed copy of its matrix for the frames, where asked and it pays
    (and fits, with the compression's working memory, in what the memory limit leaves)."""
    if compress:
        spare = memory_limit - deformer.nbytes - compression.work_bytes(*deformer.matrix.shape)
        deformer.compressed = compression.compress(deformer.matrix, z, max_bytes=spare)
    return deformer


def _points_scale(controls: np.ndarray, z: np.ndarray) -> float:
    """Without a cage, tolerances are relative to the extent of the controls and points."""
    everything = np.concatenate([controls, z])
    return polygon_scale(everything) if everything.size else 1.0


def _bind_cauchy_green(*, cage, z, complex_dtype, memory_limit, allow_outside, derivative, params,
                       compress=False, **_):
    no_params("cauchy_green", params)
    check_memory(z.size, cage.n, complex_dtype.itemsize, memory_limit, "Cauchy-Green")
    matrix = np.empty((z.size, cage.n), dtype=complex_dtype)
    row_sum = _cauchy_green_times(cage, z, None, matrix, allow_outside, derivative)
    deformer = Deformer("cauchy_green", matrix, cage.to_caller(cage.vertices), row_sum=row_sum)
    # Not the derivative: its rows scale as 1 / length, so an absolute l1 tolerance would mean
    # something different for every cage (and the overlay is not the frame's hot path).
    return _compressed(deformer, z, compress and not derivative, memory_limit)


def _keeps_constants_and_identity(cage: Cage):
    """``M`` maps the cage's constants and vertices to themselves exactly, so the rows of ``C M`` map
    them as the rows of ``C`` do; the product meets that only to eps |C| |M| (1.2e-9 on a thin comb
    whose ``M`` has entries of 2.6e5: fuzz case 4281), so each chunk is corrected by the least change
    that restores it (vertices relative to the centre: no digits lost), then put in the caller's
    column order (in the internal order first, so that any first vertex gives the same bits)."""
    V = np.stack([np.ones(cage.n), cage.vertices - cage.centre], axis=1)

    def finish(C, product):
        return exact_on(product, V, C @ V)[:, cage.order]
    return finish


def _bind_szego(*, cage, z, complex_dtype, memory_limit, allow_outside, derivative, params, compress=False, **_):

    no_params("szego", params, ("samples_per_edge",))
    check_memory(z.size, cage.n, complex_dtype.itemsize, memory_limit, "Szegő")
    check_work_memory(szego.work_bytes(cage.n, params.get("samples_per_edge"))
                       + z.size * cage.n * complex_dtype.itemsize, memory_limit, "Szegő", cage.n)
    M = szego.szego_correction(cage, internal_order=True, **params)
    matrix = np.empty((z.size, cage.n), dtype=complex_dtype)
    row_sum = _cauchy_green_times(cage, z, M, matrix, allow_outside, derivative,
                                  finish=_keeps_constants_and_identity(cage))
    deformer = Deformer("szego", matrix, cage.to_caller(cage.vertices), row_sum=row_sum)
    return _compressed(deformer, z, compress and not derivative, memory_limit)


def _bind_p2p(*, cage, z, controls, complex_dtype, memory_limit, allow_outside, derivative, params, **_):

    no_params("p2p", params, ("smoothness", "samples_per_edge", "exact", "derivative_targets", "derivative_weight"))
    constraints = controls.size + p2p.derivative_indices(params.get("derivative_targets"), controls.size).size
    check_work_memory(p2p.work_bytes(cage.n, constraints, params.get("samples_per_edge", p2p.DEFAULT_SAMPLES_PER_EDGE))
                       + z.size * constraints * complex_dtype.itemsize, memory_limit, "P2P", cage.n)
    N = p2p.p2p_correction(cage, controls, internal_order=True, **params)
    p, k = controls.size, N.shape[1]
    check_memory(z.size, k, 16, memory_limit, "P2P")  # built in complex128, kept so where float32 would lose the pins
    matrix = np.empty((z.size, k), dtype=np.complex128)
    row_sum = _cauchy_green_times(cage, z, N, matrix, allow_outside, derivative)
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
        rest_derivatives=np.ones(k - p, complex), row_sum=row_sum,
    )


def _bind_mls(kind):
    def build(*, cage, z, controls, complex_dtype, real_dtype, memory_limit, allow_outside, params, **_):

        no_params(f"mls_{kind}", params, ("alpha",))
        if controls.size == 0:
            raise InputError(f"control_points: MLS {kind} needs at least one control point")
        itemsize = real_dtype.itemsize if kind == "affine" else complex_dtype.itemsize
        check_memory(z.size, 2 * controls.size if kind == "rigid" else controls.size,
                      itemsize, memory_limit, f"MLS {kind}", working_bytes(controls.size))
        if cage is not None and not allow_outside:
            check_inside(cage, z, "points")  # the API's promise: a cage bounds the points too
        if kind == "rigid":
            engine = RigidMLS(controls, z, dtype=complex_dtype, **params)
            return CallableDeformer("mls_rigid", np.zeros((z.size, 0), complex_dtype), controls, engine=engine)
        dtype = real_dtype if kind == "affine" else complex_dtype
        weights = mls(controls, z, kind=kind, dtype=dtype, **params)
        # One control: its coordinate is the constant 1; the rest offset makes it a translation.
        offset = (z - controls[0]) if controls.size == 1 else None
        return Deformer(f"mls_{kind}", weights.astype(dtype, copy=False), controls, offset=offset, row_sum=1.0)

    return build


def _bind_real(name):
    def build(*, cage, z, real_dtype, memory_limit, allow_outside, params, compress=False, **_):
        # The baselines compute in float64; a float32 store is a second copy.
        itemsize = 8 if real_dtype.itemsize == 8 else 8 + real_dtype.itemsize
        # Checked before anything that costs m x n work (the inside test does).  Mean
        # value's chunks hold about 8 complex temporaries; harmonic budgets its own mesh.
        working = CHUNK_ENTRIES * 8 * 16 if name == "mean_value" else 0
        check_memory(z.size, cage.n, itemsize, memory_limit, name, working)
        if name == "mean_value":
            no_params(name, params)
            if not allow_outside:
                check_inside(cage, z, "points")
            weights = mean_value(cage, z)
        else:
            no_params(name, params, ("resolution",))
            weights = harmonic(cage, z, memory_limit=memory_limit - z.size * cage.n * itemsize, **params)
        # The baselines return caller order already (they take the Cage).
        deformer = Deformer(name, weights.astype(real_dtype, copy=False), cage.to_caller(cage.vertices), row_sum=1.0)
        # Harmonic's P2 finite-element rows are smooth enough too (measured on the lady cage:
        # ranks 19-47 at 256 points per leaf, 4.2x fewer bytes, 0.2 s on a 2.5 s bind).
        return _compressed(deformer, z, compress, memory_limit)

    return build


# --- the built-in methods ---------------------------------------------------

SMOOTHNESS = Parameter(
    "smoothness", "Smoothness", default=p2p.DEFAULT_SMOOTHNESS, minimum=0.0, soft_maximum=1e-3, animatable=True,
    description="Trade-off between meeting the empties and keeping the map smooth (scale-free; higher is "
    "smoother)",
)
EXACT_PINS = Parameter(
    "exact", "Exact Pins", default=False, ui_name="exact_pins",
    description="Make the mesh pass exactly through every empty",
)

for _spec in (
    MethodSpec("cauchy_green", "Cauchy-Green", "Cage: conformal, the paper's basic coordinates (Green "
               "coordinates in 2D)", 0, CAGE, _bind_cauchy_green, conformal=True, has_derivative=True),
    MethodSpec("szego", "Szegő", "Cage: conformal, follows the cage more closely than Cauchy-Green", 1, CAGE,
               _bind_szego, conformal=True, has_derivative=True),
    MethodSpec("p2p", "Point to Point", "Control empties inside a cage: conformal, smooth and local", 2, CONTROLS,
               _bind_p2p, conformal=True, has_derivative=True, takes_control_rotation=True,
               parameters=(SMOOTHNESS, EXACT_PINS)),
    MethodSpec("mls_similarity", "MLS Similarity", "Control empties: moving least squares, similarity (baseline)",
               3, CONTROLS, _bind_mls("similarity"), needs_cage=False),
    MethodSpec("mls_rigid", "MLS Rigid", "Control empties: moving least squares, rigid (baseline)", 4, CONTROLS,
               _bind_mls("rigid"), needs_cage=False, linear=False),
    MethodSpec("mls_affine", "MLS Affine", "Control empties: moving least squares, affine (baseline)", 5,
               CONTROLS, _bind_mls("affine"), needs_cage=False),
    MethodSpec("mean_value", "Mean Value", "Cage: mean-value coordinates, not conformal (baseline)", 6, CAGE,
               _bind_real("mean_value")),
    MethodSpec("harmonic", "Harmonic", "Cage: harmonic coordinates, not conformal (baseline; needs SciPy)", 7,
               CAGE, _bind_real("harmonic"), requires="scipy"),
):
    methods.register(_spec)
