"""A tiny MAVLink autopilot (1/1) on a UDP socket, for tests and benchmarks of the link and recorder.

Not a simulator (that is ``sitl_stub``): it sends HEARTBEAT at 1 Hz of wall time, ATTITUDE and
LOCAL_POSITION_NED at set rates with a vehicle clock running ``speed`` times the wall, answers
COMMAND_LONG (arm/disarm, DO_SET_MODE, SET_MESSAGE_INTERVAL, anything else UNSUPPORTED) and
TIMESYNC, and can inject faults: garbage datagrams, duplicates and reorders with a given
probability, and a number of ACKs to swallow (to exercise retries). It counts what it sent.
"""

from __future__ import annotations

import math
import random
import socket
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from ddpi_mav.link.codec import MavlinkCodec, dialect
from ddpi_mav.link.px4_modes import encode_custom_mode


SENDABLE = ("ATTITUDE", "LOCAL_POSITION_NED", "ATTITUDE_QUATERNION", "SYS_STATUS")


@dataclass
class PeerConfig:
    """What the fake autopilot sends and how badly."""

    gcs: tuple[str, int]
    bind: tuple[str, int] = ("127.0.0.1", 0)
    speed: float = 1.0
    rates_hz: dict[str, float] = field(default_factory=lambda: {"ATTITUDE": 50.0, "LOCAL_POSITION_NED": 30.0})
    fault_ratio: float = 0.0          # per datagram: garbage, duplicate or reorder, each fault_ratio / 3
    drop_acks: int = 0                # swallow the first N command ACKs
    answer_timesync: bool = True
    seed: int = 0
    mavlink1: bool = False
    signing_key: bytes | None = None  # sign output and require signed input (PX4 whitelist allowed)


