"""Raft models by the scene's ``raft.model`` key.

Built-in models are named here by module path and imported only when a scene asks for them,
so that loading a blank scene imports no raft code. Adding a model is one module (a class
with the :class:`~granular_raft.instrument.rafts.base.RaftKind` surface) plus one line in
``BUILTIN``; a test or a plug-in may :func:`register` a class at run time instead.
"""

from __future__ import annotations

import importlib

from granular_raft.instrument.rafts.base import RaftKind

NO_RAFT = "none"
"""``raft.model`` of a clean surface (the same as no ``raft:`` section)."""

BUILTIN: dict[str, str] = {
    "bingham": "granular_raft.instrument.rafts.bingham.model:BinghamRaft",
    "dem": "granular_raft.instrument.rafts.dem.model:DemRaftModel",
    "dem-calibrated": "granular_raft.instrument.rafts.calibrated.model:DemCalibratedRaft",
}

_registered: dict[str, type] = {}


def register(kind: type) -> type:
    """Add (or replace) a raft model class under its ``key``; usable as a decorator."""
    key = getattr(kind, "key", None)
    if not isinstance(key, str) or not key or key == NO_RAFT:
        raise ValueError(f"a raft model needs a string key other than {NO_RAFT!r}; got {key!r}")
    _registered[key] = kind
    return kind


def unregister(key: str) -> None:
    """Remove a class added by :func:`register` (built-ins come back)."""
    _registered.pop(key, None)


def raft_keys() -> list[str]:
    """Every accepted ``raft.model`` value."""
    return [NO_RAFT, *sorted(set(BUILTIN) | set(_registered))]


def raft_kind(key: str) -> RaftKind:
    """The class registered under ``key`` (KeyError if none)."""
    if key in _registered:
        return _registered[key]
    module, _, name = BUILTIN[key].partition(":")
    return getattr(importlib.import_module(module), name)
