"""The exit status of a Blender process is the script's own on every version in the matrix.

bpy 4.2/4.3 segfault at interpreter exit once a Panel was registered
(``blender_env.exit_crashes``); the harness leaves with ``os._exit`` there.
These check that a passing run exits 0 and that a failing one still fails.
"""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from conftest import run_blender_script

REGISTER_A_PANEL = textwrap.dedent("""
    import bpy

    class DEMO_PT_panel(bpy.types.Panel):
        bl_label, bl_space_type, bl_region_type = "Demo", "VIEW_3D", "UI"

        def draw(self, context):
            pass

    bpy.utils.register_class(DEMO_PT_panel)  # what makes 4.2/4.3 crash at exit
""")


def test_a_script_that_finishes_exits_zero():
    result = run_blender_script(REGISTER_A_PANEL + "\nprint('finished')\n")
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip().endswith("finished")


def test_a_script_that_raises_still_fails():
    result = run_blender_script(REGISTER_A_PANEL + "\nraise RuntimeError('boom')\n")
    assert result.returncode != 0 and "boom" in result.stderr


@pytest.mark.parametrize("body, expected", [("assert True", 0), ("assert False", 1)])
def test_pytest_exits_with_its_own_status(tmp_path, body, expected):
    test_file = tmp_path / "test_inner.py"
    test_file.write_text(REGISTER_A_PANEL + f"\n\ndef test_inner():\n    {body}\n")
    here = Path(__file__).resolve().parent
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(here), os.environ.get("PYTHONPATH", "")]))
    result = subprocess.run(  # this folder's conftest as a plugin: the harness under test
        [sys.executable, "-m", "pytest", "-q", "-p", "conftest", "-p", "no:cacheprovider",
         "--rootdir", str(tmp_path), str(test_file)],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300,
    )
    assert result.returncode == expected, result.stdout[-2000:] + result.stderr[-2000:]
    assert ("1 passed" if expected == 0 else "1 failed") in result.stdout
