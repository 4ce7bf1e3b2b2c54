"""A stock Blender has NumPy but no SciPy: every method the panel lists binds and
deforms there, and the one that needs SciPy (Harmonic) is not listed."""

import json
import textwrap

from complex_deform.core import methods
from conftest import run_blender_script

SCRIPT = textwrap.dedent("""
    import json, sys
    sys.modules["scipy"] = None  # as in a stock Blender: "import scipy" fails
    blender_env.use_private_user_folder(force=True)
    ext = blender_env.install_extension({zip!r})
    import bpy
    from mathutils import Vector

    listed = [item[0] for item in ext.blender.properties.method_items()]  # what the Method list shows
    moved = {{}}
    for method in listed:
        bpy.ops.wm.read_homefile(use_empty=True)
        bpy.ops.mesh.primitive_grid_add(x_subdivisions=12, y_subdivisions=12, size=2.0)
        plane = bpy.context.object
        bpy.ops.curve.primitive_bezier_circle_add(radius=2.0)
        cage = bpy.context.object
        collection = bpy.data.collections.new("Controls")
        bpy.context.scene.collection.children.link(collection)
        empties = []
        for k, (x, y) in enumerate([(-0.6, 0.0), (0.6, 0.0), (0.0, 0.6), (0.0, -0.6)]):
            empty = bpy.data.objects.new(f"C{{k}}", None)
            empty.location = (x, y, 0.0)
            collection.objects.link(empty)
            empties.append(empty)
        bpy.context.view_layer.objects.active = plane
        settings = plane.complex_deform
        settings.cage, settings.controls, settings.method = cage, collection, method
        result = bpy.ops.complex_deform.bind()
        before = [v.co.copy() for v in plane.data.vertices]
        empties[1].location.x += 0.3
        point = cage.data.splines[0].bezier_points[0]
        point.co.x += 0.3
        point.handle_left.x += 0.3
        point.handle_right.x += 0.3
        cage.data.update_tag()
        bpy.context.view_layer.update()
        shift = max((v.co - b).length for v, b in zip(plane.data.vertices, before))
        moved[method] = [sorted(result), shift, settings.last_error]
    print("RESULT " + json.dumps({{"listed": listed, "moved": moved,
                                  "scipy_loaded": "scipy.sparse" in sys.modules}}))
""")


def test_every_listed_method_works_without_scipy(extension_zip, tmp_path):
    run = run_blender_script(SCRIPT.format(zip=str(extension_zip)),
                             env={"BLENDER_USER_RESOURCES": str(tmp_path / "user")})
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Traceback" not in run.stdout + run.stderr
    result = json.loads(run.stdout.split("RESULT ", 1)[1])
    assert "HARMONIC" not in result["listed"] and not result["scipy_loaded"]
    # Every registered method but the one that needs SciPy (the source tree's registry as the reference).
    assert set(result["listed"]) == {spec.blender_id for spec in methods.specs() if spec.requires != "scipy"}
    for method, (status, shift, error) in result["moved"].items():
        assert status == ["FINISHED"] and error == "", (method, status, error)
        assert shift > 0.01, method  # the cage point or the empty moved the plane
