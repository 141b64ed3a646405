"""The simulated vehicle as a sans-I/O engine: MAVLink datagrams in, MAVLink datagrams out.

``receive(datagram)`` handles messages at the current simulated time; ``step()`` advances one physics
step (autopilot, plant, then the telemetry due at the new time). Encoded frames collect in ``outbox``.
Wall-clock work (heartbeat timing, sockets, pacing) belongs to the server.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable, Mapping

from pymavlink.dialects.v20 import common as mavlink2

from sitl_stub import handlers, profiles, statustext
from sitl_stub.autopilot import HEARTBEAT, StatusText
from sitl_stub.codec import Codec
from sitl_stub.handler_context import EngineStats, Stream
from sitl_stub.modes import Mode
from sitl_stub.onboard_control import Actuation
from sitl_stub.params import VehicleParams
from sitl_stub.setpoints import ActuatorTarget, Applied, AttitudeTarget
from sitl_stub.telemetry import STREAMS, Home, Observation, Status, ms, us

ID_ATTITUDE_TARGET = mavlink2.MAVLINK_MSG_ID_ATTITUDE_TARGET
ID_ACTUATOR_CONTROL_TARGET = mavlink2.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET
ID_POSITION_TARGET_LOCAL_NED = mavlink2.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED
SETPOINT_STREAMS = {ID_ATTITUDE_TARGET: 10.0, ID_ACTUATOR_CONTROL_TARGET: 10.0, ID_POSITION_TARGET_LOCAL_NED: 10.0}
EPS_S = 1e-9


@dataclass(frozen=True)
class Truth:
    """True vehicle state at ``t_boot_s`` (no noise) and the autopilot's view of it."""

    t_boot_s: float
    p_ned_m: tuple[float, float, float]
    v_ned_m_s: tuple[float, float, float]
    q_wxyz: tuple[float, float, float, float]
    omega_frd_rad_s: tuple[float, float, float]
    mode: str
    armed: bool
    landed: bool
    thrust: float
    torque: tuple[float, float, float]


def next_multiple(t_s: float, interval_s: float) -> float:
    """First multiple of ``interval_s`` strictly after ``t_s``: streams keep their phase on the boot clock."""
    return (math.floor(t_s / interval_s + 1e-6) + 1) * interval_s


