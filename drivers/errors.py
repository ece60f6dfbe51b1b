"""Exceptions of the driver, independent of any emulator code.

The driver must work unchanged against a real instrument behind the same wire protocol, so it
defines its own error types instead of importing the emulator's.
"""

from __future__ import annotations


class InstrumentError(Exception):
    """The instrument answered ``ERR <code>,"<message>"`` (or reported it on its error queue)."""

    def __init__(self, code: int, message: str, command: str | None = None) -> None:
        self.code = code
        self.message = message
        self.command = command
        where = f" (after {command!r})" if command else ""
        super().__init__(f"instrument error {code}: {message}{where}")

    def __repr__(self) -> str:
        return f"InstrumentError({self.code}, {self.message!r})"


class InstrumentTimeout(TimeoutError):
    """No reply after every retry of the lazy-pirate transport."""

    def __init__(self, command: str, address: str, attempts: int, timeout_s: float) -> None:
        self.command = command
        self.address = address
        self.attempts = attempts
        self.timeout_s = timeout_s
        super().__init__(
            f"no reply to {command!r} from {address} after {attempts} attempt(s) "
            f"of {timeout_s:g} s each"
        )


class ProtocolError(ValueError):
    """A reply that does not follow the wire protocol (wrong framing, unparsable value)."""


class ExchangeMismatch(AssertionError):
    """A :class:`~drivers.fake.FakeBackend` saw a request other than the expected one."""
