"""Serial-over-network servers on loopback, between one TCP client at a time and a serial
port (the emulated vehicle's pty): a real RFC 2217 server, as ser2net or a lab's
serial-over-network box is (pyserial's `serial.rfc2217.PortManager`, in the manner of
pyserial's own examples/rfc2217_server.py), or a raw TCP bridge, for `socket://`."""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Iterator

import serial
import serial.rfc2217


class _PtyPort(serial.Serial):
    """A pty has no modem lines (the ioctls that read and set them fail): none is set, and
    setting DTR or RTS (which an RFC 2217 client asks for) does nothing, as on a port
    without them; the client is told to ignore the answer (`?ign_set_control`)."""

    def _update_dtr_state(self) -> None:
        pass

    def _update_rts_state(self) -> None:
        pass

    @property
    def cts(self) -> bool:
        return False

    @property
    def dsr(self) -> bool:
        return False

    @property
    def ri(self) -> bool:
        return False

    @property
    def cd(self) -> bool:
        return False


class Rfc2217Server:
    """Serves `device` to one client at a time on 127.0.0.1:`port` (a free one), speaking
    RFC 2217 (`telnet`) or passing the bytes as they are."""

    def __init__(self, device: str, telnet: bool = True) -> None:
        self.device = device
        self.telnet = telnet
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.url = (
            f"rfc2217://127.0.0.1:{self.port}?ign_set_control"
            if telnet
            else f"socket://127.0.0.1:{self.port}"
        )
        self._alive = True
        self._threads: list[threading.Thread] = []
        self._accept = threading.Thread(target=self._serve, daemon=True)
        self._accept.start()

    def _serve(self) -> None:
        while self._alive:
            try:
                client, _ = self.listener.accept()
            except OSError:
                return
            self._bridge(client)

    def _bridge(self, client: socket.socket) -> None:
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        port = _PtyPort(self.device, timeout=0.05)
        lock = threading.Lock()

        class Out:  # what PortManager writes its answers to
            def write(self, data: bytes) -> None:
                with lock:
                    client.sendall(data)

        manager = serial.rfc2217.PortManager(port, Out()) if self.telnet else None

        def escape(data: bytes) -> bytes:
            return data if manager is None else b"".join(manager.escape(data))

        def filtered(data: bytes) -> bytes:
            return data if manager is None else b"".join(manager.filter(data))

        done = threading.Event()

        def vehicle_to_client() -> None:
            failed = 0  # reads failed in a row
            while not done.is_set():
                try:
                    data = port.read(port.in_waiting or 1)
                    failed = 0
                    if data:
                        Out().write(escape(data))
                except serial.SerialException:  # an OSError too: asked first
                    # a pty now and then reports readiness and then no data (pyserial
                    # issue 341: "device disconnected or multiple access on port?"); a
                    # serial-over-network server keeps its client through one such read,
                    # and lets go only of a port that keeps failing (0.5 s of them)
                    failed += 1
                    if failed > 20:
                        break
                    time.sleep(0.025)
                except OSError:
                    break  # the client's socket: it is gone
            done.set()

        reader = threading.Thread(target=vehicle_to_client, daemon=True)
        reader.start()
        try:
            while not done.is_set():
                data = client.recv(4096)
                if not data:
                    break
                port.write(filtered(data))
        except (OSError, serial.SerialException):
            pass
        finally:
            done.set()
            reader.join(timeout=1)
            with contextlib.suppress(OSError):
                client.close()
            port.close()

    def close(self) -> None:
        self._alive = False
        with contextlib.suppress(OSError):
            self.listener.close()


@contextlib.contextmanager
def rfc2217_server(device: str, telnet: bool = True) -> Iterator[Rfc2217Server]:
    server = Rfc2217Server(device, telnet)
    try:
        yield server
    finally:
        server.close()
