"""core.methods: the registry every caller reads; a new method is one spec away."""

import numpy as np
import pytest

from complex_deform.core import Deformer, bind, methods


def _identity_spec(number=90):
    def build(*, cage, z, complex_dtype, params, **_):
        if params:
            raise ValueError(f"identity takes no parameters, got {sorted(params)}")
        rest = cage.to_caller(cage.vertices)
        return Deformer("identity", np.zeros((z.size, rest.size), complex_dtype), rest, offset=z.astype(complex_dtype))

    return methods.MethodSpec("identity", "Identity", "Cage: leaves every point where it is (a test method)",
                              number, methods.CAGE, build)


def test_a_registered_method_binds_through_bind_and_is_gone_after_unregister():
    square = np.array([0, 1, 1 + 1j, 1j])
    points = np.array([0.25 + 0.5j, 0.75 + 0.25j])
    methods.register(_identity_spec())
    try:
        assert "identity" in methods.keys() and methods.get("identity").blender_id == "IDENTITY"
        deformer = bind("identity", square, points)
        np.testing.assert_allclose(deformer.deform(square * 3 + 1), points, atol=1e-7)
    finally:
        methods.unregister("identity")
    assert "identity" not in methods.keys()
    with pytest.raises(ValueError, match="method must be one of"):
        bind("identity", square, points)


def test_keys_and_numbers_are_unique():
    with pytest.raises(ValueError, match="registered already"):
        methods.register(methods.MethodSpec("p2p", "x", "x", 92, methods.CONTROLS, lambda **_: None))
    with pytest.raises(ValueError, match="number 2 is taken"):
        methods.register(methods.MethodSpec("other", "x", "x", 2, methods.CAGE, lambda **_: None))
    assert "other" not in methods.keys()
    # Stored settings name a method by its number: each number finds its own spec, an unknown one none.
    assert all(methods.by_number(spec.number) is spec for spec in methods.specs())
    assert methods.by_number(max(spec.number for spec in methods.specs()) + 1) is None
    assert methods.by_number(None) is None


def test_the_built_in_specs_say_what_their_methods_do():
    """Each spec's claims, checked against what its deformer does (not against a second table)."""
    cage = np.exp(2j * np.pi * np.arange(12) / 12)
    points = 0.5 * np.exp(1j * np.linspace(0, 6, 20))
    controls = np.array([0.3, -0.3, 0.3j])
    for spec in methods.specs():
        if not spec.available:
            continue
        driven = controls if spec.driven_by == methods.CONTROLS else None
        used_cage = cage if spec.needs_cage else None
        deformer = bind(spec.key, used_cage, points, driven, dtype=np.complex128)
        assert deformer.n_targets == (controls.size if driven is not None else cage.size), spec.key
        if spec.has_derivative:
            slope = bind(spec.key, used_cage, points, driven, dtype=np.complex128, derivative=True)
            np.testing.assert_allclose(slope.deform(slope.rest_targets), 1.0, atol=1e-6, err_msg=spec.key)
        else:
            with pytest.raises(ValueError, match="derivative"):
                bind(spec.key, used_cage, points, driven, derivative=True)
        for parameter in spec.parameters:  # each UI parameter is a keyword the builder takes
            bind(spec.key, used_cage, points, driven, **{parameter.name: parameter.default})
