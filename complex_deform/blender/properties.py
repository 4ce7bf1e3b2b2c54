"""``obj.complex_deform``: the per-object settings and read-only status.

Settings are ordinary properties (``smoothness`` and ``enabled`` are
keyframable).  Status is computed by getters from the rest data stored on
this group and from the runtime cache, so showing it never writes to the
scene (a write from a depsgraph handler would trigger another update).
"""

import importlib.util

import bpy
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from ..core import distortion
from ..core.p2p import DEFAULT_SMOOTHNESS
from . import overlay, rest, runtime

METHOD_ITEMS = [
    ("CAUCHY_GREEN", "Cauchy-Green", "Cage: conformal, the paper's basic coordinates (Green coordinates in 2D)"),
    ("SZEGO", "Szegő", "Cage: conformal, follows the cage more closely than Cauchy-Green"),
    ("P2P", "Point to Point", "Control empties inside a cage: conformal, smooth and local"),
    ("MLS_SIMILARITY", "MLS Similarity", "Control empties: moving least squares, similarity (baseline)"),
    ("MLS_RIGID", "MLS Rigid", "Control empties: moving least squares, rigid (baseline)"),
    ("MLS_AFFINE", "MLS Affine", "Control empties: moving least squares, affine (baseline)"),
    ("MEAN_VALUE", "Mean Value", "Cage: mean-value coordinates, not conformal (baseline)"),
]
# Harmonic coordinates need SciPy, which Blender does not ship: offer the
# method only where it works.  Last in the list, so the others keep their
# stored indices either way.
if importlib.util.find_spec("scipy") is not None:
    METHOD_ITEMS.append(("HARMONIC", "Harmonic", "Cage: harmonic coordinates, not conformal (baseline)"))

CAGE_METHODS = {"CAUCHY_GREEN", "SZEGO", "MEAN_VALUE", "HARMONIC", "P2P"}
CONTROL_METHODS = {"P2P", "MLS_SIMILARITY", "MLS_RIGID", "MLS_AFFINE"}


def _is_curve(_self, obj):
    return obj.type == "CURVE"


def _refresh(settings, context):
    from . import evaluate  # evaluate imports this module

    evaluate.refresh(settings.id_data, context)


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
    method: EnumProperty(name="Method", items=METHOD_ITEMS, default="CAUCHY_GREEN", update=_refresh)
    smoothness: FloatProperty(
        name="Smoothness", default=DEFAULT_SMOOTHNESS, min=0.0, soft_max=0.001, precision=6, step=0.001,
        description="Point to Point: trade-off between meeting the empties and keeping the map smooth "
        "(scale-free; higher is smoother)",
        options={"ANIMATABLE"}, update=_refresh,
    )
    exact_pins: BoolProperty(
        name="Exact Pins", default=False, update=_refresh,
        description="Point to Point: make the mesh pass exactly through every empty",
    )
    use_control_rotation: BoolProperty(
        name="Use Empty Rotation", default=False, update=_refresh,
        description="Point to Point: each empty's rotation and scale about the plane's normal "
        "also turn and scale the mesh around it",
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


classes = (ComplexDeformControl, ComplexDeformSettings)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.complex_deform = PointerProperty(type=ComplexDeformSettings)


def unregister():
    del bpy.types.Object.complex_deform
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
