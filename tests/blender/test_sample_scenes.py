"""The sample scenes build headlessly with the installed extension, are bound, and their
keyframed animation deforms each plane as ``core.bind(...).deform(...)`` predicts on the
scene's evaluated cage points or empties (captured by the test, not read from the extension);
the comparison scenes show what they claim."""

import bpy
import numpy as np
import pytest

import blender_scene as bs
from complex_deform.core import p2p_rigid
from complex_deform.core.geometry import boundary_distance
from sample_scenes import build, candle, figure

TOL = 5e-5  # float32 storage on shapes a few units across
# P2P Rigid starts each frame from the last one the scene showed (which the build's own frame
# walks also set): against a cold core solve it agrees to a few times its solver's tolerance
# (a relative energy change) of the shape's size (measured: 1.8e-3 on the figure's kick).
WARM_TOL = 3 * p2p_rigid.DEFAULT_TOLERANCE
FRAMES = (7, 17)  # a peak pose and one between keyframes


def _targets(copy):
    if copy.empties:
        depsgraph = bpy.context.evaluated_depsgraph_get()
        return [e.evaluated_get(depsgraph).matrix_world.translation.copy() for e in copy.empties]
    return bs.cage_points_world(copy.cage)


@pytest.fixture(scope="module", params=build.NAMES)
def built(request, ext):
    copies = build.build_scene(request.param)
    references = [bs.Reference(c.plane, c.cage, c.core_method, cage=c.cage, controls=c.empties) for c in copies]
    return request.param, copies, references


def test_scene_is_bound_to_its_cage_and_controls(built):
    name, copies, _ = built
    sizes = {"giraffe": (113, 16), "bird": (21, 0), "candle": (48, 0), "figure": (130, 7), "lady": (272, 26)}
    for copy in copies:
        settings = copy.plane.complex_deform
        assert settings.is_bound and settings.last_error == ""
        assert (settings.cage_count, settings.control_count) == sizes[name]
        assert copy.plane.data.materials[0].node_tree.nodes["Image Texture"].image.packed_file is not None
    if name == "lady":
        assert 11000 <= copies[0].plane.complex_deform.vertex_count <= 13000


@pytest.mark.parametrize("frame", FRAMES)
def test_animation_deforms_as_the_core_predicts(built, frame):
    _name, copies, references = built
    bpy.context.scene.frame_set(frame)
    for copy, ref in zip(copies, references):
        got = bs.positions(copy.plane)
        deformer = ref.deformer()
        size = np.ptp(ref.rest_xy.real) + np.ptp(ref.rest_xy.imag)
        tol = WARM_TOL * size if hasattr(deformer, "reset") else TOL  # a solver that keeps state
        assert np.abs(got - ref.expected(_targets(copy), deformer=deformer)).max() < tol, copy.plane.name
        rest = np.array([v[:] for v in ref.rest_local])
        assert np.abs(got - rest).max() > 0.05, f"{copy.plane.name} does not move at frame {frame}"


def _xy(obj) -> np.ndarray:
    """Evaluated plane vertices (object-local: the shape's own coordinates)."""
    co = bs.positions(obj)
    return co[:, 0] + 1j * co[:, 1]


def _cage_xy(cage) -> np.ndarray:
    """Evaluated cage polyline in the cage's own coordinates (the scenes only translate cages)."""
    origin = complex(cage.location.x, cage.location.y)
    return np.array([complex(p.x, p.y) for p in bs.cage_points_world(cage)]) - origin


@pytest.mark.parametrize("built", ["candle"], indirect=True)
def test_candle_szego_keeps_to_the_bent_cage_better_than_cauchy_green(built):
    _name, copies, _refs = built
    scene = bpy.context.scene
    scene.frame_set(1)
    rest = [(_xy(c.plane), _cage_xy(c.cage)) for c in copies]
    scene.frame_set(candle.SHOW_FRAME)
    misfit = []
    for copy, (plane, cage) in zip(copies, rest):
        outline = boundary_distance(cage, plane) < 0.02  # the plane's rim, just inside the cage
        misfit.append(boundary_distance(_cage_xy(copy.cage), _xy(copy.plane)[outline]).mean())
    cauchy_green, szego = misfit
    assert szego < 0.7 * cauchy_green  # measured: 0.025 against 0.044 (the rim sits 0.008 inside at rest)


@pytest.mark.parametrize("built", ["figure"], indirect=True)
def test_figure_mls_drags_the_left_leg_and_the_p2p_methods_do_not(built):
    _name, copies, _refs = built
    assert [c.method for c in copies] == [m for _, m, _ in figure.METHODS] == ["P2P", "P2P_RIGID", "MLS_RIGID"]
    scene = bpy.context.scene
    scene.frame_set(1)
    rest = [_xy(c.plane) for c in copies]
    scene.frame_set(figure.SHOW_FRAME)
    left_leg = (rest[0].real < 0.85) & (rest[0].imag < 1.2)
    p2p, rigid, mls = (np.abs(_xy(c.plane) - r)[left_leg].mean() for c, r in zip(copies, rest))
    assert mls > 3 * p2p and mls > 3 * rigid
    assert all("without folding" not in c.plane.complex_deform.notice for c in copies)  # no fold back-off
