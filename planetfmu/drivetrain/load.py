"""A driven load: an inertia with a resisting torque law.

    J_L dw/dt = shaft_torque + external_torque - load_torque(w, t)
    d(angle)/dt = w

``shaft_torque`` (N m) is the driving torque the shaft delivers,
``external_torque`` (N m) an optional further driving torque, and
``load_torque`` (N m) the torque the load resists with (positive when it
absorbs power while turning forward).  The law is chosen by ``torque_law``:

* 0, constant: load_torque = constant_torque (a torque of fixed sign, such as
  a hoist's; not friction: at rest it turns the load backwards when it
  exceeds the driving torque);
* 1, table: load_torque steps to ``table_torques[k]`` at ``table_times[k]``
  (s), right-continuous, 0 before the first time;
* 2, fan: load_torque = c * w * |w|, c = ``fan_coefficient`` (N m s^2/rad^2).

For driving torques held over a communication step, every law is integrated
exactly: constant and table laws give a constant acceleration (the table's
step is split at its switching instants); the fan law's J dw/dt = T - c w|w|
has the closed forms (T > 0) w = w_inf tanh(a t + atanh(w0/w_inf)) below
w_inf = sqrt(T/c) and w = w_inf coth(a t + acoth(w0/w_inf)) above it, with
a = sqrt(T c)/J; (T = 0) w = w0 / (1 + c w0 t/J); (T < 0, w > 0)
w = v tan(atan(w0/v) - b t), v = sqrt(-T/c), b = sqrt(-T c)/J, until the load
stops, after which it turns backwards (the same forms, mirrored).  Each
angle is the integral of its speed, (J/c) times a logarithm.
docs/drivetrain.md, 'Load'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._component import Component, check_parameters
from ..config.checks import Problem, is_finite_number

__all__ = ["Load", "LoadOutputs", "LOAD_DEFAULTS", "TORQUE_LAWS", "PAPER_CARRIER_SPEED", "PAPER_CARRIER_TORQUE"]

TORQUE_LAWS = {"constant": 0, "table": 1, "fan": 2}
PAPER_SUN_SPEED = 2183.6 * 2 * math.pi / 60  # rad/s: the paper's input speed, 228.67 rad/s
PAPER_SUN_TORQUE = 150.0  # N m
PAPER_CARRIER_SPEED = PAPER_SUN_SPEED * 39 / 132  # rad/s: Z_s/(Z_s + Z_r) of Table 1, 67.56 rad/s
PAPER_CARRIER_TORQUE = PAPER_SUN_TORQUE * 132 / 39  # N m: (Z_s + Z_r)/Z_s, 507.7 N m (lossless)

#: Default parameters (SI): a fan-type load that takes the paper's carrier
#: torque at the paper's carrier speed (docs/drivetrain.md, 'Defaults').
LOAD_DEFAULTS = {
    "inertia": 2.0,
    "torque_law": TORQUE_LAWS["fan"],
    "constant_torque": PAPER_CARRIER_TORQUE,
    "fan_coefficient": PAPER_CARRIER_TORQUE / PAPER_CARRIER_SPEED**2,
    "table_times": (0.0, 2.0, 4.0, 6.0),
    "table_torques": (0.0, PAPER_CARRIER_TORQUE, 0.5 * PAPER_CARRIER_TORQUE, PAPER_CARRIER_TORQUE),
    "initial_speed": 0.0,
}


@dataclass(frozen=True)
class LoadOutputs:
    """The load's outputs at the state's time.

    Attributes
    ----------
    speed : float
        Load speed (rad/s).
    angle : float
        Load angle (rad) from the start.
    load_torque : float
        Resisting torque (N m) at this instant (the table's value from this instant on).
    """

    speed: float
    angle: float
    load_torque: float


def _log_cosh(x: float) -> float:
    x = abs(x)
    return x + math.log1p(math.exp(-2.0 * x)) - math.log(2.0)


def _log_sinh(x: float) -> float:  # x > 0
    return x + math.log1p(-math.exp(-2.0 * x)) - math.log(2.0)


class Load(Component):
    """Load inertia with a constant, tabulated or fan-law resisting torque, integrated exactly.

    Parameters
    ----------
    inertia : float
        J_L (kg m^2), > 0.
    torque_law : int
        0 constant, 1 table, 2 fan (:data:`TORQUE_LAWS`).
    constant_torque : float
        The constant law's torque (N m).
    fan_coefficient : float
        c of the fan law (N m s^2/rad^2), >= 0.
    table_times : sequence of float
        Switching instants of the table law (s), non-decreasing.
    table_torques : sequence of float
        The torque from each instant on (N m), as many as ``table_times``.
    initial_speed : float
        Speed at the start (rad/s).
    start_time : float
        Time of the initial state (s).

    Raises
    ------
    ConfigError
        Listing every parameter that breaks its rule.
    """

    NAME = "Load"

    def __init__(self, inertia: float = LOAD_DEFAULTS["inertia"], torque_law: int = LOAD_DEFAULTS["torque_law"],
                 constant_torque: float = LOAD_DEFAULTS["constant_torque"],
                 fan_coefficient: float = LOAD_DEFAULTS["fan_coefficient"],
                 table_times=LOAD_DEFAULTS["table_times"], table_torques=LOAD_DEFAULTS["table_torques"],
                 initial_speed: float = LOAD_DEFAULTS["initial_speed"], *, start_time: float = 0.0):
        table_times, table_torques = tuple(table_times), tuple(table_torques)
        rules = [
            ("inertia", inertia, dict(positive=True)),
            ("constant_torque", constant_torque, {}),
            ("fan_coefficient", fan_coefficient, dict(nonnegative=True)),
            ("initial_speed", initial_speed, {}),
            ("start_time", start_time, {}),
        ]
        if isinstance(torque_law, bool) or torque_law not in TORQUE_LAWS.values():
            rules.append(Problem("torque_law", f"must be 0 (constant), 1 (table) or 2 (fan), got {torque_law!r}"))
        rules += [(f"table_time_{k}", value, {}) for k, value in enumerate(table_times, start=1)]
        rules += [(f"table_torque_{k}", value, {}) for k, value in enumerate(table_torques, start=1)]
        if len(table_times) != len(table_torques) or not table_times:
            rules.append(Problem("table_times", f"must be as many as table_torques and at least one, got "
                                 f"{len(table_times)} and {len(table_torques)}"))
        for k in range(1, len(table_times)):
            a, b = table_times[k - 1], table_times[k]
            if is_finite_number(a) and is_finite_number(b) and b < a:
                rules.append(Problem(f"table_time_{k + 1}", f"must be >= table_time_{k} ({a!r} s), got {b!r}"))
        check_parameters(rules)
        super().__init__(start_time)
        self.inertia, self.torque_law = float(inertia), int(torque_law)
        self.constant_torque, self.fan_coefficient = float(constant_torque), float(fan_coefficient)
        self.table_times, self.table_torques = tuple(map(float, table_times)), tuple(map(float, table_torques))
        self._speed, self._angle = float(initial_speed), 0.0

    # -- the law ---------------------------------------------------------------------------------------
    def _table_torque(self, t: float) -> float:
        torque = 0.0
        for time, value in zip(self.table_times, self.table_torques):
            if time <= t:
                torque = value
        return torque

    def resisting_torque(self, speed: float, t: float) -> float:
        """The law's torque (N m) at ``speed`` (rad/s) and time ``t`` (s)."""
        if self.torque_law == TORQUE_LAWS["constant"]:
            return self.constant_torque
        if self.torque_law == TORQUE_LAWS["table"]:
            return self._table_torque(t)
        return self.fan_coefficient * speed * abs(speed)

    def outputs(self) -> LoadOutputs:
        """The outputs now."""
        return LoadOutputs(self._speed, self._angle, self.resisting_torque(self._speed, self._time))

    # -- stepping --------------------------------------------------------------------------------------
    def step(self, step_size: float, shaft_torque: float, external_torque: float = 0.0, *,
             at: float | None = None) -> LoadOutputs:
        """Advance one communication step of ``step_size`` (s) with the driving torques (N m) held.

        Returns the outputs at the end of the step.  A refused step
        (:class:`~planetfmu.errors.InputError`) changes nothing.
        """
        h = self._check_step(step_size, at)
        shaft, external = self._inputs(shaft_torque=shaft_torque, external_torque=external_torque)
        drive = shaft + external
        if self.torque_law == TORQUE_LAWS["fan"] and self.fan_coefficient > 0:
            w, angle = self._fan(h, drive, self._speed)
            self._angle += angle
        else:
            w, t0, end = self._speed, self._time, self._time + h
            instants = [t for t in self.table_times if t0 < t < end] if self.torque_law == TORQUE_LAWS["table"] else []
            for left, right in zip([t0] + instants, instants + [end]):
                dt = right - left
                acceleration = (drive - self.resisting_torque(w, left)) / self.inertia
                self._angle += w * dt + 0.5 * acceleration * dt * dt
                w += acceleration * dt
        self._speed = float(w)
        self._advance_clock(h)
        return self.outputs()

    def _fan(self, h: float, drive: float, w0: float) -> tuple[float, float]:
        """Speed after ``h`` (s) and angle travelled (rad) under the fan law with ``drive`` (N m) held."""
        if w0 < 0 or (w0 == 0 and drive < 0):  # mirror: the forms below are for w >= 0
            w, angle = self._fan(h, -drive, -w0)
            return -w, -angle
        J, c = self.inertia, self.fan_coefficient
        scale = J / c  # rad: every angle is scale * log(...)
        if drive > 0:
            w_inf, rate = math.sqrt(drive / c), math.sqrt(drive * c) / J
            ratio = w0 / w_inf
            if ratio < 1:
                x0 = math.atanh(ratio)
                x1 = x0 + rate * h
                return w_inf * math.tanh(x1), scale * (_log_cosh(x1) - _log_cosh(x0))
            if ratio > 1:
                x0 = math.atanh(1 / ratio)  # acoth(ratio)
                x1 = x0 + rate * h
                return w_inf / math.tanh(x1), scale * (_log_sinh(x1) - _log_sinh(x0))
            return w0, w0 * h
        if drive == 0:
            return w0 / (1 + c * w0 * h / J), scale * math.log1p(c * w0 * h / J)
        v, rate = math.sqrt(-drive / c), math.sqrt(-drive * c) / J
        phase = math.atan(w0 / v)
        stop = phase / rate  # s until the load stands still
        if stop >= h:
            return v * math.tan(phase - rate * h), scale * math.log(math.cos(phase - rate * h) / math.cos(phase))
        angle = -scale * math.log(math.cos(phase))
        w, back = self._fan(h - stop, drive, 0.0)  # from rest, turning backwards
        return w, angle + back

    # -- state -----------------------------------------------------------------------------------------
    def get_state(self) -> dict:
        """The whole state as a JSON-serialisable dict."""
        return {"time": self._time, "speed": self._speed, "angle": self._angle}

    def set_state(self, state: dict) -> None:
        """Restore a state of :meth:`get_state`."""
        self._time, self._speed, self._angle = float(state["time"]), float(state["speed"]), float(state["angle"])
