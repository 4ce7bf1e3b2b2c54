"""The rest state a bind stores in the .blend, as ID properties on ``obj.complex_deform``.

Everything a frame needs except the matrix lives here, so a saved file
deforms in a fresh session: the matrix is rebuilt from this data lazily.
Arrays are stored as ID property arrays (buffer-protocol views, no copies
through Python lists).
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

KEYS = (
    "cd_bind_id", "cd_positions", "cd_keys", "cd_xyz", "cd_frame", "cd_cage",
    "cd_controls", "cd_axes", "cd_control_names", "cd_seconds",
)


@dataclass
class Rest:
    """Rest data of one bound object, as NumPy arrays."""

    bind_id: str
    positions: np.ndarray  # (m, 3) float32, object-local mesh positions at bind
    xyz: np.ndarray  # (m, 3) float64, the same points in the rest frame (x, y in plane; z normal)
    frame: np.ndarray  # (4, 4) float64, rest frame -> world (cage's location and rotation)
    cage: np.ndarray  # (n,) complex, rest cage polyline in the frame (empty if no cage)
    controls: np.ndarray  # (p,) complex, rest control positions in the frame
    axes: np.ndarray  # (p,) complex, each empty's local X axis in the frame at bind
    control_names: list[str]
    keys: dict[str, np.ndarray] = field(default_factory=dict)  # shape key name -> (m, 3) float32
    seconds: float = 0.0

    @property
    def n_vertices(self) -> int:
        return self.positions.shape[0]

    @cached_property
    def xy(self) -> np.ndarray:
        """(m,) complex, the points in the plane (``xyz``'s x + i y), converted once."""
        return self.xyz[:, 0] + 1j * self.xyz[:, 1]


def is_bound(settings) -> bool:
    return "cd_bind_id" in settings


def counts(settings) -> tuple[int, int, int]:
    """(vertices, cage points, controls) recorded at bind; zeros when unbound."""
    if not is_bound(settings):
        return 0, 0, 0
    return len(settings["cd_positions"]) // 3, len(settings["cd_cage"]) // 2, len(settings["cd_controls"]) // 2


def bind_seconds(settings) -> float:
    return float(settings.get("cd_seconds", 0.0))


def bind_id(settings) -> str:
    return settings.get("cd_bind_id", "")


def _complex(values) -> np.ndarray:
    flat = np.asarray(values, dtype=np.float64)
    return flat[0::2] + 1j * flat[1::2]


def _flat_xy(values: np.ndarray) -> np.ndarray:
    return np.stack([values.real, values.imag], axis=1).ravel().astype(np.float64)


def store(settings, data: Rest, empties=()) -> str:
    """Write ``data`` (and pointers to its control ``empties``) to ``settings`` under a new bind id."""
    # Assigning an array over an existing ID-property array writes into the
    # old buffer at its old length (a stale tail, or an overflow when longer):
    # drop the old rest first.
    clear(settings)
    new_id = uuid.uuid4().hex
    settings["cd_positions"] = np.ascontiguousarray(data.positions, np.float32).ravel()
    settings["cd_keys"] = {name: np.ascontiguousarray(co, np.float32).ravel() for name, co in data.keys.items()}
    settings["cd_xyz"] = np.ascontiguousarray(data.xyz, np.float64).ravel()
    settings["cd_frame"] = np.ascontiguousarray(data.frame, np.float64).ravel()
    settings["cd_cage"] = _flat_xy(data.cage)
    settings["cd_controls"] = _flat_xy(data.controls)
    settings["cd_axes"] = _flat_xy(data.axes)
    settings["cd_control_names"] = "\n".join(data.control_names)
    settings["cd_seconds"] = float(data.seconds)
    for empty in empties:
        settings.bound_controls.add().object = empty
    settings["cd_bind_id"] = new_id  # last: its presence marks a complete bind
    return new_id


def load(settings) -> Rest:
    positions = np.array(settings["cd_positions"], dtype=np.float32).reshape(-1, 3)
    keys = {name: np.array(co, dtype=np.float32).reshape(-1, 3) for name, co in settings["cd_keys"].items()}
    names = settings["cd_control_names"]
    return Rest(
        bind_id=settings["cd_bind_id"],
        positions=positions,
        xyz=np.array(settings["cd_xyz"], dtype=np.float64).reshape(-1, 3),
        frame=np.array(settings["cd_frame"], dtype=np.float64).reshape(4, 4),
        cage=_complex(settings["cd_cage"]),
        controls=_complex(settings["cd_controls"]),
        axes=_complex(settings["cd_axes"]),
        control_names=names.split("\n") if names else [],
        keys=keys,
        seconds=float(settings["cd_seconds"]),
    )


def clear(settings) -> None:
    for key in KEYS:
        if key in settings:
            del settings[key]
    settings.bound_controls.clear()


def bound_empties(settings, control_names: list[str], by_name) -> list:
    """The bound control empties in bind order; None where one was deleted.

    Matched by pointer, so renames change nothing.  A file bound before the
    pointers were stored has names only: those are looked up with ``by_name``.
    """
    refs = settings.bound_controls
    if len(refs) == len(control_names):
        return [ref.object for ref in refs]
    return [by_name(name) for name in control_names]
