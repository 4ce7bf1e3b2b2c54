"""A method registered in core appears in the Method list and binds, with nothing in blender/ changed."""

import bpy
import numpy as np

import blender_scene as bs


def test_a_toy_method_registered_in_core_is_offered_binds_and_goes_away(ext, scene):
    core = ext.core  # the installed extension's core: the registry the add-on reads

    def build(*, cage, z, complex_dtype, **_):  # the identity map, driven by the cage
        rest = cage.to_caller(cage.vertices)
        return core.Deformer("identity", np.zeros((z.size, rest.size), complex_dtype), rest,
                             offset=z.astype(complex_dtype))

    spec = core.methods.MethodSpec("identity", "Identity", "Cage: leaves every point where it is", 90,
                                   core.methods.CAGE, build)
    listed = lambda: [item[0] for item in ext.blender.properties.method_items()]  # noqa: E731
    core.methods.register(spec)
    try:
        assert "IDENTITY" in listed()
        plane, cage = bs.grid(subdivisions=8), bs.bezier_circle(radius=2.0)
        rest = bs.data_positions(plane)
        assert bs.bind(plane, cage=cage, method="IDENTITY") == {"FINISHED"}
        assert plane.complex_deform.is_bound and plane.complex_deform.method == "IDENTITY"
        point = cage.data.splines[0].bezier_points[0]
        point.co.x += 0.5
        cage.data.update_tag()
        bpy.context.view_layer.update()
        assert plane.complex_deform.last_error == ""
        np.testing.assert_allclose(bs.data_positions(plane), rest, atol=1e-6)  # the identity, evaluated
    finally:
        core.methods.unregister("identity")
    assert "IDENTITY" not in listed()
