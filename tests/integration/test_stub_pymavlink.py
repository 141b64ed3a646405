"""An unchanged pymavlink ``mavutil`` script flies the stub (in a subprocess: mavutil edits os.environ).

mavutil talks MAVLink 1 until it hears MAVLink 2, addresses commands to compid 0 and names PX4 Hold LOITER.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from sitl_stub.server import StubConfig, StubServer

pytestmark = pytest.mark.timeout(60)
ROOT = Path(__file__).resolve().parents[2]
SCRIPT = r"""
import json, sys, time
from pymavlink import mavutil
m = mavutil.mavlink_connection("udpin:127.0.0.1:%d", source_system=255)
m.wait_heartbeat(timeout=10)
out = {"first_mode": m.flightmode, "target": [m.target_system, m.target_component]}
def until(pred, timeout=10):
    end = time.time() + timeout
    while time.time() < end:
        msg = m.recv_match(blocking=True, timeout=0.2)
        if msg is not None and pred(msg):
            return msg
    raise SystemExit("timeout")
m.arducopter_arm()
until(lambda msg: msg.get_type() == "HEARTBEAT" and m.motors_armed())
out["armed"] = bool(m.motors_armed())
m.set_mode("TAKEOFF")
out["ack"] = until(lambda msg: msg.get_type() == "COMMAND_ACK" and msg.command == 176).result
until(lambda msg: msg.get_type() == "HEARTBEAT" and m.flightmode == "TAKEOFF")
until(lambda msg: msg.get_type() == "HEARTBEAT" and m.flightmode == "LOITER", timeout=20)
out["relative_alt_m"] = until(lambda msg: msg.get_type() == "GLOBAL_POSITION_INT").relative_alt / 1000
m.param_fetch_one("MIS_TAKEOFF_ALT")
out["takeoff_alt"] = until(lambda msg: msg.get_type() == "PARAM_VALUE").param_value
m.mav.param_request_list_send(m.target_system, m.target_component)
values = {}
first = until(lambda msg: msg.get_type() == "PARAM_VALUE")
values[first.param_id] = first.param_value
while len(values) < first.param_count:
    p = until(lambda msg: msg.get_type() == "PARAM_VALUE")
    values[p.param_id] = p.param_value
out["param_count"] = first.param_count
out["hover"] = values["MPC_THR_HOVER"]
print(json.dumps(out))
"""


def test_mavutil_script_arms_takes_off_and_reads_parameters():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    stub = StubServer(StubConfig(bind=("127.0.0.1", 0), gcs=("127.0.0.1", port), speed=5.0)).start()
    try:
        proc = subprocess.run([sys.executable, "-c", SCRIPT % port], cwd=ROOT, capture_output=True, text=True,
                              timeout=50)
    finally:
        stub.stop()
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["first_mode"] == "LOITER" and out["target"] == [1, 0]
    assert out["armed"] is True and out["ack"] == 0
    assert out["relative_alt_m"] == pytest.approx(2.5, abs=0.15) and out["takeoff_alt"] == pytest.approx(2.5)
    assert out["param_count"] > 40 and out["hover"] == pytest.approx(2 * 9.80665 / 39.2, rel=1e-6)
