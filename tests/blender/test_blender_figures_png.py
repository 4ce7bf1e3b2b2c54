"""The docs' figures are PNGs any reader takes: Blender's own image loader reads what the core tests read."""

import bpy
import numpy as np

from complex_deform.raster import read_png
from tools import render_figures


def test_blender_reads_the_figures_as_the_core_tests_do(tmp_path, scene):
    paths = render_figures.main(["--out", str(tmp_path), "shear", "coordinates"])
    assert len(paths) == 2
    for path in paths:
        image = bpy.data.images.load(str(path))
        width, height = image.size
        pixels = np.array(image.pixels[:], np.float32).reshape(height, width, image.channels)[::-1, :, :3]
        bpy.data.images.remove(image)
        ours = read_png(path)
        assert ours.shape == pixels.shape
        # sRGB bytes either way: Blender gives them as floats in [0, 1] for an 8-bit PNG.
        assert np.abs(pixels - ours).max() < 1.5 / 255, path.name
