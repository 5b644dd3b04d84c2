"""The ring's acceleration in the fixed frame: what an accelerometer on the housing reads.

The engine's ring translation (x_r, y_r) is a coordinate of the frame that
turns with the carrier at Omega_c (angle theta_c).  With J the quarter turn
[[0, -1], [1, 0]] and R(theta) the rotation by theta, the ring's position in
the fixed frame is p = R(theta_c) q, q = (x_r, y_r), and since
d/dt R(theta_c) = Omega_c R(theta_c) J (docs/model.md, 'Fixed-frame
acceleration'):

    p'' = R(theta_c) (q'' + 2 Omega_c J q' - Omega_c^2 q + Omega_c' J q)

i.e. in the carrier frame's axes

    w_x = x'' - 2 Omega_c y' - Omega_c^2 x - Omega_c' y
    w_y = y'' + 2 Omega_c x' - Omega_c^2 y + Omega_c' x

rotated by theta_c onto the housing's axes.  q'' is the engine's
``ring_acc_x``/``ring_acc_y``; q and q' are its internal channels
:data:`~.channels.RING_MOTION` (an engine built with ``ring_motion=True``).

Point samples are exact.  Acquired samples need the mean of p'' over each
internal interval of the acquisition (docs/model.md, 'Acquisition'): the
mean of w over an interval is exact (w is linear in the channels, Omega_c
held over it), and it is rotated by theta_c at the interval's centre.  The
mean of a rotated signal is not the rotation of its mean: the difference is
R(theta_mid) Omega_c J mean(s w(s)) + O((Omega_c dt)^2), s the time from the
centre, which is at most Omega_c dt |jump of w| / 8 at a stiffness switch
and Omega_c dt^2 |w'| / 12 elsewhere: 1.7e-4 / 8 of a jump for the paper's
set at 50 kHz (dt = 2.5 us, Omega_c = 67.6 rad/s).  tests/test_housing.py
measures it against finer intervals.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .channels import RING_MOTION, ChannelLayout

__all__ = ["rotating_frame_acceleration", "rotate", "fixed_frame_acceleration", "rows_at_one_speed", "one_row"]


def rotating_frame_acceleration(values, carrier_speed, carrier_acceleration=0.0) -> np.ndarray:
    """w: the fixed-frame acceleration of the ring in the carrier frame's axes (m/s^2), (K, 2).

    Parameters
    ----------
    values : ndarray (K, channels)
        Rows of an engine built with ``ring_motion=True`` (public channels,
        then :data:`~.channels.RING_MOTION`), point values or interval means.
    carrier_speed : float or ndarray (K,)
        Omega_c (rad/s) over each row.
    carrier_acceleration : float or ndarray (K,)
        Omega_c' (rad/s^2); 0 for a speed held over the row.
    """
    values = np.asarray(values, dtype=float)
    planets = (values.shape[-1] - 2 - 4) // 3
    layout = ChannelLayout(planets)
    motion = values[..., layout.ring_motion]
    x, y, vx, vy = (motion[..., j] for j in range(4))
    omega = np.asarray(carrier_speed, dtype=float)
    rate = np.asarray(carrier_acceleration, dtype=float)
    wx = values[..., layout.ring_acc_x] - 2 * omega * vy - omega**2 * x - rate * y
    wy = values[..., layout.ring_acc_y] + 2 * omega * vx - omega**2 * y + rate * x
    return np.stack([wx, wy], axis=-1)


def rotate(vectors, angle) -> np.ndarray:
    """``vectors`` (K, 2) in the carrier frame's axes, turned by ``angle`` (rad, (K,)) onto the fixed frame's."""
    vectors = np.asarray(vectors, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * vectors[..., 0] - s * vectors[..., 1], s * vectors[..., 0] + c * vectors[..., 1]], axis=-1)


def fixed_frame_acceleration(values, carrier_angle, carrier_speed, carrier_acceleration=0.0) -> np.ndarray:
    """The ring's acceleration in the fixed frame, along the housing's x and y (m/s^2), (K, 2).

    :func:`rotating_frame_acceleration` rotated by the carrier angle of each
    row (rad): the rows' instants for point values, the intervals' centres
    for interval means (the module's notes bound that approximation).
    """
    # Cheap type checks first: a co-simulation step calls this with floats every step.
    one_speed = (isinstance(carrier_speed, float) or np.ndim(carrier_speed) == 0) and (
        isinstance(carrier_acceleration, float) or np.ndim(carrier_acceleration) == 0
    )
    if one_speed:
        values = np.asarray(values, dtype=float)
        if values.ndim == 1 and (isinstance(carrier_angle, float) or np.ndim(carrier_angle) == 0):
            return one_row(values, float(carrier_angle), float(carrier_speed), float(carrier_acceleration))
        return rows_at_one_speed(values, carrier_angle, float(carrier_speed), float(carrier_acceleration))
    return rotate(rotating_frame_acceleration(values, carrier_speed, carrier_acceleration), carrier_angle)


def rows_at_one_speed(values: np.ndarray, angles, omega: float, rate: float = 0.0) -> np.ndarray:
    """:func:`fixed_frame_acceleration` of float rows (K, channels) at one carrier speed ``omega`` (rad/s) and
    acceleration ``rate`` (rad/s^2), the rows' carrier angles ``angles`` (rad, (K,)), in few numpy calls:
    w = (x'', y'') + (x, y, x', y') @ A with A the rotating-frame terms' matrix (m/s^2, (K, 2)).

    The fast path for callers that hold the arguments as floats and an ndarray already.
    """
    count = values.shape[-1] - len(RING_MOTION)
    w = values[..., :2] + values[..., count:count + 4] @ _terms(omega, rate)
    c, s = np.cos(angles), np.sin(angles)
    # (c*w_x - s*w_y, c*w_y + s*w_x) as two products and one sum: the same roundings as
    # the rotation written out (a - b is a + (-b), and -s*w_y is -(s*w_y)).
    return w * c[..., None] + w[..., ::-1] * (s[..., None] * _SIGNS)


_SIGNS = np.array([-1.0, 1.0])
_SIGNS.setflags(write=False)


@functools.lru_cache(maxsize=8)
def _terms(omega: float, rate: float) -> np.ndarray:
    """The rotating-frame terms' matrix A (4, 2) of :func:`rows_at_one_speed`, kept for the few speeds in use."""
    terms = np.array([[-omega**2, rate], [-rate, -omega**2], [0.0, 2 * omega], [-2 * omega, 0.0]])
    terms.setflags(write=False)  # shared by every caller of the same speed
    return terms


def one_row(values: np.ndarray, angle: float, omega: float, rate: float = 0.0) -> np.ndarray:
    """:func:`fixed_frame_acceleration` of one float row (channels,) at the carrier angle ``angle`` (rad),
    speed ``omega`` (rad/s) and acceleration ``rate`` (rad/s^2), with plain floats (m/s^2, (2,)):
    a co-simulation step's sample, where numpy's per-call cost would be most of the work."""
    count = len(values) - len(RING_MOTION)
    ax, ay = values[:2].tolist()
    x, y, vx, vy = values[count:count + 4].tolist()
    wx = ax - 2 * omega * vy - omega**2 * x - rate * y
    wy = ay + 2 * omega * vx - omega**2 * y + rate * x
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * wx - s * wy, s * wx + c * wy])
