"""The SCAMP link protocol (SPEC.md, version 1): an IO-free codec and shared vehicle facts.

>>> from protocol import Decoder, Hello, decode
>>> wire = Hello().to_frame(seq=0)
>>> [decode(f) for f in Decoder().feed(wire)]
[Hello(protocol_version=1)]
"""

from .crc import crc16
from .errors import (
    FieldValueError,
    LinkError,
    LinkTimeoutError,
    PayloadLengthError,
    ProtocolError,
    ScampError,
    UnknownTypeError,
)
from .framing import (
    MAX_FRAME,
    MAX_PAYLOAD,
    OVERHEAD,
    SYNC,
    Decoder,
    Direction,
    Frame,
    LinkCounters,
    encode,
)
from .messages import (
    ALL_PROPS_OK,
    HELLO_ACK_FLAG_SIMULATOR,
    MESSAGE_CLASSES,
    PROTOCOL_VERSION,
    STATUS_FLAG_WATCHDOG_TRIPPED,
    Ack,
    Arm,
    FaultKind,
    Heartbeat,
    Hello,
    HelloAck,
    Message,
    Mode,
    MotorCmd,
    MsgType,
    Pose,
    Result,
    SetRate,
    SimCurrent,
    SimFault,
    SimReset,
    Status,
    decode,
)
from .sequence import SeqCounter
from .stream import MessageDecoder, Undecodable

__all__ = [
    "ALL_PROPS_OK",
    "HELLO_ACK_FLAG_SIMULATOR",
    "MAX_FRAME",
    "MAX_PAYLOAD",
    "MESSAGE_CLASSES",
    "OVERHEAD",
    "PROTOCOL_VERSION",
    "STATUS_FLAG_WATCHDOG_TRIPPED",
    "SYNC",
    "Ack",
    "Arm",
    "Decoder",
    "Direction",
    "FaultKind",
    "FieldValueError",
    "Frame",
    "Heartbeat",
    "Hello",
    "HelloAck",
    "LinkCounters",
    "LinkError",
    "LinkTimeoutError",
    "Message",
    "MessageDecoder",
    "Mode",
    "MotorCmd",
    "MsgType",
    "PayloadLengthError",
    "Pose",
    "ProtocolError",
    "Result",
    "ScampError",
    "SeqCounter",
    "SetRate",
    "SimCurrent",
    "SimFault",
    "SimReset",
    "Status",
    "Undecodable",
    "UnknownTypeError",
    "crc16",
    "decode",
    "encode",
]
