"""Declarative validation of configuration mappings (scene files, DEM settings, ...).

A section of a YAML file is described by a list of :class:`Field` objects. ``validate_section``
checks a mapping against them and returns a new dict with every default filled in. Any problem
raises :class:`ConfigError`, whose message names the file, the key path, the offending value and
what is allowed, so that a user can fix the file without reading the code.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

_MISSING = object()


class ConfigError(ValueError):
    """A configuration value is unknown, of the wrong type, out of range or inconsistent."""

    def __init__(self, source: str, key_path: str, value: Any, allowed: str) -> None:
        self.source = source
        self.key_path = key_path
        self.value = value
        self.allowed = allowed
        shown = "<missing>" if value is _MISSING else repr(value)
        super().__init__(f"{source}: {key_path} = {shown}: {allowed}")


@dataclass(frozen=True)
class Field:
    """One key of a configuration section.

    kind: "float", "int", "str", "bool", "list[float]", "section" (a nested mapping validated by
    ``fields``) or "any". ``minimum``/``maximum`` bound numbers (inclusive unless the
    ``exclusive_*`` flag is set). ``choices`` restricts strings. ``default`` of ``_MISSING``
    (the default) makes the key required. ``note`` documents the unit and where the default
    comes from; it is shown in errors and in docs.
    """

    name: str
    kind: str
    default: Any = _MISSING
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    exclusive_maximum: bool = False
    choices: Sequence[str] | None = None
    fields: Sequence[Field] | None = None
    note: str = ""
    optional: bool = False

    @property
    def required(self) -> bool:
        return self.default is _MISSING and not self.optional

    def allowed_text(self) -> str:
        """Human-readable description of what the field accepts."""
        parts: list[str] = []
        if self.kind == "float":
            parts.append("a finite number")
        elif self.kind == "int":
            parts.append("an integer")
        elif self.kind == "str":
            parts.append("a string")
        elif self.kind == "bool":
            parts.append("true or false")
        elif self.kind == "list[float]":
            parts.append("a list of finite numbers")
        elif self.kind == "section":
            parts.append("a mapping")
        if self.minimum is not None:
            parts.append(f"{'>' if self.exclusive_minimum else '>='} {self.minimum:g}")
        if self.maximum is not None:
            parts.append(f"{'<' if self.exclusive_maximum else '<='} {self.maximum:g}")
        if self.choices:
            parts.append("one of " + ", ".join(repr(c) for c in self.choices))
        text = " ".join(parts)
        if self.note:
            text += f" ({self.note})"
        return "allowed: " + text


def _check_number(value: Any, fld: Field, source: str, path: str) -> float | int:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(source, path, value, fld.allowed_text())
    if fld.kind == "int":
        if isinstance(value, float):
            if not value.is_integer():
                raise ConfigError(source, path, value, fld.allowed_text())
            value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(source, path, value, fld.allowed_text())
    low_bad = fld.minimum is not None and (
        value <= fld.minimum if fld.exclusive_minimum else value < fld.minimum
    )
    high_bad = fld.maximum is not None and (
        value >= fld.maximum if fld.exclusive_maximum else value > fld.maximum
    )
    if low_bad or high_bad:
        raise ConfigError(source, path, value, fld.allowed_text())
    return value


def _check_value(value: Any, fld: Field, source: str, path: str) -> Any:
    kind = fld.kind
    if kind in ("float", "int"):
        return _check_number(value, fld, source, path)
    if kind == "str":
        if not isinstance(value, str):
            raise ConfigError(source, path, value, fld.allowed_text())
        if fld.choices is not None and value not in fld.choices:
            raise ConfigError(source, path, value, fld.allowed_text())
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(source, path, value, fld.allowed_text())
        return value
    if kind == "list[float]":
        if not isinstance(value, list) or not value:
            raise ConfigError(source, path, value, fld.allowed_text())
        item = Field(fld.name, "float", minimum=fld.minimum, maximum=fld.maximum,
                     exclusive_minimum=fld.exclusive_minimum,
                     exclusive_maximum=fld.exclusive_maximum)
        return [_check_number(v, item, source, f"{path}[{i}]") for i, v in enumerate(value)]
    if kind == "section":
        if not isinstance(value, Mapping):
            raise ConfigError(source, path, value, fld.allowed_text())
        return validate_section(value, fld.fields or (), source, path)
    if kind == "any":
        return value
    raise ValueError(f"unknown field kind {kind!r} for {path}")


def validate_section(
    data: Mapping[str, Any] | None,
    fields: Sequence[Field],
    source: str,
    path: str = "",
) -> dict[str, Any]:
    """Validate ``data`` against ``fields`` and return a dict with defaults filled in.

    Unknown keys, missing required keys, wrong types and out-of-range values raise
    :class:`ConfigError` naming ``source`` (a file name or "<built-in scene x>") and the dotted
    key path.
    """
    data = {} if data is None else data
    if not isinstance(data, Mapping):
        raise ConfigError(source, path or "<top level>", data, "allowed: a mapping of keys")
    known = {f.name: f for f in fields}
    for key in data:
        if key not in known:
            key_path = f"{path}.{key}" if path else str(key)
            raise ConfigError(
                source, key_path, data[key],
                "unknown key; allowed keys here: " + ", ".join(sorted(known)),
            )
    out: dict[str, Any] = {}
    for fld in fields:
        key_path = f"{path}.{fld.name}" if path else fld.name
        if fld.name in data and data[fld.name] is not None:
            out[fld.name] = _check_value(data[fld.name], fld, source, key_path)
        elif fld.kind == "section" and not fld.optional:
            out[fld.name] = validate_section({}, fld.fields or (), source, key_path)
        elif fld.required:
            raise ConfigError(source, key_path, _MISSING, "required; " + fld.allowed_text())
        elif fld.optional and fld.default is _MISSING:
            out[fld.name] = None
        else:
            out[fld.name] = fld.default
    return out


def check_relation(
    ok: bool, source: str, key_path: str, value: Any, allowed: str
) -> None:
    """Raise ConfigError unless a cross-field relation ``ok`` holds."""
    if not ok:
        raise ConfigError(source, key_path, value, allowed)


Validator = Callable[[dict[str, Any], str], None]


class _SafeLoaderWithExponents(yaml.SafeLoader):
    """SafeLoader that also reads ``1e-3`` as a float (YAML 1.1 wants ``1.0e-3``)."""


_SafeLoaderWithExponents.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def load_yaml(text: str) -> Any:
    """Parse YAML safely, with exponent floats such as ``1e-3`` read as numbers."""
    return yaml.load(text, Loader=_SafeLoaderWithExponents)  # noqa: S506 - a SafeLoader
