"""What a drivetrain run records, where it writes it, and the summary of its steady end.

Both masters hand the same rows to a :class:`DrivetrainFiles`:

- ``drivetrain.csv``: one row per communication point t_m = m*H (m = 0 the
  initialised state), :data:`DRIVETRAIN_COLUMNS`: the values on the wires at
  t_m.  Outputs that describe a step (``sun_torque``, ``ring_torque``,
  means over it) describe the step that ends at t_m; the speed command and
  ``shaft_torque`` at t_m are what the motor and the gearbox hold over the
  step that starts there (the gearbox's ``load_torque`` input is the shaft
  torque).
- ``vibration.csv``: one row per vibration sample at the rate K/H,
  :func:`vibration_columns`: the sensor's signal and the gearbox's channels,
  labelled with the instant they describe (the acquisition's delay taken
  off), from t = 0 on.
- ``summary.json`` (:func:`summary`), written when the run ends, also when
  an FMU stopped it.

Every block of rows is flushed as it is written, so what a stopped run wrote
stays readable.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..config import GearSet
from ..dynamics.channels import ChannelLayout
from ..fmi.variables import FRAME_CHANNELS, frame_names
from .drivetrain_scenario import INSTANCES, MASTER_INPUTS, DrivetrainScenario, flange_connections, vibration_connections

__all__ = [
    "DRIVETRAIN_COLUMNS", "DRIVETRAIN_SOURCES", "vibration_columns", "DrivetrainWiring", "drivetrain_row",
    "vibration_rows", "DrivetrainFiles", "summary", "write_summary",
]

# column: (unit, what it is)
DRIVETRAIN_COLUMNS = {
    "time": ("s", "communication point t_m"),
    "speed_command": ("rad/s", "the motor's speed command over the step from t_m"),
    "motor_speed": ("rad/s", "motor (and sun) speed at t_m"),
    "motor_torque": ("N.m", "the motor's electromagnetic torque at t_m"),
    "sun_torque": ("N.m", "torque the gearbox takes from the motor, mean over the step ending at t_m"),
    "carrier_speed": ("rad/s", "carrier speed at t_m"),
    "ring_torque": ("N.m", "torque the housing exerts on the ring, mean over the step ending at t_m"),
    "shaft_torque": ("N.m", "shaft torque at t_m: the gearbox's load_torque and the load's drive over the next step"),
    "load_speed": ("rad/s", "load speed at t_m"),
    "load_torque": ("N.m", "the load machine's resisting torque at t_m: its fan law plus the load step"),
}
# column -> (instance, output variable); time and speed_command come from the master
DRIVETRAIN_SOURCES = {
    "motor_speed": ("motor", "speed"),
    "motor_torque": ("motor", "torque"),
    "sun_torque": ("gearbox", "sun_torque"),
    "carrier_speed": ("gearbox", "carrier_speed"),
    "ring_torque": ("gearbox", "ring_torque"),
    "shaft_torque": ("shaft", "torque"),
    "load_speed": ("load", "speed"),
    "load_torque": ("load", "load_torque"),
}


def vibration_columns(planets: int) -> list[str]:
    """vibration.csv's columns: time, the sensor signal, then the gearbox's frame channels."""
    return ["time", "signal", *FRAME_CHANNELS, *ChannelLayout(planets).names]


class DrivetrainWiring:
    """Which values an FMU reads and writes at every communication point, in flat index form.

    Every instance's outputs the run needs are read in one fmi2GetReal into
    one flat array; every instance's inputs are gathered from it (and from
    the master's inputs) with one index array.

    Parameters
    ----------
    gearset : GearSet
    scenario : DrivetrainScenario
    """

    def __init__(self, gearset: GearSet, scenario: DrivetrainScenario):
        n = gearset.geometry.planets
        K = scenario.frame_size
        self.layout = ChannelLayout(n)
        self.frame_channels = list(FRAME_CHANNELS) + self.layout.names  # vibration.csv's gearbox columns
        connections = flange_connections() + vibration_connections(scenario.coupling, n, K)
        outputs: dict[str, list[str]] = {name: [] for name in INSTANCES}
        for source, variable, _, _ in connections:
            outputs[source].append(variable)
        for instance, variable in DRIVETRAIN_SOURCES.values():
            outputs[instance].append(variable)
        gearbox_frame, signal = _frame_variables(self.frame_channels, K), _frame_variables(["signal"], K)
        outputs["gearbox"] += gearbox_frame
        outputs["sensor"] += signal
        self.outputs = {name: list(dict.fromkeys(names)) for name, names in outputs.items()}  # unique, in order
        offsets, start = {}, 0
        for name in INSTANCES:
            offsets[name] = start
            start += len(self.outputs[name])
        self.size = start
        self._offsets = offsets
        # inputs: (instance, variable) -> flat index; master inputs come after the outputs
        master = {pair: self.size + i for i, pair in enumerate(MASTER_INPUTS)}
        self.inputs: dict[str, list[str]] = {name: [] for name in INSTANCES}
        gather: dict[str, list[int]] = {name: [] for name in INSTANCES}
        for source, variable, target, input_name in connections:
            self.inputs[target].append(input_name)
            gather[target].append(self.index(source, variable))
        for (instance, input_name), position in master.items():
            self.inputs[instance].append(input_name)
            gather[instance].append(position)
        self.gather = {name: np.array(indices, dtype=int) for name, indices in gather.items()}
        self.columns = {column: self.index(*source) for column, source in DRIVETRAIN_SOURCES.items()}
        self.gearbox_frame = np.array([self.index("gearbox", name) for name in gearbox_frame]).reshape(-1, K)
        self.signal = np.array([self.index("sensor", name) for name in signal])
        self.delay_variable = "acquisition_delay_samples" if K > 1 else "acquisition_delay_steps"

    def span(self, instance: str) -> slice:
        """Where ``instance``'s outputs sit in the flat array."""
        start = self._offsets[instance]
        return slice(start, start + len(self.outputs[instance]))

    def index(self, instance: str, variable: str) -> int:
        """Position of ``instance``'s output ``variable`` in the flat array."""
        return self._offsets[instance] + self.outputs[instance].index(variable)


