"""Time-varying operating inputs: sun speed and torque, zero-order held.

An input schedule is a table of instants with the sun speed (rad/s) and sun
torque (N*m) that apply from each instant on.  A run samples it at every
output instant t_k and holds that value over [t_k, t_k + 1/fs), exactly as a
fixed-step co-simulation master sets FMU inputs at its communication points.
Before the first row the first row applies; after the last row, the last.

Single values are checked by the shared family of
:mod:`planetfmu.config.checks`; the schedule's columns are checked whole
(vectorised) and their messages name the column, the row and the rule.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import GearSet
from ..config.checks import require_finite
from ..errors import InputError

__all__ = ["InputSchedule", "INPUT_COLUMNS", "INTERPOLATIONS"]

INPUT_COLUMNS = ("input_speed", "input_torque", "load_torque")
INTERPOLATIONS = ("hold", "linear")
_ROUND_OFF = 1e-12  # relative: instants this close before a row's time take that row


@dataclass(frozen=True, eq=False)
class InputSchedule:
    """Sun speed and torque over time: held from each row on, or linear between rows.

    Attributes
    ----------
    times : ndarray (R,)
        Strictly increasing instants (s).
    input_speed : ndarray (R,)
        Sun speed at each instant (rad/s), >= 0.
    input_torque : ndarray (R,)
        Sun torque at each instant (N*m).
    interpolation : {"hold", "linear"}
        "hold" (default): each row's values apply until the next row.
        "linear": values vary linearly between rows (held before the first
        and after the last); a run then ramps the speed within each sample
        interval with the exact mesh phase, and holds the torque sampled at
        each output instant.  Only the library runs take it: FMUs hold their
        inputs over each step (docs/fmu.md).
    """

    times: np.ndarray
    input_speed: np.ndarray
    input_torque: np.ndarray
    interpolation: str = "hold"

    def __post_init__(self):
        if self.interpolation not in INTERPOLATIONS:
            raise InputError(f"interpolation must be one of {', '.join(INTERPOLATIONS)}, got {self.interpolation!r}")
        t = np.asarray(self.times, dtype=float)
        speed = np.asarray(self.input_speed, dtype=float)
        torque = np.asarray(self.input_torque, dtype=float)
        problems = []
        if t.ndim != 1 or t.size == 0 or speed.shape != t.shape or torque.shape != t.shape:
            problems.append("times, input_speed and input_torque must be 1-D arrays of one non-zero length")
        else:
            for name, values in (("time", t), ("input_speed", speed), ("input_torque", torque)):
                bad = np.nonzero(~np.isfinite(values))[0]
                if bad.size:
                    problems.append(f"{name} must be finite (row {bad[0] + 1} is {float(values[bad[0]])!r})")
            if np.any(np.diff(t) <= 0):
                row = int(np.nonzero(np.diff(t) <= 0)[0][0]) + 2
                problems.append(f"time must be strictly increasing (row {row})")
            negative = np.nonzero(speed < 0)[0]
            if negative.size:
                problems.append(
                    f"input_speed must be >= 0 rad/s (row {negative[0] + 1} is {speed[negative[0]]:g})"
                )
        if problems:
            raise InputError("; ".join(problems))
        for name, values in (("times", t), ("input_speed", speed), ("input_torque", torque)):
            values.setflags(write=False)
            object.__setattr__(self, name, values)

    @classmethod
    def constant(cls, input_speed: float, input_torque: float) -> "InputSchedule":
        """Inputs that never change.

        Parameters
        ----------
        input_speed : float
            Sun speed (rad/s), >= 0.
        input_torque : float
            Sun torque (N*m).

        Returns
        -------
        InputSchedule

        Raises
        ------
        InputError
            If either is not a finite number, or the speed is negative.
        """
        speed = require_finite("input_speed", input_speed)
        torque = require_finite("input_torque", input_torque)
        return cls(np.array([0.0]), np.array([speed]), np.array([torque]))

    @classmethod
    def from_gearset(cls, gearset: GearSet) -> "InputSchedule":
        """The gear set's operating point, held for ever."""
        return cls.constant(gearset.operation.input_speed, gearset.operation.input_torque)

    @classmethod
    def from_csv(cls, path: str | Path, defaults: GearSet | None = None, interpolation: str = "hold") -> "InputSchedule":
        """Read ``time`` then ``input_speed`` and/or ``input_torque`` or ``load_torque`` columns.

        A missing input column takes the operating point of ``defaults``
        (the paper's Table 1 when None); ``interpolation`` as the attribute.
        ``load_torque`` (N*m, on the carrier) states the torque on the other
        flange: it becomes the sun torque load*Zs/(Zs + Zr) of ``defaults``'s
        teeth, and cannot come with ``input_torque``.

        Raises
        ------
        InputError
            If the file cannot be read, has unknown or missing columns, or
            breaks a rule of :class:`InputSchedule`.
        """
        defaults = defaults or GearSet()
        path = Path(path)
        try:
            with path.open(newline="", encoding="utf-8") as handle:
                rows = list(csv.reader(handle))
        except OSError as error:
            raise InputError(f"cannot read input file {str(path)!r}: {error.strerror or error}") from None
        rows = [row for row in rows if row and any(cell.strip() for cell in row)]
        if len(rows) < 2:
            raise InputError(f"input file {str(path)!r} needs a header and at least one row")
        header = [cell.strip() for cell in rows[0]]
        if header[0] != "time":
            raise InputError(f"input file {str(path)!r}: the first column must be 'time', got {header[0]!r}")
        unknown = [name for name in header[1:] if name not in INPUT_COLUMNS]
        if unknown or len(set(header)) != len(header) or len(header) < 2 or {"input_torque", "load_torque"} <= set(header):
            raise InputError(
                f"input file {str(path)!r}: columns after 'time' must be input_speed and/or one torque, "
                f"input_torque (on the sun) or load_torque (on the carrier), got {', '.join(header[1:]) or 'none'}"
            )
        for number, row in enumerate(rows[1:], start=2):
            if len(row) != len(header):
                raise InputError(f"input file {str(path)!r}: row {number} has {len(row)} values, the header {len(header)}")
        try:
            data = np.array([[float(cell) for cell in row] for row in rows[1:]])
        except ValueError as error:
            raise InputError(f"input file {str(path)!r}: {error}") from None
        columns = dict(zip(header, data.T))
        n = data.shape[0]
        speed = columns.get("input_speed", np.full(n, defaults.operation.input_speed))
        torque = columns.get("input_torque", np.full(n, defaults.operation.input_torque))
        if "load_torque" in columns:
            torque = defaults.geometry.sun_torque_of_load(columns["load_torque"])  # as the FMU computes it
        try:
            return cls(columns["time"], speed, torque, interpolation)
        except InputError as error:
            raise InputError(f"input file {str(path)!r}: {error}") from None

    def at(self, times) -> tuple[np.ndarray, np.ndarray]:
        """Speed (rad/s) and torque (N*m) in effect at ``times`` (s).

        An instant within 1e-12 (relative) before a row's time takes that row:
        computed instants (k/fs, a master's t0 + m*h) land an ulp either side
        of a row placed on a communication point, and must not take the
        previous row's inputs for a whole step.
        """
        t = np.asarray(times, dtype=float)
        if self.interpolation == "linear":
            return np.interp(t, self.times, self.input_speed), np.interp(t, self.times, self.input_torque)
        index = np.searchsorted(self.times, t + _ROUND_OFF * np.abs(t), side="right") - 1
        index = np.clip(index, 0, self.times.size - 1)
        return self.input_speed[index], self.input_torque[index]

    @property
    def is_constant(self) -> bool:
        """True if speed and torque never change."""
        return bool(np.all(self.input_speed == self.input_speed[0]) and np.all(self.input_torque == self.input_torque[0]))

