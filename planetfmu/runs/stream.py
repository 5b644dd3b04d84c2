"""One communication step at a time: the gearbox as a co-simulation component sees it.

:class:`GearboxStream` wraps an :class:`~planetfmu.dynamics.engine.Engine` for a
fixed-step master: each :meth:`GearboxStream.step` holds the inputs over the
step and returns the outputs at its end.

With ``antialias`` the outputs are acquired like :mod:`planetfmu.signals.acquisition`
does for a batch record, but causally: exact interval means at L times the
communication rate, then the same FIR, one output per step.  A causal
linear-phase filter delays by half its length, so the outputs after the step
ending at t describe the instant t - D*h (D = ``delay_steps``, 17), and the
carrier angle is delayed alike so that a sensor downstream stays consistent.
On the first step the stream learns h and fills the filter from the settled
state 2*D steps earlier (inputs held at their first values), so every output
is valid.  A master that labels the outputs after step k with
t_k + h - D*h, and runs D steps past its end, gets exactly the batch record
of :func:`planetfmu.runs.batch.simulate` (for the default periodic start: a
``static`` or ``rest`` start state applies where each path's engine starts,
2*D steps before t = 0 here, D steps before in the batch record).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..signals.acquisition import AntiAliasFilter
from ..config import GearSet
from ..dynamics.engine import Engine
from ..errors import InputError
from ..dynamics.kinematics import carrier_speed, kinematics

__all__ = ["GearboxStream", "StreamOutputs"]


class StreamOutputs:
    """Outputs of one step: carrier angle (rad), carrier speed (rad/s), channels."""

    __slots__ = ("carrier_angle", "carrier_speed", "values")

    def __init__(self, carrier_angle: float, carrier_speed: float, values: np.ndarray):
        self.carrier_angle = carrier_angle
        self.carrier_speed = carrier_speed
        self.values = values


class _CausalFir:
    """Streaming FIR on rows of internal samples, one output per push of L rows."""

    def __init__(self, taps: np.ndarray, channels: int):
        self.taps = taps
        self._buffer = np.zeros((2 * taps.size, channels))
        self._filled = taps.size  # starts on zero history

    def push(self, rows: np.ndarray) -> np.ndarray:
        T = self.taps.size
        n = rows.shape[0]
        if self._filled + n > self._buffer.shape[0]:
            keep = T - n
            self._buffer[:keep] = self._buffer[self._filled - keep : self._filled]
            self._filled = keep
        self._buffer[self._filled : self._filled + n] = rows
        self._filled += n
        # Convolution: the newest sample meets taps[0]; the taps are symmetric.
        return self.taps @ self._buffer[self._filled - T : self._filled]


class GearboxStream:
    """Stateful gearbox for a fixed-step master.

    Parameters
    ----------
    gearset : GearSet
    antialias : bool
        Acquire the outputs (anti-aliased, delayed by ``delay_steps``) instead
        of returning point values.
    input_speed, input_torque : float, optional
        Initial inputs (rad/s, N*m); default the operating point.
    start : {"periodic", "static", "rest"}
        Initial state of the engine.
    """

    def __init__(
        self,
        gearset: GearSet,
        *,
        antialias: bool = False,
        input_speed: float | None = None,
        input_torque: float | None = None,
        start: str = "periodic",
    ):
        self.gearset = gearset
        self.antialias = bool(antialias)
        self._start = start
        self.engine = Engine(gearset, start=start, input_speed=input_speed, input_torque=input_torque)
        self._step_size: float | None = None
        self._fir: _CausalFir | None = None
        self._history: deque[tuple[float, float]] = deque()  # (angle, carrier speed) at step ends
        self._last_speed = (float("nan"), float("nan"))  # (input speed, carrier speed) cache

    def get_state(self) -> dict:
        """Engine, filter and delay line as plain JSON-ready values (for FMU state)."""
        fir = None
        if self._fir is not None:
            fir = {"buffer": self._fir._buffer.tolist(), "filled": self._fir._filled}
        return {
            "engine": self.engine.get_state(),
            "step_size": self._step_size,
            "fir": fir,
            "history": [list(item) for item in self._history],
        }

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state` of a stream of the same gear set and antialias setting."""
        self.engine.set_state(state["engine"])
        self._step_size = state["step_size"]
        self._fir = None
        if state["fir"] is not None:
            design = AntiAliasFilter(1.0 / self._step_size)
            self._intervals = design.oversampling
            self._fir = _CausalFir(design.taps, self.engine.output_count)
            self._fir._buffer = np.array(state["fir"]["buffer"], dtype=float)
            self._fir._filled = int(state["fir"]["filled"])
        maxlen = AntiAliasFilter(1.0).delay_samples + 1 if self.antialias else None
        self._history = deque((tuple(item) for item in state["history"]), maxlen=maxlen)

    def _carrier_speed(self, input_speed: float) -> float:
        if input_speed != self._last_speed[0]:
            self._last_speed = (input_speed, carrier_speed(self.gearset, input_speed))
        return self._last_speed[1]

    @property
    def delay_steps(self) -> int:
        """Steps by which the outputs lag (0 without anti-aliasing)."""
        return AntiAliasFilter(1.0).delay_samples if self.antialias else 0

    def outputs(self) -> StreamOutputs:
        """Point values at the current instant (before the first step, also with antialias)."""
        engine = self.engine
        return StreamOutputs(engine.carrier_angle, carrier_speed(self.gearset, engine.input_speed), engine.outputs())

    def step(self, step_size: float, input_speed: float, input_torque: float) -> StreamOutputs:
        """Hold the inputs (rad/s, N*m) over ``step_size`` (s) and return the outputs.

        Raises
        ------
        InputError
            For invalid inputs or a non-positive step, or (with antialias) a
            step size that differs from the first one.
        """
        if not self.antialias:
            values = self.engine.step(step_size, input_speed, input_torque)
            return StreamOutputs(self.engine.carrier_angle, self._carrier_speed(self.engine.input_speed), values)
        if self._step_size is None:
            self._begin_acquisition(step_size, input_speed, input_torque)
        elif abs(step_size - self._step_size) > 1e-9 * self._step_size:
            # Masters that count time in integer nanoseconds (libcosim) round the
            # step by an ulp; a real change of step size would break the filter.
            raise InputError(
                f"step size must stay {self._step_size!r} s with anti-aliasing on (the filter is designed for it), "
                f"got {step_size!r}"
            )
        return self._acquire(input_speed, input_torque)

    def _begin_acquisition(self, step_size: float, input_speed: float, input_torque: float) -> None:
        if not (step_size > 0 and math.isfinite(step_size)):
            raise InputError(f"step size must be a finite number > 0 s, got {step_size!r}")
        design = AntiAliasFilter(1.0 / step_size)
        D = design.delay_samples
        self._step_size = step_size
        self._intervals = design.oversampling
        self._fir = _CausalFir(design.taps, self.engine.output_count)
        # Restart 2*D steps earlier on the settled state of the first inputs, so
        # that the filter holds real history from the first output on.
        f_mesh = kinematics(self.gearset, input_speed).mesh_frequency_hz
        phase0 = self.engine.phase
        self.engine = Engine(
            self.gearset,
            start=self._start,
            input_speed=input_speed,
            input_torque=input_torque,
            mesh_phase=phase0 - f_mesh * 2 * D * step_size,
        )
        self._history = deque(maxlen=D + 1)
        for _ in range(2 * D):
            self._acquire(input_speed, input_torque)

    def _acquire(self, input_speed: float, input_torque: float) -> StreamOutputs:
        engine = self.engine
        means = engine.step_means(self._step_size, input_speed, input_torque, self._intervals)
        self._history.append((engine.carrier_angle, self._carrier_speed(engine.input_speed)))
        values = self._fir.push(means)
        # The filter's centre is D steps back: report that instant's angle and speed.
        angle, speed = self._history[0]
        return StreamOutputs(angle, speed, values)
