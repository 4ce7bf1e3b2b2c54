"""The core is pure NumPy: importing it (and every module in it) never loads Blender's bpy."""

import pkgutil
import subprocess
import sys
import types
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
def test_core_modules_are_modules():
    """``import complex_deform.core.X as m`` gives the module X for every module (no function shadows one)."""
    for info in pkgutil.iter_modules(complex_deform.core.__path__):
        namespace = {}
        exec(f"import complex_deform.core.{info.name} as m", namespace)
        assert isinstance(namespace["m"], types.ModuleType), info.name


def test_the_public_functions_are_reached_on_the_package():
    for name in ("cauchy_green", "mean_value", "harmonic", "mls", "bind"):
        assert callable(getattr(complex_deform.core, name)), name
    from complex_deform.core.moving_least_squares import RigidMLS  # the class the API doc names
    assert isinstance(RigidMLS, type)
