"""What the artist reads: scene problems (``Fault``) and the core's messages in the UI's terms."""

from __future__ import annotations

import traceback

from ..core.errors import InputError


class Fault(Exception):
    """A scene problem an artist can fix; its message says what and how."""


# A fold-free method's frame whose mesh would fold between its vertices (the map is checked at them).
FOLD_BETWEEN_VERTICES = ("this pose would fold the picture between mesh vertices; kept the last "
                         "fold-free shape (move the controls back, raise Smoothness, or bind a denser mesh)")

# What an artist can fix (shown as the status or reported); anything else is a bug.
ARTIST_ERRORS = (Fault, InputError)
_printed: set[str] = set()


def internal_error(problem: BaseException) -> str:
    """A bug, not the artist's mistake: its traceback goes to the console once, the status asks for a report."""
    text = f"{type(problem).__name__}: {problem}"
    if text not in _printed:
        _printed.add(text)
        print("complex_deform: internal error, please report it with this traceback:")
        traceback.print_exception(type(problem), problem, problem.__traceback__)
    return f"internal error ({text}); please report it (the console shows the details). Rebind may help"


def run_reported(operator, doing: str, work, expected=()):
    """An operator's ``work()``: an artist's problem (or one of the ``expected`` exceptions) is reported as
    "Cannot {doing}: ..." and cancels, and so is a bug, as an internal error; never a traceback."""
    try:
        return work()
    except (*ARTIST_ERRORS, *expected) as problem:
        operator.report({"ERROR"}, f"Cannot {doing}: {artist_message(problem)}")
    except Exception as problem:  # noqa: BLE001 - a bug: reported, not a traceback in the artist's face
        operator.report({"ERROR"}, f"Cannot {doing}: {internal_error(problem)}")
    return {"CANCELLED"}


# The core names its inputs as a script would; an artist sees scene objects.
_CORE_NAMES = (("points:", "mesh vertices:"), ("control_points:", "control empties:"),
               ("targets:", "cage or controls:"), ("cage:", "cage curve:"))


# The core's advice names its arguments; the artist sees the UI's settings.
_CORE_SETTINGS = (
    ("raise memory_limit", "raise Memory Limit in the add-on preferences (Edit > Preferences > Add-ons > "
                           "Complex Deform)"),
    ("use exact=True", "turn on Exact Pins"),
    ("use fewer mesh vertices", "lower the Vertex Count (fewer mesh vertices)"),
    ("raise resolution or simplify the cage", "simplify the cage (fewer, longer edges)"),
)


def artist_message(problem: Exception) -> str:
    text = str(problem).strip() or type(problem).__name__
    for core_name, scene_name in _CORE_NAMES:
        if text.lower().startswith(core_name):
            text = scene_name + text[len(core_name):]
            break
    for core_words, ui_words in _CORE_SETTINGS:
        text = text.replace(core_words, ui_words)
    return text[0].upper() + text[1:]
