"""UDP transport of the stub: bound socket, peers, datagram batching and simulated outgoing loss.

Before any peer is heard everything goes to ``gcs`` (PX4 SITL: bind 14580, send to 14540); after
that the stub replies to every peer heard in the last ``peer_timeout_s`` of wall time (the most
recent one is never dropped). Frames sent together are packed into datagrams of <= 1400 bytes.
"""

from __future__ import annotations

import random
import socket
from dataclasses import dataclass

from sitl_stub.params import ConfigError

Address = tuple[str, int]
MAX_DATAGRAM = 1400
RECV_BATCH = 256  # datagrams handled per poll before the loop steps physics again


@dataclass
class LinkStats:
    rx_datagrams: int = 0
    tx_datagrams: int = 0
    tx_dropped: int = 0  # by the configured loss
    tx_errors: int = 0


class UdpLink:
    """Bound UDP socket, peer book-keeping, batching and simulated outgoing loss."""

    def __init__(self, bind: Address, gcs: Address | None, loss: float, seed: int, peer_timeout_s: float) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(bind)
        except OSError as exc:
            self.sock.close()
            raise ConfigError(f"cannot bind UDP {bind[0]}:{bind[1]}: {exc}") from exc
        self.sock.setblocking(False)
        self.address: Address = self.sock.getsockname()[:2]
        self.gcs = gcs
        self.loss = loss
        self._rng = random.Random(seed ^ 0x5EED)
        self.peer_timeout_s = peer_timeout_s
        self.peers: dict[Address, float] = {}
        self.stats = LinkStats()

    def recv(self, limit: int = RECV_BATCH) -> list[tuple[bytes, Address]]:
        """Datagrams waiting in the socket (non-blocking)."""
        out = []
        for _ in range(limit):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ICMP port unreachable reported on the next call
                continue
            out.append((data, addr[:2]))
        self.stats.rx_datagrams += len(out)
        return out

    def heard(self, addr: Address, wall_s: float) -> None:
        self.peers[addr] = wall_s

    def destinations(self, wall_s: float) -> list[Address]:
        if not self.peers:
            return [self.gcs] if self.gcs else []
        latest = max(self.peers, key=self.peers.__getitem__)
        for addr in [a for a, t in self.peers.items() if wall_s - t > self.peer_timeout_s and a != latest]:
            del self.peers[addr]
        return list(self.peers)

    def send(self, frames: list[bytes], wall_s: float) -> None:
        """Send frames (batched) to every destination, dropping a fraction ``loss`` of datagrams."""
        if not frames:
            return
        datagrams, cur = [], b""
        for f in frames:
            if cur and len(cur) + len(f) > MAX_DATAGRAM:
                datagrams.append(cur)
                cur = b""
            cur += f
        datagrams.append(cur)
        for addr in self.destinations(wall_s):
            for d in datagrams:
                if self.loss and self._rng.random() < self.loss:
                    self.stats.tx_dropped += 1
                    continue
                try:
                    self.sock.sendto(d, addr)
                    self.stats.tx_datagrams += 1
                except OSError:
                    self.stats.tx_errors += 1

    def close(self) -> None:
        self.sock.close()
