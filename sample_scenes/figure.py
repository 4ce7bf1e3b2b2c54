"""(d) Two legs a thin gap apart in the plane but far apart inside the shape: P2P (left)
against MLS similarity (right) with the same control keyframes (paper Fig. 12).
MLS drags the left leg along with the kicking right one; P2P does not."""

from . import common, shapes

LAST_FRAME = 24
SHOW_FRAME = 7  # the most telling pose (comparison renders)
GAP = 3.0


def build() -> list[common.Copy]:
    shape = shapes.figure()
    pose = lambda t: shapes.figure_kick(shape, t)  # noqa: E731
    copies = [common.add_copy(f"Figure {label}", "figure", shape, method, pose, LAST_FRAME, keys=9, offset=x)
              for label, method, x in (("P2P", "P2P", 0.0), ("MLS", "MLS_SIMILARITY", GAP))]
    for copy, text in zip(copies, ("P2P", "MLS similarity")):
        common.label(text, copy.plane.location.x + sum(shape.extent[:2]) / 2, -0.35)
    return copies
