"""Headless Blender with the *installed* extension, for scripts outside pytest.

    from tools import blender_env
    blender_env.use_private_user_folder()   # before the first ``import bpy``
    module = blender_env.install_extension()

Blender reads ``BLENDER_USER_RESOURCES`` once, when ``bpy`` is first
imported, so a private folder must be chosen before that; the extension is
then built from the source tree and installed from its zip, exactly as an
artist's *Install from Disk* would (the source tree is never imported as the
add-on).  ``tests/blender/conftest.py`` does the same for the tests.

Scripts that import ``bpy`` end with ``blender_env.leave()`` (see there: the
4.2/4.3 module crashes at exit).
"""

from __future__ import annotations

import atexit
import importlib
import os
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXTENSION_MODULE = "bl_ext.user_default.complex_deform"


def _temporary_folder(prefix: str) -> str:
    """A temporary folder removed when this process exits."""
    folder = tempfile.mkdtemp(prefix=prefix)
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


def use_private_user_folder(force: bool = False) -> Path:
    """Point Blender at a fresh user folder unless one is set (``force``: always) or bpy is loaded."""
    if force or "BLENDER_USER_RESOURCES" not in os.environ:
        if "bpy" in sys.modules:
            raise RuntimeError("bpy was imported before a private Blender user folder was chosen")
        os.environ["BLENDER_USER_RESOURCES"] = _temporary_folder("complex_deform_user_")
    return Path(os.environ["BLENDER_USER_RESOURCES"])


def install_extension(zip_path: Path | None = None):
    """Build (unless ``zip_path`` is given), install and enable the extension; return its module.

    Installing again in the same process is a no-op: the enabled module is returned.
    """
    if EXTENSION_MODULE in sys.modules:
        return sys.modules[EXTENSION_MODULE]
    use_private_user_folder()
    import bpy

    if zip_path is None:
        sys.path.insert(0, str(ROOT / "tools"))
        import build_extension

        zip_path = build_extension.build(Path(_temporary_folder("complex_deform_dist_")))
    result = bpy.ops.extensions.package_install_files(
        filepath=str(zip_path), repo="user_default", enable_on_install=True
    )
    if result != {"FINISHED"}:
        raise RuntimeError(f"installing {zip_path} failed: {result}")
    return importlib.import_module(EXTENSION_MODULE)


def exit_crashes() -> bool:
    """Whether this ``bpy`` crashes while the interpreter shuts down.

    The 4.2 and 4.3 modules free Python-registered UI classes after Python has
    shut down (``bpy_class_free`` <- ``~SpaceType`` <- exit handlers): SIGSEGV
    at exit once any Panel was registered, after all output was complete, and
    4.3 can hang there instead.  Fixed upstream in 4.4.
    """
    bpy = sys.modules.get("bpy")
    return bpy is not None and bpy.app.version < (4, 4)


def leave(code: int = 0) -> None:
    """End the process with exit status ``code``.

    Where the module crashes at exit, run the ``atexit`` handlers (temporary
    folders), flush, and skip the interpreter's shutdown with ``os._exit``, so
    the status is the script's own, not the crash's.  Elsewhere a normal exit.
    """
    if exit_crashes():
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)
