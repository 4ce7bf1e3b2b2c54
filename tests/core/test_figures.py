"""The figure command writes every docs figure, small, and the pictures say what the paper's do:
read back from the PNGs, the Szegő and P2P coordinates of a right-leg handle are darker (smaller)
on the left leg than the Cauchy–Green and MLS ones."""

import numpy as np
import pytest

from complex_deform.raster import luminance, read_png, to_pixel
from tools import render_figures as rf

PANELS = {"shear": 3, "cauchy_green_vs_szego": 3, "szego_coordinate": 3, "coordinates": 4,
          "p2p_vs_mls": 3, "giraffe_walk": 3, "rigid_methods": 4}


@pytest.fixture(scope="module")
def images(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    paths = rf.main(["--out", str(out)])
    return {p.stem: (p, read_png(p)) for p in paths}


def test_every_figure_is_written_small_with_its_panels(images):
    assert set(images) == set(PANELS) == set(rf.FIGURES)
    for name, (path, pixels) in images.items():
        assert path.stat().st_size < 300 * 1024, name
        assert pixels.shape == (rf.PANEL, PANELS[name] * rf.PANEL + (PANELS[name] - 1) * rf.GAP, 3), name
        drawn = (pixels < 0.97).any(axis=2).mean()
        assert 0.05 < drawn < 0.9, f"{name}: {drawn:.0%} of the pixels drawn"


def _panel_brightness(pixels, name, panel, z) -> float:
    """Mean luminance of figure ``name``'s panel ``panel`` at world points ``z``."""
    row, col = to_pixel(rf.view(name), z)
    return float(luminance(pixels[row, col + panel * (rf.PANEL + rf.GAP)]).mean())


def test_heat_maps_show_szego_and_p2p_more_local(images):
    _path, pixels = images["coordinates"]
    _shape, z = rf.rest_points("coordinates")
    left_leg = z[(z.real > 0.1) & (z.real < 0.8) & (z.imag > 0.1) & (z.imag < 1.2)]
    cauchy_green, szego, p2p, mls = (_panel_brightness(pixels, "coordinates", k, left_leg) for k in range(4))
    assert szego < 0.5 * cauchy_green
    assert p2p < 0.8 * mls


def test_deformation_panels_differ_from_the_rest_panel(images):
    for name in ("shear", "cauchy_green_vs_szego", "p2p_vs_mls", "giraffe_walk", "rigid_methods"):
        pixels = images[name][1]
        panels = [pixels[:, k * (rf.PANEL + rf.GAP):k * (rf.PANEL + rf.GAP) + rf.PANEL] for k in range(PANELS[name])]
        assert all(np.abs(p - panels[0]).mean() > 0.01 for p in panels[1:]), name
        for k in range(2, PANELS[name]):
            assert np.abs(panels[k - 1] - panels[k]).mean() > 0.002, f"{name}: two methods look the same"
