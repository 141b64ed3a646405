"""Test relays that stand between the companion and the stub on a byte-stream link and can cut it.

``TcpRelay`` listens on loopback and forwards each client to the stub's ``--tcp`` port; ``PtyRelay``
joins two pseudo-terminals (the stub opens one's ``/dev/pts/N``, the companion the other's), like a
null-modem cable. :meth:`cut` unplugs the link: ``TcpRelay`` closes the connection and, with
``refuse=True``, stops listening (else it accepts the companion's reconnect); ``PtyRelay`` closes the
companion's pseudo-terminal (its reads then fail with EIO, as an unplugged USB adapter's do).
"""

from __future__ import annotations

import os
import select
import socket
import threading
import tty


class _Relay:
    def __init__(self) -> None:
        self.upstream_bytes = 0   # companion -> stub
        self.cuts = 0
        self._cut = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self):
        self._thread.start()
        return self

    def cut(self) -> None:
        """Unplug the link (once; done by the relay thread within 50 ms)."""
        self._cut.set()

    def _cut_due(self) -> bool:
        return self._cut.is_set() and self.cuts == 0

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


class TcpRelay(_Relay):
    """Loopback TCP forwarder to ``upstream`` (host, port); ``.port`` is where the companion connects.
    With ``companion=(host, port)`` it dials the companion's ``tcpin`` instead (once)."""

    def __init__(self, upstream: tuple[str, int], refuse: bool = False, companion: tuple | None = None) -> None:
        super().__init__()
        self.upstream, self.refuse, self.companion = upstream, refuse, companion
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.port = self.listener.getsockname()[1]
        self.clients = 0

    def _run(self) -> None:
        pair: tuple[socket.socket, socket.socket] | None = None
        if self.companion is not None:
            pair = (socket.create_connection(self.companion), socket.create_connection(self.upstream))
            self.refuse = True
        while not self._stop.is_set():
            watch = [self.listener] if pair is None and self.listener.fileno() >= 0 else list(pair or ())
            ready, _, _ = select.select(watch, [], [], 0.05)
            if pair is None:
                if ready:
                    client, _ = self.listener.accept()
                    pair = (client, socket.create_connection(self.upstream))
                    self.clients += 1
                continue
            if not self._pump(pair, ready) or self._cut_due():
                self.cuts += self._cut_due()
                for s in pair:
                    s.close()
                pair = None
                if self.refuse and self.cuts:
                    self.listener.close()
        for s in pair or ():
            s.close()
        self.listener.close()

    def _pump(self, pair: tuple[socket.socket, socket.socket], ready: list) -> bool:
        client, stub = pair
        for src, dst in ((client, stub), (stub, client)):
            if src in ready:
                data = src.recv(65536)
                if not data:
                    return False
                dst.sendall(data)
                if src is client:
                    self.upstream_bytes += len(data)
        return True


class PtyRelay(_Relay):
    """Two raw pseudo-terminals joined: ``stub_path`` for ``sitl-stub --serial``, ``companion_path`` for
    ``serial://``."""

    def __init__(self) -> None:
        super().__init__()
        self.stub_master, self.stub_slave = os.openpty()
        self.comp_master, self.comp_slave = os.openpty()
        for fd in (self.stub_slave, self.comp_slave):
            tty.setraw(fd)   # before anyone opens them: no echo, no line editing
        self.stub_path, self.companion_path = os.ttyname(self.stub_slave), os.ttyname(self.comp_slave)
        for fd in (self.stub_master, self.comp_master):
            os.set_blocking(fd, False)

    def _run(self) -> None:
        comp = self.comp_master
        while not self._stop.is_set():
            fds = [self.stub_master] + ([comp] if comp is not None else [])
            ready, _, _ = select.select(fds, [], [], 0.05)
            if comp is not None and comp in ready:
                data = self._read(comp)
                self.upstream_bytes += len(data)
                self._write(self.stub_master, data)
            if self.stub_master in ready:
                data = self._read(self.stub_master)
                if comp is not None:
                    self._write(comp, data)
            if comp is not None and self._cut_due():
                self.cuts += 1
                os.close(comp)
                os.close(self.comp_slave)
                comp = self.comp_master = None
        for fd in (self.stub_master, self.stub_slave, self.comp_master, self.comp_slave if comp else None):
            if fd is not None:
                os.close(fd)

    @staticmethod
    def _read(fd: int) -> bytes:
        try:
            return os.read(fd, 65536)
        except (BlockingIOError, OSError):  # EIO while nobody has the other end open
            return b""

    @staticmethod
    def _write(fd: int, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                view = view[os.write(fd, view):]
            except BlockingIOError:
                select.select([], [fd], [], 0.05)