def _frame_variables(channels: list[str], frame_size: int) -> list[str]:
    """The FMU variables of frame ``channels``: ``name[k]`` for K > 1, the scalars for K = 1
    (where the gearbox's carrier angle is the frame's)."""
    if frame_size > 1:
        return frame_names(channels, frame_size)
    return ["carrier_angle" if name in FRAME_CHANNELS else name for name in channels]


def drivetrain_row(wiring: DrivetrainWiring, values: np.ndarray, t: float) -> np.ndarray:
    """drivetrain.csv's row at t (s) from the flat values of a communication point (:class:`DrivetrainWiring`)."""
    row = np.empty(len(DRIVETRAIN_COLUMNS))
    for i, column in enumerate(DRIVETRAIN_COLUMNS):
        if column == "time":
            row[i] = t
        elif column == "speed_command":
            row[i] = values[wiring.size]  # the first master input
        elif column == "load_torque":  # the law's torque less the driving external torque (the step)
            row[i] = values[wiring.columns[column]] - values[wiring.size + 1]
        else:
            row[i] = values[wiring.columns[column]]
    return row


def vibration_rows(frame: np.ndarray, signal: np.ndarray, step: int, K: int, H: float, delay: int) -> np.ndarray:
    """vibration.csv rows of the gearbox frame of ``step`` (channels, K) and its sensor signal (K,).

    Sample k (1..K) of step m describes t_m + (k - D)*H/K; rows before t = 0 are dropped.
    """
    labels = step * K + np.arange(1, K + 1) - delay
    keep = labels >= 0
    return np.column_stack([labels[keep] * (H / K), signal[keep], frame.T[keep]])


class DrivetrainFiles:
    """drivetrain.csv and vibration.csv in ``out_dir``, written block by block.

    Parameters
    ----------
    out_dir : str or Path
        Created if missing; the two files are replaced.
    planets : int
        N, for the vibration channels.
    """

    def __init__(self, out_dir, planets: int):
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.drivetrain_path = self.out_dir / "drivetrain.csv"
        self.vibration_path = self.out_dir / "vibration.csv"
        self._drivetrain = self.drivetrain_path.open("w", encoding="utf-8", newline="")
        self._vibration = self.vibration_path.open("w", encoding="utf-8", newline="")
        self._drivetrain.write(",".join(DRIVETRAIN_COLUMNS) + "\n")
        self._vibration.write(",".join(vibration_columns(planets)) + "\n")
        self._flush()
        self.rows: list[np.ndarray] = []  # drivetrain rows, kept for the summary (small: one per step)
        self.ring_mesh_force: list[np.ndarray] = []  # per block of rows: (time, mean ring-mesh force over the planets, N)

    def add_drivetrain(self, rows: np.ndarray) -> None:
        """Append rows (n, len(DRIVETRAIN_COLUMNS))."""
        rows = np.atleast_2d(rows)
        np.savetxt(self._drivetrain, rows, fmt="%.17g", delimiter=",")
        self.rows.append(rows)
        self._flush()

    def add_vibration(self, rows: np.ndarray, layout: ChannelLayout) -> None:
        """Append rows (n, len(vibration_columns)) and keep each row's mean ring-mesh force."""
        if rows.shape[0] == 0:
            return
        np.savetxt(self._vibration, rows, fmt="%.17g", delimiter=",")
        self._flush()
        channels = rows[:, 2 + len(FRAME_CHANNELS):]
        self.ring_mesh_force.append(np.column_stack([rows[:, 0], channels[:, layout.ring_mesh_force].mean(axis=1)]))

    def drivetrain_table(self) -> dict[str, np.ndarray]:
        """The drivetrain rows written so far, by column."""
        data = np.concatenate(self.rows) if self.rows else np.zeros((0, len(DRIVETRAIN_COLUMNS)))
        return dict(zip(DRIVETRAIN_COLUMNS, data.T))

    def _flush(self) -> None:
        self._drivetrain.flush()
        self._vibration.flush()

    def close(self) -> None:
        self._drivetrain.close()
        self._vibration.close()


