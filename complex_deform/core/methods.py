"""The one place that knows each deformation method: a spec per method, kept in a registry.

``bind`` dispatches through it; the Blender side reads it for the Method
list, the panel's rows and settings, the bind checks and the distortion
overlay.  Adding a method is one core module with its builder, one
``register(MethodSpec(...))`` and its tests; nothing in ``blender/`` changes.

A builder is called as ``build(cage=, z=, controls=, complex_dtype=,
real_dtype=, memory_limit=, allow_outside=, derivative=, compress=, params=)`` with
checked inputs (``cage`` a ``geometry.Cage`` or None, ``controls`` complex
or None) and returns a ``binding.Deformer``; ``compress`` says whether it may
also keep a compressed copy of a large matrix for the frames (``core.compressed``).
"""

from __future__ import annotations
from .errors import InputError

import functools
import importlib.util
from dataclasses import dataclass
from typing import Callable

CAGE, CONTROLS = "cage", "controls"


@dataclass(frozen=True)
class Parameter:
    """A setting of a method that an artist sees (a core keyword argument with its UI)."""

    name: str  # the keyword ``bind`` takes
    label: str
    description: str
    default: float | bool
    minimum: float | None = None
    soft_maximum: float | None = None
    animatable: bool = False
    ui_name: str = ""  # the Blender property, where it differs from ``name``

    @property
    def setting(self) -> str:
        return self.ui_name or self.name


@dataclass(frozen=True)
class MethodSpec:
    key: str  # "p2p": what ``bind`` takes; Blender's identifier is its upper case
    label: str  # "Point to Point"
    description: str  # one line, shown as the Method's tooltip
    number: int  # a stable id: Blender stores the Method by it
    driven_by: str  # CAGE (targets are cage vertices) or CONTROLS (targets are control points)
    build: Callable
    needs_cage: bool = True  # a control method may need the cage as its domain (P2P) or not (MLS)
    conformal: bool = False
    has_derivative: bool = False  # ``bind(..., derivative=True)`` gives g' (the distortion overlay)
    linear: bool = True  # one matrix product per frame (else the deformer computes)
    takes_control_rotation: bool = False  # derivative targets from the controls' rotation and scale
    requires: str | None = None  # an optional module it imports ("scipy")
    parameters: tuple[Parameter, ...] = ()

    @property
    def blender_id(self) -> str:
        return self.key.upper()

    @property
    def available(self) -> bool:
        """Whether it can run here (its optional dependency imports)."""
        return self.requires is None or _importable(self.requires)


@functools.lru_cache(maxsize=None)
def _importable(module: str) -> bool:
    # Looked up once: Blender asks for the Method list on every read of Method.
    return importlib.util.find_spec(module) is not None


_registry: dict[str, MethodSpec] = {}


def register(spec: MethodSpec) -> MethodSpec:
    if spec.key in _registry:
        raise InputError(f"a method {spec.key!r} is registered already")
    if any(other.number == spec.number for other in _registry.values()):
        raise InputError(f"method number {spec.number} is taken (it identifies stored settings)")
    if spec.driven_by not in (CAGE, CONTROLS):
        raise InputError(f"driven_by must be {CAGE!r} or {CONTROLS!r}, not {spec.driven_by!r}")
    _registry[spec.key] = spec
    return spec


def unregister(key: str) -> None:
    _registry.pop(key, None)


def get(key: str) -> MethodSpec:
    """The spec of ``key`` (a ValueError lists the known ones)."""
    found = _registry.get(key)
    if found is None:
        raise InputError(f"method must be one of {', '.join(_registry)}; got {key!r}")
    return found


def by_number(number) -> MethodSpec | None:
    """The spec stored settings name by ``number`` (see ``MethodSpec.number``), or None."""
    return next((spec for spec in _registry.values() if spec.number == number), None)


def by_blender_id(identifier: str) -> MethodSpec:
    return get(identifier.lower())


def specs() -> list[MethodSpec]:
    """Every registered method, in the order of their numbers."""
    return sorted(_registry.values(), key=lambda spec: spec.number)


def keys() -> tuple[str, ...]:
    return tuple(spec.key for spec in specs())
