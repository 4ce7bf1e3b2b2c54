"""Operators poll: in a file with nothing to work on their buttons are greyed with the reason."""

import bpy
import pytest

import blender_scene as bs

NEEDS_A_MESH = ["bind", "rebind", "unbind", "bake", "export_image", "add_cage", "add_control", "remesh_plane"]
NEEDS_A_BOUND_MESH = ["rebind", "unbind", "bake"]


@pytest.mark.parametrize("name", NEEDS_A_MESH)
def test_in_an_empty_file_every_operator_that_needs_a_mesh_is_greyed_with_why(scene, name):
    operator = getattr(bpy.ops.complex_deform, name)
    assert not operator.poll()
    with pytest.raises(RuntimeError, match=r"poll\(\) Cannot .*(select the plane|select a bound plane)"):
        operator()


@pytest.mark.parametrize("name", NEEDS_A_BOUND_MESH)
def test_on_an_unbound_plane_the_bound_only_operators_say_bind_first(scene, name):
    bs.activate(bs.grid())
    assert bpy.ops.complex_deform.bind.poll() and bpy.ops.complex_deform.add_cage.poll()
    assert not getattr(bpy.ops.complex_deform, name).poll()


def test_in_edit_mode_bind_is_greyed_and_says_so(scene):
    plane = bs.grid()
    bs.activate(plane)
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        with pytest.raises(RuntimeError, match="is in Edit Mode; switch to Object Mode"):
            bpy.ops.complex_deform.bind()
        assert bpy.ops.complex_deform.add_control.poll()  # At Selected works from Edit Mode
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")


def test_making_an_image_plane_or_pinning_needs_no_active_object(scene):
    assert bpy.ops.complex_deform.image_to_plane.poll() and bpy.ops.complex_deform.pin.poll()
