"""A bound coordinate matrix in fewer bytes: low-rank blocks over a spatial tree of the points.

A frame of a cage method is one product of the bound ``m x n`` matrix with
the targets, and it is memory-bound: at the paper's size (12321 points, a
272-point cage) it reads 26.8 MB of complex64 for 6.7 M multiply-adds.
Row ``i`` of the matrix is the coordinate functions at point ``z_i``; they
are analytic inside the cage (Cauchy–Green and Szegő are holomorphic, mean
value real-analytic) and singular only on it (Cauchy–Green only at the
vertices: log branch points).  So the block of rows of a small cluster of
points is numerically low-rank.  Away from the cage the rows are smooth
over the cluster and a few terms of their expansion about its centre
reproduce them (about ``log(1/tol) / log(distance / radius)`` for a
holomorphic row); next to the cage only the columns of the few vertices
nearby are not smooth over the cluster, and they add about their number.
Measured at 256 points per leaf on the lady cage: ranks 10-40 of 272 for
Cauchy–Green and Szegő, 31-57 for mean value (two real variables), 15-32
for points packed within 1e-7 to 0.2 edge lengths of the edges.

Layout.  The points are split by a k-d tree (median cuts across the longer
side) into leaves of about ``LEAF_POINTS``.  Each leaf's block is stored as
``U V`` (``V`` with orthonormal rows, ``r x n``; ``U``, ``m_leaf x r``) or,
where that saves too little, dense.  A product is then a handful of NumPy
calls, whatever the number of leaves: one product by every ``V`` stacked
(``sum r x n``), one batched product per group of leaves of similar rank
(their ``U`` padded with zero columns to the group's largest rank; at most
``MAX_GROUPS`` groups, cut to waste the fewest padded bytes), one product
by the dense rows, all into one buffer in leaf order, and one gather back
to the points' order.

Accuracy.  For every row ``i``, ``||C_i - C~_i||_1 <= tolerance`` (by
default 1e-6), checked exactly at compression on the stored (rounded)
factors against the given matrix, so for targets ``f`` with their mean
``c`` removed a point moves by at most ``tolerance * max |f - c|``.  Rows
summing to 1 and ``C @ cage = z`` are kept to the same tolerance (both are
products with a vector).  The factors are stored in the matrix's own dtype:
complex64 factors do hold the bound: ``U`` is refitted to the rounded
``V``, so only ``U``'s own rounding is left, measured to add at most 1e-7
to a row's error; the rows' errors end at most 4.6e-7 on the test cages.
The product itself rounds in float32 as the dense one does (measured:
1-2e-7 of ``max |f - c|`` against the exact product of ``C~``; the dense
product 2-9e-7 against that of ``C``).

Cost.  Per batch of leaves (in float64): a Gaussian sketch of the block's
row space (``Om @ block``, ``k = SKETCH`` rows), its orthonormal basis, the
block in that basis, the basis re-ordered by the SVD of a ``k x k``
triangle, the rank from a bound (``_sketched``), the refit and the exact
check: two passes of ``m x n x k`` multiply-adds, one of ``m x n x r`` and
small ``k x k`` LAPACK calls per leaf (about 0.2 s at the paper's size on
one core).  Leaves whose rank the sketch cannot reach are sketched again,
wider, if that can still pay; otherwise they stay dense.  Why a sketch and
not the SVD of each block: that cost 1.3 s at the paper's size.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError

DEFAULT_TOLERANCE = 1e-6
# Below this many entries the dense product is fast already (its matrix sits in cache); not compressed.
MIN_ENTRIES = 1 << 19
# A compressed form is kept only if it reads at least this many times fewer bytes than the dense one.
MIN_SAVING = 1.5
# Points per leaf: a leaf's rank grows slowly with its size, while the stacked V (r x n per leaf)
# grows with the number of leaves; 256 gave the fewest bytes on the lady cage (128: 8 % more,
# 512: 1-2 % more; from 192 to 512 the product time did not change beyond the noise).
LEAF_POINTS = 256
# Rows of the first sketch (leaves that need more are sketched again, twice as wide), and the
# margin of sketched rows a rank must leave unused to be trusted.  32 covers three quarters of the
# lady cage's leaves (ranks 10-40) and every leaf of a 72-point cage; 48 for all cost as much.
SKETCH = 32
OVERSAMPLE = 6
# Groups of leaves by rank in the product, each one batched call.  On the lady cage four pad U by
# 13 % (Cauchy-Green; 4 % mean value); three store 3 % more bytes in all, one 38 % more.
MAX_GROUPS = 4
# The share of the tolerance the truncation bound may use; the rest is for what the sketch missed
# and for rounding the factors (measured: rounding to complex64 added at most 1e-7 to a row).
# The bound is about twice the actual error, so rows end near 0.4 of the tolerance; 0.8 here
# saved only 3 % of the bytes.
TRUNCATION_SHARE = 0.5
# Entries of one batch of leaf blocks in float64 (16 MB complex): bounds the working memory.
WORK_ENTRIES = 1 << 20
# A leaf is factored only if its factors take at most this share of its dense bytes.
LEAF_SAVING = 0.8
_SEED = 20090401


class CompressedMatrix:
    """``C~``, within ``tolerance`` (l1 per row) of the matrix it was built from; see the module.

    ``matvec(x)`` is ``C~ @ x`` for ``x`` of shape ``(n,)`` or ``(n, k)``, computed in the
    storage dtype like the dense product, returned widened (complex128 or float64).
    """

    def __init__(self, shape, dtype, tolerance, V, groups, dense, inverse, max_error, ranks):
        self.shape = shape
        self.dtype = np.dtype(dtype)
        self.tolerance = tolerance
        self._V = V  # every leaf's V, stacked
        self._groups = groups  # per group: take (L, r), V's rows per leaf; U (L, leaf, r)
        self._dense = dense  # the rows of the leaves kept dense
        # The products fill one buffer in leaf order (each group's padded leaves, then the dense
        # rows); inverse[i] is where point i's row is.  One gather back beats a scatter per
        # group (measured 0.18 against 0.22 ms at the paper's size).
        self._inverse = inverse
        self._buffer_rows = sum(U.shape[0] * U.shape[1] for _, U in groups) + dense.shape[0]
        self.max_error = max_error  # the largest l1 row error measured at compression
        self.ranks = ranks  # per compressed leaf (diagnostics)

    @property
    def nbytes(self) -> int:
        arrays = [self._V, self._dense, self._inverse]
        for group in self._groups:
            arrays.extend(group)
        return int(sum(a.nbytes for a in arrays))

    @property
    def wide_dtype(self):
        return np.complex128 if self.dtype.kind == "c" else np.float64

    def matvec(self, x) -> np.ndarray:
        x = np.asarray(x)
        m, n = self.shape
        if x.ndim not in (1, 2) or x.shape[0] != n:
            raise InputError(f"matvec: expected {n} rows, got an array of shape {x.shape}")
        if x.ndim == 1:
            return self._vector(x.astype(self.dtype, copy=False))
        # Column by column: BLAS's matrix-vector products beat its products by two columns (measured
        # 2 x 0.2 ms against 0.5 ms on the lady cage), and the second pass finds the factors in cache.
        columns = np.ascontiguousarray(x.T, dtype=self.dtype)
        out = np.empty((m, x.shape[1]), dtype=self.wide_dtype)
        for j, column in enumerate(columns):
            out[:, j] = self._vector(column)
        return out

    def _vector(self, x: np.ndarray) -> np.ndarray:
        w = self._V @ x
        buffer = np.empty(self._buffer_rows, dtype=self.dtype)
        start = 0
        for take, U in self._groups:
            count, size, _ = U.shape
            np.matmul(U, w[take][..., None], out=buffer[start:start + count * size].reshape(count, size, 1))
            start += count * size
        if self._dense.shape[0]:
            np.matmul(self._dense, x, out=buffer[start:])
        return buffer[self._inverse].astype(self.wide_dtype)

    __matmul__ = matvec

    def todense(self) -> np.ndarray:
        """``C~`` as an ``m x n`` array in the wide dtype (exact products of the stored factors)."""
        wide = self._V.astype(self.wide_dtype)
        blocks = [(U.astype(self.wide_dtype) @ wide[take]).reshape(-1, self.shape[1]) for take, U in self._groups]
        return np.concatenate(blocks + [self._dense.astype(self.wide_dtype)])[self._inverse]


def work_bytes(m: int, n: int, leaf_points: int = LEAF_POINTS) -> int:
    """About the most memory ``compress`` holds while it works (its result aside): the float64
    batch of leaf blocks, a copy of it for the leaves sketched again, and smaller temporaries."""
    count = max(1, -(-m // max(1, leaf_points)))
    size = -(-m // count)
    leaves = min(count, max(1, WORK_ENTRIES // max(1, size * n)))
    return 3 * leaves * size * n * 16


def row_errors(approximation, matrix) -> np.ndarray:
    """The l1 norm of each row of ``matrix - approximation.todense()`` (in float64)."""
    wide = np.complex128 if np.iscomplexobj(matrix) else np.float64
    return np.abs(np.asarray(matrix, dtype=wide) - approximation.todense()).sum(axis=1)


def compress(matrix, points, tolerance=DEFAULT_TOLERANCE, *, max_bytes=None,
             leaf_points=LEAF_POINTS) -> CompressedMatrix | None:
    """``matrix`` (``m x n``, rows for ``points``) compressed to ``tolerance``, or None if that does
    not pay: fewer than ``MIN_ENTRIES`` entries, a saving below ``MIN_SAVING`` in bytes, or more
    than ``max_bytes`` stored."""
    matrix = np.asarray(matrix)
    if matrix.ndim != 2 or matrix.dtype not in (np.float32, np.float64, np.complex64, np.complex128):
        raise InputError(f"compress: expected a 2-D float or complex matrix, got {matrix.dtype} {matrix.shape}")
    z = np.asarray(points)
    if z.ndim == 2 and z.shape[1:] == (2,) and not np.iscomplexobj(z):
        z = z[:, 0] + 1j * z[:, 1]
    if z.ndim != 1 or z.size != matrix.shape[0] or z.dtype.kind not in "iufc":
        raise InputError(f"compress: expected {matrix.shape[0]} points (one per row), got shape {z.shape}")
    if not np.isfinite(z).all():
        raise InputError("compress: points must be finite")
    try:
        tolerance = float(tolerance)
    except (TypeError, ValueError):
        raise InputError(f"compress: tolerance must be a number, got {tolerance!r}") from None
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise InputError(f"compress: tolerance must be a finite number > 0, got {tolerance!r}")
    m, n = matrix.shape
    if m * n < MIN_ENTRIES or (max_bytes is not None and max_bytes <= 0):
        return None
    leaf_points = max(1, int(leaf_points))
    perm, starts = _leaves(z.astype(np.complex128), -(-m // leaf_points))
    sizes = np.diff(starts)
    size = int(sizes.max())
    complex_ = matrix.dtype.kind == "c"
    work = np.complex128 if complex_ else np.float64
    rng = np.random.default_rng(_SEED)

    count = sizes.size
    ranks = np.full(count, -1)
    factors = [None] * count  # (U, V) per factored leaf, storage dtype
    errors = np.zeros(count)
    step = max(1, WORK_ENTRIES // (size * n))
    buffer = np.empty((min(step, count), size, n), dtype=work)  # reused: fresh pages cost faults
    for first in range(0, count, step):
        batch = np.arange(first, min(first + step, count))
        blocks = _blocks(matrix, perm, starts, batch, buffer)
        done = _factor_leaves(blocks, sizes[batch], tolerance, matrix.dtype, rng)
        for leaf, (rank, U, V, error) in zip(batch, done):
            if rank >= 0:
                ranks[leaf], factors[leaf], errors[leaf] = rank, (U, V), error

    compressed = _assemble(matrix, perm, starts, size, ranks, factors, errors, tolerance)
    dense_bytes = matrix.nbytes
    if compressed.nbytes * MIN_SAVING > dense_bytes:
        return None
    if max_bytes is not None and compressed.nbytes > max_bytes:
        return None
    return compressed


def _leaves(z: np.ndarray, count: int):
    """A k-d tree of ``count`` leaves of near-equal size: the permutation of the points that
    lists them leaf by leaf (in tree order, so neighbours in it are neighbours in space), and
    where each leaf starts."""
    leaves = []
    stack = [(np.arange(z.size), max(1, min(count, z.size)))]
    while stack:
        index, parts = stack.pop()
        if parts == 1:
            leaves.append(index)
            continue
        p = z[index]
        key = p.real if np.ptp(p.real) >= np.ptp(p.imag) else p.imag
        left = parts // 2
        cut = index.size * left // parts
        split = np.argpartition(key, cut)
        stack.append((index[split[cut:]], parts - left))
        stack.append((index[split[:cut]], left))
    starts = np.concatenate([[0], np.cumsum([leaf.size for leaf in leaves])])
    return np.concatenate(leaves), starts


def _blocks(matrix, perm, starts, batch, buffer):
    """The leaves' rows as ``(len(batch), size, n)`` in ``buffer``'s precision, padded with zero rows."""
    out = buffer[:batch.size]
    for j, leaf in enumerate(batch):
        rows = perm[starts[leaf]:starts[leaf + 1]]
        out[j, :rows.size] = matrix[rows]
        out[j, rows.size:] = 0
    return out


def _hermitian(a):
    return np.conj(np.swapaxes(a, -1, -2))


def _factor_leaves(blocks, sizes, tolerance, storage, rng):
    """Factor a batch of leaf blocks: per leaf ``(rank, U, V, max l1 row error)``, rank -1 if
    it stays dense."""
    G, size, n = blocks.shape
    finite = np.isfinite(blocks).all(axis=(1, 2))
    blocks[~finite] = 0  # (kept dense; NaN would poison the batched LAPACK calls)
    result = [(-1, None, None, 0.0)] * G
    # Factoring pays only below this rank (the padding of a group aside).
    useful = np.floor(LEAF_SAVING * sizes * n / (sizes + n)).astype(int)
    todo = np.flatnonzero(finite & (useful >= 1))
    k = min(SKETCH, n, size)
    while todo.size:
        ranks, U, V = _sketched(blocks if todo.size == G else blocks[todo], k, tolerance, rng)
        # A rank within OVERSAMPLE of the sketch's width may miss what the sketch did not see.
        trusted = (ranks <= k - OVERSAMPLE) | (k == min(n, size))
        ok = trusted & (ranks <= useful[todo])
        for j in np.flatnonzero(ok):
            leaf = todo[j]
            r = ranks[j]
            factored = _fit(blocks[leaf], U[j, :, :r], V[j, :r], tolerance, storage)
            if factored is None and r < k:  # the rounding took more than its share: one more try
                r = min(k, r + 4)
                factored = _fit(blocks[leaf], U[j, :, :r], V[j, :r], tolerance, storage)
            if factored is not None and factored[0].shape[1] <= useful[leaf]:
                result[leaf] = (factored[0].shape[1], *factored)
        wider = min(n, size, 2 * k)
        # Sketch again, wider, only the leaves the sketch was too narrow for and where a rank
        # that the wider sketch can trust would still pay.
        again = todo[~trusted & (useful[todo] > k - OVERSAMPLE)]
        if wider == k or not again.size:
            break
        todo, k = again, wider
    return result


def _sketched(blocks, k, tolerance, rng):
    """Per block: an orthonormal row basis ``V`` (``k x n``) ordered by importance, ``U = block V^H``,
    and the least rank whose truncation bound is within ``TRUNCATION_SHARE * tolerance``.

    The bound is the triangle inequality over the dropped rank-1 terms: row ``i`` of
    ``block - U[:, :r] V[:r]`` has l1 norm at most ``sum_{j >= r} |U_ij| ||V_j||_1`` (plus what
    the sketch missed, which the exact check after rounding sees).  It costs ``k`` numbers per
    row, where the exact error for every candidate rank would cost a pass over the block each;
    measured, the actual error at the chosen rank is 0.4-0.8 of it (a rank or so given away).
    """
    G, size, n = blocks.shape
    if np.iscomplexobj(blocks):
        sketch = rng.standard_normal((k, size)) + 1j * rng.standard_normal((k, size))
    else:
        sketch = rng.standard_normal((k, size))
    Q = np.linalg.qr(_hermitian(sketch @ blocks))[0]  # (G, n, k): the sketched row space
    U0 = blocks @ Q
    # Ordered by the SVD of U0 = P S Gh, through its k x k triangle (its right factor is U0's).
    _, s, Gh = np.linalg.svd(np.linalg.qr(U0, mode="r"))
    V = Gh @ _hermitian(Q)
    U = U0 @ _hermitian(Gh)
    terms = np.abs(U) * np.abs(V).sum(axis=2)[:, None, :]
    tails = np.cumsum(terms[:, :, ::-1], axis=2)[:, :, ::-1].max(axis=1)  # (G, k): bound for rank j
    within = np.concatenate([tails, np.zeros((G, 1))], axis=1) <= TRUNCATION_SHARE * tolerance
    # At least rank 1: a zero block is no use to anyone, and its leaf would need a special case.
    return np.maximum(np.argmax(within, axis=1), 1), U, V


def _fit(block, U, V, tolerance, storage):
    """``(U, V, error)`` in ``storage``, or None if the error exceeds ``tolerance``: ``V`` rounded,
    ``U`` refitted to the rounded ``V`` and rounded, and ``error`` the exact largest l1 row error
    of the stored factors.

    The refit is the least-squares ``U`` for the rounded ``V``, so that only ``U``'s rounding is
    left (with ``U`` = ``block V^H`` unrefitted, ``V``'s rounding doubled the error).  As the
    truncation residual ``E`` is orthogonal to ``V``'s rows, ``block Vs^H = U (V Vs^H) + E (Vs - V)^H``
    and the last term is ``tolerance * eps`` small: the refit costs ``r x r`` work, not a pass.
    """
    Vs = V.astype(storage)
    Vw = Vs.astype(block.dtype)
    if V.shape[0]:
        U = U @ np.linalg.solve(Vw @ _hermitian(Vw), Vw @ _hermitian(V)).conj().T
    Us = U.astype(storage)
    error = float(np.abs(block - Us.astype(block.dtype) @ Vw).sum(axis=1).max(initial=0.0))
    if not error <= tolerance:
        return None
    return Us, Vs, error


def _groups_by_rank(ranks: np.ndarray, most: int) -> list:
    """The largest rank of each group when the leaves, sorted by rank, are cut into at most
    ``most`` groups so that ``U``'s padded bytes (each leaf padded to its group's largest rank)
    are least: a dynamic programme over the distinct ranks."""
    values, counts = np.unique(ranks, return_counts=True)
    below = np.cumsum(counts)  # leaves with rank <= values[j]
    d = values.size
    cost = below * values  # one group up to values[j]
    cuts = [[j] for j in range(d)]
    best_cost, best_cuts = cost[-1], cuts[-1]
    for _ in range(1, most):
        new_cost, new_cuts = cost.copy(), [c[:] for c in cuts]
        for j in range(1, d):
            options = cost[:j] + (below[j] - below[:j]) * values[j]
            i = int(np.argmin(options))
            if options[i] < new_cost[j]:
                new_cost[j], new_cuts[j] = options[i], cuts[i] + [j]
        cost, cuts = new_cost, new_cuts
        if cost[-1] < best_cost:
            best_cost, best_cuts = cost[-1], cuts[-1]
    return [int(values[j]) for j in best_cuts]


def _assemble(matrix, perm, starts, size, ranks, factors, errors, tolerance):
    """The ``CompressedMatrix`` of the leaves' factors (rank > 0) and dense rows (the rest)."""
    m, n = matrix.shape
    storage = matrix.dtype
    factored = np.flatnonzero(ranks > 0)
    groups, V_parts, order = [], [], []  # order: the original row of each buffer row (m: padding)
    offset = 0
    if factored.size:
        lower = 0
        for top in _groups_by_rank(ranks[factored], MAX_GROUPS):
            members = factored[(ranks[factored] > lower) & (ranks[factored] <= top)]
            lower = top
            if not members.size:
                continue
            U = np.zeros((members.size, size, top), storage)
            take = np.zeros((members.size, top), np.intp)
            rows = np.full((members.size, size), m, np.intp)
            for j, leaf in enumerate(members):
                Uj, Vj = factors[leaf]
                r = Vj.shape[0]
                count = starts[leaf + 1] - starts[leaf]
                U[j, :count, :r] = Uj[:count]
                take[j, :r] = np.arange(offset, offset + r)
                take[j, r:] = offset  # any row of V: its column of U is zero
                rows[j, :count] = perm[starts[leaf]:starts[leaf + 1]]
                V_parts.append(Vj)
                offset += r
            groups.append((take, U))
            order.append(rows.ravel())
    dense_rows = [perm[starts[l]:starts[l + 1]] for l in np.flatnonzero(ranks <= 0)]
    dense_rows = np.concatenate(dense_rows) if dense_rows else np.zeros(0, np.intp)
    order.append(dense_rows)
    order = np.concatenate(order)
    inverse = np.empty(m + 1, np.intp)
    inverse[order] = np.arange(order.size)
    V = np.concatenate(V_parts) if V_parts else np.zeros((0, n), storage)
    return CompressedMatrix((m, n), storage, tolerance, np.ascontiguousarray(V), groups,
                            np.ascontiguousarray(matrix[dense_rows]), inverse[:m].copy(),
                            float(errors.max(initial=0.0)), ranks[factored])
