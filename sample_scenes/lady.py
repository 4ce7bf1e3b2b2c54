"""(e) The paper's "lady with whip" scale: about 12000 vertices, a 272-point cage and
26 control empties (P2P); the arm lifts and the whip cracks."""

from . import common, shapes

LAST_FRAME = 24
SHOW_FRAME = 16  # the most telling pose (comparison renders)


def build() -> list[common.Copy]:
    shape = shapes.lady()
    return [common.add_copy("Lady", "lady", shape, "P2P", lambda t: shapes.lady_crack(shape, t),
                            LAST_FRAME, keys=7)]
