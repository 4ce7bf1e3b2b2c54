"""(b) A bird flaps: Szegő coordinates on a 21-point cage bent by cage keyframes (paper Fig. 6)."""

from . import common, shapes

LAST_FRAME = 24
SHOW_FRAME = 7  # the most telling pose (comparison renders)


def build() -> list[common.Copy]:
    shape = shapes.bird()
    return [common.add_copy("Bird", "bird", shape, "SZEGO", lambda t: shapes.bird_flap(shape, t),
                            LAST_FRAME, keys=9)]
