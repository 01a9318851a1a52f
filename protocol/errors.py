"""The exception tree shared by every part of the project.

ScampError
 +-- ProtocolError        malformed message content (from the peer, or built locally)
 |    +-- PayloadLengthError   a payload whose length does not fit its TYPE
 |    +-- FieldValueError      one named field out of its range
 |    +-- UnknownTypeError     a TYPE the spec does not define
 +-- LinkError            the port: cannot open, closed, version mismatch
      +-- LinkTimeoutError     the peer stayed silent (also a TimeoutError)
"""

from __future__ import annotations


class ScampError(Exception):
    """Base of every error this project raises on purpose."""


class ProtocolError(ScampError):
    """A message or frame that does not follow docs/protocol.md."""


class PayloadLengthError(ProtocolError, ValueError):
    """A payload whose length is not the one its TYPE fixes (the vehicle answers BAD_LENGTH)."""

    def __init__(self, message_name: str, expected: int, got: int) -> None:
        super().__init__(f"{message_name}: payload must be {expected} bytes, got {got}")
        self.message_name = message_name
        self.expected = expected
        self.got = got


class FieldValueError(ProtocolError, ValueError):
    """A field outside its allowed range (the vehicle answers BAD_VALUE)."""

    def __init__(self, message_name: str, field: str, value: object, allowed: str) -> None:
        super().__init__(f"{message_name}.{field}: {value!r} is out of range ({allowed})")
        self.message_name = message_name
        self.field = field
        self.value = value
        self.allowed = allowed


class UnknownTypeError(ProtocolError):
    """A TYPE byte that names no message (the vehicle answers UNKNOWN_TYPE)."""

    def __init__(self, type_: int) -> None:
        super().__init__(f"unknown message TYPE 0x{type_:02X}")
        self.type = type_


class LinkError(ScampError):
    """The serial link failed: the port cannot be opened, closed under us, or the peer is wrong."""


class LinkTimeoutError(LinkError, TimeoutError):
    """The peer did not answer in time."""
