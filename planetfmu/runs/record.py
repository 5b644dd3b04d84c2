"""The record of a run: sampled channels, transducer signal and inputs, in SI units.

Every runner (the library's batch run, the fmpy, libcosim and SSP masters)
returns this type, so records of different runners compare column by column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dynamics.channels import ChannelLayout

__all__ = ["Record"]


@dataclass(frozen=True, eq=False)
class Record:
    """Sampled outputs of a run (or of one chunk of it).

    Attributes
    ----------
    time : ndarray (K,)
        Sample instants (s).
    signal : ndarray (K,)
        Transducer acceleration, eq. (3) scaled by (R_r - R_c) (m/s^2).
    ring_acc_x, ring_acc_y : ndarray (K,)
        Ring acceleration in the carrier frame (m/s^2).
    carrier_angle : ndarray (K,)
        Carrier angle in the fixed frame, unwrapped (rad).
    v : ndarray (K, N)
        Each planet's contribution v_i (m/s^2).
    mf : ndarray (K, N)
        Modulation function of each planet (1/m).
    sun_mesh_force, ring_mesh_force : ndarray (K, N)
        Mesh forces of each planet (N).
    input_speed, input_torque : ndarray (K,)
        Sun speed (rad/s) and torque (N*m) held from each sample on.
    ring_acc_fixed_x, ring_acc_fixed_y : ndarray (K,) or None
        Ring acceleration in the fixed frame, along the housing's axes
        (m/s^2; :mod:`planetfmu.dynamics.housing`); None where the runner
        does not give it.
    """

    time: np.ndarray
    signal: np.ndarray
    ring_acc_x: np.ndarray
    ring_acc_y: np.ndarray
    carrier_angle: np.ndarray
    v: np.ndarray
    mf: np.ndarray
    sun_mesh_force: np.ndarray
    ring_mesh_force: np.ndarray
    input_speed: np.ndarray
    input_torque: np.ndarray
    ring_acc_fixed_x: np.ndarray | None = None
    ring_acc_fixed_y: np.ndarray | None = None

    @property
    def planets(self) -> int:
        return self.v.shape[1]

    @property
    def sample_rate(self) -> float:
        """Sample rate (Hz), from the first two instants."""
        return 1.0 / (self.time[1] - self.time[0])

    def columns(self) -> dict[str, np.ndarray]:
        """The CSV columns: time, signal, ring_acc_x, ring_acc_y, carrier_angle, v_1..v_N, mf_1..mf_N."""
        out = {
            "time": self.time,
            "signal": self.signal,
            "ring_acc_x": self.ring_acc_x,
            "ring_acc_y": self.ring_acc_y,
            "carrier_angle": self.carrier_angle,
        }
        out.update({f"v_{i + 1}": self.v[:, i] for i in range(self.planets)})
        out.update({f"mf_{i + 1}": self.mf[:, i] for i in range(self.planets)})
        if self.ring_acc_fixed_x is not None:  # last, so that the columns before keep their places
            out["ring_acc_fixed_x"] = self.ring_acc_fixed_x
            out["ring_acc_fixed_y"] = self.ring_acc_fixed_y
        return out

    @classmethod
    def from_channels(cls, time, carrier_angle, channels, mf, signal, input_speed, input_torque, fixed=None) -> "Record":
        """A record from engine channels (columns as :class:`planetfmu.dynamics.channels.ChannelLayout`).

        ``fixed`` (K, 2): the fixed-frame ring acceleration x, y, if the runner gives it.
        """
        channels = np.asarray(channels)
        layout = ChannelLayout.of(channels)
        return cls(
            time=time,
            signal=signal,
            ring_acc_x=channels[:, layout.ring_acc_x],
            ring_acc_y=channels[:, layout.ring_acc_y],
            carrier_angle=carrier_angle,
            v=channels[:, layout.v],
            mf=mf,
            sun_mesh_force=channels[:, layout.sun_mesh_force],
            ring_mesh_force=channels[:, layout.ring_mesh_force],
            input_speed=input_speed,
            input_torque=input_torque,
            ring_acc_fixed_x=None if fixed is None else np.asarray(fixed)[:, 0],
            ring_acc_fixed_y=None if fixed is None else np.asarray(fixed)[:, 1],
        )

    @classmethod
    def concatenate(cls, parts: list["Record"]) -> "Record":
        names = [f for f in cls.__dataclass_fields__]
        return cls(**{name: None if any(getattr(p, name) is None for p in parts)
                      else np.concatenate([getattr(p, name) for p in parts]) for name in names})
