"""Complex barycentric coordinates in pure NumPy (no ``bpy`` here).

Weber, Ben-Chen, Gotsman: "Complex Barycentric Coordinates with Applications
to Planar Shape Deformation", Eurographics 2009.  Points and cages are
complex arrays (an ``(n, 2)`` real array is accepted too); a cage may be
clockwise or counter-clockwise and columns follow the caller's vertex order.
"""

from . import methods, p2p_rigid  # p2p_rigid registers its method
from .binding import Deformer, bind
from .cauchy_green import cauchy_green, cauchy_green_derivative
from .errors import InputError
from .harmonic import harmonic
from .live import LiveDeformer, live
from .mean_value import mean_value
from .mls import mls
from .p2p import p2p_correction
from .szego import szego_correction

__all__ = [
    "methods",
    "p2p_rigid",
    "Deformer",
    "bind",
    "cauchy_green",
    "cauchy_green_derivative",
    "harmonic",
    "InputError",
    "live",
    "LiveDeformer",
    "mean_value",
    "mls",
    "p2p_correction",
    "szego_correction",
]
