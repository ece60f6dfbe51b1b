"""The device seam: a device is a model advanced by ``process(dt)``, described as data.

As in Lewis, the model and its interface are declared apart. A device kind (:class:`DeviceKind`)
names the scene section it is built from, the fields of that section, the function that builds
the model from a loaded scene, and the module holding its server interface (the fragment of
the command table bound to it and its stream topic; see
:class:`granular_raft.instrument.server.interface.DeviceInterface`). The emulator builds the
devices a scene names and advances them in registration order, so a device that observes
another (a camera watching the raft) runs after the one that moves the physics (the
rheometer, which owns rotor, liquid and raft).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from granular_raft.instrument.validation import Field


class Device(Protocol):
    """A simulated device: settings and readings as attributes and methods, time by process."""

    def process(self, dt_s: float) -> Any:
        """Advance by ``dt_s`` of simulated time; return what it produced (its stream data)."""
        ...

    def pop_events(self) -> list[tuple[int, str]]:
        """Instrument events since the last call, as (code, message), oldest first."""
        ...

    def reset(self) -> None:
        """*RST: the device's power-on settings; the scene stays."""
        ...

    def reseed(self, seed: int) -> None:
        """Restart the device's noise from ``seed``."""
        ...


@dataclass(frozen=True)
class BuildContext:
    """What a device may use when it is built: the cell's models and the run's seed."""

    liquid: Any
    """The scene's liquid model (granular_raft.instrument.cell.liquid.LiquidFlow)."""
    raft: Any
    """The scene's raft model behind the raft seam, or None."""
    seed: int
    devices: Mapping[str, Device]
    """Devices built before this one (registration order)."""
    long_call: Callable[[Callable[[], Any]], Any] = lambda work: work()
    """Run a long computation that changes no state the server reads (a raft exchange)."""
    stop_requested: Callable[[], bool] = lambda: False
    """Whether the running advance is to end (ABOR, a server stop): a long computation that
    can be cut short checks it between pieces."""


@dataclass(frozen=True)
class DeviceKind:
    """One kind of device: its scene section, its fields, its builder and its interface.

    ``required``: every scene has one (the rheometer); otherwise it is built only when the
    scene has its section. ``check`` validates relations between its fields and the rest of the
    scene (raises ConfigError). ``interface`` is "module:attribute" of its
    DeviceInterface, imported by the server only.
    """

    name: str
    section: str
    fields: Sequence[Field]
    build: Callable[[Mapping[str, Any], Mapping[str, Any], BuildContext], Device]
    interface: str
    required: bool = False
    check: Callable[[Mapping[str, Any], Mapping[str, Any], str], None] | None = None
