"""Opening any pyserial port URL as an asyncio stream pair.

pyserial-asyncio-fast selects on the port's file descriptor, and sets a write timeout some
URL handlers do not take: `rfc2217://` (a vehicle behind ser2net or a lab's serial-over-
network box) has neither a descriptor nor write timeouts, and said "write_timeout is
currently not supported". A port with a descriptor (a device, a pty, `spy://`) and
`socket://` go through pyserial-asyncio-fast as before; one without is read by a thread of
its own (`ThreadedSerialTransport`), which hands each chunk to the event loop in order.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import threading
import urllib.parse
from typing import Any

import serial
import serial_asyncio_fast

READ_POLL_S = 0.05  # wall seconds a threaded read waits before it looks for a close


def has_descriptor(port: Any) -> bool:
    """The opened port has a file descriptor the event loop can select on."""
    try:
        return isinstance(port.fileno(), int)
    except (AttributeError, OSError, ValueError, serial.SerialException):
        return False


class ThreadedSerialTransport(asyncio.Transport):
    """A transport for a pyserial port with no file descriptor: a reader thread does the
    blocking reads and hands each chunk to the loop (call_soon_threadsafe keeps their
    order); writes go to the port at once (pyserial's are short and blocking)."""

    def __init__(
        self, loop: asyncio.AbstractEventLoop, protocol: asyncio.Protocol, port: Any
    ) -> None:
        super().__init__({"serial": port})
        self._loop = loop
        self._protocol = protocol
        self.serial = port
        self._closing = False
        port.timeout = READ_POLL_S
        self._thread = threading.Thread(
            target=self._read_forever, name=f"serial-reader {port.name}", daemon=True
        )
        loop.call_soon(protocol.connection_made, self)
        loop.call_soon(self._thread.start)

    def _read_forever(self) -> None:
        port = self.serial
        while not self._closing:
            try:
                data = port.read(max(1, port.in_waiting))
            except Exception as err:  # pyserial's, or the socket's under it
                if not self._closing:
                    with contextlib.suppress(RuntimeError):  # the loop is closed
                        self._loop.call_soon_threadsafe(self._lost, err)
                return
            if data:
                with contextlib.suppress(RuntimeError):
                    self._loop.call_soon_threadsafe(self._received, data)

    def _received(self, data: bytes) -> None:
        if not self._closing:
            self._protocol.data_received(data)

    def _lost(self, err: Exception | None) -> None:
        if self._closing:
            return
        self._closing = True
        with contextlib.suppress(Exception):
            self.serial.close()
        self._protocol.connection_lost(err)

    def write(self, data: bytes | bytearray | memoryview) -> None:
        if self._closing:
            return
        try:
            self.serial.write(bytes(data))
        except (serial.SerialException, OSError) as err:
            self._lost(err)

    def is_closing(self) -> bool:
        return self._closing

    def close(self) -> None:
        if self._closing:
            return
        self._closing = True
        self._thread.join(timeout=4 * READ_POLL_S)
        with contextlib.suppress(Exception):
            self.serial.close()
        self._loop.call_soon(self._protocol.connection_lost, None)

    def abort(self) -> None:
        self.close()

    def get_write_buffer_size(self) -> int:
        return 0  # written at once

    def can_write_eof(self) -> bool:
        return False

    def pause_reading(self) -> None:  # the link reads all it is given: nothing to pause
        pass

    def resume_reading(self) -> None:
        pass


PORT_HANDLERS = "scamp.port_handlers"  # entry points: packages of pyserial URL handlers
IN_PROCESS = "sim"  # the URL scheme of the emulated vehicle in this process


def in_process_url(words: list[str]) -> str:
    """The URL of the emulated vehicle in this process that `scamp-sim WORDS` would serve
    on a pty (docs/emulator.md, "In the station's process"): each word an `arg`."""
    return f"{IN_PROCESS}://?" + urllib.parse.urlencode([("arg", w) for w in words])


@functools.cache
def register_port_handlers() -> None:
    """Add the pyserial URL handler packages installed vehicles declare (entry point group
    `scamp.port_handlers`, as scamp-sim declares `sim://`) to those pyserial searches (once
    a process):
    the station reaches such a vehicle by its URL without naming it in an import."""
    from importlib.metadata import entry_points

    for point in entry_points(group=PORT_HANDLERS):
        if point.value not in serial.protocol_handler_packages:
            serial.protocol_handler_packages.append(point.value)


async def open_port(url: str, baudrate: int) -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
    """The port at `url` (any pyserial URL or device), as a reader and writer. Raises what
    pyserial raises (serial.SerialException, OSError, ValueError) where it cannot be opened."""
    scheme = url.split("://", 1)[0] if "://" in url else ""
    if scheme == "socket":  # pyserial-asyncio-fast opens it as a plain asyncio connection
        return await serial_asyncio_fast.open_serial_connection(url=url, baudrate=baudrate)
    register_port_handlers()
    loop = asyncio.get_running_loop()
    port = await loop.run_in_executor(None, lambda: serial.serial_for_url(url, baudrate=baudrate))
    reader = asyncio.StreamReader(loop=loop)
    protocol = asyncio.StreamReaderProtocol(reader, loop=loop)
    transport: asyncio.Transport
    if has_descriptor(port):
        transport = serial_asyncio_fast.SerialTransport(loop, protocol, port)
        _quiet_fatal_errors(loop, transport)
    else:
        transport = ThreadedSerialTransport(loop, protocol, port)
    return reader, asyncio.StreamWriter(transport, protocol, reader, loop)


def _quiet_fatal_errors(loop: asyncio.AbstractEventLoop, transport: asyncio.Transport) -> None:
    """pyserial-asyncio-fast reports a port that failed under it (a write to a vehicle that
    has just died) to the loop's exception handler, whose default prints a traceback, and
    then aborts the transport with the error, which the link says in one line as the link
    lost. This transport's reports are left to that; every other goes where it went."""
    before = loop.get_exception_handler()

    def handler(loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
        if context.get("transport") is transport:
            return
        if before is not None:
            before(loop, context)
        else:
            loop.default_exception_handler(context)

    loop.set_exception_handler(handler)
