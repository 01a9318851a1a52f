"""CRC-16/CCITT-FALSE as docs/protocol.md fixes it, computed by crcmod's C extension."""

from __future__ import annotations

from collections.abc import Callable

import crcmod.predefined

#: poly 0x1021, init 0xFFFF, no reflection, no final xor; crc16(b"123456789") == 0x29B1
crc16: Callable[[bytes | bytearray | memoryview], int] = crcmod.predefined.mkCrcFun(
    "crc-ccitt-false"
)


# crcmod's function is a thin Python wrapper around (data, init, table) -> crc; the decoder's
# hot loop calls the C routine directly and saves a Python call per frame.
_defaults: tuple[int, object, Callable[..., int]] = crc16.__defaults__  # type: ignore[assignment]
CRC_INIT, CRC_TABLE, crc16_raw = _defaults


def crc_is_native() -> bool:
    """True when crcmod runs its C extension (the speed goal depends on it)."""
    import sys

    return bool(getattr(sys.modules["crcmod.crcmod"], "_usingExtension", False))
