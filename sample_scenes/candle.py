"""(c) A candle on a bent cage, Cauchy–Green (left) against Szegő (right) (paper Fig. 10):
Szegő keeps to the cage, Cauchy–Green bends the candle away from it."""

from . import common, shapes

LAST_FRAME = 24
SHOW_FRAME = 7  # the most telling pose (comparison renders)
GAP = 3.0  # x distance between the two copies


def build() -> list[common.Copy]:
    shape = shapes.candle()
    return common.side_by_side("Candle", "candle", shape, lambda t: shapes.candle_bend(shape, t), LAST_FRAME,
                               [("CG", "CAUCHY_GREEN", "Cauchy–Green"), ("Szego", "SZEGO", "Szegő")], GAP)