def summary(gearset: GearSet, scenario: DrivetrainScenario, files: DrivetrainFiles, *, master: str, wall_time: float,
            error: str | None = None) -> dict:
    """The run's summary: the steady end's speed, torques and power balance, and the load step's mesh force ratio.

    Power over step m (from t_m to t_m+1) is exact for the held inputs:
    in, ``sun_torque`` (the step's mean, read at t_m+1) times the sun speed
    over it (``motor_speed`` at t_m); out, ``shaft_torque`` at t_m (the
    gearbox's held ``load_torque``) times the carrier speed over it (read at
    t_m+1).  Their means over the last ``steady_window`` give the ratio.
    """
    table = files.drivetrain_table()
    done = len(table["time"])
    out: dict = {
        "master": master,
        "completed": error is None and done == scenario.steps + 1,
        "error": error,
        "simulated_time_s": float(table["time"][-1]) if done else 0.0,
        "wall_time_s": wall_time,
        "scenario": {key: getattr(scenario, key) for key in scenario.__dataclass_fields__},
        "target_speed_rad_s": scenario.sun_speed(gearset),
        "nominal_load_torque_nm": scenario.nominal_load(gearset),
    }
    out["real_time_factor"] = out["simulated_time_s"] / wall_time if wall_time > 0 else math.inf
    end = float(table["time"][-1]) if done else 0.0
    steps = np.nonzero(table["time"][:-1] >= end - scenario.window - 1e-9 * scenario.step)[0] if done else []
    if len(steps) == 0 or end < scenario.window * (1 - 1e-9):
        return out
    before, after = steps, steps + 1
    power_in = table["sun_torque"][after] * table["motor_speed"][before]
    power_out = table["shaft_torque"][before] * table["carrier_speed"][after]
    steady = {
        "window_s": [float(table["time"][before[0]]), float(table["time"][after[-1]])],
        "motor_speed_rad_s": float(np.mean(table["motor_speed"][after])),
        "speed_error": float(np.mean(table["motor_speed"][after]) / scenario.sun_speed(gearset) - 1)
        if scenario.sun_speed(gearset) > 0 else None,
        "carrier_speed_rad_s": float(np.mean(table["carrier_speed"][after])),
        "mean_sun_torque_nm": float(np.mean(table["sun_torque"][after])),
        "mean_ring_torque_nm": float(np.mean(table["ring_torque"][after])),
        "mean_shaft_torque_nm": float(np.mean(table["shaft_torque"][before])),
        "mean_load_torque_nm": float(np.mean(table["load_torque"][after])),
        "power_in_w": float(np.mean(power_in)),
        "power_out_w": float(np.mean(power_out)),
    }
    steady["power_ratio"] = steady["power_out_w"] / steady["power_in_w"] if steady["power_in_w"] else None
    steady["torque_balance"] = (
        (steady["mean_sun_torque_nm"] + steady["mean_ring_torque_nm"]) / steady["mean_shaft_torque_nm"] - 1
        if steady["mean_shaft_torque_nm"] else None
    )
    steady["power_balanced_1e-4"] = steady["power_ratio"] is not None and abs(steady["power_ratio"] - 1) <= 1e-4
    out["steady"] = steady
    out["load_step"] = _load_step(scenario, files)
    return out


def _load_step(scenario: DrivetrainScenario, files: DrivetrainFiles) -> dict | None:
    """Mean ring-mesh force over the steady second before the load step and over the steady window (N)."""
    if not files.ring_mesh_force or scenario.load_step_time >= scenario.duration:
        return None
    times, forces = np.concatenate(files.ring_mesh_force).T
    start = max(0.0, scenario.load_step_time - scenario.window)
    before = forces[(times >= start) & (times < scenario.load_step_time)]
    after = forces[times >= scenario.duration - scenario.window]
    if before.size == 0 or after.size == 0:
        return None
    return {
        "before_n": float(before.mean()),
        "after_n": float(after.mean()),
        "ratio": float(after.mean() / before.mean()) if before.mean() else None,
        "load_ratio": 1.0 + scenario.load_step,
    }


def write_summary(out_dir, data: dict) -> Path:
    """Write ``data`` to ``out_dir``/summary.json; returns its path."""
    path = Path(out_dir) / "summary.json"
    path.write_text(json.dumps(data, indent=2, default=float) + "\n", encoding="utf-8")
    return path
