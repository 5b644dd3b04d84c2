"""A speed-controlled motor: rotor inertia, PI speed controller, symmetric torque limit with anti-windup.

With e = speed_command - speed (rad/s) and z the controller's integral of e
(rad), the unsaturated law and the rotor are

    u = kp * e + ki * z                  (N m)
    J dw/dt = T - load_torque,  T = u,   dz/dt = e,   d(angle)/dt = w

where ``load_torque`` (N m) is what the driven machine takes from the shaft
(the gearbox's sun torque).  The torque is limited to |T| <= T_max.
Anti-windup is the conditioning technique (Hanus, Kinnaert & Henrotte 1987):
while the limit holds, the integrator state is kept at the value that puts
the unsaturated law exactly on the limit, z = (+-T_max - kp e)/ki, so the
controller leaves the limit without delay or overshoot of the integrator.
Whenever the law lies beyond the limit at the start of a step (a start from
rest, a new command), the integrator is first moved onto the limit.

Both phases are integrated exactly for inputs held over a step:

* unsaturated, (w, z, angle) is a linear system with constant inputs: its
  exact discretisation is the matrix exponential of the augmented system
  (cached per step length);
* saturated, the acceleration a = (+-T_max - load_torque)/J is constant:
  w is linear, the angle quadratic, and the controller leaves the limit at
  the instant, given in closed form, when the unsaturated law would start
  to move inward (s * (ki e - kp a) falls to 0, s the limit's sign);
* the instant the unsaturated torque reaches the limit is located by root
  finding on the exact solution (brentq): u(t) is a sum of exponentials
  whose derivative has at most one zero in an interval shorter than half its
  oscillation period, so checking each such piece's ends and its one extremum
  finds every crossing.

docs/drivetrain.md, 'Motor'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._component import Component, check_parameters


__all__ = ["Motor", "MotorOutputs", "MOTOR_DEFAULTS"]

#: Default parameters (SI): a 35 kW class motor for the paper's sun speed and
#: torque, tuned for the 1 ms Jacobi drivetrain (docs/drivetrain.md, 'Defaults').
MOTOR_DEFAULTS = {
    "rotor_inertia": 0.2,
    "speed_gain": 8.0,
    "integral_gain": 40.0,
    "torque_limit": 300.0,
    "initial_speed": 0.0,
}
_LIMIT_TOLERANCE = 1e-12  # relative: |u| within this of T_max counts as on the limit
_MAX_PHASES = 64  # saturated and unsaturated phases in one step at the most


@dataclass(frozen=True)
class MotorOutputs:
    """The motor's outputs at the state's time.

    Attributes
    ----------
    speed : float
        Rotor speed (rad/s).
    angle : float
        Rotor angle (rad) from the start.
    torque : float
        Electromagnetic torque (N m), positive when it drives forward.
    saturated : bool
        The torque is at its limit.
    """

    speed: float
    angle: float
    torque: float
    saturated: bool


class Motor(Component):
    """Rotor inertia with a PI speed controller and a symmetric torque limit, integrated exactly.

    Parameters
    ----------
    rotor_inertia : float
        J_m (kg m^2), > 0.
    speed_gain : float
        Proportional gain kp (N m s/rad), >= 0.
    integral_gain : float
        Integral gain ki (N m/rad), > 0.
    torque_limit : float
        T_max (N m), > 0: the torque stays in [-T_max, T_max].
    initial_speed : float
        Speed at the start (rad/s); the integrator starts at 0.
    start_time : float
        Time of the initial state (s).

    Raises
    ------
    ConfigError
        Listing every parameter that breaks its rule.
    """

    NAME = "Motor"

    def __init__(self, rotor_inertia: float = MOTOR_DEFAULTS["rotor_inertia"],
                 speed_gain: float = MOTOR_DEFAULTS["speed_gain"],
                 integral_gain: float = MOTOR_DEFAULTS["integral_gain"],
                 torque_limit: float = MOTOR_DEFAULTS["torque_limit"],
                 initial_speed: float = MOTOR_DEFAULTS["initial_speed"], *, start_time: float = 0.0):
        check_parameters([
            ("rotor_inertia", rotor_inertia, dict(positive=True)),
            ("speed_gain", speed_gain, dict(nonnegative=True)),
            ("integral_gain", integral_gain, dict(positive=True)),
            ("torque_limit", torque_limit, dict(positive=True)),
            ("initial_speed", initial_speed, {}),
            ("start_time", start_time, {}),
        ])
        super().__init__(start_time)
        self.rotor_inertia, self.speed_gain = float(rotor_inertia), float(speed_gain)
        self.integral_gain, self.torque_limit = float(integral_gain), float(torque_limit)
        self._speed, self._angle, self._integral = float(initial_speed), 0.0, 0.0
        self._command = 0.0  # the last step's speed command (rad/s): the torque output's
        J, kp, ki = self.rotor_inertia, self.speed_gain, self.integral_gain
        # x = (w, z, angle), v = (speed_command, load_torque): x' = A x + B v
        self._augmented = np.array([
            [-kp / J, ki / J, 0.0, kp / J, -1.0 / J],
            [-1.0, 0.0, 0.0, 1.0, 0.0],
            [1.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0],
        ])
        self._transitions: dict[float, np.ndarray] = {}
        # Half the oscillation period of J s^2 + kp s + ki (s), inf if not oscillatory:
        # u' has at most one zero in a piece this long (module docstring).
        discriminant = kp * kp - 4.0 * J * ki
        self._piece = math.inf if discriminant >= 0 else 0.5 * math.pi / (math.sqrt(-discriminant) / (2.0 * J))

    # -- outputs ---------------------------------------------------------------------------------------
    def _law(self, speed: float, integral: float, command: float) -> float:
        return self.speed_gain * (command - speed) + self.integral_gain * integral

    def _torque(self, speed: float, integral: float, command: float) -> float:
        return min(max(self._law(speed, integral, command), -self.torque_limit), self.torque_limit)

    def outputs(self, speed_command: float | None = None) -> MotorOutputs:
        """The outputs now, the torque for ``speed_command`` (rad/s; default the last step's)."""
        command = self._command if speed_command is None else self._inputs(speed_command=speed_command)[0]
        torque = self._torque(self._speed, self._integral, command)
        return MotorOutputs(self._speed, self._angle, torque, abs(torque) >= self.torque_limit * (1 - _LIMIT_TOLERANCE))

    # -- stepping --------------------------------------------------------------------------------------
    def step(self, step_size: float, speed_command: float, load_torque: float, *, at: float | None = None) -> MotorOutputs:
        """Advance one communication step of ``step_size`` (s) with ``speed_command`` (rad/s) and ``load_torque`` (N m) held.

        Returns the outputs at the end of the step.  A refused step
        (:class:`~planetfmu.errors.InputError`) changes nothing.
        """
        h = self._check_step(step_size, at)
        command, load = self._inputs(speed_command=speed_command, load_torque=load_torque)
        state = (self._speed, self._integral, self._angle)
        elapsed, phases = 0.0, 0
        while elapsed < h:
            remaining, phases = h - elapsed, phases + 1
            state = self._conditioned(*state, command)
            sign = self._limit_sign(*state, command, load) if phases < _MAX_PHASES else 0
            if sign:
                duration, state = self._saturated(remaining, sign, *state, command, load)
                if not elapsed + duration > elapsed:  # on the switching surface by rounding: it leaves the limit now
                    sign = 0
            if not sign:
                detect = phases < _MAX_PHASES  # (a last resort against chattering: the output is clipped)
                duration, new = self._unsaturated(remaining, *state, command, load, detect=detect)
                if not elapsed + duration > elapsed:  # grazing the limit (rounding): move on, the output is clipped
                    duration, new = self._unsaturated(remaining, *state, command, load, detect=False)
                state = new
            elapsed = h if duration >= remaining else elapsed + duration
        self._speed, self._integral, self._angle = (float(x) for x in state)
        self._command = command
        self._advance_clock(h)
        return self.outputs()

    def _conditioned(self, w, z, angle, command):
        """The state with the integrator moved onto the limit if the law lies beyond it (a start, a new command)."""
        u = self._law(w, z, command)
        if abs(u) > self.torque_limit:
            z = (math.copysign(self.torque_limit, u) - self.speed_gain * (command - w)) / self.integral_gain
        return (w, z, angle)

    def _limit_sign(self, w, z, angle, command, load) -> int:
        """+1 or -1 if the torque is on (or beyond) that limit and stays there, else 0."""
        u = self._law(w, z, command)
        limit = self.torque_limit * (1 - _LIMIT_TOLERANCE)
        if abs(u) < limit:
            return 0
        sign = 1 if u > 0 else -1
        acceleration = (sign * self.torque_limit - load) / self.rotor_inertia
        return sign if sign * (self.integral_gain * (command - w) - self.speed_gain * acceleration) > 0 else 0

    def _saturated(self, remaining, sign, w, z, angle, command, load):
        """Constant acceleration at the limit until it ends (closed form) or ``remaining`` (s) is over."""
        kp, ki, J = self.speed_gain, self.integral_gain, self.rotor_inertia
        a = (sign * self.torque_limit - load) / J
        # Leaves when ki * e(t) = kp * a, e(t) = e0 - a t: only if sign * a > 0 (g decreases).
        e0 = command - w
        duration = (e0 - kp * a / ki) / a if sign * a > 0 else math.inf
        t = min(max(duration, 0.0), remaining)
        w_end = w + a * t
        angle_end = angle + w * t + 0.5 * a * t * t
        z_end = (sign * self.torque_limit - kp * (command - w_end)) / ki  # conditioned integrator
        return t, (w_end, z_end, angle_end)

    def _transition(self, tau: float) -> np.ndarray:
        matrix = self._transitions.get(tau)
        if matrix is None:
            from scipy.linalg import expm

            matrix = expm(self._augmented * tau)
            if len(self._transitions) > 64:
                self._transitions.clear()
            self._transitions[tau] = matrix
        return matrix

    def _propagate(self, tau, w, z, angle, command, load):
        """The exact unsaturated state after ``tau`` (s)."""
        if tau == 0.0:
            return (w, z, angle)
        x = self._transition(tau) @ np.array([w, z, angle, command, load])
        return (x[0], x[1], x[2])

    def _excess(self, state, command) -> float:
        return abs(self._law(state[0], state[1], command)) - self.torque_limit

    def _rate(self, state, command, load) -> float:
        """du/dt of the unsaturated law (N m/s)."""
        w, z, _ = state
        e = command - w
        acceleration = (self._law(w, z, command) - load) / self.rotor_inertia
        return -self.speed_gain * acceleration + self.integral_gain * e

    def _unsaturated(self, remaining, w, z, angle, command, load, detect=True):
        """Exact linear motion until the torque reaches its limit (if ``detect``) or ``remaining`` (s) is over."""
        from scipy.optimize import brentq

        start = (w, z, angle)
        if not detect:
            return remaining, self._propagate(remaining, *start, command, load)
        pieces = max(1, math.ceil(remaining / self._piece)) if math.isfinite(self._piece) else 1
        edges = [remaining * k / pieces for k in range(pieces + 1)]
        at = lambda tau: self._propagate(tau, *start, command, load)  # noqa: E731
        excess = lambda tau: self._excess(at(tau), command)  # noqa: E731
        tolerance = self.torque_limit * 1e-9
        for left, right in zip(edges, edges[1:]):
            candidates = [right]
            rate_left, rate_right = self._rate(at(left), command, load), self._rate(at(right), command, load)
            if rate_left * rate_right < 0:  # one extremum of u inside: check it too
                candidates.insert(0, brentq(lambda tau: self._rate(at(tau), command, load), left, right, xtol=1e-15))
            low = left
            for tau in candidates:
                if excess(tau) > tolerance:
                    crossing = brentq(excess, low, tau, xtol=1e-15) if excess(low) < 0 else low
                    return crossing, at(crossing)
                low = tau
        return remaining, at(remaining)

    # -- state -----------------------------------------------------------------------------------------
    def get_state(self) -> dict:
        """The whole state as a JSON-serialisable dict."""
        return {"time": self._time, "speed": self._speed, "angle": self._angle, "integral": self._integral,
                "command": self._command}

    def set_state(self, state: dict) -> None:
        """Restore a state of :meth:`get_state`."""
        self._time, self._speed, self._angle = float(state["time"]), float(state["speed"]), float(state["angle"])
        self._integral, self._command = float(state["integral"]), float(state["command"])


