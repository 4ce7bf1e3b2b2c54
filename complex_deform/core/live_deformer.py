"""Frame-to-frame coherence: re-evaluate only the columns whose targets moved.

An artist dragging one cage point changes one target per update; the full
product costs ``m * n`` while that point's column costs ``m``.  A
``LiveDeformer`` remembers the last targets and result and, when few targets
changed, adds ``matrix[:, changed] @ delta`` to a complex128 accumulator
(so rounding does not build up); it recomputes from scratch every
``resync_every`` partial updates and whenever many targets changed.
"""

from __future__ import annotations

import numpy as np

from .binding import CallableDeformer, Deformer
from .errors import InputError


def is_linear(deformer: Deformer) -> bool:
    """True for deformers that are one complex matrix product (plus a fixed offset)."""
    return not isinstance(deformer, CallableDeformer) and np.iscomplexobj(deformer.matrix)


class LiveDeformer:
    """Wraps a linear :class:`Deformer`; ``deform`` gives the same result, faster on small edits.

    Every other attribute is the wrapped deformer's.
    """

    message = ""  # a matrix product has nothing to say about a frame (found without __getattr__)

    def __init__(self, deformer: Deformer, max_changed_fraction: float = 0.125, resync_every: int = 64):
        if not is_linear(deformer):
            raise InputError("LiveDeformer: only complex matrix deformers are linear in complex targets")
        self.deformer = deformer
        self.max_changed = max(1, int(max_changed_fraction * deformer.matrix.shape[1]))
        self.resync_every = resync_every
        self.partial_updates = 0  # since the last full product
        self._inputs = None
        self._result = None

    def __getattr__(self, name):
        return getattr(self.deformer, name)

    def deform(self, targets, derivatives=None) -> np.ndarray:
        inputs = self.deformer.input_vector(targets, derivatives)
        matrix = self.deformer.matrix
        if self._inputs is not None:
            changed = np.flatnonzero(inputs != self._inputs)
            if changed.size == 0:
                return self._result.copy()
            if changed.size <= self.max_changed and self.partial_updates < self.resync_every:
                delta = inputs[changed] - self._inputs[changed]
                self._result += matrix[:, changed] @ delta
                self._inputs = inputs
                self.partial_updates += 1
                return self._result.copy()
        self._result = self.deformer.product(inputs)  # the wrapped deform, inputs checked once
        self._inputs = inputs
        self.partial_updates = 0
        return self._result.copy()


def live(deformer: Deformer):
    """``deformer`` wrapped in a :class:`LiveDeformer` where that is exact, else itself."""
    return LiveDeformer(deformer) if is_linear(deformer) else deformer
