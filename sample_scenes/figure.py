"""(d) Two legs a thin gap apart in the plane but far apart inside the shape, the right one
kicked out by the same control keyframes with three methods (paper Fig. 12, and issue 10):
P2P (left) is conformal, so the swung hip swells and the leg shrinks; P2P Rigid (middle)
keeps every part's size and leaves the left leg where it is; MLS Rigid (right) keeps sizes
but does not know the shape, so it drags the left leg along with the kicking right one."""

from . import common, shapes

LAST_FRAME = 24
SHOW_FRAME = 7  # the most telling pose (comparison renders)
GAP = 3.0
METHODS = [("P2P", "P2P", "P2P"), ("Rigid", "P2P_RIGID", "P2P Rigid"), ("MLS", "MLS_RIGID", "MLS Rigid")]


def build() -> list[common.Copy]:
    shape = shapes.figure()
    return common.side_by_side("Figure", "figure", shape, lambda t: shapes.figure_kick(shape, t), LAST_FRAME,
                               METHODS, GAP)
