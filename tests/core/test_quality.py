"""The paper's qualitative claims, measured: Szegő follows the cage, P2P keeps
geodesically far parts still where MLS drags them along (Figs. 10 and 12)."""

import struct
import zlib

import numpy as np

from complex_deform import demo
from complex_deform.core import bind
from complex_deform.raster import write_png
from complex_deform.samples import grid_inside, two_legged_figure

CAGE, CONTROLS, _ = two_legged_figure()
POINTS = grid_inside(CAGE, 0.04)
LEFT_LEG = (POINTS.real < 0.9) & (POINTS.imag < 1.2)


def left_leg_motion(method, targets, controls=None):
    moved = bind(method, CAGE, POINTS, controls).deform(targets)
    return np.abs(moved - POINTS)[LEFT_LEG].mean()


def test_szego_moves_the_untouched_leg_much_less_than_cauchy_green():
    bent = demo.bend_right_leg(CAGE)
    assert left_leg_motion("szego", bent) < 0.25 * left_leg_motion("cauchy_green", bent)


def test_p2p_moves_the_other_leg_much_less_than_mls_similarity():
    dragged = demo.swing_right_leg_controls(CONTROLS)
    p2p = left_leg_motion("p2p", dragged, CONTROLS)
    mls = left_leg_motion("mls_similarity", dragged, CONTROLS)
    assert p2p < mls / 3


def read_png(path):
    """Decode an 8-bit RGB PNG with no filtering, independently of the writer."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, width = 8, b"", None
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        assert zlib.crc32(kind + body) == struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])[0]
        if kind == b"IHDR":
            width, height = struct.unpack(">II", body[:8])
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(height, 1 + 3 * width)
    assert (raw[:, 0] == 0).all()
    return raw[:, 1:].reshape(height, width, 3)


def test_png_round_trip(tmp_path):
    pixels = np.random.default_rng(0).integers(0, 256, (7, 5, 3)) / 255
    decoded = read_png(write_png(tmp_path / "x.png", pixels))
    assert np.array_equal(decoded, np.round(pixels * 255).astype(np.uint8))


def test_demo_writes_five_panels_that_differ(tmp_path, capsys):
    demo.run(str(tmp_path))
    image = read_png(tmp_path / "demo.png").astype(int)
    assert image.shape == (300, 5 * 300 + 4 * 8, 3)
    panels = [image[:, k * 308:k * 308 + 300] for k in range(5)]
    for other in panels[1:]:
        assert np.abs(other - panels[0]).sum(axis=2).astype(bool).mean() > 0.01
    assert "Szegő" in capsys.readouterr().out