class Engine:
    """Plant + autopilot + MAVLink protocol at simulated time ``t_s = step_index * dt_s``."""

    def __init__(self, vehicle: VehicleParams = VehicleParams(), *, seed: int = 0, physics_rate_hz: float = 500.0,
                 param_overrides: Mapping[str, float] | None = None, home: Home = Home(),
                 sysid: int = 1, compid: int = 1) -> None:
        self.vehicle = vehicle
        self.dt_s = 1.0 / physics_rate_hz
        self.sysid, self.compid = sysid, compid
        self.home = home
        self.parts = profiles.build(vehicle, seed, self.dt_s, physics_rate_hz, param_overrides)
        self.params, self.plant, self.autopilot = self.parts.params, self.parts.plant, self.parts.autopilot
        self.sensors = self.parts.sensors
        self.codec = Codec(sysid, compid)
        self.mav = self.codec.mav
        self.step_index = 0
        self.outbox: list[bytes] = []
        self.stats = EngineStats()
        self.unix_time_s = 0.0  # set by the server before each call (SYSTEM_TIME only)
        self.streams: dict[int, Stream] = {}
        for msg_id in list(STREAMS) + list(SETPOINT_STREAMS):
            iv = self.default_interval_s(msg_id)
            self.streams[msg_id] = Stream(iv, iv if iv else math.inf)
        self._next_any_s = 0.0
        self._act = Actuation()
        self._act_t_s = 0.0
        self._obs: Observation | None = None
        self._snapshot = (0, self.plant.x, self.plant.landed, self._act)
        self._text_ids = statustext.TextIds()

    @property
    def t_s(self) -> float:
        return self.step_index * self.dt_s

    # --- output -------------------------------------------------------------------------------
    def send(self, msg) -> None:
        """Encode ``msg`` into the outbox."""
        self.outbox.append(self.codec.encode(msg))
        self.stats.sent += 1

    def heartbeat_msg(self):
        ap = self.autopilot
        return self.mav.heartbeat_encode(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, ap.base_mode,
                                         ap.mode.custom_mode, ap.system_status, 3)

    def heartbeat(self) -> None:
        self.send(self.heartbeat_msg())

    def drain_events(self) -> bool:
        """Send queued status texts; True if a heartbeat is due now (mode or arming changed)."""
        beat = False
        for ev in self.autopilot.events:
            if ev == HEARTBEAT:
                beat = True
            elif isinstance(ev, StatusText):
                for c in statustext.split(ev.severity, ev.text, self._text_ids.take()):
                    self.send(self.mav.statustext_encode(c.severity, c.text, c.id, c.chunk_seq))
        self.autopilot.events.clear()
        if beat:
            self.heartbeat()
        return beat

    # --- input --------------------------------------------------------------------------------
    def receive(self, datagram: bytes, after_setpoint: Callable[[], None] | None = None) -> tuple[int, int]:
        """Handle one datagram; returns (valid frames from a peer, set-points accepted).

        ``after_setpoint`` runs after each accepted set-point (lockstep advances time there)."""
        valid = setpoints = 0
        for msg in self.codec.decode(datagram):
            if msg.get_srcSystem() == self.sysid and msg.get_srcComponent() == self.compid:
                continue  # our own frames echoed back
            if msg.get_srcSystem() != 0:
                valid += 1
            n = handlers.dispatch(self, msg)
            self.drain_events()
            if n:
                setpoints += n
                if after_setpoint is not None:
                    after_setpoint()
        return valid, setpoints

    # --- simulation ---------------------------------------------------------------------------
    def step(self) -> None:
        """One physics step from t to t + dt, then the telemetry due at t + dt."""
        t = self.t_s
        parts = self.parts
        if parts.control_steps == 1 or self.step_index % parts.control_steps == 0:
            x = parts.sensors.control_state(self.plant.x, t, self.plant.landed) if parts.estimates else self.plant.x
            act = self.autopilot.update(x, self.plant.landed, t)
            self._act_t_s = t
        else:  # between the autopilot's loop ticks its outputs hold
            act = dataclasses.replace(self._act, applied=None)
        self._act = act
        self.drain_events()  # a mode change shows in a heartbeat before anything sent in the new mode
        self._setpoint_streams(act, t)
        self.plant.step(act.thrust, act.torque)
        self.step_index += 1
        self.stats.steps += 1
        self._obs = None
        self._snapshot = (self.step_index, self.plant.x, self.plant.landed, act)
        if self.t_s + EPS_S >= self._next_any_s:
            self._telemetry(self.t_s)

    def observation(self) -> Observation:
        """Published (noisy) state at the current time, computed once per step."""
        if self._obs is None:
            self._obs = self.sensors.observe(self.plant.x, self.t_s)
        return self._obs

    def status(self) -> Status:
        ap = self.autopilot
        return Status(ap.landed_state(self.plant.landed), self._act.thrust, self.unix_time_s, ap.prearm_ok,
                      ap.preflight.remaining_pct, ap.preflight.voltage_mv)

    def build(self, msg_id: int):
        """A message of ``msg_id`` for the current time, or None if the stub cannot produce it."""
        if msg_id in STREAMS:
            return STREAMS[msg_id][1](self.mav, self.observation(), self.home, self.status())
        if msg_id == ID_ATTITUDE_TARGET:
            t = self._act_t_s if self.parts.periodic_attitude_target else self.t_s
            return self._attitude_target(t, self._act.q_sp, self._act.rates_sp, self._act.thrust, 0)
        if msg_id == ID_ACTUATOR_CONTROL_TARGET:
            a = self._act
            return self._actuator_target(self.t_s, (*a.torque, a.thrust))
        if msg_id == ID_POSITION_TARGET_LOCAL_NED:
            p = self._act.p_sp or (math.nan,) * 3
            return self.mav.position_target_local_ned_encode(ms(self.t_s), 1, 0b110111111000, *p, *(0.0,) * 6,
                                                             math.nan, math.nan)
        return handlers.build_extra(self, msg_id)

    def _telemetry(self, t: float) -> None:
        nxt = math.inf
        for msg_id, st in self.streams.items():
            if st.interval_s is None or msg_id in SETPOINT_STREAMS:
                continue
            if t + EPS_S >= st.next_due_s:
                self.send(self.build(msg_id))
                st.next_due_s = next_multiple(t, st.interval_s)
            nxt = min(nxt, st.next_due_s)
        self._next_any_s = nxt

    def _setpoint_streams(self, act: Actuation, t: float) -> None:
        """ATTITUDE_TARGET / ACTUATOR_CONTROL_TARGET: one echo per applied offboard set-point (rate-limited by
        the interval) stamped with its effect time; otherwise periodic from the onboard controllers (armed)."""
        target = self.autopilot.active_target if self.autopilot.mode is Mode.OFFBOARD else None
        for msg_id, kind in ((ID_ATTITUDE_TARGET, AttitudeTarget), (ID_ACTUATOR_CONTROL_TARGET, ActuatorTarget)):
            st = self.streams[msg_id]
            if st.interval_s is None:
                continue
            if isinstance(target, kind) and not (kind is AttitudeTarget and self.parts.periodic_attitude_target):
                if act.applied is not None and t - st.last_sent_s + EPS_S >= st.interval_s:
                    self._echo(act.applied)
                    st.last_sent_s = t
            elif self.autopilot.armed and t + EPS_S >= st.next_due_s and not (
                    kind is AttitudeTarget and isinstance(target, ActuatorTarget)):
                self.send(self.build(msg_id))
                st.next_due_s = next_multiple(t, st.interval_s)
        st = self.streams[ID_POSITION_TARGET_LOCAL_NED]
        if st.interval_s is not None and act.p_sp is not None and t + EPS_S >= st.next_due_s:
            self.send(self.build(ID_POSITION_TARGET_LOCAL_NED))
            st.next_due_s = next_multiple(t, st.interval_s)

    def _echo(self, applied: Applied) -> None:
        tg = applied.target
        self.stats.echoes += 1
        if isinstance(tg, AttitudeTarget):
            self.send(self._attitude_target(applied.t_s, tg.q_wxyz, tg.body_rates_rad_s, tg.thrust, tg.type_mask))
        elif isinstance(tg, ActuatorTarget):
            self.send(self._actuator_target(applied.t_s, tg.controls))

    def _attitude_target(self, t: float, q, rates, thrust, type_mask: int):
        q = q if q is not None else (1.0, 0.0, 0.0, 0.0)
        r = [v if v is not None and math.isfinite(v) else 0.0 for v in (rates or (0.0, 0.0, 0.0))]
        return self.mav.attitude_target_encode(ms(t), type_mask, q, r[0], r[1], r[2], thrust or 0.0)

    def _actuator_target(self, t: float, controls):
        return self.mav.actuator_control_target_encode(us(t), 0, [*controls, 0.0, 0.0, 0.0, 0.0])

    # --- message intervals --------------------------------------------------------------------
    def default_interval_s(self, msg_id: int) -> float | None:
        hz = STREAMS[msg_id][0] if msg_id in STREAMS else SETPOINT_STREAMS.get(msg_id)
        return None if not hz else 1.0 / hz

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL: -1 off, 0 default, else microseconds (floored at one physics step)."""
        st = self.streams.get(msg_id)
        if st is None or not math.isfinite(interval_us):
            return False
        if interval_us < 0:
            st.interval_s = None
        elif interval_us == 0:
            st.interval_s = self.default_interval_s(msg_id)
        else:
            st.interval_s = max(interval_us * 1e-6, self.parts.min_interval_s.get(msg_id, self.dt_s * self.parts.control_steps))
        st.next_due_s = next_multiple(self.t_s, st.interval_s) if st.interval_s else math.inf
        st.last_sent_s = -math.inf
        self._next_any_s = min(self._next_any_s, st.next_due_s)
        return True

    def truth(self) -> Truth:
        """Consistent snapshot of the last step (safe to call from another thread)."""
        k, x, landed, a = self._snapshot
        ap = self.autopilot
        return Truth(k * self.dt_s, tuple(x[0:3]), tuple(x[3:6]), tuple(x[6:10]), tuple(x[10:13]),  # type: ignore[arg-type]
                     ap.mode.name, ap.armed, landed, a.thrust, a.torque)
