"""The viewport home: the Pin tool's operator on given rays, the tool's registration, the sidebar tab."""

import bpy
import pytest
from mathutils import Vector

import blender_scene as bs

DOWN = (0.0, 0.0, -1.0)


def _pin(x, y, **options):
    return bpy.ops.complex_deform.pin(ray_origin=(x, y, 5.0), ray_direction=DOWN, **options)


def _controls(plane):
    collection = plane.complex_deform.controls
    return [] if collection is None else sorted(collection.all_objects, key=lambda o: o.name)


def test_a_click_on_the_plane_adds_a_control_at_the_hit_point(scene):
    plane = bs.grid(size=2.0, location=(0.5, 0.0, 0.25))
    assert plane.complex_deform.controls is None
    assert _pin(0.8, -0.3) == {"FINISHED"}
    (control,) = _controls(plane)
    assert (control.matrix_world.translation - Vector((0.8, -0.3, 0.25))).length < 1e-5  # on the plane
    assert control.type == "EMPTY" and plane.complex_deform.controls.name == "Plane Controls"
    assert _pin(1.2, 0.6) == {"FINISHED"}  # the second goes into the same collection
    assert len(_controls(plane)) == 2


def test_a_click_off_every_mesh_adds_nothing(scene):
    plane = bs.grid(size=2.0)
    assert _pin(7.0, 7.0) == {"CANCELLED"}
    assert plane.complex_deform.controls is None and not [o for o in bpy.data.objects if o.type == "EMPTY"]


def test_a_click_on_a_control_moves_it_and_honours_auto_keying(scene, ext):
    plane = bs.grid(size=2.0)
    _pin(0.2, 0.2)
    (control,) = _controls(plane)
    scene.tool_settings.use_keyframe_insert_auto = True
    scene.frame_set(5)
    assert _pin(0.2, 0.2, move_to=(0.5, -0.1, 0.0), use_move_to=True) == {"FINISHED"}
    assert len(_controls(plane)) == 1  # moved, not a second control
    assert (control.location - Vector((0.5, -0.1, 0.0))).length < 1e-6
    curves = [c for c in ext.blender.compat.action_fcurves(control.animation_data) if c.data_path == "location"]
    assert curves and all(k.co.x == 5 for c in curves for k in c.keyframe_points)


def test_without_auto_keying_a_move_sets_no_key(scene):
    plane = bs.grid(size=2.0)
    _pin(0.2, 0.2)
    scene.tool_settings.use_keyframe_insert_auto = False
    _pin(0.2, 0.2, move_to=(0.4, 0.4, 0.0), use_move_to=True)
    (control,) = _controls(plane)
    assert control.animation_data is None


def test_ctrl_click_removes_the_control_under_the_pointer_only(scene):
    plane = bs.grid(size=2.0)
    _pin(-0.5, 0.0)
    _pin(0.5, 0.0)
    assert _pin(0.5, 0.0, remove=True) == {"FINISHED"}
    (left,) = _controls(plane)
    assert left.location.x == pytest.approx(-0.5, abs=1e-6)
    assert _pin(0.0, 0.9, remove=True) == {"CANCELLED"}  # nothing there
    assert len(_controls(plane)) == 1


def test_a_pin_on_a_bound_plane_says_to_rebind_and_rebind_uses_it(scene):
    plane, cage = bs.grid(subdivisions=12), bs.bezier_circle(radius=2.0)
    bs.activate(plane)
    settings = plane.complex_deform
    settings.cage, settings.method = cage, "P2P"
    _pin(-0.4, 0.1)
    _pin(0.4, 0.1)
    assert bpy.ops.complex_deform.bind() == {"FINISHED"} and settings.control_count == 2
    _pin(0.0, -0.5)
    assert settings.control_count == 2  # reported, not silently used
    assert bpy.ops.complex_deform.rebind() == {"FINISHED"} and settings.control_count == 3


def test_pins_are_placed_in_object_mode_only(scene):
    plane = bs.grid(size=2.0)
    bs.activate(plane)
    bpy.ops.object.mode_set(mode="EDIT")
    assert not bpy.ops.complex_deform.pin.poll()
    bpy.ops.object.mode_set(mode="OBJECT")
    assert bpy.ops.complex_deform.pin.poll()


def test_the_pin_tool_is_in_the_object_mode_toolbar_with_its_keymap(ext):
    from bl_ui.space_toolsystem_common import ToolSelectPanelHelper

    toolbar = ToolSelectPanelHelper._tool_class_from_space_type("VIEW_3D")
    ids = [tool.idname for tool in toolbar._tools_flatten(toolbar.tools_from_context(bpy.context, "OBJECT"))
           if tool is not None]
    assert "complex_deform.pin_tool" in ids
    (tool,) = [t for t in toolbar._tools_flatten(toolbar.tools_from_context(bpy.context, "OBJECT"))
               if t is not None and t.idname == "complex_deform.pin_tool"]
    assert tool.keymap is not None
    keymap = ext.blender.pins.PinTool.bl_keymap
    assert ("complex_deform.pin", {"type": "LEFTMOUSE", "value": "PRESS"}, None) in keymap
    (remove,) = [item for item in keymap if item[1].get("ctrl")]
    assert remove[0] == "complex_deform.pin" and ("remove", True) in remove[2]["properties"]


def test_the_sidebar_tab_shows_the_same_panels(ext):
    for name in ("complex_deform", "complex_deform_output", "complex_deform_setup"):
        sidebar, properties = getattr(bpy.types, f"VIEW3D_PT_{name}"), getattr(bpy.types, f"OBJECT_PT_{name}")
        assert (sidebar.bl_space_type, sidebar.bl_region_type) == ("VIEW_3D", "UI")
        assert sidebar.bl_category == "Complex Deform"
        assert sidebar.draw is properties.draw  # one implementation, two places
        assert sidebar.bl_label == properties.bl_label
    assert bpy.types.VIEW3D_PT_complex_deform_output.bl_parent_id == "VIEW3D_PT_complex_deform"


class _Layout:
    """Records what a panel's draw shows."""

    def __init__(self):
        self.texts, self.props, self.ops = [], [], []
        self.use_property_split = False
        self.enabled = True

    def row(self, **_):
        return self

    column = box = row

    def prop(self, _data, name, **_):
        self.props.append(name)

    def operator(self, idname, **_):
        self.ops.append(idname)
        return type("Op", (), {})()

    def label(self, text="", **_):
        self.texts.append(text)


def _draw(panel_class, obj):
    from types import SimpleNamespace

    layout = _Layout()
    panel = SimpleNamespace(layout=layout, draw_status=getattr(panel_class, "draw_status", None))
    panel_class.draw(panel, SimpleNamespace(object=obj, scene=bpy.context.scene))
    return layout


def test_the_new_panel_rows_draw(scene, ext):
    panels = ext.blender.panels
    empty = bpy.data.objects.new("Pin", None)
    scene.collection.objects.link(empty)
    assert {"depth", "rotation"} <= set(_draw(panels.OBJECT_PT_complex_deform_control, empty).props)
    plane = bs.grid()
    plane.complex_deform.method = "P2P_RIGID"
    shown = _draw(panels.OBJECT_PT_complex_deform, plane)
    assert {"controls", "smoothness", "exact_pins", "rigidity"} <= set(shown.props)  # from the registry
    plane.complex_deform.show_distortion = True
    output = _draw(ext.blender.output_panel.OBJECT_PT_complex_deform_output, plane)
    assert "distortion_range" in output.props
    assert any("1.30x" in text for text in output.texts) and any("fold" in text.lower() for text in output.texts)
