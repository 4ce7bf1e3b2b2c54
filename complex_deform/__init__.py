"""complex_deform: conformal 2D deformation with complex barycentric coordinates.

The Blender side is imported only by ``register`` so that
``complex_deform.core`` stays importable (and testable) without ``bpy``.
"""


def register():
    from . import blender

    blender.register()


def unregister():
    from . import blender

    blender.unregister()
