"""A linear deformer composed with an affine map of its plane into 3-D, as one real product.

A frame in Blender needs ``T(deform(u))`` as float32 mesh positions, where
``T(w) = Re(w) a + Im(w) b + c`` takes the binding's plane into the mesh's
object space (``a``, ``b``: 3-vectors; ``c``: per point).  Done in turn that
is a complex product, a complex128 result, a float32 copy and a second small
product: a dozen NumPy calls, which cost more than the arithmetic on small
meshes.  ``T`` is real-linear and so is ``u -> M u``, so their composition
is one real ``(3m, 2k)`` matrix ``W`` on the inputs' parts ``(Re u_1, Im u_1, Re u_2, ...)``::

    T(M u) = W parts(u - u0) + T(M u0)

built once.  ``u0`` (the inputs when it is built) keeps the float32 product
small: its image is computed by the deformer's own product in float64, so a
cage far from the origin loses no digits.
"""

from __future__ import annotations

import numpy as np

from .binding import CallableDeformer, Deformer

# The largest W (bytes) worth building: beyond it the complex product reads fewer bytes than W.
MAX_BYTES = 4 * 2**20


def supports(deformer) -> bool:
    """True for a deformer that is one uncompressed matrix product, small enough for ``W``."""
    if not isinstance(deformer, Deformer) or isinstance(deformer, CallableDeformer) or deformer.compressed is not None:
        return False
    m, k = deformer.matrix.shape
    return 3 * m * 2 * k * 4 <= MAX_BYTES


class MeshImage:
    """``positions(u) = T(deformer.product(u))`` as ``(m, 3)`` float32 for checked inputs ``u``
    (``deformer.input_vector``); ``linear`` is ``(2, 3)`` (the rows ``a``, ``b``), ``constant``
    ``(m, 3)`` or ``(3,)``; ``reference`` is the inputs ``u0`` the product is taken from."""

    def __init__(self, deformer: Deformer, linear: np.ndarray, constant: np.ndarray, reference: np.ndarray):
        if not supports(deformer):
            raise ValueError("MeshImage needs a small uncompressed matrix deformer (see supports)")
        a, b = np.asarray(linear, np.float64)
        matrix = deformer.matrix
        if np.iscomplexobj(matrix):
            real, imag = matrix.real.astype(np.float64), matrix.imag.astype(np.float64)
            # Re(M u) = Mr x - Mi y and Im(M u) = Mi x + Mr y, for u = x + i y.
            on_x = real[:, None, :] * a[None, :, None] + imag[:, None, :] * b[None, :, None]
            on_y = real[:, None, :] * b[None, :, None] - imag[:, None, :] * a[None, :, None]
        else:  # a real matrix moves x and y alike
            real = matrix.astype(np.float64)
            on_x, on_y = real[:, None, :] * a[None, :, None], real[:, None, :] * b[None, :, None]
        m, k = matrix.shape
        # Stored as W's transpose with x and y of each input interleaved, (2k, 3m): the product is
        # then 2k long rows scaled and added, which reads memory in order (W itself, 12 floats a
        # row, is 3x slower), and the inputs' change is a view of complex numbers as float pairs.
        interleaved = np.stack([on_x, on_y], axis=3).reshape(3 * m, 2 * k)
        self.weights_t = np.ascontiguousarray(interleaved.T, dtype=np.float32)
        self.reference = np.asarray(reference, np.complex128).copy()
        moved = deformer.product(self.reference)
        base = moved.real[:, None] * a + moved.imag[:, None] * b + np.asarray(constant, np.float64)
        self.base = base.astype(np.float32).ravel()

    def positions(self, inputs: np.ndarray) -> np.ndarray:
        change = (np.asarray(inputs, np.complex128) - self.reference).view(np.float64)  # x0, y0, x1, y1, ...
        out = change.astype(np.float32) @ self.weights_t
        out += self.base
        return out.reshape(-1, 3)
