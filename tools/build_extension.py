"""Build the Blender extension zip: ``python tools/build_extension.py --out dist``.

The package lives in ``complex_deform/`` and the manifest at the repository
root, so the package and manifest are staged together in a temporary folder
(the zip root must hold ``__init__.py``) and built there with the extension
CLI that ships inside the ``bpy`` wheel; the zip is then validated.
"""

from __future__ import annotations

import argparse
import re
import importlib.util
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "complex_deform"
MANIFEST = ROOT / "blender_manifest.toml"
IGNORED = shutil.ignore_patterns("__pycache__", "*.pyc", "tests", ".*")


def extension_cli() -> Path:
    """``blender_ext.py`` inside the installed ``bpy`` wheel (found without importing bpy)."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        sys.exit("build_extension: the bpy module is not installed in this Python (make build sets up .venv with it)")
    base = Path(next(iter(spec.submodule_search_locations)))
    found = sorted(base.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        sys.exit(f"build_extension: blender_ext.py not found under {base}")
    return found[-1]


def version() -> str:
    """``complex_deform.__version__``, read without importing the package."""
    found = re.search(r'^__version__ = "([^"]+)"', (PACKAGE / "__init__.py").read_text(), re.M)
    if found is None:
        sys.exit("build_extension: complex_deform/__init__.py has no __version__")
    return found.group(1)


def stamped_manifest() -> str:
    """The manifest with the package's version written after its ``id`` (the version's one place)."""
    text = MANIFEST.read_text()
    if re.search(r"^version\s*=", text, re.M):
        sys.exit("build_extension: blender_manifest.toml must not hold a version; set complex_deform.__version__")
    return re.sub(r'^(id = .*)$', lambda m: f'{m.group(1)}\nversion = "{version()}"', text, count=1, flags=re.M)


def run(cli: Path, *args: str) -> None:
    subprocess.run([sys.executable, str(cli), *args], check=True)


def build(out: Path) -> Path:
    cli = extension_cli()
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="complex_deform_build_") as tmp:
        stage = Path(tmp) / "complex_deform"
        shutil.copytree(PACKAGE, stage, ignore=IGNORED)
        (stage / MANIFEST.name).write_text(stamped_manifest())
        run(cli, "build", "--source-dir", str(stage), "--output-dir", str(out))
    zips = sorted(out.glob("complex_deform-*.zip"), key=lambda p: p.stat().st_mtime)
    if not zips:
        sys.exit(f"build_extension: no zip was written to {out}")
    run(cli, "validate", str(zips[-1]))
    return zips[-1]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "dist", help="output folder (created)")
    args = parser.parse_args(argv)
    print(build(args.out.resolve()))


if __name__ == "__main__":
    main()
