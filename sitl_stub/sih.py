"""PX4's SIH quadrotor (``sihsim_quadx``) as the stub's plant: four rotors with first-order lag (pure).

SIH (``src/modules/simulation/simulator_sih/sih.cpp``) turns the four motor outputs u_i (0..1, PX4
rotor order: front right, rear left, front left, rear right) into

    T = T_MAX (u0 + u1 + u2 + u3)                          along -z body
    tau = (L_ROLL T_MAX (-u0 + u1 + u2 - u3),  L_PITCH T_MAX (u0 - u1 + u2 - u3),  Q_MAX (u0 + u1 - u2 - u3))

with each u_i lagging its command by SIH_T_TAU (first order), linear drag -KDV v and angular drag
-KDW w. Here T_MAX = max_thrust_n / 4, L = max_torque_nm[0] / (2 T_MAX) (max_torque_nm reports the
largest roll/pitch torque, two rotors at 1 and two at 0), Q_MAX = max_torque_nm[2] / 2. The rigid body,
drag, wind and ground contact are the stub's ``dynamics`` (RK4 on the physics grid).
"""

from __future__ import annotations

from collections import deque
from typing import Callable

from sitl_stub.dynamics import REST_STATE, Quadrotor, State
from sitl_stub.params import VehicleParams

Mixer = Callable[[float, tuple[float, float, float]], list[float]]


class SihQuadrotor(Quadrotor):
    """The SIH plant driven by ``mixer(thrust, torque) -> motor commands`` (PX4's control allocation)."""

    def __init__(self, params: VehicleParams, dt_s: float, mixer: Mixer, delay_steps: int = 0,
                 x0: State = REST_STATE) -> None:
        """``delay_steps``: physics steps between a command and the motors seeing it (SIH reads PX4's
        outputs at its next loop)."""
        super().__init__(params, dt_s, x0)
        self._queue: deque[tuple[float, float, float, float]] = deque([(0.0, 0.0, 0.0, 0.0)] * delay_steps)
        self._mixer = mixer
        self.rotor_max_n = params.max_thrust_n / 4.0
        self.l_roll = params.max_torque_nm[0] / (2.0 * self.rotor_max_n)
        self.l_pitch = params.max_torque_nm[1] / (2.0 * self.rotor_max_n)
        self.q_max = params.max_torque_nm[2] / 2.0
        self.motors = [0.0, 0.0, 0.0, 0.0]  # effective outputs after the lag
        self._cmd_in: tuple[float, float, float, float] | None = None
        self._cmd = [0.0, 0.0, 0.0, 0.0]

    def step(self, thrust: float, u: tuple[float, float, float]) -> None:
        """Advance one step with PX4's collective thrust (0..1) and torque set-points."""
        key = (thrust, u[0], u[1], u[2])
        if self._queue:
            self._queue.append(key)
            key = self._queue.popleft()
        if key != self._cmd_in:
            self._cmd_in = key
            self._cmd = self._mixer(key[0], key[1:]) if any(key) else [0.0, 0.0, 0.0, 0.0]
        a, m = self._lag, self.motors
        for i in range(4):
            m[i] += a * (self._cmd[i] - m[i])
        t = self.rotor_max_n
        self.thrust_n = t * (m[0] + m[1] + m[2] + m[3])
        self.torque_nm = (self.l_roll * t * (-m[0] + m[1] + m[2] - m[3]),
                          self.l_pitch * t * (m[0] - m[1] + m[2] - m[3]),
                          self.q_max * (m[0] + m[1] - m[2] - m[3]))
        self._advance()

    def reset(self, x0: State = REST_STATE) -> None:
        super().reset(x0)
        self.motors = [0.0, 0.0, 0.0, 0.0]
        self._cmd_in = None
        self._queue = deque([(0.0, 0.0, 0.0, 0.0)] * len(self._queue))

