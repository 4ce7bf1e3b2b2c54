"""The Python examples in the README and docs run as written."""

import re
from pathlib import Path

import numpy as np
import pytest

from complex_deform.core.geometry import as_points

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = [(path, block) for path in (ROOT / "README.md", ROOT / "docs" / "api.md")
            for block in re.findall(r"```python\n(.*?)```", path.read_text(), re.S)
            if "deformer = bind(method" not in block]  # the signature block is not runnable


@pytest.mark.parametrize("path, code", EXAMPLES, ids=[f"{p.name}-{k}" for k, (p, _) in enumerate(EXAMPLES)])
def test_example_runs(path, code):
    namespace = {}
    exec(compile(code, str(path), "exec"), namespace)
    moved = [v for k, v in namespace.items() if k in ("moved", "bent", "dragged")]
    kept = namespace.get("kept")  # an example whose map leaves the points where they are
    assert (moved or kept is not None) and all(np.isfinite(v).all() for v in moved)
    deformer, points = namespace.get("deformer"), namespace.get("points")
    if kept is not None:
        np.testing.assert_allclose(kept, as_points(points), atol=1e-6)
    elif deformer is not None and points is not None:
        z = as_points(points)
        scale = np.ptp(z.real) + np.ptp(z.imag)
        # At its rest targets a bound deformer gives the points back (every method's identity) ...
        np.testing.assert_allclose(deformer.deform(deformer.rest_targets), z, atol=1e-5 * scale)
        # ... and what the example shows moved them.
        assert any(np.abs(np.asarray(v) - z).max() > 1e-6 * scale for v in moved if np.shape(v) == z.shape)
