"""One guard per precondition, shared by the operators' ``poll`` and ``execute``.

Each ``*_problem`` function returns the sentence that says what is wrong and
what to do, or None.  ``poll`` hands it to ``poll_message_set`` (Blender
greys the button and shows why, and a script calling the operator gets it in
the RuntimeError); ``execute`` reports the same sentence where it checks again.
"""

from __future__ import annotations

from . import rest


def linked_problem(obj) -> str | None:
    """Why ``obj``'s vertices cannot be written: it or its mesh comes from another .blend file."""
    for block in (obj, obj.data):
        library = getattr(block, "library", None)
        if library is not None:
            return (f"'{block.name}' is linked from library '{library.filepath}': its vertices cannot be "
                    "changed here; make it local (Object > Relations > Make Local), then Bind")
    return None


def mesh_problem(obj, doing: str, editable: bool = True) -> str | None:
    """The active object must be a mesh (``editable``: of this file, not linked from a library)."""
    if obj is None or obj.type != "MESH":
        kind = "nothing" if obj is None else f"'{obj.name}' ({obj.type.lower()})"
        return f"Cannot {doing}: the active object is {kind}; select the plane (a mesh) and make it active"
    linked = linked_problem(obj) if editable else None
    return f"Cannot {doing}: {linked}" if linked else None


def object_mode_problem(obj, doing: str, editable: bool = True) -> str | None:
    """The active mesh must be in Object Mode."""
    problem = mesh_problem(obj, doing, editable)
    if problem is None and obj.mode == "EDIT":
        problem = f"Cannot {doing}: '{obj.name}' is in Edit Mode; switch to Object Mode first"
    return problem


def bound_problem(obj, doing: str, editable: bool = True) -> str | None:
    """The active object must be a bound mesh (in Object Mode)."""
    if obj is None or obj.type != "MESH" or not rest.is_bound(obj.complex_deform):
        name = "nothing" if obj is None else f"'{obj.name}'"
        return f"Cannot {doing}: the active object ({name}) is not a bound mesh; select a bound plane"
    return object_mode_problem(obj, doing, editable)


def object_mode_context_problem(context, doing: str) -> str | None:
    """The 3D viewport must be in Object Mode (adding objects)."""
    if context.mode != "OBJECT":
        return f"Cannot {doing} in {context.mode.replace('_', ' ').title()} mode: switch to Object Mode first"
    return None


def passes(operator_class, problem: str | None) -> bool:
    """For ``poll``: True when there is no problem, else False with the reason shown on the button."""
    if problem is None:
        return True
    operator_class.poll_message_set(problem)
    return False
