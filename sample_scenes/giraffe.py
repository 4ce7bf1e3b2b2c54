"""(a) A giraffe walks: P2P Cauchy–Green, 16 control empties, a 113-point cage (paper Fig. 8)."""

from . import common, shapes

LAST_FRAME = 24
SHOW_FRAME = 7  # the most telling pose (comparison renders)


def build() -> list[common.Copy]:
    shape = shapes.giraffe()
    return [common.add_copy("Giraffe", "giraffe", shape, "P2P", lambda t: shapes.giraffe_walk(shape, t),
                            LAST_FRAME, keys=9)]
