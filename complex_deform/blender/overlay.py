"""The distortion overlay: how much the map scales each part of the plane, and where it folds.

With ``show_distortion`` on, every deformation write also writes two POINT
attributes on the mesh:

- ``complex_deform_distortion`` (FLOAT_COLOR): a diverging ramp on
  ``log2 |g'|``: blue where the map shrinks, white where it keeps the size,
  red where it grows, saturating at a factor of 4; folds in green.  Show it
  with Viewport Shading > Color > Attribute.
- ``complex_deform_scale`` (FLOAT): the local scale itself, for shaders and
  Geometry Nodes.

The scale is a length ratio in the binding's plane.  For the conformal
methods (Cauchy-Green, Szegő, Point to Point) it is ``|g'|`` at each vertex
from the derivative coordinates (``core.bind(..., derivative=True)``: one
more matrix-vector product per frame, its deformer cached beside the map's).
The other methods (MLS, mean value, harmonic) are not holomorphic and have
no single scale: they fall back to the square root of the area ratio
(deformed / rest) of the triangles around each vertex, averaged.

A vertex is flagged as a fold where ``|g'|`` is below ``FOLD_SCALE`` or a
triangle around it flipped orientation in the plane (every method).
"""

from __future__ import annotations

import numpy as np

from ..core.binding import DERIVATIVE_METHODS
from . import runtime

COLOR_ATTRIBUTE = "complex_deform_distortion"
SCALE_ATTRIBUTE = "complex_deform_scale"
FOLD_SCALE = 0.05  # |g'| below this (a 20-fold shrink) counts as a fold
SATURATION = 2.0  # log2 of the scale at which the ramp is fully red (4x) or blue (1/4)
FOLD_COLOR = (0.0, 1.0, 0.0, 1.0)

# Triangles and their rest areas per bind id (a bind never changes its topology).
CACHED_MESHES = 16
_triangles: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def refresh(obj, item, key, targets=None, derivatives=None, moved=None) -> None:
    """After a write: update the overlay of ``obj`` if it is on (``key=None``: the rest shape is shown)."""
    if not obj.complex_deform.show_distortion:
        return
    data = item.rest
    rest_xy = data.xyz[:, 0] + 1j * data.xyz[:, 1]
    if key is None:
        moved, scale = rest_xy, np.ones(rest_xy.size)
    elif key[0].lower() in DERIVATIVE_METHODS:
        from .evaluate import build_deformer  # evaluate imports this module

        derivative = runtime.deformer(item, ("DERIVATIVE", *key), lambda: build_deformer(data, key, True))
        scale = np.abs(derivative.deform(targets, derivatives))
    else:
        scale = None
    triangles, rest_areas = triangles_of(obj.data, item.bind_id, rest_xy)
    areas = signed_areas(moved, triangles)
    flipped = np.sign(areas) != np.sign(rest_areas)
    if scale is None:
        ratio = np.abs(areas) / np.where(rest_areas == 0, 1, np.abs(rest_areas))
        scale = per_vertex(np.sqrt(ratio), triangles, rest_xy.size)
    folded = scale < FOLD_SCALE
    if flipped.any():  # rare: skip the scatter on ordinary frames
        folded |= per_vertex(flipped, triangles, rest_xy.size) > 0
    write(obj.data, scale, colors(scale, folded))


def triangles_of(mesh, bind_id: str, rest_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mesh's triangles ``(t, 3)`` and their signed rest areas in the plane, cached per bind."""
    found = _triangles.get(bind_id)
    if found is None:
        mesh.calc_loop_triangles()
        flat = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
        mesh.loop_triangles.foreach_get("vertices", flat)
        triangles = flat.reshape(-1, 3)
        found = triangles, signed_areas(rest_xy, triangles)
        while len(_triangles) >= CACHED_MESHES:
            _triangles.pop(next(iter(_triangles)))
        _triangles[bind_id] = found
    return found


def signed_areas(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Twice the signed area of each triangle of complex ``points`` (positive: counter-clockwise)."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    return ((b - a).conjugate() * (c - a)).imag


def per_vertex(values: np.ndarray, triangles: np.ndarray, count: int) -> np.ndarray:
    """Mean over the triangles around each vertex of a per-triangle value (0 for loose vertices)."""
    index = triangles.ravel()
    weights = np.repeat(np.asarray(values, np.float64), 3)
    total = np.bincount(index, weights, minlength=count)
    return total / np.maximum(np.bincount(index, minlength=count), 1)


def colors(scale: np.ndarray, folded: np.ndarray) -> np.ndarray:
    """RGBA ``(m, 4)``: white at scale 1, towards red (grow) or blue (shrink) on log2, green at folds."""
    t = np.clip(np.log2(np.maximum(scale, 1e-30)) / SATURATION, -1.0, 1.0)
    grow, shrink = np.maximum(t, 0.0), np.maximum(-t, 0.0)
    rgba = np.ones((scale.size, 4), np.float32)
    rgba[:, 0] = 1.0 - shrink
    rgba[:, 1] = 1.0 - grow - shrink
    rgba[:, 2] = 1.0 - grow
    rgba[folded] = FOLD_COLOR
    return rgba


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


def toggled(settings, context) -> None:
    """``show_distortion`` changed: draw the overlay now (rewriting the mesh once), or remove it."""
    obj = settings.id_data
    if obj.type != "MESH":
        return
    if not settings.show_distortion:
        remove(obj.data)
        return
    from . import evaluate  # evaluate imports this module

    evaluate.refresh(obj, context, force=True)
