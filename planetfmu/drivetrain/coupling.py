"""The drivetrain's Jacobi co-simulation at library level, with a rigid kinematic gearbox stand-in.

Motor -> gearbox (sun) -> gearbox (carrier) -> shaft -> load.  Every
component steps from the others' outputs at the previous communication
point (Jacobi, fixed step), as the FMUs do under a fixed-step master: a
signal crossing one component boundary arrives one step late.  The gearbox
stand-in is what the gearbox FMU is for the rigid motion:

    carrier_speed = ratio * sun_speed
    sun_torque = ratio * load_torque + J_eq * d(sun_speed)/dt + ripple

with ratio = Z_s / (Z_s + Z_r), J_eq the gear set's inertia reflected to
the sun (its rate from the last two input values) and an optional ripple at
the mesh frequency.  docs/drivetrain.md, 'The 1 ms Jacobi coupling'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._component import Component, check_parameters
from .load import PAPER_SUN_SPEED, Load
from .motor import Motor
from .shaft import Shaft

__all__ = ["RigidGearbox", "DrivetrainRecord", "jacobi_drivetrain", "PAPER_RATIO", "PAPER_MESH_FREQUENCY"]

PAPER_RATIO = 39 / 132  # carrier speed / sun speed of Table 1 (Z_s = 39, Z_r = 93), ring fixed
PAPER_MESH_FREQUENCY = 1000.0  # Hz: Z_r * f_carrier at the paper's speed (999.99 Hz)


class RigidGearbox(Component):
    """Kinematic planetary stand-in: rigid speed ratio, torque ratio, reflected inertia and a mesh ripple.

    Parameters
    ----------
    ratio : float
        Carrier speed / sun speed (-), > 0.
    reflected_inertia : float
        J_eq (kg m^2) at the sun, >= 0.
    ripple_amplitude : float
        Amplitude of the sun-torque ripple (N m), >= 0.
    ripple_frequency : float
        Its frequency (Hz), >= 0.
    initial_sun_speed : float
        The sun speed before the first step (rad/s), for the first rate.
    start_time : float
        Time of the initial state (s).
    """

    NAME = "RigidGearbox"

    def __init__(self, ratio: float = PAPER_RATIO, reflected_inertia: float = 1e-2, ripple_amplitude: float = 0.0,
                 ripple_frequency: float = PAPER_MESH_FREQUENCY, initial_sun_speed: float = 0.0, *,
                 start_time: float = 0.0):
        check_parameters([
            ("ratio", ratio, dict(positive=True)),
            ("reflected_inertia", reflected_inertia, dict(nonnegative=True)),
            ("ripple_amplitude", ripple_amplitude, dict(nonnegative=True)),
            ("ripple_frequency", ripple_frequency, dict(nonnegative=True)),
            ("initial_sun_speed", initial_sun_speed, {}),
        ])
        super().__init__(start_time)
        self.ratio, self.reflected_inertia = float(ratio), float(reflected_inertia)
        self.ripple_amplitude, self.ripple_frequency = float(ripple_amplitude), float(ripple_frequency)
        self._last_sun_speed = float(initial_sun_speed)

    def outputs(self, sun_speed: float, load_torque: float, rate: float = 0.0) -> tuple[float, float]:
        """(carrier_speed (rad/s), sun_torque (N m)) now for these inputs and sun acceleration ``rate`` (rad/s^2)."""
        ripple = self.ripple_amplitude * math.sin(2 * math.pi * self.ripple_frequency * self._time)
        return self.ratio * sun_speed, self.ratio * load_torque + self.reflected_inertia * rate + ripple

    def step(self, step_size: float, sun_speed: float, load_torque: float, *, at: float | None = None):
        """Advance one step with the inputs held; returns (carrier_speed, sun_torque) at its end."""
        h = self._check_step(step_size, at)
        sun_speed, load_torque = self._inputs(sun_speed=sun_speed, load_torque=load_torque)
        rate = (sun_speed - self._last_sun_speed) / h
        self._last_sun_speed = sun_speed
        self._advance_clock(h)
        return self.outputs(sun_speed, load_torque, rate)


@dataclass(frozen=True)
class DrivetrainRecord:
    """Outputs of every component at each communication point t_k = k h (SI).

    Attributes
    ----------
    time : ndarray (s)
    motor_speed, carrier_speed, load_speed : ndarray (rad/s)
    motor_torque, sun_torque, shaft_torque, load_torque : ndarray (N m)
    """

    time: np.ndarray
    motor_speed: np.ndarray
    motor_torque: np.ndarray
    sun_torque: np.ndarray
    carrier_speed: np.ndarray
    shaft_torque: np.ndarray
    load_speed: np.ndarray
    load_torque: np.ndarray


def jacobi_drivetrain(duration: float, step: float = 1e-3, *, motor: Motor | None = None,
                      gearbox: RigidGearbox | None = None, shaft: Shaft | None = None, load: Load | None = None,
                      speed_command: float = PAPER_SUN_SPEED, external_torque: float = 0.0) -> DrivetrainRecord:
    """Run motor, gearbox stand-in, shaft and load in a fixed-step Jacobi loop for ``duration`` (s).

    Each component steps over [t_k, t_k + ``step``] with its inputs held at
    the others' outputs at t_k.  Components default to their defaults (a
    start from rest); ``speed_command`` (rad/s) and ``external_torque``
    (N m, on the load) are held throughout.
    """
    motor, gearbox = motor or Motor(), gearbox or RigidGearbox()
    shaft, load = shaft or Shaft(), load or Load()
    n = int(round(duration / step))
    columns = {name: np.empty(n + 1) for name in DrivetrainRecord.__dataclass_fields__}
    m, l_out = motor.outputs(speed_command), load.outputs()
    carrier, sun = gearbox.outputs(m.speed, shaft.outputs().torque)
    s_out = shaft.outputs(carrier, l_out.speed)
    for k in range(n + 1):
        row = dict(time=k * step, motor_speed=m.speed, motor_torque=m.torque, sun_torque=sun, carrier_speed=carrier,
                   shaft_torque=s_out.torque, load_speed=l_out.speed, load_torque=l_out.load_torque)
        for name, value in row.items():
            columns[name][k] = value
        if k == n:
            break
        inputs = (m.speed, sun, carrier, s_out.torque, l_out.speed)
        m = motor.step(step, speed_command, inputs[1])
        carrier, sun = gearbox.step(step, inputs[0], inputs[3])
        s_out = shaft.step(step, inputs[2], inputs[4])
        l_out = load.step(step, inputs[3], external_torque)
    return DrivetrainRecord(**columns)
