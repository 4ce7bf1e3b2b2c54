"""An image as a deformable plane: its alpha, a triangulated mesh with UVs, a material.

The outline mathematics is ``core.outline``, what to cover and the triangle
clean-up ``core.mesh_quality``; here the image is read, the constrained
Delaunay triangulation is Blender's own (``mathutils.geometry.delaunay_2d_cdt``),
and the mesh and material are made.
The plane lies in its object's local XY plane, centred on the origin, with
the image's aspect ratio; a vertex at ``(x, y)`` shows the image at
``u = x / width + 1/2``, ``v = y / height + 1/2``.
"""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector
from mathutils.geometry import delaunay_2d_cdt

from ..core import mesh_quality, outline
from ..core.geometry import signed_area


class ImageProblem(Exception):
    """The image cannot become a plane; the message says why."""


def load(filepath: str, image_name: str):
    """The image named ``image_name``, else the file at ``filepath``; returns (image, newly loaded)."""
    if image_name:
        image = bpy.data.images.get(image_name)
        if image is None:
            raise ImageProblem(f"no image named '{image_name}' is loaded")
        return image, False
    if not filepath:
        raise ImageProblem("no image given: pick an image file")
    path = Path(bpy.path.abspath(filepath))
    if not path.is_file():
        raise ImageProblem(f"the file '{path}' does not exist")
    before = set(bpy.data.images)
    try:
        image = bpy.data.images.load(str(path), check_existing=True)
    except RuntimeError as problem:
        raise ImageProblem(f"'{path.name}' could not be read as an image ({problem})") from None
    return image, image not in before


