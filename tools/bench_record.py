"""Benchmark of the recorder: sustained messages/s recorded with zero loss, CPU microseconds per message.

A synthetic PX4-like sender (subprocess; one MAVLink 2 frame per datagram: ATTITUDE,
ATTITUDE_QUATERNION and LOCAL_POSITION_NED in turn, a HEARTBEAT each second) feeds, on loopback,
one of two receivers (each a subprocess writing the same MCAP flight log):

* ``ddpi``: ``Vehicle`` (asyncio UDP, MavlinkCodec) -> ``TelemetryLogger`` -> ``FlightLogWriter``;
* ``mavutil``: a plain ``pymavlink.mavutil`` ``recv_msg()`` loop -> ``msg.to_dict()`` -> ``json.dumps``
  -> ``mcap.Writer`` (same topics, JSON and JSON Schema).

For each offered rate the receiver's CPU time over the run and the messages it logged are
measured; the "sustained" figure is the highest offered rate logged with zero loss.

    python tools/bench_record.py [--seconds 3] [--rates 2000 5000 10000 20000 30000]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IDLE_END_S = 1.0
REFERENCE_RATE = 5000.0  # offered msgs/s at which CPU per message is compared  # a receiver stops after this long without datagrams (once it got some)


# -- sender -------------------------------------------------------------------------------------
def _sender(port: int, rate: float, seconds: float) -> dict:
    sys.path.insert(0, str(ROOT))
    from ddpi_mav.link.codec import MavlinkCodec

    codec = MavlinkCodec(1, 1)
    mav = codec.mav
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    dest = ("127.0.0.1", port)
    sent, t0 = 0, time.monotonic()
    next_hb = t0
    while True:
        now = time.monotonic()
        elapsed = now - t0
        if elapsed >= seconds:
            break
        if now >= next_hb:
            sock.sendto(codec.encode(mav.heartbeat_encode(2, 12, 29, 50593792, 3)), dest)
            sent += 1
            next_hb += 1.0
        due = int(elapsed * rate)
        while sent < due:
            ms = int((time.monotonic() - t0) * 1000)
            k = sent % 3
            if k == 0:
                msg = mav.attitude_encode(ms, 0.01, -0.02, 0.3, 0.001, 0.002, 0.003)
            elif k == 1:
                msg = mav.attitude_quaternion_encode(ms, 1.0, 0.0, 0.0, 0.0, 0.001, 0.002, 0.003)
            else:
                msg = mav.local_position_ned_encode(ms, 1.0, 2.0, -3.0, 0.1, 0.2, 0.3)
            sock.sendto(codec.encode(msg), dest)
            sent += 1
        time.sleep(0.0005)
    return {"sent": sent, "seconds": time.monotonic() - t0}


# -- receivers ----------------------------------------------------------------------------------
def _receiver_ddpi(port: int, out: str) -> dict:
    sys.path.insert(0, str(ROOT))
    from ddpi_mav.flightlog.writer import FlightLogWriter
    from ddpi_mav.link.vehicle import Vehicle
    from ddpi_mav.recorder import TelemetryLogger

    async def main() -> dict:
        vehicle = Vehicle(f"udpin://127.0.0.1:{port}", passive=True)
        with FlightLogWriter(out) as log:
            await vehicle.open()
            logger = TelemetryLogger(vehicle, log).start()
            print("ready", flush=True)
            count = lambda: vehicle.loss_stats()["datagrams"]  # noqa: E731
            while count() == 0:
                await asyncio.sleep(0.001)
            cpu0 = time.process_time()
            seen, last_change = count(), time.monotonic()
            while time.monotonic() - last_change < IDLE_END_S:
                await asyncio.sleep(0.05)
                if count() != seen:
                    seen, last_change = count(), time.monotonic()
            await logger.stop()
            await vehicle.close()
            stats = vehicle.loss_stats()
            logged = logger.written
        return {"logged": logged, "cpu_s": time.process_time() - cpu0, "bad_frames": stats["bad_frames"],
                "lost_seq": stats["total"]["lost"]}

    return asyncio.run(main())


def _receiver_mavutil(port: int, out: str) -> dict:
    from mcap.writer import Writer
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=245, source_component=190)
    channels: dict[str, int] = {}
    logged, cpu0 = 0, None
    with open(out, "wb") as f:
        writer = Writer(f)
        writer.start()
        print("ready", flush=True)
        while True:
            msg = conn.recv_match(blocking=True, timeout=IDLE_END_S)  # the idiomatic blocking loop
            if msg is None:
                if cpu0 is not None:
                    break
                continue
            if cpu0 is None:
                cpu0 = time.process_time()
            kind = msg.get_type()
            if kind == "BAD_DATA" or kind.startswith("UNKNOWN"):
                continue
            d = msg.to_dict()
            d.pop("mavpackettype", None)
            tb = d.get("time_boot_ms")
            d["t_boot_s"] = tb / 1000.0 if tb is not None else None
            channel = channels.get(kind)
            if channel is None:
                schema = {"title": f"mavlink.{kind}", "type": "object",
                          "properties": {k: {} for k in d}}
                sid = writer.register_schema(f"mavlink.{kind}", "jsonschema", json.dumps(schema).encode())
                channel = channels[kind] = writer.register_channel(f"/vehicle/{kind.lower()}", "json", sid)
            t_ns = time.time_ns()
            writer.add_message(channel, t_ns, json.dumps(d).encode(), int((tb or 0) * 1e6))
            logged += 1
        writer.finish()
    return {"logged": logged, "cpu_s": time.process_time() - (cpu0 or 0.0), "bad_frames": None, "lost_seq": None}


# -- orchestration ------------------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _role(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, __file__, "--role", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def trial(receiver: str, rate: float, seconds: float, tmp: Path) -> dict:
    """One run: offered ``rate`` msgs/s for ``seconds`` into ``receiver``; counts, loss and CPU per message."""
    port, out = _free_port(), tmp / f"bench_{receiver}_{int(rate)}.mcap"
    rx = _role(receiver, str(port), str(out))
    assert rx.stdout is not None
    if rx.stdout.readline().strip() != "ready":
        raise RuntimeError(f"{receiver} receiver failed: {rx.communicate()[1][-500:]}")
    tx = _role("sender", str(port), str(rate), str(seconds))
    tx_out, tx_err = tx.communicate(timeout=seconds + 60)
    rx_out, rx_err = rx.communicate(timeout=seconds + 60)
    if tx.returncode or rx.returncode:
        raise RuntimeError(f"bench role failed: {tx_err[-500:]} {rx_err[-500:]}")
    sent = json.loads(tx_out.splitlines()[-1])
    got = json.loads(rx_out.splitlines()[-1])
    out.unlink(missing_ok=True)
    logged = got["logged"]
    return {"receiver": receiver, "offered_rate": rate, "achieved_rate": sent["sent"] / sent["seconds"],
            "sent": sent["sent"], "logged": logged, "lost": sent["sent"] - logged,
            "cpu_us_per_msg": 1e6 * got["cpu_s"] / max(logged, 1),
            "cpu_fraction": got["cpu_s"] / sent["seconds"], "bad_frames": got["bad_frames"]}


def run(seconds: float = 3.0, rates: tuple[float, ...] = (2000, 5000, 10000, 20000, 30000),
        receivers: tuple[str, ...] = ("ddpi", "mavutil"), tmp: str | Path | None = None) -> dict:
    """All trials and the summary figures: sustained zero-loss rate and CPU us/msg per receiver, ratios."""
    import tempfile

    tmp_dir = Path(tmp) if tmp else Path(tempfile.mkdtemp(prefix="bench_record_"))
    trials = [trial(r, rate, seconds, tmp_dir) for r in receivers for rate in rates]
    reference = REFERENCE_RATE if REFERENCE_RATE in rates else min(rates)
    summary: dict[str, dict] = {}
    for r in receivers:
        mine = [t for t in trials if t["receiver"] == r]
        clean = [t["achieved_rate"] for t in mine if t["lost"] == 0]
        at_ref = next(t for t in mine if t["offered_rate"] == reference)
        summary[r] = {"sustained_zero_loss_msgs_s": max(clean) if clean else 0.0,
                      "reference_rate": reference, "cpu_us_per_msg": at_ref["cpu_us_per_msg"],
                      "lost_at_reference": at_ref["lost"],
                      "cpu_us_per_msg_by_rate": {t["offered_rate"]: t["cpu_us_per_msg"] for t in mine}}
    out: dict = {"seconds": seconds, "trials": trials, "summary": summary}
    if "ddpi" in summary and "mavutil" in summary:
        d, m = summary["ddpi"], summary["mavutil"]
        out["cpu_ratio_mavutil_over_ddpi"] = m["cpu_us_per_msg"] / d["cpu_us_per_msg"]
        out["rate_ratio_ddpi_over_mavutil"] = (d["sustained_zero_loss_msgs_s"] / m["sustained_zero_loss_msgs_s"]
                                               if m["sustained_zero_loss_msgs_s"] else None)
    return out


def _main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--role", nargs="+", help=argparse.SUPPRESS)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--rates", type=float, nargs="+", default=[2000, 5000, 10000, 20000, 30000])
    parser.add_argument("--receivers", nargs="+", default=["ddpi", "mavutil"])
    args = parser.parse_args()
    if args.role:
        role, *rest = args.role
        if role == "sender":
            result = _sender(int(rest[0]), float(rest[1]), float(rest[2]))
        elif role == "ddpi":
            result = _receiver_ddpi(int(rest[0]), rest[1])
        else:
            result = _receiver_mavutil(int(rest[0]), rest[1])
        print(json.dumps(result), flush=True)
        return
    figures = run(args.seconds, tuple(args.rates), tuple(args.receivers))
    for t in figures["trials"]:
        print(f"{t['receiver']:>8} offered {t['offered_rate']:>7.0f}/s achieved {t['achieved_rate']:>8.0f}/s "
              f"logged {t['logged']:>7}/{t['sent']:<7} lost {t['lost']:>5}  {t['cpu_us_per_msg']:6.1f} us/msg "
              f"({100 * t['cpu_fraction']:.0f} % of a core)")
    for r, s in figures["summary"].items():
        print(f"{r}: sustained zero-loss {s['sustained_zero_loss_msgs_s']:.0f} msgs/s; "
              f"{s['cpu_us_per_msg']:.1f} CPU us/msg at {s['reference_rate']:.0f} msgs/s "
              f"(lost {s['lost_at_reference']})")
    if "cpu_ratio_mavutil_over_ddpi" in figures:
        ratio = figures["rate_ratio_ddpi_over_mavutil"]
        print(f"ratio mavutil/ddpi CPU per message: {figures['cpu_ratio_mavutil_over_ddpi']:.2f}; "
              f"ddpi/mavutil sustained zero-loss rate: {'inf (mavutil lost messages at every rate)' if ratio is None else f'{ratio:.2f}'}")


if __name__ == "__main__":
    os.environ.setdefault("PYTHONPATH", str(ROOT))
    _main()
