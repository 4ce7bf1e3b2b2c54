"""Blender test set-up: build the extension zip once, install it into a fresh user folder.

``BLENDER_USER_RESOURCES`` must be set before the first ``import bpy``, so it
is set when this file is imported (pytest imports it before the test modules
of this folder); ``tests/core`` never sees bpy.
"""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))  # blender_scene helpers
sys.path.insert(0, str(ROOT))  # the source-tree core (the independent reference) and tools/

from tools import blender_env  # noqa: E402

USER_RESOURCES = blender_env.use_private_user_folder(force=True)  # removed at exit
_session = None


def pytest_sessionfinish(session):
    # Not pytest_sessionstart: a conftest below the rootdir (``pytest tests``) loads after the session started.
    global _session
    _session = session


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Leave with pytest's own exit status where the bpy module would crash at exit (4.2, 4.3).

    Runs after every other plugin has finished (the summary is printed), so a
    failed run still exits non-zero; see ``blender_env.exit_crashes``.
    """
    if blender_env.exit_crashes() and _session is not None:
        blender_env.leave(int(_session.exitstatus))


def run_blender_script(source: str, *args, env=None, timeout=300) -> subprocess.CompletedProcess:
    """Run ``source`` in a fresh Python process (with ``tools`` importable); capture its output.

    The script ends through ``blender_env.leave()``, so its exit status is its
    own on every Blender version (4.2/4.3 crash at exit otherwise); an
    exception still exits non-zero.
    """
    prelude = f"import sys\nsys.path.insert(0, {str(ROOT)!r})\nfrom tools import blender_env\n"
    code = prelude + textwrap.dedent(source) + "\nblender_env.leave()\n"
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True,
                          env=dict(os.environ, **(env or {})), timeout=timeout)


PLAY_WITHOUT_EXTENSION = """
    import json, sys
    import bpy
    bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
    out = {"extension": hasattr(bpy.types.Object, "complex_deform")}
    plane = bpy.data.objects[sys.argv[2]]
    for frame in json.loads(sys.argv[3]):
        bpy.context.scene.frame_set(frame)
        mesh = plane.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
        out[frame] = [v.co[:] for v in mesh.vertices]
    print("RESULT" + json.dumps(out))
"""


def play_without_extension(blend: Path, frames, tmp_path: Path, plane: str = "Plane"):
    """``plane``'s evaluated positions at ``frames`` in a fresh Blender whose user folder has no extension
    at all (what a farm or another artist without it sees); returns (extension present, {frame: array})."""
    import json

    import numpy as np

    result = run_blender_script(PLAY_WITHOUT_EXTENSION, blend, plane, json.dumps(list(frames)),
                                env={"BLENDER_USER_RESOURCES": str(tmp_path / "no_extension")})
    assert result.returncode == 0, result.stderr[-2000:]
    out = json.loads(next(l for l in result.stdout.splitlines() if l.startswith("RESULT"))[len("RESULT"):])
    present = out.pop("extension")
    return present, {int(frame): np.array(positions) for frame, positions in out.items()}


def build_zip(out: Path) -> Path:
    result = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "build_extension.py"), "--out", str(out)],
        check=True, capture_output=True, text=True,
    )
    return Path(result.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory):
    """The zip under test: ``COMPLEX_DEFORM_ZIP`` (one zip for every Blender in the matrix), else built now."""
    given = os.environ.get("COMPLEX_DEFORM_ZIP")
    return Path(given) if given else build_zip(tmp_path_factory.mktemp("dist"))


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
