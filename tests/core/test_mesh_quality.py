"""core.mesh_quality and core.image_grid against brute-force distances, hand-built meshes and exact maps."""

import numpy as np
import pytest

from complex_deform.core import image_grid, mesh_quality, outline

import artwork


def _distances(mask):
    """Euclidean and Chebyshev distance (in pixels) from every pixel to the nearest set pixel, by brute force."""
    rows, cols = np.mgrid[0:mask.shape[0], 0:mask.shape[1]]
    sr, sc = np.nonzero(mask)
    dr = np.abs(rows[..., None] - sr)
    dc = np.abs(cols[..., None] - sc)
    return np.sqrt(dr ** 2 + dc ** 2).min(axis=-1), np.maximum(dr, dc).min(axis=-1)


@pytest.mark.parametrize("grow", [1, 2, 3, 4])
def test_growing_lies_between_the_disc_and_the_square(grow):
    alpha = np.zeros((30, 40))
    alpha[12, 5:30] = 0.3  # a 1-pixel line
    alpha[20, 33] = 0.01  # a faint dot
    mask = mesh_quality.visible_mask(alpha, close=0, grow=grow)
    euclid, chebyshev = _distances(alpha > 0)
    assert mask[euclid <= grow].all()
    assert not mask[chebyshev > grow].any()


def test_closing_bridges_small_gaps_only_and_keeps_every_visible_pixel():
    alpha = np.zeros((30, 60))
    alpha[5:25, 10] = alpha[5:25, 15] = 1.0  # 4 empty columns between
    alpha[5:25, 40] = alpha[5:25, 53] = 1.0  # 12 empty columns between
    closed = mesh_quality.visible_mask(alpha, close=3, grow=0)
    assert closed[alpha > 0].all()
    assert closed[10:20, 11:15].all()  # bridged
    assert not closed[10:20, 44:50].any()  # too far apart
    faint = mesh_quality.visible_mask(np.full((4, 4), 0.9 / 255), close=0, grow=0)
    assert faint.all()  # 1/255 after rounding is visible
    with pytest.raises(ValueError, match="close and grow"):
        mesh_quality.visible_mask(alpha, grow=-1)


def test_closing_at_the_image_border_eats_nothing():
    alpha = np.zeros((20, 20))
    alpha[:, :3] = 1.0  # touches the left, top and bottom borders
    closed = mesh_quality.visible_mask(alpha, close=4, grow=0)
    assert np.array_equal(closed, alpha > 0)


def test_alpha_on_a_region_by_hand():
    alpha = np.zeros((10, 10))
    alpha[2:4, 2:6] = 1.0  # 8 pixels of alpha 1
    alpha[7, 7] = 0.5
    square = [np.array([2, 6, 6 + 4j, 2 + 4j])]  # covers the 8 pixels exactly
    assert mesh_quality.alpha_on_region(alpha, square) == pytest.approx(8 / 8.5)
    half = [np.array([2, 4, 4 + 4j, 2 + 4j])]
    assert mesh_quality.alpha_on_region(alpha, half) == pytest.approx(4 / 8.5)


@pytest.mark.parametrize("name", [name for name in artwork.IMAGES if name != "opaque_photo"])
def test_the_traced_visible_mask_holds_all_the_alpha(name):
    """Before any meshing: the outline of the visible mask contains every pixel with alpha.

    (A fully opaque image is meshed as its rectangle: tracing would cut its corners diagonally.)
    """
    alpha = artwork.IMAGES[name]()[..., 3]
    loops = outline.trace_alpha(mesh_quality.visible_mask(alpha).astype(float), 0.5)
    assert mesh_quality.alpha_on_region(alpha, loops) == pytest.approx(1.0, abs=1e-12)


# --- triangles ------------------------------------------------------------------

def _conforming(triangles):
    """Every edge is used at most twice, and then in opposite directions (a consistently oriented surface)."""
    directed = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    pairs = {tuple(e) for e in directed.tolist()}
    return len(pairs) == len(directed)


