"""A deformer's points carried by a fixed affine map into float32 3-D positions, in one product.

A frame in Blender needs ``T(deform(targets))`` as float32 positions, where
``T(w) = [Re w, Im w] @ linear + constant`` takes the binding's plane into the
mesh's object space.  Done in turn that is a complex product, a complex128
result, a float32 copy of it and a second small product.  For a complex
matrix ``M`` (float32 view ``Mf``, real and imaginary parts side by side)

    T(M u) = Mf @ W(u) + constant,   W[2j] = Re(conj(u_j) (a + ib)),  W[2j+1] = Im(conj(u_j) (a + ib))

with ``a``, ``b`` the rows of ``linear``: one ``(m, 2n) x (2n, 3)`` float32
product gives the positions.  A real matrix (the real barycentric baselines)
multiplies ``[x, y] @ linear`` the same way.  Targets are taken relative to
their centre as ``Deformer.product`` does, and the centre's and the offset's
images are added in float64, so a cage far from the origin keeps its digits.
"""

from __future__ import annotations

import numpy as np

from .binding import CallableDeformer, Deformer

# Above this many matrix columns the separate complex product reads the same bytes with fewer
# operations (the fused product multiplies by 3 output columns instead of 2): see bench_frames.
MAX_COLUMNS = 32


def supports(deformer) -> bool:
    """True for a deformer that is one (uncompressed) matrix product with few columns."""
    return (isinstance(deformer, Deformer) and not isinstance(deformer, CallableDeformer)
            and deformer.compressed is None and deformer.matrix.shape[1] <= MAX_COLUMNS
            and deformer.matrix.flags.c_contiguous)  # its float32 view is then free


class AffineImage:
    """``positions(values) = T(deformer.product(values))`` as ``(m, 3)`` float32, for checked ``values``
    (``deformer.input_vector``); ``linear`` is ``(2, 3)``, ``constant`` ``(m, 3)`` or ``(3,)``."""

    def __init__(self, deformer: Deformer, linear: np.ndarray, constant: np.ndarray):
        if not supports(deformer):
            raise ValueError("AffineImage needs an uncompressed matrix deformer (see supports)")
        self.deformer = deformer
        self.linear = np.asarray(linear, np.float64)
        self.complex_linear = self.linear[0] + 1j * self.linear[1]
        matrix = deformer.matrix
        self.is_complex = np.iscomplexobj(matrix)
        self.stored = matrix.view(matrix.real.dtype) if self.is_complex else matrix
        offset = 0.0 if deformer.offset is None else self._image(deformer.offset)
        self.fixed = np.broadcast_to(np.asarray(constant, np.float64) + offset, (matrix.shape[0], 3))

    def _image(self, w) -> np.ndarray:
        """The linear part of ``T`` on complex ``w`` (any shape), in float64: shape ``w.shape + (3,)``."""
        w = np.asarray(w)
        return w.real[..., None] * self.linear[0] + w.imag[..., None] * self.linear[1]

    def _weights(self, values: np.ndarray) -> np.ndarray:
        """``W`` for ``values``: the right-hand side of the one float32 product."""
        n = values.size
        if self.is_complex:
            w = np.conj(values)[:, None] * self.complex_linear
            weights = np.empty((n, 2, 3), self.stored.dtype)
            weights[:, 0], weights[:, 1] = w.real, w.imag
            return weights.reshape(2 * n, 3)
        return self._image(values).astype(self.stored.dtype)

    def positions(self, values: np.ndarray) -> np.ndarray:
        deformer = self.deformer
        count, shift = deformer.n_targets, self.fixed
        if deformer.row_sum is not None and count:
            centre = values[:count].mean()
            values = values.copy()
            values[:count] -= centre
            shift = shift + self._image(np.multiply(deformer.row_sum, centre))
        out = self.stored @ self._weights(values)
        out += shift  # added in float64, rounded once
        return out.astype(np.float32, copy=False)  # a complex128 matrix (P2P) gives float64
