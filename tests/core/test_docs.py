"""The Python examples in the README and docs run as written."""

import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = [(path, block) for path in (ROOT / "README.md", ROOT / "docs" / "api.md")
            for block in re.findall(r"```python\n(.*?)```", path.read_text(), re.S)
            if "deformer = bind(method" not in block]  # the signature block is not runnable


@pytest.mark.parametrize("path, code", EXAMPLES, ids=[f"{p.name}-{k}" for k, (p, _) in enumerate(EXAMPLES)])
def test_example_runs(path, code):
    namespace = {}
    exec(compile(code, str(path), "exec"), namespace)
    moved = [v for k, v in namespace.items() if k in ("moved", "bent", "dragged")]
    assert moved and all(np.isfinite(v).all() for v in moved)
