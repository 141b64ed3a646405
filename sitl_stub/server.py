"""The stub over UDP (and optionally TCP and a serial tty): one thread runs the engine, paces simulated time and moves datagrams.

    with StubServer(StubConfig(bind=("127.0.0.1", 0), speed=10.0)) as stub:
        host, port = stub.address   # clients send here; the stub answers every peer it hears
        stub.sim_time_s, stub.truth()

Networking (peers, batching, loss) is in ``link``, the TCP/serial streams in ``stream_link``; the vehicle
itself in ``engine``. Everything the vehicle sends goes to every link; it listens on all of them.
"""

from __future__ import annotations

import math
import select
import threading
import time
from dataclasses import dataclass, field
from typing import Mapping

from sitl_stub.clock import Pacer
from sitl_stub.codec import signing_timestamp
from sitl_stub.engine import Engine, Truth
from sitl_stub.link import Address, LinkStats, UdpLink
from sitl_stub.params import ConfigError, VehicleParams
from sitl_stub.stream_link import SerialLink, TcpListenLink
from sitl_stub.telemetry import Home


@dataclass(frozen=True)
class StubConfig:
    """Everything a stub instance needs; see ``sitl_stub/README.md`` for the time modes."""

    bind: Address = ("127.0.0.1", 14580)
    gcs: Address | None = ("127.0.0.1", 14540)
    speed: float = 1.0
    lockstep: bool = False
    lockstep_step_s: float = 0.01
    seed: int = 0
    params: VehicleParams = field(default_factory=VehicleParams)
    physics_rate_hz: float = 500.0
    loss: float = 0.0
    signing_key: bytes | None = None
    param_overrides: Mapping[str, float] = field(default_factory=dict)
    home: Home = field(default_factory=Home)
    heartbeat_hz: float = 1.0
    peer_timeout_s: float = 10.0
    min_wake_s: float = 0.001  # accelerated time: physics runs in batches of at least this much wall time
    tcp: Address | None = None  # also listen for one TCP client here
    serial: str | None = None   # also talk over this tty (opened raw)

    def __post_init__(self) -> None:
        if self.physics_rate_hz not in (500.0, 1000.0):
            raise ConfigError(f"physics rate must be 500 or 1000 Hz (a whole-ms grid), got {self.physics_rate_hz}")
        if not (self.speed > 0 and math.isfinite(self.speed)):
            raise ConfigError(f"speed must be > 0, got {self.speed}")
        steps = self.lockstep_step_s * self.physics_rate_hz
        if not (steps >= 1 and abs(steps - round(steps)) < 1e-6):
            raise ConfigError(f"lockstep step {self.lockstep_step_s} s is not a multiple of the physics step")
        if not 0.0 <= self.loss < 1.0:
            raise ConfigError(f"loss must be in [0, 1), got {self.loss}")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise ConfigError("signing key must be 32 bytes")
        if not self.heartbeat_hz >= 1.0:
            raise ConfigError(f"heartbeat rate must be >= 1 Hz, got {self.heartbeat_hz}")
        if not self.min_wake_s >= 0:
            raise ConfigError(f"min_wake_s must be >= 0, got {self.min_wake_s}")


