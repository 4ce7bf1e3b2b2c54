"""A linear deformer composed with an affine map of its plane into 3-D, in as few NumPy calls as possible.

A frame in Blender needs ``T(deform(u))`` as float32 mesh positions, where
``T(w) = Re(w) a + Im(w) b + c`` takes the binding's plane into the mesh's
object space (``a``, ``b``: 3-vectors; ``c``: per point).  Done in turn that
is a centred complex product, a complex128 result, a float32 copy and a
second small product: a dozen and more NumPy calls, which cost more than the
arithmetic on small meshes.  ``T`` is real-linear and so is ``u -> M u``, so::

    T(M u) = T_lin(M (u - u0)) + T(M u0)

where ``T(M u0)`` is computed once, by the deformer's own product in float64
(``u0``: the inputs when the image is built, so a cage far from the origin
loses no digits and the float32 product sees only the change).  A small
matrix is composed with ``T_lin`` into one real ``(3m, 2k)`` matrix ``W``
on the change's parts ``(Re, Im)`` of each input: one product straight to
the positions.  ``W`` has 3x the bytes of ``M``, so a larger matrix keeps
``M`` (shared with the deformer, not copied) and applies ``T_lin`` after.

Most planes lie flat in their binding's plane, turned, moved and scaled in
it: then ``T_lin(w) = (Re(t w), Im(t w), 0)`` for one complex ``t``, which
scales the inputs instead, and the product adds straight onto the x, y of
the kept positions (a view of them as complex numbers): ``M``'s bytes and
no second product, which beats ``W`` once the matrices no longer stay in the
cache between frames (a layered character's parts).
"""

from __future__ import annotations

import numpy as np

from ._shared import real_product
from .binding import CallableDeformer, Deformer

# The largest W (bytes) worth building.  W has 3x the bytes of the complex matrix; it saves a few
# NumPy calls (10-20 us here), which a cold read of the extra bytes outweighs beyond about 1 MB
# (measured in frames: 4096 points x 6 controls, 0.6 MB, gains; x 24 cage points, 2.4 MB, loses).
MAX_BYTES = 2**20


def supports(deformer) -> bool:
    """True for a deformer that is one uncompressed matrix product (a compressed one reads fewer bytes
    through its own product)."""
    return isinstance(deformer, Deformer) and not isinstance(deformer, CallableDeformer) and \
        deformer.compressed is None


def turn_of(linear: np.ndarray) -> complex | None:
    """``t`` where the rows ``a, b`` of ``linear`` take ``w`` to ``Re(w) a + Im(w) b = (Re(t w), Im(t w), 0)``
    (a plane flat in its binding's plane), to rounding; else None."""
    a, b = np.asarray(linear, np.float64)
    tolerance = 1e-12 * np.abs(linear).max()
    if max(abs(a[2]), abs(b[2]), abs(b[0] + a[1]), abs(b[1] - a[0])) <= tolerance:
        return complex(a[0], a[1])
    return None


def add_in_plane(out: np.ndarray, moved: np.ndarray) -> np.ndarray:
    """``out`` (``(m, 3)`` float32, C order) with complex ``moved`` added to its x, y, in place."""
    np.ndarray(out.shape[:1], np.complex64, buffer=out, strides=out.strides[:1])[:] += moved
    return out


def _fits_w(matrix: np.ndarray) -> bool:
    m, k = matrix.shape
    return 3 * m * 2 * k * 4 <= MAX_BYTES


class MeshImage:
    """``positions(u) = T(deformer.product(u))`` as ``(m, 3)`` float32 for checked inputs ``u``
    (``deformer.input_vector``); ``linear`` is ``(2, 3)`` (the rows ``a``, ``b``), ``constant``
    ``(m, 3)`` or ``(3,)``; ``reference`` is the inputs ``u0`` the product is taken from.  ``turn``:
    ``t`` where the plane lies flat (see above), else None."""

    def __init__(self, deformer: Deformer, linear: np.ndarray, constant: np.ndarray, reference: np.ndarray):
        if not supports(deformer):
            raise ValueError("MeshImage needs an uncompressed matrix deformer (see supports)")
        a, b = np.asarray(linear, np.float64)
        matrix = deformer.matrix
        self.reference = np.asarray(reference, np.complex128).copy()
        moved = deformer.product(self.reference)
        base = moved.real[:, None] * a + moved.imag[:, None] * b + np.asarray(constant, np.float64)
        self.base = base.astype(np.float32).ravel()
        self.weights_t, self.is_complex, self.turn = None, np.iscomplexobj(matrix), turn_of(linear)
        if self.turn is not None or not _fits_w(matrix):
            self.matrix, self.linear = matrix, np.stack([a, b]).astype(np.float32)
            return
        if self.is_complex:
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

    def positions(self, inputs: np.ndarray) -> np.ndarray:
        # np.dot, not @: NumPy's matmul costs 5-10 us more per call on these shapes.
        change = np.asarray(inputs, np.complex128) - self.reference
        if self.weights_t is not None:
            out = np.dot(change.view(np.float64).astype(np.float32), self.weights_t)  # (x0, y0, x1, y1, ...)
            out += self.base
            return out.reshape(-1, 3)
        matrix = self.matrix
        if self.turn is not None:
            change *= self.turn
        if self.is_complex:
            moved = np.dot(matrix, change.astype(matrix.dtype))
        else:
            moved = real_product(matrix, change)
        if self.turn is not None:
            return add_in_plane(self.base.reshape(-1, 3).copy(), moved)
        out = np.dot(moved.view(matrix.real.dtype).reshape(-1, 2).astype(np.float32, copy=False), self.linear)
        out += self.base.reshape(-1, 3)
        return out