class FakeAutopilot:
    """Run with ``with FakeAutopilot(PeerConfig(gcs=addr)) as peer:``; ``peer.sent`` counts per message name."""

    def __init__(self, config: PeerConfig) -> None:
        self.config = config
        self.codec = MavlinkCodec(1, 1, signing_key=config.signing_key)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(config.bind)
        self.sock.settimeout(0.002)
        self.address = self.sock.getsockname()
        self.peer = config.gcs
        self.sent: Counter[str] = Counter()
        self.faults: Counter[str] = Counter()
        self.received: Counter[str] = Counter()
        self.armed = False
        self.custom_mode = encode_custom_mode("HOLD")
        self.rates_hz = dict(config.rates_hz)
        self._rng = random.Random(config.seed)
        self._held: bytes | None = None
        self._acks_to_drop = config.drop_acks
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fake-autopilot", daemon=True)
        self._t0 = time.monotonic()

    # -- lifecycle ------------------------------------------------------------------------------
    def start(self) -> FakeAutopilot:
        self._t0 = time.monotonic()
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        self.sock.close()

    def __enter__(self) -> FakeAutopilot:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def boot_s(self) -> float:
        """The fake vehicle's boot time now (s), ``speed`` x wall time since start."""
        return self.boot_at(time.monotonic())

    def boot_at(self, monotonic_s: float) -> float:
        """The fake vehicle's boot time (s) at a ``time.monotonic()`` instant."""
        return (monotonic_s - self._t0) * self.config.speed

    # -- loop -----------------------------------------------------------------------------------
    def _run(self) -> None:
        due: dict[str, float] = {}
        next_hb = 0.0
        while not self._stop.is_set():
            self._receive()
            now = time.monotonic()
            if now >= next_hb:
                self._send_heartbeat()
                next_hb = now + 1.0
            boot = self.boot_s
            for name, rate in list(self.rates_hz.items()):
                if rate <= 0:
                    continue
                period = self.config.speed / rate  # wall seconds between messages
                when = due.setdefault(name, now)
                while when <= now:
                    self._send(self._telemetry(name, boot))
                    when += period
                due[name] = when

    def _telemetry(self, name: str, boot: float) -> Any:
        mav, ms = self.codec.mav, int(boot * 1000)
        if name == "ATTITUDE":
            return mav.attitude_encode(ms, 0.1 * math.sin(boot), 0.05, 0.3, 0.01, -0.02, 0.003)
        if name == "LOCAL_POSITION_NED":
            return mav.local_position_ned_encode(ms, math.cos(boot), math.sin(boot), -2.0, -math.sin(boot),
                                                 math.cos(boot), 0.0)
        if name == "ATTITUDE_QUATERNION":
            return mav.attitude_quaternion_encode(ms, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if name == "SYS_STATUS":
            return mav.sys_status_encode(32, 32, 32, 100, 12000, -1, 80, 0, 0, 0, 0, 0, 0)
        raise ValueError(f"fake autopilot cannot send {name}")

    def _send_heartbeat(self) -> None:
        base = dialect.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (dialect.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        state = dialect.MAV_STATE_ACTIVE if self.armed else dialect.MAV_STATE_STANDBY
        self._send(self.codec.mav.heartbeat_encode(dialect.MAV_TYPE_QUADROTOR, dialect.MAV_AUTOPILOT_PX4, base,
                                                   self.custom_mode, state))

    def _send(self, msg: Any, faults: bool = True) -> None:
        data = self.codec.encode(msg, force_mavlink1=self.config.mavlink1)
        self.sent[msg.get_type()] += 1
        ratio = self.config.fault_ratio if faults else 0.0
        r = self._rng.random()
        if r < ratio / 3:
            self._sendto(bytes(self._rng.getrandbits(8) for _ in range(self._rng.randint(1, 60))))
            self.faults["garbage"] += 1
            self._sendto(data)
        elif r < 2 * ratio / 3:
            self._sendto(data)
            self._sendto(data)
            self.faults["duplicate"] += 1
        elif r < ratio and self._held is None:
            self._held = data  # sent after the next datagram
            self.faults["reorder"] += 1
            return
        else:
            self._sendto(data)
        if self._held is not None:
            held, self._held = self._held, None
            self._sendto(held)

    def _sendto(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.peer)
        except OSError:
            self.faults["send_error"] += 1

    # -- requests -------------------------------------------------------------------------------
    def _receive(self) -> None:
        try:
            data, addr = self.sock.recvfrom(65536)
        except (TimeoutError, socket.timeout, BlockingIOError):
            return
        except OSError:
            return
        self.peer = addr
        for msg in self.codec.feed(data, datagram=True):
            self.received[msg.get_type()] += 1
            if msg.get_type() == "COMMAND_LONG":
                self._command(msg)
            elif msg.get_type() == "TIMESYNC" and msg.tc1 == 0 and self.config.answer_timesync:
                self._send(self.codec.mav.timesync_encode(int(self.boot_s * 1e9), msg.ts1), faults=False)

    def _command(self, msg: Any) -> None:
        result = dialect.MAV_RESULT_ACCEPTED
        if msg.command == dialect.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = round(msg.param1) == 1
        elif msg.command == dialect.MAV_CMD_DO_SET_MODE:
            self.custom_mode = int(msg.param2) << 16 | int(msg.param3) << 24
        elif msg.command == dialect.MAV_CMD_SET_MESSAGE_INTERVAL:
            cls = dialect.mavlink_map.get(int(msg.param1))
            if cls is None or cls.msgname not in SENDABLE:
                result = dialect.MAV_RESULT_FAILED
            else:
                self.rates_hz[cls.msgname] = 1e6 / msg.param2 if msg.param2 > 0 else 0.0
        else:
            result = dialect.MAV_RESULT_UNSUPPORTED
        if self._acks_to_drop > 0:
            self._acks_to_drop -= 1
            return
        hdr = msg.get_header()
        self._send(self.codec.mav.command_ack_encode(msg.command, result, 255, 0, hdr.srcSystem, hdr.srcComponent),
                   faults=False)
        if msg.command in (dialect.MAV_CMD_COMPONENT_ARM_DISARM, dialect.MAV_CMD_DO_SET_MODE):
            self._send_heartbeat()
