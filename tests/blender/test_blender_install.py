"""The zip builds from one command, validates, installs and enables on every Blender in the matrix;
handlers register once."""

import subprocess
import sys
import tomllib
import zipfile

import bpy  # first: it puts Blender's script modules (addon_utils) on sys.path

import addon_utils  # noqa: E402

from conftest import ROOT


def cli():
    sys.path.insert(0, str(ROOT / "tools"))
    import build_extension

    return build_extension.extension_cli()


def test_zip_is_clean_and_validates(extension_zip):
    names = zipfile.ZipFile(extension_zip).namelist()
    assert "__init__.py" in names and "blender_manifest.toml" in names
    assert "core/binding.py" in names and "blender/handlers.py" in names
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc") or n.startswith("tests/")]
    assert not {"demo.py", "raster.py", "samples.py"} & set(names)  # developer tooling stays out
    result = subprocess.run([sys.executable, str(cli()), "validate", str(extension_zip)],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_installed_from_zip_not_source(ext):
    assert ext.__name__ == "bl_ext.user_default.complex_deform"
    assert "complex_deform" in {m.__name__.rsplit(".", 1)[-1] for m in addon_utils.modules()}
    assert hasattr(bpy.types.Object, "complex_deform")
    assert hasattr(bpy.ops.complex_deform, "bind")


def _our_handlers():
    counts = {}
    for name in ("depsgraph_update_post", "frame_change_post", "load_post", "undo_post"):
        counts[name] = sum(1 for h in getattr(bpy.app.handlers, name)
                           if getattr(h, "__module__", "").startswith("bl_ext.user_default.complex_deform"))
    return counts


def test_handlers_registered_once_across_enable_disable(ext, scene):
    module = "bl_ext.user_default.complex_deform"
    assert _our_handlers() == dict.fromkeys(_our_handlers(), 1)
    for _ in range(3):
        addon_utils.disable(module)
        assert set(_our_handlers().values()) == {0}
        assert not hasattr(bpy.types.Object, "complex_deform")
        addon_utils.enable(module)
    addon_utils.enable(module)  # enabling twice does not add handlers either
    assert _our_handlers() == dict.fromkeys(_our_handlers(), 1)
    bpy.ops.wm.read_homefile(use_empty=True)  # persistent across loads
    assert _our_handlers() == dict.fromkeys(_our_handlers(), 1)


def _version(text: str) -> tuple[int, ...]:
    return tuple(int(part) for part in text.split("."))


def test_manifest_minimum_is_the_oldest_blender_in_the_matrix(extension_zip):
    """Every version the matrix runs has requirements/blender-X.Y.txt pinning its bpy exactly."""
    with zipfile.ZipFile(extension_zip) as archive:
        minimum = _version(tomllib.loads(archive.read("blender_manifest.toml").decode())["blender_version_min"])
    pinned = {}
    for path in (ROOT / "requirements").glob("blender-*.txt"):
        (line,) = [l for l in path.read_text().splitlines() if l.startswith("bpy==")]
        pinned[_version(path.stem.removeprefix("blender-"))] = _version(line.removeprefix("bpy=="))
    oldest = min(pinned)
    assert minimum == oldest + (0,), (minimum, sorted(pinned))
    assert bpy.app.version[:2] in pinned, f"Blender {bpy.app.version} is not in the matrix"
    assert bpy.app.version == pinned[bpy.app.version[:2]]  # the pinned release is the one running
    assert bpy.app.version >= minimum


def test_the_zip_carries_the_packages_version_its_one_place(extension_zip):
    import re

    source = re.search(r'^__version__ = "([^"]+)"', (ROOT / "complex_deform" / "__init__.py").read_text(), re.M)
    with zipfile.ZipFile(extension_zip) as archive:
        manifest = tomllib.loads(archive.read("blender_manifest.toml").decode())
    assert manifest["version"] == source.group(1)
    assert extension_zip.name == f"complex_deform-{source.group(1)}.zip"
    assert not re.search(r"^version\s*=", (ROOT / "blender_manifest.toml").read_text(), re.M)
