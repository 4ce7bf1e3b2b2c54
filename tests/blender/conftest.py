"""Blender test set-up: build the extension zip once, install it into a fresh user folder.

``BLENDER_USER_RESOURCES`` must be set before the first ``import bpy``, so it
is set when this file is imported (pytest imports it before the test modules
of this folder); ``tests/core`` never sees bpy.
"""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))  # blender_scene helpers
sys.path.insert(0, str(ROOT))  # the source-tree core (the independent reference) and tools/

from tools import blender_env  # noqa: E402

USER_RESOURCES = blender_env.use_private_user_folder(force=True)  # removed at exit


def build_zip(out: Path) -> Path:
    result = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "build_extension.py"), "--out", str(out)],
        check=True, capture_output=True, text=True,
    )
    return Path(result.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory):
    return build_zip(tmp_path_factory.mktemp("dist"))


@pytest.fixture(scope="session")
def ext(extension_zip):
    """The installed, enabled extension module ``bl_ext.user_default.complex_deform``."""
    module = blender_env.install_extension(extension_zip)
    assert Path(module.__file__).is_relative_to(USER_RESOURCES)
    return module


@pytest.fixture
def scene(ext):
    """An empty scene with the extension enabled."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)
    return bpy.context.scene
