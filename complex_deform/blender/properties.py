"""``obj.complex_deform``: the per-object settings and read-only status.

Settings are ordinary properties (``smoothness`` and ``enabled`` are
keyframable).  Status is computed by getters from the rest data stored on
this group and from the runtime cache, so showing it never writes to the
scene (a write from a depsgraph handler would trigger another update).
"""

import bpy
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from ..core import distortion, methods
from . import overlay, rest, runtime

# Blender keeps only pointers into the strings a Method list callback returns:
# every list handed out stays referenced here.
_method_lists: dict[tuple, list] = {}


def method_items(_settings=None, _context=None) -> list:
    """The Method list: each registered method that can run here (Harmonic only with SciPy).

    Items carry the method's stable number, so a stored Method keeps its meaning
    whatever else is registered.
    """
    listed = tuple((s.blender_id, s.label, s.description, s.number) for s in methods.specs() if s.available)
    return _method_lists.setdefault(listed, list(listed))


def method_spec(settings) -> methods.MethodSpec:
    return methods.by_blender_id(settings.method)


def _is_curve(_self, obj):
    return obj.type == "CURVE"


def _refresh(settings, context):
    from . import evaluate  # evaluate imports this module

    evaluate.refresh(settings.id_data, context)


def _refresh_users(settings, context):
    from . import evaluate  # evaluate imports this module

    evaluate.refresh_users_of(settings.id_data, context)


def _notice(settings) -> str:
    from . import notices  # notices imports this module

    return "\n".join(notices.notices(settings.id_data))


def _matrix_size(self):
    return runtime.matrix_description(self.id_data.name, rest.counts(self))


class ComplexDeformControl(bpy.types.PropertyGroup):
    """One control empty as it was bound: a pointer, so renaming the empty changes nothing."""

    object: PointerProperty(name="Empty", type=bpy.types.Object)


class ComplexDeformSettings(bpy.types.PropertyGroup):
    cage: PointerProperty(
        name="Cage", type=bpy.types.Object, poll=_is_curve,
        description="Closed curve (one Bézier or poly spline) around the mesh, read at its own resolution",
    )
    controls: PointerProperty(
        name="Controls", type=bpy.types.Collection,
        description="Collection of empties that drive the control-point methods (ordered by name)",
    )
    method: EnumProperty(name="Method", items=method_items, default=methods.get("cauchy_green").number,
                         update=_refresh)
    # ... and one property per method parameter, from the registry (see _add_parameter_properties).
    rotation: EnumProperty(
        name="Rotation", default="AUTO", update=_refresh_users, items=[
            ("AUTO", "Auto", "The map chooses the rotation around this control (an unrotated empty pins no angle)"),
            ("FIXED", "Fixed", "The empty's rotation and scale about the plane's normal turn and scale the "
                               "picture around it"),
        ],
        description="Control empties, for the methods that take it (Point to Point, Point to Point \u2014 "
        "Rigid): whether this empty's rotation is imposed",
    )
    depth: FloatProperty(
        name="Depth", default=0.0, soft_min=-10.0, soft_max=10.0, step=100, options={"ANIMATABLE"},
        update=_refresh_users,
        description="Control empties: the part this control moves is drawn in front of parts with a "
        "lower Depth where they overlap (as Puppet Warp's pin depth)",
    )
    enabled: BoolProperty(
        name="Enabled", default=True, options={"ANIMATABLE"}, update=_refresh,
        description="Deform the mesh; when off the rest shape is shown",
    )
    show_distortion: BoolProperty(
        name="Show Distortion", default=False, update=overlay.toggled,
        description="Write the map's local scale as the color attribute 'complex_deform_distortion' "
        "(blue shrinks, white keeps, red grows; green marks folds) on every update",
    )
    distortion_range: FloatProperty(
        name="Range", default=distortion.DEFAULT_RANGE, min=0.01, soft_max=3.0,
        update=overlay.toggled,
        description="Show Distortion: the scale change at which the colour is fully red (1 + Range) or "
        "fully blue (1 / (1 + Range)); 0.3 shows 30 % changes, 3 shows up to 4x",
    )

    bound_controls: CollectionProperty(
        type=ComplexDeformControl, options={"HIDDEN"},
        description="The control empties in the order they were bound (kept by Bind, read every frame)",
    )

    # Read-only status.
    is_bound: BoolProperty(name="Bound", get=lambda self: rest.is_bound(self))
    vertex_count: IntProperty(name="Vertices", get=lambda self: rest.counts(self)[0])
    cage_count: IntProperty(name="Cage Points", get=lambda self: rest.counts(self)[1])
    control_count: IntProperty(name="Controls", get=lambda self: rest.counts(self)[2])
    matrix_size: StringProperty(name="Matrix", get=_matrix_size)
    bind_seconds: FloatProperty(name="Bind Time", unit="TIME_ABSOLUTE", get=lambda self: rest.bind_seconds(self))
    last_error: StringProperty(name="Last Error", get=lambda self: runtime.status(self.id_data.name))
    notice: StringProperty(name="Notice", get=lambda self: _notice(self),
                           description="What has no visible effect in this set-up and why (one line each)")


def _parameter_property(parameter: methods.Parameter):
    common = dict(name=parameter.label, description=parameter.description, default=parameter.default,
                  options={"ANIMATABLE"} if parameter.animatable else set(), update=_refresh)
    if isinstance(parameter.default, bool):
        return BoolProperty(**common)
    limits = {key: value for key, value in (("min", parameter.minimum), ("soft_max", parameter.soft_maximum))
              if value is not None}
    return FloatProperty(precision=6, step=0.001, **limits, **common)


def _add_parameter_properties(settings_class) -> None:
    """A setting for each parameter of the registered methods (methods may share one, e.g. Smoothness)."""
    seen = {}
    for spec in methods.specs():
        for parameter in spec.parameters:
            if seen.setdefault(parameter.setting, parameter) != parameter:
                raise ValueError(f"two methods define the setting {parameter.setting!r} differently")
    for name, parameter in seen.items():
        settings_class.__annotations__[name] = _parameter_property(parameter)


_add_parameter_properties(ComplexDeformSettings)
classes = (ComplexDeformControl, ComplexDeformSettings)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.complex_deform = PointerProperty(type=ComplexDeformSettings)


def unregister():
    del bpy.types.Object.complex_deform
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
