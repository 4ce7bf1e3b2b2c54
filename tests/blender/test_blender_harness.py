"""The exit status of a Blender process is the script's own on every version in the matrix.

bpy 4.2/4.3 segfault at interpreter exit once a Panel was registered
(``blender_env.exit_crashes``); the harness leaves with ``os._exit`` there.
These check that a passing run exits 0 and that a failing one still fails,
with the extension installed (its panels are what crash 4.2).  A bare
``register_class`` of a Panel that is never unregistered also makes bpy 4.5
hang at exit; add-ons are unregistered at exit, so the extension does not.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import run_blender_script

INSTALL = """
blender_env.use_private_user_folder(force=True)
blender_env.install_extension({zip!r})  # registers the extension's panels
"""


def test_a_script_that_finishes_exits_zero(extension_zip):
    result = run_blender_script(INSTALL.format(zip=str(extension_zip)) + "\nprint('finished')\n")
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip().endswith("finished")


def test_a_script_that_raises_still_fails(extension_zip):
    result = run_blender_script(INSTALL.format(zip=str(extension_zip)) + "\nraise RuntimeError('boom')\n")
    assert result.returncode != 0 and "boom" in result.stderr


@pytest.mark.parametrize("body, expected", [("assert True", 0), ("assert False", 1)])
def test_pytest_exits_with_its_own_status(tmp_path, extension_zip, body, expected):
    test_file = tmp_path / "test_inner.py"
    test_file.write_text(f"def test_inner(ext):\n    {body}\n")  # ext: the conftest installs the extension
    here = Path(__file__).resolve().parent
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(here), os.environ.get("PYTHONPATH", "")]),
               COMPLEX_DEFORM_ZIP=str(extension_zip))
    result = subprocess.run(  # this folder's conftest as a plugin: the harness under test
        [sys.executable, "-m", "pytest", "-q", "-p", "conftest", "-p", "no:cacheprovider",
         "--rootdir", str(tmp_path), str(test_file)],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300,
    )
    assert result.returncode == expected, result.stdout[-2000:] + result.stderr[-2000:]
    assert ("1 passed" if expected == 0 else "1 failed") in result.stdout
