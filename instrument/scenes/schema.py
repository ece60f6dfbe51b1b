"""The scene schema: which sections a scene has, their validation, the validated Scene.

A scene names the cell geometry, the liquid, the numerics, the devices (the rheometer, and
those a scene adds) and, optionally, a raft. Everything is validated before anything is
built: an unknown key, a wrong type, a value out of range or a physically impossible set-up
raises :class:`~granular_raft.instrument.validation.ConfigError` naming the file, the key
path, the value and what is allowed. The sections' fields live with what they describe
(cell/fields.py, each device's fields.py, each raft model's config).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import yaml

from granular_raft.drivers.schema import yaml_problem
from granular_raft.instrument.cell.fields import (
    GEOMETRY_FIELDS,
    LIQUID_FIELDS,
    NUMERICS_FIELDS,
    check_geometry,
)
from granular_raft.instrument.devices.registry import DEVICE_KINDS
from granular_raft.instrument.limits import (
    SEED_MAX,
)
from granular_raft.instrument.rafts.registry import NO_RAFT, raft_keys, raft_kind
from granular_raft.instrument.validation import (
    ConfigError,
    Field,
    load_yaml,
    validate_section,
)

TOP_FIELDS = [
    Field("name", "str", note="scene name"),
    Field("description", "str", ""),
    Field("seed", "int", 0, minimum=0, maximum=SEED_MAX, note="seed of every random generator"),
    Field("geometry", "section", fields=GEOMETRY_FIELDS),
    Field("liquid", "section", fields=LIQUID_FIELDS),
    *(Field(kind.section, "section", fields=kind.fields, optional=not kind.required,
            note=f"the {kind.name} device") for kind in DEVICE_KINDS),
    Field("numerics", "section", fields=NUMERICS_FIELDS),
    Field("raft", "any", optional=True,
          note="raft model section; model: none, or a registered raft model "
               "(bingham, dem, dem-calibrated)"),
]


@dataclass(frozen=True)
class Scene:
    """A validated scene: ``raw`` holds every section with all defaults filled in."""

    name: str
    source: str
    raw: dict[str, Any]
    yaml_text: str
    raft: Any = field(default=None)

    @property
    def seed(self) -> int:
        return int(self.raw["seed"])

    @property
    def geometry(self) -> dict[str, float]:
        return self.raw["geometry"]

    @property
    def liquid(self) -> dict[str, float]:
        return self.raw["liquid"]

    @property
    def rheometer(self) -> dict[str, Any]:
        return self.raw["rheometer"]

    @property
    def numerics(self) -> dict[str, Any]:
        return self.raw["numerics"]

    @property
    def raft_model(self) -> str:
        raft = self.raw.get("raft")
        return NO_RAFT if not raft else str(raft.get("model", NO_RAFT))


def _validate_raft(raft: Any, raw: dict[str, Any], source: str) -> Any:
    """Validate the raft section by its model's registered class; its config (or None)."""
    if raft is None:
        return None
    if not isinstance(raft, Mapping):
        raise ConfigError(source, "raft", raft, "allowed: a mapping with a key 'model'")
    model = raft.get("model", NO_RAFT)
    keys = raft_keys()
    if model not in keys:
        raise ConfigError(source, "raft.model", model,
                          "allowed: one of " + ", ".join(repr(m) for m in keys))
    if model == NO_RAFT:
        return None
    return raft_kind(model).parse(raft, raw, source)


def parse_scene(text: str, source: str) -> Scene:
    """Parse and validate scene YAML ``text``; ``source`` labels the file in errors."""
    try:
        data = load_yaml(text)
    except yaml.YAMLError as exc:
        raise ConfigError(source, "<file>", "<unparsable>", yaml_problem(exc)) from None
    if not isinstance(data, Mapping):
        raise ConfigError(source, "<top level>", data, "allowed: a mapping of scene sections")
    raw = validate_section(data, TOP_FIELDS, source)
    check_geometry(raw["geometry"], source)
    for kind in DEVICE_KINDS:
        if kind.check is not None and raw.get(kind.section) is not None:
            kind.check(raw[kind.section], raw, source)
    raft_config = _validate_raft(raw["raft"], raw, source)
    return Scene(name=raw["name"], source=source, raw=copy.deepcopy(raw), yaml_text=text,
                 raft=raft_config)
