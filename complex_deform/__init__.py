"""complex_deform: conformal 2D deformation with complex barycentric coordinates.

The Blender side is imported only by ``register`` so that
``complex_deform.core`` stays importable (and testable) without ``bpy``.
"""

# The one place the version lives: pyproject.toml reads it, tools/build_extension.py writes it into the
# extension's manifest, the Makefile names the zip after it.
__version__ = "0.1.0"


def register():
    from . import blender

    blender.register()


def unregister():
    from . import blender

    blender.unregister()
