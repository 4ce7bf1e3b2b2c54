"""The Blender side of complex_deform: settings, operators, panel and handlers.

Thin by design: it reads the scene into the cage's plane, calls
``complex_deform.core`` and writes vertices back (see ``evaluate``).
"""

from . import bake, export, handlers, operators, output_panel, panels, pins, preferences, properties, workflow

# Registration order: properties before the UI that shows them.
_modules = (preferences, properties, operators, panels, handlers, bake, export, output_panel, workflow, pins)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
