"""A compliant shaft: a torsional spring-damper between two flanges.

Flange a is the driving side (the gearbox carrier), flange b the driven
side (the load).  The state is the twist phi = angle_a - angle_b (rad); over
a communication step the flange speeds are held, so the twist grows
linearly and its integration is exact:

    phi(t + h) = phi(t) + h * (speed_a - speed_b)

The output torque (N m) refers to the end of the step:

    torque = stiffness * phi(t + h) + damping * (speed_a - speed_b)

positive when the shaft transmits power from a to b (it drives b forward and
brakes a).  docs/drivetrain.md, 'Shaft'.
"""

from __future__ import annotations

from dataclasses import dataclass

from ._component import Component, check_parameters

__all__ = ["Shaft", "ShaftOutputs", "SHAFT_DEFAULTS"]

#: Default parameters (SI): a carrier output shaft whose first drivetrain mode
#: at h = 1 ms stays far from the coupling's stability limit (docs/drivetrain.md, 'Defaults').
SHAFT_DEFAULTS = {"stiffness": 2.0e4, "damping": 120.0, "initial_twist": 0.0}


@dataclass(frozen=True)
class ShaftOutputs:
    """The shaft's outputs at the state's time.

    Attributes
    ----------
    torque : float
        Shaft torque (N m), positive when power flows from flange a to flange b.
    twist : float
        angle_a - angle_b (rad).
    """

    torque: float
    twist: float


class Shaft(Component):
    """Torsional spring-damper with exact integration of the twist for held flange speeds.

    Parameters
    ----------
    stiffness : float
        Torsional stiffness k (N m/rad), >= 0.
    damping : float
        Torsional damping d (N m s/rad), >= 0.
    initial_twist : float
        Twist at the start (rad).
    start_time : float
        Time of the initial state (s).

    Raises
    ------
    ConfigError
        Listing every parameter that breaks its rule.
    """

    NAME = "Shaft"

    def __init__(self, stiffness: float = SHAFT_DEFAULTS["stiffness"], damping: float = SHAFT_DEFAULTS["damping"],
                 initial_twist: float = SHAFT_DEFAULTS["initial_twist"], *, start_time: float = 0.0):
        check_parameters([
            ("stiffness", stiffness, dict(nonnegative=True)),
            ("damping", damping, dict(nonnegative=True)),
            ("initial_twist", initial_twist, {}),
            ("start_time", start_time, {}),
        ])
        super().__init__(start_time)
        self.stiffness, self.damping = float(stiffness), float(damping)
        self._twist = float(initial_twist)
        self._relative_speed = 0.0  # speed_a - speed_b of the last step (rad/s): the damper's part of the torque

    def outputs(self, speed_a: float | None = None, speed_b: float | None = None) -> ShaftOutputs:
        """The outputs now; with ``speed_a``, ``speed_b`` (rad/s) the damper uses them, else the last step's."""
        if speed_a is not None:
            speed_a, speed_b = self._inputs(speed_a=speed_a, speed_b=speed_b)
            relative = speed_a - speed_b
        else:
            relative = self._relative_speed
        return ShaftOutputs(self.stiffness * self._twist + self.damping * relative, self._twist)

    def step(self, step_size: float, speed_a: float, speed_b: float, *, at: float | None = None) -> ShaftOutputs:
        """Advance one communication step of ``step_size`` (s) with the flange speeds (rad/s) held.

        Returns the outputs at the end of the step.  A refused step
        (:class:`~planetfmu.errors.InputError`: bad step, start time or input)
        changes nothing.
        """
        h = self._check_step(step_size, at)
        speed_a, speed_b = self._inputs(speed_a=speed_a, speed_b=speed_b)
        self._relative_speed = speed_a - speed_b
        self._twist += h * self._relative_speed
        self._advance_clock(h)
        return self.outputs()

    def get_state(self) -> dict:
        """The whole state as a JSON-serialisable dict."""
        return {"time": self._time, "twist": self._twist, "relative_speed": self._relative_speed}

    def set_state(self, state: dict) -> None:
        """Restore a state of :meth:`get_state`."""
        self._time, self._twist = float(state["time"]), float(state["twist"])
        self._relative_speed = float(state["relative_speed"])