class StubServer:
    """A PX4-like quadrotor on UDP. ``start()`` runs it in a thread; ``serve_forever()`` in the caller's."""

    def __init__(self, config: StubConfig | None = None) -> None:
        self.config = config or StubConfig()
        c = self.config
        self.engine = Engine(c.params, seed=c.seed, physics_rate_hz=c.physics_rate_hz,
                             param_overrides=c.param_overrides, home=c.home)
        if c.signing_key is not None:
            self.engine.codec.enable_signing(c.signing_key, signing_timestamp(time.time()))
        self.pacer = Pacer(self.engine.dt_s, c.speed)
        self._lockstep_steps = int(round(c.lockstep_step_s * c.physics_rate_hz))
        self._link: UdpLink | None = None
        self._streams: list[TcpListenLink | SerialLink] = []
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._wall0 = 0.0
        self._error: BaseException | None = None
        # Each wake-up costs tens of microseconds of CPU, so accelerated time runs steps in batches
        # (5 steps = 1 ms of wall time at x10); speed 1 wakes every step (2 ms).
        self._batch = max(1, min(self.pacer.max_burst, int(c.min_wake_s * c.speed / self.engine.dt_s)))

    # --- public API ---------------------------------------------------------------------------
    @property
    def address(self) -> Address:
        """(host, port) actually bound."""
        if self._link is None:
            raise RuntimeError("stub not started")
        return self._link.address

    @property
    def tcp_address(self) -> Address | None:
        """(host, port) of the TCP listener (the bound port when 0 was asked for), or None."""
        return next((s.address for s in self._streams if isinstance(s, TcpListenLink)), None)

    @property
    def sim_time_s(self) -> float:
        """Current simulated boot time (s)."""
        return self.engine.step_index * self.engine.dt_s

    def truth(self) -> Truth:
        return self.engine.truth()

    def stats(self) -> dict:
        """Counters: physics steps, set-points, echoes, frames in/out, bad frames, signing rejects, slips."""
        e, c = self.engine.stats, self.engine.codec.stats
        link = self._link.stats if self._link else LinkStats()
        wall = time.monotonic() - self._wall0 if self._wall0 else 0.0
        return {"sim_time_s": self.sim_time_s, "wall_time_s": wall, "steps": e.steps, "setpoints": e.setpoints,
                "echoes": e.echoes, "frames_sent": e.sent, "frames_received": c.frames, "bad_frames": c.bad_frames,
                "unknown_frames": c.unknown, "signature_rejects": c.signature_rejects,
                "rx_datagrams": link.rx_datagrams, "tx_datagrams": link.tx_datagrams,
                "tx_dropped": link.tx_dropped, "slips": self.pacer.slips, "peers": len(self._link.peers) if self._link else 0,
                "streams": {s.kind: {"connects": s.connects, "rx_reads": s.stats.rx_datagrams,
                                     "tx_writes": s.stats.tx_datagrams, "tx_dropped": s.stats.tx_dropped}
                            for s in self._streams},
                "error": repr(self._error) if self._error else None}

    def banner(self) -> str:
        c, (host, port) = self.config, self.address
        gcs = f"{c.gcs[0]}:{c.gcs[1]}" if c.gcs else "nobody"
        mode = f"lockstep {c.lockstep_step_s:g} s per set-point" if c.lockstep else f"speed x{c.speed:g}"
        streams = "".join(f", {s.describe()}" for s in self._streams)
        return (f"sitl-stub: listening on udp {host}:{port}{streams}, sending to {gcs} until a peer is heard; "
                f"sysid 1 compid 1; {mode}; physics {c.physics_rate_hz:g} Hz; "
                f"hover thrust {c.params.hover_thrust:.6f}{'; signing on' if c.signing_key else ''}"
                f"{'; profile px4 (PX4 v1.14 + SIH)' if c.params.profile == 'px4' else ''}")

    def bind(self) -> Address:
        """Bind the socket (idempotent); returns the bound address."""
        if self._link is None:
            c = self.config
            self._link = UdpLink(c.bind, c.gcs, c.loss, c.seed, c.peer_timeout_s)
            try:
                if c.tcp is not None:
                    self._streams.append(TcpListenLink(c.tcp))
                if c.serial is not None:
                    self._streams.append(SerialLink(c.serial))
            except ConfigError:
                self._close_links()
                raise
        return self._link.address

    def start(self) -> "StubServer":
        """Bind and run in a background thread; returns once bound."""
        if self._thread is None:
            self.bind()
            self._thread = threading.Thread(target=self._run_safely, name="sitl-stub", daemon=True)
            self._thread.start()
        return self

    def serve_forever(self) -> None:
        """Bind and run in this thread until ``stop()`` (or KeyboardInterrupt, which propagates)."""
        self.bind()
        try:
            self._run()
        finally:
            self._close()

    def stop(self) -> None:
        """Stop the loop, join the thread and close the socket. Idempotent."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._close()

    def __enter__(self) -> "StubServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # --- loop ---------------------------------------------------------------------------------
    def _close(self) -> None:
        if self._link is not None and (self._thread is None or not self._thread.is_alive()):
            self._close_links()

    def _close_links(self) -> None:
        self._link.close()  # type: ignore[union-attr]
        for stream in self._streams:
            stream.close()

    def _run_safely(self) -> None:
        try:
            self._run()
        except BaseException as exc:  # reported by stats()["error"]; the thread ends quietly
            self._error = exc
        finally:
            self._close()

    def _flush(self, wall_s: float) -> None:
        eng = self.engine
        if eng.outbox:
            self._link.send(eng.outbox, wall_s)  # type: ignore[union-attr]
            for stream in self._streams:
                stream.send(eng.outbox, wall_s)
            eng.outbox = []

    def _lockstep_advance(self) -> None:
        for _ in range(self._lockstep_steps):
            self.engine.step()
        self._flush(time.monotonic())

    def _poll(self) -> None:
        """Handle waiting datagrams; in lockstep each set-point advances simulated time."""
        eng = self.engine
        after = self._lockstep_advance if self.config.lockstep else None
        for stream in self._streams:
            stream.poll(time.monotonic())
            stream.flush()
        for link in (self._link, *self._streams):
            for data, addr in link.recv():  # type: ignore[union-attr]
                wall = time.monotonic()
                eng.unix_time_s = time.time()
                valid, _ = eng.receive(data, after)
                if valid:
                    link.heard(addr, wall)  # type: ignore[union-attr]
                self._flush(wall)

    def _run(self) -> None:
        eng, c = self.engine, self.config
        period = 1.0 / c.heartbeat_hz
        self._wall0 = now = time.monotonic()
        self.pacer.start(now, eng.step_index)
        next_beat = now
        sock = self._link.sock  # type: ignore[union-attr]
        while not self._stop.is_set():
            self._poll()
            now = time.monotonic()
            if not c.lockstep:
                n = self.pacer.due(now, eng.step_index)
                if n >= self._batch:
                    eng.unix_time_s = time.time()
                    for k in range(n):
                        eng.step()
                        if k + 1 < n:
                            self._poll()
                    self._flush(now)
            now = time.monotonic()
            if now >= next_beat:
                eng.heartbeat()
                self._flush(now)
                next_beat = next_beat + period if next_beat + period > now else now + period
            timeout = min(next_beat - now, 0.05)
            if not c.lockstep:
                timeout = min(timeout, self.pacer.wall_of(eng.step_index + self._batch) - now)
            if timeout > 0:
                select.select([sock, *(fd for s in self._streams for fd in s.fds())], [], [], timeout)
