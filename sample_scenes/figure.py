"""(d) Two legs a thin gap apart in the plane but far apart inside the shape: P2P (left)
against MLS similarity (right) with the same control keyframes (paper Fig. 12).
MLS drags the left leg along with the kicking right one; P2P does not."""

from . import common, shapes

LAST_FRAME = 24
SHOW_FRAME = 7  # the most telling pose (comparison renders)
GAP = 3.0


def build() -> list[common.Copy]:
    shape = shapes.figure()
    return common.side_by_side("Figure", "figure", shape, lambda t: shapes.figure_kick(shape, t), LAST_FRAME,
                               [("P2P", "P2P", "P2P"), ("MLS", "MLS_SIMILARITY", "MLS similarity")], GAP)
