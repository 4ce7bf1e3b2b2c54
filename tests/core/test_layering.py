"""The core is pure NumPy: importing it (and every module in it) never loads Blender's bpy."""

import pkgutil
import subprocess
import sys
from pathlib import Path

import complex_deform.core

ROOT = Path(__file__).resolve().parents[2]


def test_importing_every_core_module_leaves_bpy_out():
    modules = [f"complex_deform.core.{m.name}" for m in pkgutil.iter_modules(complex_deform.core.__path__)]
    assert len(modules) > 10
    code = ("import importlib, sys\n"
            f"for name in {modules!r}:\n"
            "    importlib.import_module(name)\n"
            "print('bpy' in sys.modules, 'mathutils' in sys.modules)\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["False", "False"]
