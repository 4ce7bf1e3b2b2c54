"""(c) A candle on a bent cage, Cauchy–Green (left) against Szegő (right) (paper Fig. 10):
Szegő keeps to the cage, Cauchy–Green bends the candle away from it."""

from . import common, shapes

LAST_FRAME = 24
SHOW_FRAME = 7  # the most telling pose (comparison renders)
GAP = 3.0  # x distance between the two copies


def build() -> list[common.Copy]:
    shape = shapes.candle()
    pose = lambda t: shapes.candle_bend(shape, t)  # noqa: E731
    copies = [common.add_copy(f"Candle {label}", "candle", shape, method, pose, LAST_FRAME, keys=9, offset=x)
              for label, method, x in (("CG", "CAUCHY_GREEN", 0.0), ("Szego", "SZEGO", GAP))]
    for copy, text in zip(copies, ("Cauchy–Green", "Szegő")):
        common.label(text, copy.plane.location.x + sum(shape.extent[:2]) / 2, -0.35)
    return copies