def test_a_cap_is_flipped_with_its_neighbour():
    xy = np.array([[0, 0], [2, 0], [1, 1], [1, -0.01]])
    triangles = np.array([[0, 1, 2], [0, 3, 1]])  # a fine triangle and a cap below its base
    area = mesh_quality.triangle_areas(xy, triangles).sum()
    assert mesh_quality.thin_triangles(xy, triangles).tolist() == [1]
    fixed = mesh_quality.flip_caps(xy, triangles)
    assert len(fixed) == 2 and _conforming(fixed)
    assert mesh_quality.triangle_areas(xy, fixed).min() > 0
    assert mesh_quality.triangle_areas(xy, fixed).sum() == pytest.approx(area)
    assert np.degrees(mesh_quality.triangle_angles(xy, fixed)).min() > 5


def test_a_cap_on_the_boundary_is_dropped_and_flat_triangles_are_slivers():
    xy = np.array([[0, 0], [1, 0], [2, 0], [1, 1], [1, 1e-12]])
    triangles = np.array([[0, 1, 3], [1, 2, 3], [0, 2, 1]])  # the last is three collinear points
    assert mesh_quality.slivers(xy, triangles).tolist() == [2]
    fixed = mesh_quality.flip_caps(xy, triangles)
    assert fixed.tolist() == [[0, 1, 3], [1, 2, 3]]
    cleaned_xy, cleaned = mesh_quality.drop_slivers(xy, triangles)
    assert len(cleaned) == 2 and len(cleaned_xy) == 4  # the unused vertex 4 is gone


def test_a_thin_angle_forced_by_the_outline_is_allowed():
    spike = np.array([[0, 0], [10, 0.3], [10, -0.3]])[[0, 2, 1]]  # a 3.4-degree tip, one triangle
    assert mesh_quality.thin_triangles(spike, np.array([[0, 1, 2]])).size == 0
    # The same tip split in two at a point inside: the angles there are not forced.
    fan = np.array([[0, 0], [10, -0.3], [10, 0.3], [5, 0]])
    triangles = np.array([[0, 1, 3], [3, 1, 2], [0, 3, 2]])
    assert mesh_quality.thin_triangles(fan, triangles).size > 0


# --- image grid -----------------------------------------------------------------

def test_the_grid_of_a_rotated_scaled_image_and_its_canvases():
    rng = np.random.default_rng(3)
    width, height = 40, 25
    a = 7.0 * np.exp(0.4j)  # pixels per plane unit, rotated
    b = 3 - 11j
    z = rng.uniform(-3, 3, 50) + 1j * rng.uniform(-2, 2, 50)
    pixels = a * z + b
    uv = np.column_stack([pixels.real / width, pixels.imag / height])
    grid = image_grid.image_grid(z, uv, width, height)
    assert grid.step == pytest.approx(1 / a)
    assert grid.pixel_of(z) == pytest.approx(pixels)
    assert grid.centre == pytest.approx((complex(width, height) / 2 - b) / a)
    same = image_grid.canvas(grid)
    assert same.offset == (0, 0) and same.size == (width, height) and same.centre == pytest.approx(grid.centre)
    inside = (np.array([-3.2 + 5j, width + 4.5 + (height + 0.1) * 1j]) - b) / a
    grown = image_grid.canvas(grid, contain=inside)
    assert grown.offset == (-4, 0) and grown.size == (width + 4 + 5, height + 1)
    sharp = image_grid.canvas(grid, scale=2.0)
    assert sharp.size == (2 * width, 2 * height) and sharp.pixel_size == pytest.approx(abs(1 / a) / 2)
    assert sharp.centre == pytest.approx(grid.centre)


def test_uvs_that_are_not_a_plain_projection_have_no_grid():
    z = np.array([0, 1, 1 + 1j, 1j, 0.5 + 0.5j])
    stretched = np.column_stack([z.real, 2 * z.imag])  # not square pixels for a square image
    with pytest.raises(ValueError, match="not a plain image projection"):
        image_grid.image_grid(z, stretched, 10, 10)
    mirrored = np.column_stack([1 - z.real, z.imag])
    with pytest.raises(ValueError, match="not a plain image projection"):
        image_grid.image_grid(z, mirrored, 10, 10)
    with pytest.raises(ValueError, match="scale"):
        image_grid.canvas(image_grid.image_grid(z, np.column_stack([z.real, z.imag]), 10, 10), scale=0)
