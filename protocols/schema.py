"""A small validator for procedure files: checkers composed into a schema.

A checker is a callable ``check(value, where) -> value`` that returns the value it accepts
(converted, defaults filled in) or raises :class:`ProcedureError`. ``where`` is a
:class:`Where`: the file and the key path, so that every message reads like
``blank.yaml: steps[3].sweep.points = -2: an integer >= 1``: file, key, value, what is allowed.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

Checker = Callable[[Any, "Where"], Any]


class ProcedureError(ValueError):
    """A procedure file, or an override of it, that cannot be run; says why and what is allowed."""

    def __init__(self, source: str, key_path: str, value: Any, allowed: str) -> None:
        self.source = source
        self.key_path = key_path
        self.value = value
        self.allowed = allowed
        if value is MISSING:
            key = f"{key_path} is missing"
        elif value is NO_VALUE:
            key = key_path
        else:
            key = f"{key_path} = {value!r}" if key_path else repr(value)
        super().__init__(f"{source}: {key}: {allowed}" if key else f"{source}: {allowed}")


class _Missing:
    def __repr__(self) -> str:
        return "<missing>"


class _NoValue:
    def __repr__(self) -> str:
        return "<no value>"


MISSING: Any = _Missing()
NO_VALUE: Any = _NoValue()
"""``value`` of an error about the file as a whole (a YAML syntax error, an unreadable file)."""


@dataclass(frozen=True)
class Where:
    """The file being checked and the key path inside it."""

    source: str
    path: str = ""

    def key(self, name: str) -> Where:
        """The path of a mapping key below this one."""
        return Where(self.source, f"{self.path}.{name}" if self.path else name)

    def item(self, index: int) -> Where:
        """The path of a list item below this one."""
        return Where(self.source, f"{self.path}[{index}]")

    def fail(self, value: Any, allowed: str) -> ProcedureError:
        """The error to raise for ``value`` at this place."""
        return ProcedureError(self.source, self.path, value, allowed)


def _bounds_text(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    parts = []
    if low is not None:
        parts.append(f"{'>' if low_open else '>='} {low:g}")
    if high is not None:
        parts.append(f"{'<' if high_open else '<='} {high:g}")
    return " and ".join(parts)


def number(
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
    unit: str = "",
) -> Checker:
    """A finite real number within the bounds (``*_open``: the bound itself is excluded)."""
    bounds = _bounds_text(low, high, low_open, high_open)
    allowed = "a finite number" + (f" {bounds}" if bounds else "") + (f" ({unit})" if unit else "")

    def check(value: Any, where: Where) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise where.fail(value, allowed)
        result = float(value)
        if not math.isfinite(result):
            raise where.fail(value, allowed)
        if low is not None and (result < low or (low_open and result == low)):
            raise where.fail(value, allowed)
        if high is not None and (result > high or (high_open and result == high)):
            raise where.fail(value, allowed)
        return result

    return check


def integer(low: int | None = None, high: int | None = None) -> Checker:
    """A whole number within inclusive bounds (``3.0`` is not accepted: write ``3``)."""
    bounds = _bounds_text(low, high, False, False)
    allowed = "an integer" + (f" {bounds}" if bounds else "")

    def check(value: Any, where: Where) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise where.fail(value, allowed)
        if (low is not None and value < low) or (high is not None and value > high):
            raise where.fail(value, allowed)
        return value

    return check


def text(non_empty: bool = True) -> Checker:
    """A string (non-empty unless told)."""
    allowed = "a non-empty string" if non_empty else "a string"

    def check(value: Any, where: Where) -> str:
        if not isinstance(value, str) or (non_empty and not value.strip()):
            raise where.fail(value, allowed)
        return value

    return check


def choice(*names: str) -> Checker:
    """One of ``names``, case-insensitive; returns the spelling given in ``names``."""
    allowed = "one of " + ", ".join(names)
    lookup = {name.lower(): name for name in names}

    def check(value: Any, where: Where) -> str:
        if not isinstance(value, str) or value.lower() not in lookup:
            raise where.fail(value, allowed)
        return lookup[value.lower()]

    return check


def on_off() -> Checker:
    """A switch: ``true``/``false``, ``on``/``off`` (YAML reads bare on/off as booleans)."""
    allowed = "on or off (true or false)"

    def check(value: Any, where: Where) -> bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("on", "off"):
            return value.lower() == "on"
        raise where.fail(value, allowed)

    return check


@dataclass(frozen=True)
class Key:
    """One key of a mapping: its checker and default (``MISSING``: required)."""

    check: Checker
    default: Any = MISSING
    doc: str = ""


def mapping(keys: Mapping[str, Key], *, empty_is_none: bool = True) -> Checker:
    """A mapping with exactly the given keys (unknown ones are errors); defaults filled in.

    ``None`` (an empty YAML value, as in ``reset:``) counts as an empty mapping.
    """
    known = ", ".join(keys) or "no keys"

    def check(value: Any, where: Where) -> dict[str, Any]:
        if value is None and empty_is_none:
            value = {}
        if not isinstance(value, Mapping):
            raise where.fail(value, f"a mapping with keys {known}")
        for name in value:
            if name not in keys:
                raise where.key(str(name)).fail(value[name], f"unknown key; allowed: {known}")
        result: dict[str, Any] = {}
        for name, key in keys.items():
            if name in value:
                result[name] = key.check(value[name], where.key(name))
            elif key.default is MISSING:
                raise where.key(name).fail(MISSING, f"required ({key.doc or 'no default'})")
            else:
                result[name] = key.default
        return result

    return check


def optional(check: Checker) -> Checker:
    """``None`` or what ``check`` accepts."""

    def wrapped(value: Any, where: Where) -> Any:
        return None if value is None else check(value, where)

    return wrapped


def number_list(item: Checker, *, non_empty: bool = True) -> Checker:
    """A list whose items ``item`` accepts (a tuple is returned)."""

    def check(value: Any, where: Where) -> tuple[Any, ...]:
        if not isinstance(value, list | tuple) or (non_empty and not value):
            raise where.fail(value, "a non-empty list of numbers, e.g. [1.0e-6, 2.0e-6]")
        return tuple(item(entry, where.item(index)) for index, entry in enumerate(value))

    return check


def identifier(what: str = "a name") -> Checker:
    """A group name: letters, digits, ``_``, ``-``, ``.`` (it becomes an HDF5 group)."""
    allowed = f"{what}: letters, digits, _, - and . (no / or spaces)"

    def check(value: Any, where: Where) -> str:
        if not isinstance(value, str) or not re.match(r"^[A-Za-z0-9_.\-]+$", value):
            raise where.fail(value, allowed)
        return value

    return check