def alpha_of(image) -> np.ndarray:
    """The alpha channel as a ``(height, width)`` float32 array, rows bottom to top."""
    width, height = image.size
    if width == 0 or height == 0:
        raise ImageProblem(f"the image '{image.name}' has no pixels (is the file missing or unreadable?)")
    pixels = np.empty(width * height * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    return pixels[3::4].reshape(height, width)


OUTLINES = ("VISIBLE", "THRESHOLD", "RECTANGLE")


def plane_loops(alpha: np.ndarray, size: float, mode: str, threshold: float = 0.5):
    """The plane's outline loops in object units, and whether they follow the alpha.

    ``mode``: VISIBLE covers every pixel above alpha 1/255 (gaps of a few
    pixels closed, grown a little: the texture's alpha does the cut-out);
    THRESHOLD follows the pixels above ``threshold`` tightly; RECTANGLE, or
    an image with nothing transparent, gives the full image.  The longer
    image side measures ``size``.
    """
    if mode not in OUTLINES:
        raise ValueError(f"outline: expected one of {', '.join(OUTLINES)}, got {mode!r}")
    height, width = alpha.shape
    scale = size / max(width, height)
    centre = complex(width, height) / 2
    if mode == "VISIBLE":
        field, level = mesh_quality.visible_mask(alpha).astype(np.float32), 0.5
        if not field.any():
            raise ImageProblem("the image is fully transparent (no pixel has alpha above 1/255)")
    else:
        field, level = alpha, threshold
        if mode == "THRESHOLD" and not (alpha > threshold).any():
            raise ImageProblem(f"no pixel is more opaque than the threshold {threshold:g}: "
                               "lower Alpha Threshold or pick another Outline")
    if mode != "RECTANGLE" and not (field > level).all():
        loops = outline.trace_alpha(field, level)
        return [(loop - centre) * scale for loop in loops], True
    corners = np.array([0, width, width + 1j * height, 1j * height]) - centre
    return [corners * scale], False


def triangulate(loops, vertex_count: int, keep_islands: bool = True):
    """Vertices ``(m, 2)`` and CCW triangles ``(t, 3)`` filling the region at about ``vertex_count`` vertices.

    Holes smaller than a triangle are filled (they would only make slivers);
    islands that small are kept when ``keep_islands`` (a dot of the drawing),
    else dropped.  No triangle is flat (``mesh_quality.drop_slivers``).
    """
    spacing = outline.spacing_for(loops, vertex_count)
    tiny = 0.5 * spacing * spacing
    # Outlines run counter-clockwise (positive area), holes clockwise.
    loops = [loop for loop in loops if abs(signed_area(loop)) >= tiny or (keep_islands and signed_area(loop) > 0)]
    if not loops:
        raise ImageProblem("the opaque part is smaller than one triangle at this density: "
                           "raise Vertex Count")
    boundary = [outline.resample(loop[outline.simplify(loop, tolerance=0.05 * spacing * spacing)], spacing)
                for loop in loops]
    inner = outline.lattice_points(boundary, spacing)
    points = np.concatenate(boundary + [inner])
    edges, start = [], 0
    for loop in boundary:
        index = np.arange(start, start + loop.size)
        edges.extend(zip(index.tolist(), np.roll(index, -1).tolist()))
        start += loop.size
    coords = [Vector((z.real, z.imag)) for z in points.tolist()]
    verts, _edges, faces, *_ = delaunay_2d_cdt(coords, edges, [], 0, spacing * 1e-5, False)
    xy = np.array([v.to_tuple() for v in verts], dtype=np.float64).reshape(-1, 2)
    triangles = np.array([f for f in faces if len(f) == 3], dtype=np.int64).reshape(-1, 3)
    # The triangulation fills the convex hull: keep the triangles inside the outline.
    centroids = xy[triangles].mean(axis=1)
    triangles = triangles[outline.inside_region(boundary, centroids[:, 0] + 1j * centroids[:, 1])]
    # Three collinear outline points make a flat triangle whose centroid lies
    # on the outline itself; the filter cannot tell its side.
    return mesh_quality.drop_slivers(xy, mesh_quality.flip_caps(xy, triangles))


def make_mesh(name: str, xy: np.ndarray, triangles: np.ndarray, width: float, height: float):
    """A mesh in the XY plane with a UV map that pins each vertex to the image point under it."""
    mesh = bpy.data.meshes.new(name)
    co = np.column_stack([xy, np.zeros(len(xy))])
    mesh.from_pydata(co.tolist(), [], triangles.tolist())
    uv = xy / [width, height] + 0.5
    layer = mesh.uv_layers.new(name="UVMap")
    corners = np.empty(len(mesh.loops), dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", corners)
    layer.data.foreach_set("uv", uv[corners].astype(np.float32).ravel())
    mesh.update()
    return mesh


def make_material(image, shader: str):
    """Image Texture into Principled BSDF (or Emission over Transparent), alpha wired for both engines."""
    material = bpy.data.materials.new(image.name)
    if not material.node_tree:  # Blender before 5.0 starts without nodes
        material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    texture = nodes.new("ShaderNodeTexImage")
    texture.image = image
    texture.extension = "EXTEND"
    texture.location = (-600, 0)
    out.location = (300, 0)
    if shader == "EMISSION":
        emission = nodes.new("ShaderNodeEmission")
        transparent = nodes.new("ShaderNodeBsdfTransparent")
        mix = nodes.new("ShaderNodeMixShader")
        emission.location, transparent.location, mix.location = (-250, -100), (-250, 100), (50, 0)
        links.new(texture.outputs["Color"], emission.inputs["Color"])
        links.new(texture.outputs["Alpha"], mix.inputs["Fac"])
        links.new(transparent.outputs["BSDF"], mix.inputs[1])
        links.new(emission.outputs["Emission"], mix.inputs[2])
        links.new(mix.outputs["Shader"], out.inputs["Surface"])
    else:
        bsdf = nodes.new("ShaderNodeBsdfPrincipled")
        bsdf.location = (-250, 0)
        links.new(texture.outputs["Color"], bsdf.inputs["Base Color"])
        links.new(texture.outputs["Alpha"], bsdf.inputs["Alpha"])
        links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    material.surface_render_method = "BLENDED"  # EEVEE: semi-transparent pixels blend, not dithered
    return material


def keep_with_file(image, pack: bool) -> str:
    """Pack ``image`` into the .blend, or keep it external with a path relative to the .blend.

    Returns a warning, or ''.  A relative path needs a saved .blend; until
    then the path stays absolute (Blender makes it relative on save).
    """
    if image.packed_file is not None or image.source not in {"FILE", "GENERATED"}:
        return ""
    if pack:
        try:
            image.pack()
        except RuntimeError as problem:
            return f"the image could not be packed into the .blend ({problem}); it stays a separate file"
        return ""
    if image.source == "FILE" and bpy.data.is_saved and image.filepath and not image.filepath.startswith("//"):
        try:
            image.filepath = bpy.path.relpath(image.filepath)
        except ValueError:  # another drive (Windows): no relative path exists
            return "the image is on another drive than the .blend: its path stays absolute"
    return ""
