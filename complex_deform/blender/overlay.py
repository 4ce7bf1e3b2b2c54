"""The distortion overlay: how much the map scales each part of the plane, and where it folds.

With ``show_distortion`` on, every deformation write also writes two POINT
attributes on the mesh:

- ``complex_deform_distortion`` (FLOAT_COLOR): a diverging ramp on the log of
  the local scale: blue where the map shrinks, white where it keeps the size,
  red where it grows, saturating at ``1 ± distortion_range`` (30 % by
  default); folds in green.  Show it with Viewport Shading > Color > Attribute.
- ``complex_deform_scale`` (FLOAT): the local scale itself, for shaders and
  Geometry Nodes.

The scale is a length ratio in the binding's plane.  For the conformal
methods it is ``|g'|`` at each vertex from the derivative coordinates
(``core.bind(..., derivative=True)``: one more matrix-vector product per
frame, its deformer cached beside the map's); the others fall back to the
triangles' area ratios.  The mathematics is ``core.distortion``'s; this
module reads the mesh and writes the attributes.
"""

from __future__ import annotations

import numpy as np

from ..core import distortion, methods
from . import runtime

COLOR_ATTRIBUTE = "complex_deform_distortion"
SCALE_ATTRIBUTE = "complex_deform_scale"

# Triangles and their rest areas per bind id (a bind never changes its topology).
CACHED_MESHES = 16
_triangles: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def refresh(obj, item, key, targets=None, derivatives=None, moved=None, deformer=None,
            derivative_deformer=None) -> None:
    """After a write: update the overlay of ``obj`` if it is on (``key=None``: the rest shape is shown).

    A deformer that knows its Jacobian's singular values (P2P Rigid, a harmonic map) gives the scale
    as their geometric mean (the area's) and folds where the smaller one is not positive.  For the
    other conformal maps ``derivative_deformer()`` binds g' (cached beside the map's deformer).
    """
    if not obj.complex_deform.show_distortion:
        return
    rest_xy = item.rest.xy
    singular = None
    if key is None:
        moved, scale = rest_xy, np.ones(rest_xy.size)
    elif hasattr(deformer, "singular_values"):
        singular = deformer.singular_values()
        scale = np.sqrt(np.abs(singular[:, 0] * singular[:, 1]))
    elif methods.by_blender_id(key[0]).has_derivative:
        derivative = runtime.deformer(item, ("DERIVATIVE", *key), derivative_deformer)
        scale = np.abs(derivative.deform(targets, derivatives))
    else:
        scale = None
    triangles, rest_areas = triangles_of(obj.data, item.bind_id, rest_xy)
    areas = distortion.signed_areas(moved, triangles)
    if scale is None:
        scale = distortion.area_scale(rest_areas, areas, triangles, rest_xy.size)
    folded = distortion.folds(scale, rest_areas, areas, triangles)
    if singular is not None:
        folded |= singular[:, 1] <= 0
    write(obj.data, scale, distortion.colors(scale, folded, obj.complex_deform.distortion_range))


def triangles_of(mesh, bind_id: str, rest_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mesh's triangles ``(t, 3)`` and their signed rest areas in the plane, cached per bind."""
    found = _triangles.get(bind_id)
    if found is None:
        mesh.calc_loop_triangles()
        flat = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
        mesh.loop_triangles.foreach_get("vertices", flat)
        triangles = flat.reshape(-1, 3)
        found = triangles, distortion.signed_areas(rest_xy, triangles)
        while len(_triangles) >= CACHED_MESHES:
            _triangles.pop(next(iter(_triangles)))
        _triangles[bind_id] = found
    return found


def write(mesh, scale: np.ndarray, rgba: np.ndarray) -> None:
    color = _attribute(mesh, COLOR_ATTRIBUTE, "FLOAT_COLOR")
    color.data.foreach_set("color", np.ascontiguousarray(rgba, np.float32).ravel())
    _attribute(mesh, SCALE_ATTRIBUTE, "FLOAT").data.foreach_set("value", scale.astype(np.float32))
    if mesh.color_attributes.active_color is None:
        mesh.color_attributes.active_color = mesh.color_attributes[COLOR_ATTRIBUTE]


def _attribute(mesh, name: str, data_type: str):
    found = mesh.attributes.get(name)
    if found is not None and (found.domain, found.data_type) != ("POINT", data_type):
        mesh.attributes.remove(found)
        found = None
    return found if found is not None else mesh.attributes.new(name, data_type, "POINT")


def remove(mesh) -> None:
    for name in (COLOR_ATTRIBUTE, SCALE_ATTRIBUTE):
        found = mesh.attributes.get(name)
        if found is not None:
            mesh.attributes.remove(found)
