"""Client side of the virtual rheometer: it runs unchanged against a real instrument.

Nothing here imports ``instrument``: the driver knows only the wire protocol.
"""

from drivers.errors import ExchangeMismatch, InstrumentError, InstrumentTimeout, ProtocolError
from drivers.fake import FakeBackend
from drivers.records import TRACE_COLUMNS, Clock, Identity, Measurement, Mode, TraceBlock
from drivers.rheometer import Rheometer
from drivers.stream import SeqTracker, Stream, StreamSample
from drivers.transport import Backend, BinaryReply, ZmqBackend

__all__ = [
    "TRACE_COLUMNS",
    "Backend",
    "BinaryReply",
    "Clock",
    "ExchangeMismatch",
    "FakeBackend",
    "Identity",
    "InstrumentError",
    "InstrumentTimeout",
    "Measurement",
    "Mode",
    "ProtocolError",
    "Rheometer",
    "SeqTracker",
    "Stream",
    "StreamSample",
    "TraceBlock",
    "ZmqBackend",
]
