"""Internals the core modules share, private to ``core``: one chunking policy, the least-squares
solvers, and the number and memory-budget checks that builders run before any work."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .errors import InputError


# --- chunking: one policy for every (rows x width) temporary ----------------------

# Rows per chunk: keeps each complex128 temporary near 16 MB for n = 272.
CHUNK_ENTRIES = 1 << 20


def chunk_rows(n: int) -> int:
    return max(64, CHUNK_ENTRIES // max(n, 1))


def map_chunks(cage, z: np.ndarray, work, out: np.ndarray):
    """Fill ``out[rows]`` with ``work(z[rows], rows)`` chunk by chunk, on a few threads.

    NumPy releases the GIL inside its loops, so two threads nearly halve the
    time on two cores; each chunk owns its slice of ``out``.
    """
    step = chunk_rows(cage.n)
    slices = [slice(s, min(s + step, z.size)) for s in range(0, z.size, step)]

    def fill(rows):
        out[rows] = work(z[rows], rows)

    workers = min(len(slices), os.cpu_count() or 1, 4)
    if workers <= 1 or len(slices) == 1:
        for rows in slices:
            fill(rows)
    else:
        with ThreadPoolExecutor(workers) as pool:
            list(pool.map(fill, slices))
    return out


def row_chunks(m: int, width: int):
    step = chunk_rows(width)
    for start in range(0, m, step):
        yield slice(start, min(start + step, m))


# --- least squares ------------------------------------------------------------------

# Up to this many sample-matrix entries (16 MB complex) the QR route is used.
QR_ENTRIES = 1 << 20


def least_squares(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A^+ B`` for a tall, full-column-rank ``A`` by Householder QR.

    The triangular factor of ``[A | B]`` holds ``R`` and ``Q* B`` side by
    side, so ``Q`` is never formed (that costs more than the factorisation).
    """
    n = A.shape[1]
    R = np.linalg.qr(np.hstack([A, B.astype(A.dtype, copy=False)]), mode="r")
    return np.linalg.solve(R[:n, :n], R[:n, n:])


def add_gram(G: np.ndarray, A: np.ndarray) -> None:
    """``G += A* A`` (only the lower triangle is kept up to date when SciPy's ``zherk`` is there)."""
    try:
        from scipy.linalg.blas import zherk
    except ImportError:
        G += A.conj().T @ A
        return
    zherk(1.0, A, beta=1.0, c=G, trans=2, lower=1, overwrite_c=1)


def gram_solve(G: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """``G^-1 rhs`` for a Hermitian positive definite ``G`` whose lower triangle is filled,
    equilibrated first (columns of very different lengths: short edges)."""
    G = np.tril(G) + np.tril(G, -1).conj().T
    scale = 1.0 / np.sqrt(G.diagonal().real)
    G *= scale[:, None]
    G *= scale[None, :]
    return scale[:, None] * np.linalg.solve(G, scale[:, None] * rhs)


def exact_on(M: np.ndarray, V: np.ndarray, W: np.ndarray) -> np.ndarray:
    """``M`` corrected, by the least change, so that ``M V = W`` (exact properties of the true ``M``)."""
    M += (W - M @ V) @ np.linalg.solve(V.conj().T @ V, V.conj().T)
    return M


# --- checks a builder runs before the work ---------------------------------------------

def positive_number(value, name: str, allow_zero: bool = False) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not np.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name} must be a finite number {bound}, got {value!r}")
    return number


def check_memory(m: int, k: int, itemsize: int, limit: int, method: str, working: int = 0) -> None:
    """Refuse, before any work, a bind whose matrix and temporaries exceed ``limit`` bytes."""
    need = m * k * itemsize + working
    if need > limit:
        raise InputError(memory_message(f"the {method} matrix for {m} points x {k} columns", need, limit))


def memory_message(what: str, need: int, limit: int) -> str:
    """The over-budget message (the Blender side names its own settings for the last clause)."""
    return (
        f"bind: {what} needs {need / 2**20:.0f} MiB, over the limit of "
        f"{limit / 2**20:.0f} MiB; use fewer mesh vertices, a cage with fewer points, a "
        "control-point method (P2P stores one column per control point), or raise memory_limit"
    )


def check_work_memory(need: int, limit: int, method: str, n: int) -> None:
    """Refuse, before any work, a bind whose intermediates exceed the limit."""
    if need > limit:
        raise InputError(
            f"bind: {method} on a {n}-point cage needs about {need / 2**20:.0f} MiB while it "
            f"binds, over the Memory Limit of {limit / 2**20:.0f} MiB; use a cage with fewer "
            "points or raise the Memory Limit in the extension's preferences"
        )


def no_params(method: str, params: dict, allowed=()):
    unknown = set(params) - set(allowed)
    if unknown:
        raise InputError(
            f"{method}: unknown parameter(s) {', '.join(sorted(unknown))}; "
            f"it accepts {', '.join(allowed) or 'none'}"
        )


def real_product(matrix: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``matrix @ (x, y)`` of a real matrix and complex ``values``, as complex in the matrix's precision:
    two matrix-vector products, which BLAS runs 3-4x faster than one by an ``(k, 2)`` array."""
    dtype = matrix.dtype
    result = np.empty(matrix.shape[0], np.result_type(dtype, np.complex64))
    parts = result.view(dtype).reshape(-1, 2)
    parts[:, 0] = np.dot(matrix, values.real.astype(dtype))
    parts[:, 1] = np.dot(matrix, values.imag.astype(dtype))
    return result
