"""Scene builders and independent references for the Blender tests.

References are computed here with mathutils from the scene's evaluated data
and ``complex_deform.core`` from the source tree -- never from the
extension's own stored state or output.
"""

import bpy
import numpy as np
from mathutils import Matrix, Vector

from complex_deform import core


def grid(name="Plane", size=2.0, subdivisions=20, location=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1)):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=subdivisions, y_subdivisions=subdivisions, size=size,
                                    location=location, rotation=rotation)
    obj = bpy.context.object
    obj.name = name
    obj.scale = scale  # the operator's own scale argument is ignored
    return obj


def bezier_circle(name="Cage", radius=2.0, location=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1)):
    bpy.ops.curve.primitive_bezier_circle_add(radius=radius, location=location, rotation=rotation)
    obj = bpy.context.object
    obj.name = name
    obj.scale = scale
    return obj


def poly_cage(points, name="Cage", cyclic=True, location=(0, 0, 0), rotation=(0, 0, 0)):
    curve = bpy.data.curves.new(name, "CURVE")
    curve.dimensions = "2D"
    spline = curve.splines.new("POLY")
    spline.points.add(len(points) - 1)
    for point, (x, y) in zip(spline.points, points):
        point.co = (x, y, 0.0, 1.0)
    spline.use_cyclic_u = cyclic
    obj = bpy.data.objects.new(name, curve)
    obj.location, obj.rotation_euler = location, rotation
    bpy.context.scene.collection.objects.link(obj)
    return obj


def empties(locations, collection_name="Controls", parent=None):
    collection = bpy.data.collections.new(collection_name)
    bpy.context.scene.collection.children.link(collection)
    made = []
    for index, location in enumerate(locations):
        empty = bpy.data.objects.new(f"E{index:02d}", None)
        empty.location = location
        empty.parent = parent
        collection.objects.link(empty)
        made.append(empty)
    return collection, made


def move_to(obj, collection):
    """Link ``obj`` to ``collection`` only (out of every collection and scene it was in)."""
    collection.objects.link(obj)
    for user in [c for c in obj.users_collection if c != collection]:
        user.objects.unlink(obj)


def hidden_collection(obj, **flags):
    """Move ``obj`` into a new collection of the scene with ``flags`` set (``hide_viewport=True``...)."""
    holder = bpy.data.collections.new("Holder")
    bpy.context.scene.collection.children.link(holder)
    move_to(obj, holder)
    for name, value in flags.items():
        setattr(holder, name, value)


def ortho_camera(scene, ortho_scale: float, height: float = 5.0):
    """A top-down orthographic camera over the origin, made the scene's camera."""
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.data.type, camera.data.ortho_scale = "ORTHO", ortho_scale
    camera.location = (0, 0, height)
    scene.collection.objects.link(camera)
    scene.camera = camera
    return camera


def activate(obj):
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)


def bind(obj, **settings):
    activate(obj)
    for key, value in settings.items():
        setattr(obj.complex_deform, key, value)
    return bpy.ops.complex_deform.bind()


def positions(obj) -> np.ndarray:
    """Evaluated vertex positions (object-local) -- what the viewport and renders show."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    co = np.array([v.co[:] for v in mesh.vertices])
    evaluated.to_mesh_clear()
    return co


def data_positions(obj) -> np.ndarray:
    return np.array([v.co[:] for v in obj.data.vertices])


def rest_frame(matrix_world: Matrix) -> Matrix:
    location, rotation, _ = matrix_world.decompose()
    return Matrix.LocRotScale(location, rotation, None)


def cage_points_world(cage):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = cage.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    world = [evaluated.matrix_world @ v.co for v in mesh.vertices]
    evaluated.to_mesh_clear()
    return world


def in_plane(frame: Matrix, world_points) -> np.ndarray:
    inverse = frame.inverted()
    local = [inverse @ Vector(p) for p in world_points]
    return np.array([p.x + 1j * p.y for p in local])


class Reference:
    """Rest state captured by the test itself at bind time, and the core's answer later."""

    def __init__(self, obj, frame_source, method="cauchy_green", cage=None, controls=(), **params):
        self.obj = obj
        self.frame = rest_frame(frame_source.matrix_world.copy())
        inverse = self.frame.inverted()
        self.rest_local = [v.co.copy() for v in obj.data.vertices]
        points = [inverse @ (obj.matrix_world @ co) for co in self.rest_local]
        self.rest_xy = np.array([p.x + 1j * p.y for p in points])
        self.rest_normal = np.array([p.z for p in points])
        self.method, self.params, self.cage = method, params, cage
        self.cage_xy = in_plane(self.frame, cage_points_world(cage)) if cage is not None else None
        self.controls_xy = in_plane(self.frame, [e.matrix_world.translation for e in controls]) if controls else None

    def deformer(self):
        return core.bind(self.method, self.cage_xy, self.rest_xy, self.controls_xy, **self.params)

    def current_frame(self) -> Matrix:
        """The frame the plane is carried in now: the cage object's, as it moves; else the bind frame."""
        return rest_frame(self.cage.matrix_world) if self.cage is not None else self.frame

    def expected(self, targets_world, derivatives=None, deformer=None) -> np.ndarray:
        """Object-local positions the core gives for world-space targets (a fresh deformer, or
        ``deformer``: one that keeps state between frames is driven through the test's own sequence)."""
        frame = self.current_frame()
        moved = (deformer or self.deformer()).deform(in_plane(frame, targets_world), derivatives)
        to_local = self.obj.matrix_world.inverted() @ frame
        return np.array([(to_local @ Vector((z.real, z.imag, n)))[:] for z, n in zip(moved, self.rest_normal)])


def eevee_engine() -> str:
    """EEVEE's render engine id: "BLENDER_EEVEE_NEXT" in Blender 4.2 to 4.5, "BLENDER_EEVEE" from 5.0."""
    engines = {item.identifier for item in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
    return "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in engines else "BLENDER_EEVEE"
