"""FMI variable lists of the two FMUs, and parameters back to a gear set.

This module describes the FMUs' interfaces in plain data, so the pythonfmu
slaves in ``fmu_src/`` stay short and planetfmu itself never imports
pythonfmu: :func:`register` receives the pythonfmu module from the slave.

Gearbox parameters are named after the TOML schema: ``[gearset]`` keys as they
are, other sections prefixed with the section name (``sun_mass``,
``mesh_sun_planet_stiffness_max``, ``damping_stiffness_coefficient``, ...).
All are SI (angles in rad); ``[operation]`` gives the start values of the
inputs ``input_speed`` (rad/s) and ``input_torque`` (N*m); ``[sensor]``
belongs to the RingSensor FMU.  The number of planets is fixed when an FMU is
built (it sets the variable list).

Each variable carries what modelDescription.xml declares about it: its unit
(every Real has one, ``"1"`` for a dimensionless quantity; :data:`UNITS` gives
their SI base units), and ``min``/``max`` wherever the gear set's validation
has a rule.  FMI bounds are inclusive, so a rule "> 0" is declared as
``min = 0`` with ``min_exclusive`` noting that 0 itself is refused.  pythonfmu
cannot write units, bounds or these capabilities; :mod:`.build` adds them to
the built FMU from this data (:func:`declarations`).  docs/fmu.md lists them.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config import Body, Damping, GearSet, Geometry, Mesh, Problem, Sensor, gearset_from_dict, gearset_to_dict
from ..dynamics.channels import FIXED_FRAME, output_names
from ..dynamics.kinematics import kinematics
from ..dynamics.stability import UnstableOperatingPoint
from ..errors import ConfigError

__all__ = [
    "VariableSpec",
    "CONFIG_FILE",
    "gearbox_variables",
    "sensor_variables",
    "gearset_from_parameters",
    "sensor_from_parameters",
    "sensor_planet_angles",
    "sensor_geometry",
    "gearset_from_resources",
    "register",
    "GEARBOX_OUTPUTS",
    "WINDOW_CODES",
    "FRAME_CODES",
    "UNITS",
    "DISPLAY_UNITS",
    "FmuDeclarations",
    "declarations",
    "default_experiment",
    "output_names",
    "fmu_name",
    "fmu_message",
    "FRAME_FILE",
    "frame_name",
    "frame_names",
    "fmu_file_name",
    "frame_size_from_resources",
    "frame_connections",
    "write_frame",
    "write_initial_frame",
    "write_fixed_frame",
    "check_frame_inputs",
    "FIXED_FRAME",
    "fixed_frame_outputs",
]

CONFIG_FILE = "planetfmu_config.json"  # in the FMU's resources: the build-time config
FRAME_FILE = "planetfmu_frame_size.txt"  # in the FMU's resources: the build-time frame size K
FRAME_CHANNELS = ("carrier_angle_frame",)  # gearbox frame outputs besides the engine channels
WINDOW_CODES = {"distance": 0, "hann": 1}
FRAME_CODES = {"carrier": 0, "fixed": 1}  # the RingSensor's `frame` parameter: Sensor.frame


@dataclass(frozen=True)
class VariableSpec:
    """One FMI scalar variable and what modelDescription.xml declares about it.

    Attributes
    ----------
    name : str
    type : {"Real", "Integer", "Boolean"}
    causality : {"parameter", "input", "output", "local"}
    variability : {"constant", "fixed", "tunable", "discrete", "continuous"}
    start : float, int or bool
        The start value; for an output with ``initial="calculated"`` only the
        value before initialisation (not declared: initialisation computes it).
    description : str
    initial : str or None
        FMI ``initial`` attribute ("exact", "calculated") where one is needed.
    unit : str or None
        Unit of a Real (a key of :data:`UNITS`); None for Integer and Boolean,
        which FMI 2.0 gives no unit.
    min, max : float, int or None
        Inclusive FMI bounds, where the model has a rule.
    min_exclusive, max_exclusive : bool
        The rule excludes the bound itself (e.g. a mass > 0 is declared
        ``min = 0``, which FMI cannot say more precisely).
    display_unit : str or None
        Unit a tool should show (a key of :data:`DISPLAY_UNITS`), e.g. deg.
    """

    name: str
    type: str
    causality: str
    variability: str
    start: Any
    description: str
    initial: str | None = None
    unit: str | None = None
    min: Any = None
    max: Any = None
    min_exclusive: bool = False
    max_exclusive: bool = False
    display_unit: str | None = None

    def rule(self) -> str:
        """The bounds as a readable rule, e.g. ">= 1 and < 2", or "" without bounds."""
        parts = []
        if self.min is not None:
            parts.append(f"{'>' if self.min_exclusive else '>='} {self.min:g}")
        if self.max is not None:
            parts.append(f"{'<' if self.max_exclusive else '<='} {self.max:g}")
        return " and ".join(parts)


# SI base-unit exponents of every unit the FMUs use (FMI 2.0 <BaseUnit>: kg, m,
# s, A, K, mol, cd, rad); "1" is a dimensionless quantity.  rad is kept as a
# base unit, as FMI recommends, so that rad/s and Hz (or 1/s) stay apart.
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "kg": {"kg": 1},
    "m": {"m": 1},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "Hz": {"s": -1},
    "1/m": {"m": -1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "m/s2": {"m": 1, "s": -2},
    # the drivetrain FMUs (planetfmu.fmi.drivetrain_variables)
    "kg.m2": {"kg": 1, "m": 2},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.m.s2/rad2": {"kg": 1, "m": 2, "rad": -2},
}
# Display units (value in the unit = factor * value in SI): the TOML schema's.
DISPLAY_UNITS: dict[str, tuple[str, float]] = {
    "deg": ("rad", 180 / math.pi),
    "rpm": ("rad/s", 60 / (2 * math.pi)),
}

# field: (unit, text, bounds); bounds as keyword arguments of VariableSpec,
# the rules of planetfmu.config's validation.
_POSITIVE = dict(min=0.0, min_exclusive=True)
_NONNEGATIVE = dict(min=0.0)
_BODY_FIELDS = {
    "mass": ("kg", "mass", _POSITIVE),
    "equivalent_mass": ("kg", "I/r^2 in u = r*theta coordinates", _POSITIVE),
    "bearing_stiffness": ("N/m", "radial bearing stiffness", _NONNEGATIVE),
    "torsional_stiffness": ("N/m", "torsional support stiffness on u = r*theta", _NONNEGATIVE),
}
_MESH_FIELDS = {
    "stiffness_max": ("N/m", "mesh stiffness with two tooth pairs in contact", _POSITIVE),
    "stiffness_min": ("N/m", "mesh stiffness with one tooth pair in contact (<= stiffness_max)", _POSITIVE),
    "contact_ratio": ("1", "transverse contact ratio", dict(min=1.0, max=2.0, max_exclusive=True)),
}
_DAMPING_FIELDS = {
    "mass_coefficient": ("1/s", "Rayleigh coefficient a of C = a*M + b*K_mean", _NONNEGATIVE),
    "stiffness_coefficient": ("s", "Rayleigh coefficient b of C = a*M + b*K_mean", _NONNEGATIVE),
}


def _real(name, start, unit, text, causality="parameter", variability="fixed", initial=None, **bounds) -> VariableSpec:
    return VariableSpec(name, "Real", causality, variability, float(start), text, initial, unit=unit, **bounds)


def _integer(name, start, text, causality="parameter", variability="fixed", initial=None, **bounds) -> VariableSpec:
    return VariableSpec(name, "Integer", causality, variability, int(start), text, initial, **bounds)


def _gearbox_parameters(gearset: GearSet) -> list[VariableSpec]:
    g = gearset.geometry
    specs = [
        _integer("planets", g.planets, "number of planets, fixed at build", "local", "constant", min=1),
        _integer("sun_teeth", g.sun_teeth, "sun tooth count Zs", min=1),
        _integer("planet_teeth", g.planet_teeth, "planet tooth count Zp", min=1),
        _integer("ring_teeth", g.ring_teeth, "ring tooth count Zr = Zs + 2*Zp", min=1),
        _real("module", g.module, "m", "module", **_POSITIVE),
        _real("pressure_angle", g.pressure_angle, "rad", "pressure angle", min=0.0, max=math.pi / 2,
              min_exclusive=True, max_exclusive=True, display_unit="deg"),
    ]
    for body in ("sun", "planet", "ring", "carrier"):
        spec: Body = getattr(gearset, body)
        for field, (unit, text, bounds) in _BODY_FIELDS.items():
            value = gearset.equivalent_mass(body) if field == "equivalent_mass" else getattr(spec, field)
            where = "carrier-planet bearing stiffness" if (body, field) == ("planet", "bearing_stiffness") else text
            specs.append(_real(f"{body}_{field}", value, unit, f"{body}: {where}", **bounds))
    for mesh in ("sun_planet", "ring_planet"):
        spec: Mesh = getattr(gearset, mesh)
        for field, (unit, text, bounds) in _MESH_FIELDS.items():
            value = gearset.contact_ratio(mesh) if field == "contact_ratio" else getattr(spec, field)
            specs.append(_real(f"mesh_{mesh}_{field}", value, unit, f"{mesh.replace('_', '-')} {text}", **bounds))
    for field, (unit, text, bounds) in _DAMPING_FIELDS.items():
        specs.append(_real(f"damping_{field}", getattr(gearset.damping, field), unit, text, **bounds))
    specs += _fault_parameters(gearset)
    specs += _error_parameters(gearset)
    return specs


def _error_parameters(gearset: GearSet) -> list[VariableSpec]:
    """The eccentricities and transmission error amplitudes (docs/faults.md, 'Displacement errors').

    Planet position errors stay fixed at build: they move the planets.
    """
    errors = gearset.errors
    specs = []
    for member, where in (("sun", "the sun's pitch circle from its axis"), ("carrier", "the carrier's pin circle from its axis")):
        specs.append(_real(f"errors_{member}_eccentricity", getattr(errors, f"{member}_eccentricity"), "m",
                           f"{member} run-out: offset of {where}", **_NONNEGATIVE))
        specs.append(_real(f"errors_{member}_eccentricity_angle", getattr(errors, f"{member}_eccentricity_angle"), "rad",
                           f"direction of the {member} run-out at mesh phase 0, in the carrier frame from planet 1",
                           display_unit="deg"))
    n = gearset.geometry.planets
    for mesh in ("sun_planet", "ring_planet"):
        amplitudes = getattr(errors, f"{mesh}_transmission_error") or (0.0,) * n
        for planet, amplitude in enumerate(amplitudes, start=1):
            specs.append(_real(f"errors_{mesh}_transmission_error_{planet}", amplitude, "m",
                               f"amplitude of the static transmission error of planet {planet}'s "
                               f"{mesh.replace('_', '-')} mesh (first mesh harmonic)", **_NONNEGATIVE))
    return specs


def _errors_from_parameters(values: Mapping[str, Any], base: GearSet):
    """``base``'s errors with the eccentricities and transmission errors of the ``errors_*`` parameters."""
    n = base.geometry.planets
    changes = {}
    for member in ("sun", "carrier"):
        changes[f"{member}_eccentricity"] = float(values[f"errors_{member}_eccentricity"])
        changes[f"{member}_eccentricity_angle"] = float(values[f"errors_{member}_eccentricity_angle"])
    for mesh in ("sun_planet", "ring_planet"):
        amplitudes = tuple(float(values[f"errors_{mesh}_transmission_error_{k}"]) for k in range(1, n + 1))
        changes[f"{mesh}_transmission_error"] = amplitudes if any(amplitudes) else ()
    return dataclasses.replace(base.errors, **changes)


def _fault_parameters(gearset: GearSet) -> list[VariableSpec]:
    """``fault_<k>_tooth``, ``_severity`` (crack, spall) and ``_extent`` (spall) of each fault of the build.

    Which gear, planet and flank, and the kind, are fixed at build (docs/faults.md).
    """
    specs = []
    for k, fault in enumerate(gearset.faults, start=1):
        where = fault.member if fault.planet is None else f"planet {fault.planet}"
        what = f"fault {k} ({fault.kind} of a {where} tooth{', ' + fault.flank + ' flank' if fault.flank else ''}; fixed at build)"
        specs.append(_integer(f"fault_{k}_tooth", fault.tooth, f"{what}: the damaged tooth, 1 .. the tooth count", min=1))
        if fault.kind != "breakage":
            specs.append(_real(f"fault_{k}_severity", fault.severity, "1",
                               f"{what}: relative loss of mesh stiffness while the tooth is loaded", min=0.0, max=1.0,
                               max_exclusive=True))
        if fault.kind == "spall":
            specs.append(_real(f"fault_{k}_extent", fault.extent, "1",
                               f"{what}: part of the tooth's contact the spall covers", **_POSITIVE, max=1.0))
    return specs


def _faults_from_parameters(values: Mapping[str, Any], base: GearSet) -> tuple:
    faults = []
    for k, fault in enumerate(base.faults, start=1):
        changes = {"tooth": int(values[f"fault_{k}_tooth"])}
        if fault.kind != "breakage":
            changes["severity"] = float(values[f"fault_{k}_severity"])
        if fault.kind == "spall":
            changes["extent"] = float(values[f"fault_{k}_extent"])
        faults.append(dataclasses.replace(fault, **changes))
    return tuple(faults)


GEARBOX_OUTPUTS = ("carrier_angle", "carrier_speed", "mesh_frequency", "sun_torque", "ring_torque")


def frame_name(name: str, k: int) -> str:
    """FMI 2.0 structured name of sample ``k`` (1..K) of the frame variable ``name``, e.g. ``v_1[3]``."""
    return f"{name}[{k}]"


def frame_names(names, frame_size: int) -> list[str]:
    """``name[k]`` for every name of ``names`` and k = 1..K, name by name (each array contiguous)."""
    return [frame_name(name, k) for name in names for k in range(1, frame_size + 1)]


def fmu_file_name(name: str, frame_size: int = 1, fmi_version: int = 2) -> str:
    """File name of the FMU ``name`` built with ``frame_size`` K: ``name.fmu``, or ``name_K<K>.fmu`` for K > 1.

    FMUs of different K differ in their variables, so they are kept apart
    in one folder.  An FMI 3.0 build (``fmi_version`` 3) appends ``_fmi3``:
    ``name_fmi3.fmu``, ``name_K<K>_fmi3.fmu``.
    """
    stem = name if frame_size == 1 else f"{name}_K{frame_size}"
    return f"{stem}.fmu" if fmi_version == 2 else f"{stem}_fmi{fmi_version}.fmu"


def _check_frame_size(frame_size) -> int:
    if isinstance(frame_size, bool) or not isinstance(frame_size, int) or frame_size < 1:
        raise ConfigError([f"frame_size must be an integer >= 1 (samples per communication step), got {frame_size!r}"])
    return frame_size


def _gearbox_output_texts(n: int) -> dict:
    texts = {
        "carrier_angle": ("rad", "carrier angle in the fixed frame, unwrapped, 0 at the start time", {}),
        "carrier_speed": ("rad/s", "carrier speed", _NONNEGATIVE),
        "mesh_frequency": ("Hz", "gear mesh frequency", _NONNEGATIVE),
        "sun_torque": ("N.m", "torque the gearbox takes from the input shaft (positive: power in), mean over the "
                       "step, never delayed: sun teeth torque + J_eq * d(input_speed)/dt", {}),
        "ring_torque": ("N.m", "torque the housing exerts on the ring to hold it (reaction on the mounts), mean "
                        "over the step, never delayed", {}),
        "ring_acc_x": ("m/s2", "ring acceleration along x, carrier frame", {}),
        "ring_acc_y": ("m/s2", "ring acceleration along y, carrier frame", {}),
        "carrier_angle_frame": ("rad", "carrier angle at the sample's instant (delayed like the vibration)", {}),
        "ring_acc_fixed_x": ("m/s2", "ring acceleration along the housing's x, fixed frame (docs/model.md)", {}),
        "ring_acc_fixed_y": ("m/s2", "ring acceleration along the housing's y, fixed frame (docs/model.md)", {}),
    }
    for i in range(1, n + 1):
        texts[f"v_{i}"] = ("m/s2", f"planet {i} contribution: dynamic ring-mesh force / ring mass", {})
        texts[f"sun_mesh_force_{i}"] = ("N", f"sun-planet {i} mesh force", {})
        texts[f"ring_mesh_force_{i}"] = ("N", f"ring-planet {i} mesh force", {})
    return texts


def gearbox_variables(gearset: GearSet, frame_size: int = 1) -> list[VariableSpec]:
    """Variables of the PlanetaryGearbox FMU, start values from ``gearset``.

    Outputs are ``initial="calculated"``: fmi2ExitInitializationMode computes
    them from the parameters and inputs, so they declare no start value.

    Parameters
    ----------
    gearset : GearSet
    frame_size : int
        Samples per communication step K (-), fixed at build.  K = 1: today's
        scalar outputs.  K > 1: the vibration channels and
        ``carrier_angle_frame`` as ``name[k]``, k = 1..K (sample k of the step
        [t, t + h] at t + k*h/K, delayed by ``acquisition_delay_samples`` of
        h/K with antialias), the scalars ``carrier_angle``, ``carrier_speed``
        and ``mesh_frequency`` undelayed at t + h, and the constant ``frame_size``.
    """
    K = _check_frame_size(frame_size)
    op = gearset.operation
    specs = _gearbox_parameters(gearset)
    if K > 1:
        specs.insert(1, _integer("frame_size", K, "samples per communication step K, fixed at build", "local", "constant", min=1))
    delay_name = "acquisition_delay_steps" if K == 1 else "acquisition_delay_samples"
    specs.append(
        VariableSpec(
            "antialias",
            "Boolean",
            "parameter",
            "fixed",
            False,
            f"acquire outputs like a DAQ (anti-aliased, delayed by {delay_name}) instead of point values",
        )
    )
    specs.append(
        VariableSpec(
            "exact_speed",
            "Boolean",
            "parameter",
            "fixed",
            False,
            "decompose the model at every distinct input_speed (slow when it changes every step) instead of "
            "interpolating between speed nodes while it changes (docs/time.md)",
        )
    )
    if K == 1:
        specs.append(
            _integer(
                "acquisition_delay_steps", 0, "communication steps by which the outputs lag with antialias on, else 0",
                "output", "discrete", "calculated", min=0,
            )
        )
    else:
        specs.append(
            _integer(
                "acquisition_delay_samples", 0,
                "samples of h/K by which the frame outputs lag with antialias on (17), else 0",
                "output", "discrete", "calculated", min=0,
            )
        )
    specs += [
        _real("input_speed", op.input_speed, "rad/s", "sun (input) speed, held over each step", "input", "continuous",
              display_unit="rpm", **_NONNEGATIVE),
        _real("input_torque", op.input_torque, "N.m", "torque on the sun, balanced by the carrier, held over each "
              "step (the vibration observer's load; 0 when load_torque loads the carrier)", "input", "continuous"),
        _real("load_torque", 0.0, "N.m", "torque with which the driven machine resists at the carrier (positive: "
              "power out), held over each step; input_torque must then be 0", "input", "continuous"),
    ]
    n = gearset.geometry.planets
    texts = _gearbox_output_texts(n)
    if K == 1:
        for name in GEARBOX_OUTPUTS + tuple(output_names(n)) + FIXED_FRAME:
            unit, text, bounds = texts[name]
            specs.append(_real(name, 0.0, unit, text, "output", "continuous", "calculated", **bounds))
        return specs
    for name in GEARBOX_OUTPUTS:
        unit, text, bounds = texts[name]
        specs.append(_real(name, 0.0, unit, f"{text}, at the end of the step (undelayed)", "output", "continuous",
                           "calculated", **bounds))
    for name in tuple(output_names(n)) + FRAME_CHANNELS + FIXED_FRAME:
        unit, text, bounds = texts[name]
        for k in range(1, K + 1):
            specs.append(_real(frame_name(name, k), 0.0, unit, f"{text}, sample {k} of {K}", "output", "continuous",
                               "calculated", **bounds))
    return specs


def sensor_variables(gearset: GearSet, frame_size: int = 1) -> list[VariableSpec]:
    """Variables of the RingSensor FMU, start values from ``gearset``.

    Outputs are ``initial="calculated"`` (computed from the inputs at
    fmi2ExitInitializationMode), so they declare no start value.  With
    ``frame_size`` K > 1 the inputs ``carrier_angle``, ``v_i`` and outputs
    ``signal``, ``mf_i`` are frames ``name[k]``, k = 1..K, each sample
    computed from the inputs of the same k, plus the constant ``frame_size``.
    """
    K = _check_frame_size(frame_size)
    s = gearset.sensor
    n = gearset.geometry.planets

    def names(name):
        return [name] if K == 1 else [frame_name(name, k) for k in range(1, K + 1)]

    def sample(text, name):
        return text if K == 1 else f"{text}, sample {name.rpartition('[')[2].rstrip(']')} of {K}"

    specs = [
        _integer("planets", n, "number of planets, fixed at build", "local", "constant", min=1),
        _real("ring_radius", s.ring_radius, "m", "R_r of the paper's eq. (1)-(3), > carrier_radius", **_POSITIVE),
        _real("carrier_radius", s.carrier_radius, "m", "R_c of the paper's eq. (1)-(3)", **_POSITIVE),
        _real("sensor_angle", s.angle, "rad", "transducer position in the fixed frame (the paper: pi/2)",
              display_unit="deg"),
        _integer("window", WINDOW_CODES[s.window], "modulation window: 0 distance (the paper's eq. 2), 1 hann (its Fig. 6)",
                 min=min(WINDOW_CODES.values()), max=max(WINDOW_CODES.values())),
        _real("hann_alpha", s.hann_alpha, "1", "hann window value at closest approach", **_NONNEGATIVE),
        _real("hann_beta", s.hann_beta, "1", "hann window depth: alpha*(1 - beta) at the farthest position",
              min=0.0, max=1.0),
        _integer("frame", FRAME_CODES[s.frame],
                 "what the transducer reads: 0 carrier (V_i as it is, the paper), 1 fixed (on the housing, radial "
                 "axis at sensor_angle: V_i projected from planet i's ring-mesh line of action)",
                 min=min(FRAME_CODES.values()), max=max(FRAME_CODES.values())),
    ]
    if K > 1:
        specs.insert(1, _integer("frame_size", K, "samples per communication step K, fixed at build", "local", "constant", min=1))
    specs += [
        _real(name, 0.0, "rad", sample("carrier angle in the fixed frame", name), "input", "continuous")
        for name in names("carrier_angle")
    ]
    for i in range(1, n + 1):
        specs += [
            _real(name, 0.0, "m/s2", sample(f"carrier-frame vibration V_{i} modulated by planet {i}'s window", name),
                  "input", "continuous")
            for name in names(f"v_{i}")
        ]
    specs += [
        _real(name, 0.0, "m/s2", sample("transducer acceleration, eq. (3) scaled by (R_r - R_c)", name), "output",
              "continuous", "calculated")
        for name in names("signal")
    ]
    for i in range(1, n + 1):
        specs += [
            _real(name, 0.0, "1/m", sample(f"modulation function of planet {i}", name), "output", "continuous",
                  "calculated")
            for name in names(f"mf_{i}")
        ]
    return specs


def frame_size_from_resources(resources: str | Path | None) -> int:
    """The build-time frame size K an FMU's resources record (1 if absent)."""
    if resources is None:
        return 1
    path = Path(resources) / FRAME_FILE
    if not path.exists():
        return 1
    return _check_frame_size(int(path.read_text(encoding="utf-8").strip()))


def frame_connections(coupling: str, planets: int, frame_size: int) -> list[tuple[str, str]]:
    """(gearbox output, sensor input) pairs wiring FMUs of ``frame_size`` K, every sample k.

    For K = 1 :func:`planetfmu.signals.sensor.sensor_connections`; for K > 1
    each of its pairs for k = 1..K, the gearbox's ``carrier_angle_frame[k]``
    (the angle of sample k, delayed like the vibration) feeding the sensor's
    ``carrier_angle[k]``.
    """
    from ..signals.couplings import sensor_connections

    pairs = sensor_connections(coupling, planets)
    if frame_size == 1:
        return pairs
    rename = {"carrier_angle": "carrier_angle_frame"}
    return [
        (frame_name(rename.get(source, source), k), frame_name(target, k))
        for source, target in pairs
        for k in range(1, frame_size + 1)
    ]


def write_frame(block, frame) -> None:
    """Write a :class:`~planetfmu.runs.stream.StreamFrame`'s samples into ``block``.

    ``block`` is the (channels + 1, K) view of the gearbox's frame buffer
    (:meth:`~.frame_buffer.FrameBuffer.block` of
    ``output_names(N) + FRAME_CHANNELS``): the engine channels in
    ChannelLayout order, then ``carrier_angle_frame``, a row each.
    """
    block[:-1] = frame.values.T
    block[-1] = frame.carrier_angle_frame


def write_initial_frame(block, outputs) -> None:
    """Frame outputs before the first step: every sample of ``block`` (as :func:`write_frame`) holds the point
    values of ``outputs`` (a :class:`~planetfmu.runs.stream.StreamOutputs`) at the start."""
    block[:-1] = outputs.values[:, None]
    block[-1] = outputs.carrier_angle


def fixed_frame_outputs(out) -> dict:
    """The gearbox's fixed-frame outputs :data:`FIXED_FRAME` of a K = 1 step, by FMI 2 variable name.

    ``out`` is a :class:`~planetfmu.runs.stream.StreamOutputs`.  A K > 1
    build writes its frames with :func:`write_fixed_frame`.
    """
    import numpy as np

    return dict(zip(FIXED_FRAME, np.atleast_2d(np.asarray(out.fixed, dtype=float))[0].tolist()))


def write_fixed_frame(block, out) -> None:
    """Write the fixed-frame outputs of ``out`` into ``block``, the (2, K) view of :data:`FIXED_FRAME`'s frames.

    ``out`` is a :class:`~planetfmu.runs.stream.StreamFrame`, or the
    :class:`~planetfmu.runs.stream.StreamOutputs` point values before the
    first step (every sample then holds them).
    """
    import numpy as np

    fixed = np.atleast_2d(np.asarray(out.fixed, dtype=float))  # (samples, 2)
    block[:] = fixed.T  # one row of samples broadcasts over K


def check_frame_inputs(angles, vibrations) -> None:
    """Refuse sensor frame inputs that are not finite numbers, naming the first one (e.g. ``v_2[3]``).

    Parameters
    ----------
    angles : ndarray (K,)
        ``carrier_angle[k]`` (rad).
    vibrations : ndarray (K, N)
        ``v_i[k]`` (m/s^2).

    Raises
    ------
    InputError
    """
    import numpy as np

    from ..config.checks import require_finite

    if np.all(np.isfinite(angles)) and np.all(np.isfinite(vibrations)):
        return
    for k, angle in enumerate(angles, start=1):
        require_finite(frame_name("carrier_angle", k), float(angle))
    for i in range(vibrations.shape[1]):
        for k, value in enumerate(vibrations[:, i], start=1):
            require_finite(frame_name(f"v_{i + 1}", k), float(value))


@dataclass(frozen=True)
class FmuDeclarations:
    """Everything modelDescription.xml declares for one FMU, beyond what pythonfmu writes.

    Attributes
    ----------
    variables : list of VariableSpec
    capabilities : dict
        CoSimulation flags (name -> bool).
    default_experiment : dict
        ``startTime``, ``stopTime`` (may be absent), ``stepSize`` (s).
    """

    variables: list
    capabilities: dict
    default_experiment: dict


# Capabilities that hold for every parameter value: the gearbox with antialias
# refuses a changed step size (its filter is designed for the first), so it
# cannot declare variable communication steps; the sensor is stateless.
_CAPABILITIES = {
    "PlanetaryGearbox": dict(
        canHandleVariableCommunicationStepSize=False, canGetAndSetFMUstate=True, canSerializeFMUstate=True
    ),
    "RingSensor": dict(
        canHandleVariableCommunicationStepSize=True, canGetAndSetFMUstate=True, canSerializeFMUstate=True
    ),
}
_VARIABLES = {"PlanetaryGearbox": gearbox_variables, "RingSensor": sensor_variables}
PAPER_REVOLUTIONS = 16  # carrier revolutions of the paper's run
PAPER_STEP = 2e-5  # s: the paper's 50 kHz sampling


def default_experiment(gearset: GearSet) -> dict:
    """The paper's run for ``gearset``: 16 carrier revolutions at 50 kHz from t = 0 (s).

    1.488 s for Table 1.  With a zero input speed the carrier never turns and
    no stop time is given.
    """
    experiment = {"startTime": 0.0, "stepSize": PAPER_STEP}
    f_carrier = kinematics(gearset).carrier_frequency_hz
    if f_carrier > 0:
        experiment["stopTime"] = PAPER_REVOLUTIONS / f_carrier
    return experiment


def declarations(name: str, gearset: GearSet, frame_size: int = 1) -> FmuDeclarations | None:
    """What the FMU ``name`` ("PlanetaryGearbox" or "RingSensor") of ``frame_size`` K declares for ``gearset``; None for another name."""
    if name not in _VARIABLES:
        return None
    experiment = default_experiment(gearset)
    experiment["stepSize"] = frame_size * PAPER_STEP  # K samples of the paper's 50 kHz per step
    return FmuDeclarations(_VARIABLES[name](gearset, frame_size), dict(_CAPABILITIES[name]), experiment)


def fmu_name(field: str | None) -> str | None:
    """The FMU variable that carries the TOML-schema field ``field`` (e.g. "sun.mass" -> "sun_mass").

    The naming rule of this module: ``[gearset]`` keys as they are, the
    ``[sensor]`` keys as they are (but ``angle`` is ``sensor_angle``), the
    operating point as the gearbox inputs, every other section as a prefix.
    """
    if field is None:
        return None
    section, _, key = field.rpartition(".")
    fault = re.fullmatch(r"fault\[(\d+)\]", section)
    if fault:  # fault[k].severity -> fault_k_severity
        return f"fault_{fault.group(1)}_{key}"
    if section == "gearset":
        return key
    if section == "sensor":
        return "sensor_angle" if key == "angle" else key
    if section == "operation":
        return {"input_speed_rpm": "input_speed"}.get(key, key)
    if section == "errors":  # angles in rad, one amplitude per planet: errors.x_angle_deg -> errors_x_angle, [k] -> _k
        key = re.sub(r"\[(\d+)\]$", r"_\1", key.removesuffix("_deg") if key.endswith("_angle_deg") else key)
    return f"{section.replace('.', '_')}_{key}"


def fmu_message(error: Exception) -> str:
    """The text of a library error for an FMU's log, parameters named as the FMU's variables."""
    if isinstance(error, UnstableOperatingPoint):
        return error.describe(fmu_name)
    if isinstance(error, ConfigError):
        return str(ConfigError([p.renamed(fmu_name) if isinstance(p, Problem) else p for p in error.problems]))
    return str(error)


def _validated(build):
    try:
        return build()
    except ConfigError as error:
        raise ConfigError([p.renamed(fmu_name) if isinstance(p, Problem) else p for p in error.problems]) from None


def gearset_from_parameters(values: Mapping[str, Any], base: GearSet) -> GearSet:
    """The gear set described by gearbox parameter ``values`` (SI); sensor, operation, planet positions from ``base``.

    The faults are ``base``'s, with the tooth, severity and extent of the
    ``fault_<k>_*`` parameters, the eccentricities and transmission errors those of the ``errors_*`` ones.

    Raises
    ------
    ConfigError
        Listing every rule the values break.
    """
    geometry = Geometry(
        planets=base.geometry.planets,
        sun_teeth=int(values["sun_teeth"]),
        planet_teeth=int(values["planet_teeth"]),
        ring_teeth=int(values["ring_teeth"]),
        module=float(values["module"]),
        pressure_angle=float(values["pressure_angle"]),
    )
    bodies = {
        body: Body(**{field: float(values[f"{body}_{field}"]) for field in _BODY_FIELDS})
        for body in ("sun", "planet", "ring", "carrier")
    }
    meshes = {
        mesh: Mesh(**{field: float(values[f"mesh_{mesh}_{field}"]) for field in _MESH_FIELDS})
        for mesh in ("sun_planet", "ring_planet")
    }
    damping = Damping(**{field: float(values[f"damping_{field}"]) for field in _DAMPING_FIELDS})
    return _validated(
        lambda: GearSet(geometry=geometry, damping=damping, operation=base.operation, sensor=base.sensor,
                        faults=_faults_from_parameters(values, base), errors=_errors_from_parameters(values, base),
                        **bodies, **meshes)
    )


def sensor_planet_angles(base: GearSet) -> tuple[float, ...] | None:
    """The planets' angles psi_n (rad) for the RingSensor of a build with position errors, else None (equal spacing)."""
    return None if base.errors.symmetric else base.planet_angles()


def sensor_geometry(base: GearSet) -> tuple[tuple[float, ...] | None, float]:
    """What the RingSensor takes from its build's gear set: :func:`sensor_planet_angles` and the pressure angle alpha (rad).

    alpha sets the direction of each planet's ring-mesh line of action, which
    a fixed-frame transducer (``frame`` 1) projects on its axis.
    """
    return sensor_planet_angles(base), base.geometry.pressure_angle


def sensor_from_parameters(values: Mapping[str, Any]) -> Sensor:
    """The transducer described by RingSensor parameter ``values`` (SI).

    Raises
    ------
    ConfigError
        If the radii, window or frame break a rule (checked as part of a gear set).
    """
    codes = {code: name for name, code in WINDOW_CODES.items()}
    window = codes.get(int(values["window"]), f"code {values['window']}")
    frames = {code: name for name, code in FRAME_CODES.items()}
    frame = frames.get(int(values["frame"]), f"code {values['frame']}")
    sensor = Sensor(
        ring_radius=float(values["ring_radius"]),
        carrier_radius=float(values["carrier_radius"]),
        angle=float(values["sensor_angle"]),
        window=window,
        hann_alpha=float(values["hann_alpha"]),
        hann_beta=float(values["hann_beta"]),
        frame=frame,
    )
    _validated(lambda: GearSet(sensor=sensor))  # validates the sensor's rules
    return sensor


def gearset_from_resources(resources: str | Path | None) -> GearSet:
    """The build-time gear set stored in an FMU's resources (Table 1 if absent)."""
    if resources is None:
        return GearSet()
    path = Path(resources) / CONFIG_FILE
    if not path.exists():
        return GearSet()
    return gearset_from_dict(json.loads(path.read_text(encoding="utf-8")))


def config_json(gearset: GearSet) -> str:
    """The gear set as the JSON an FMU's resources carry."""
    return json.dumps(gearset_to_dict(gearset), indent=1, sort_keys=True)


def register(slave, specs: list[VariableSpec], pythonfmu) -> None:
    """Set each variable's start value on ``slave`` and register it with pythonfmu.

    ``pythonfmu`` is the imported pythonfmu package of the calling slave.
    Calculated outputs hold their placeholder start until initialisation
    computes them.  Frame samples ``name[k]`` live in one
    :class:`~.frame_buffer.FrameBuffer`, ``slave._frames``, instead of
    attributes (the slave writes whole frames into it).  Units and bounds are not pythonfmu's business: the build
    adds them to modelDescription.xml (:func:`declarations`).
    """
    from .frame_buffer import FrameBuffer, is_frame_name

    kinds = {"Real": pythonfmu.Real, "Integer": pythonfmu.Integer, "Boolean": pythonfmu.Boolean}
    if "_frames" in vars(slave):
        raise RuntimeError("register is called once per slave (its frame buffer would be replaced)")
    frames = [spec for spec in specs if spec.type == "Real" and is_frame_name(spec.name)]
    slave._frames = buffer = FrameBuffer([spec.name for spec in frames], [spec.start for spec in frames])
    for spec in specs:
        options = dict(
            causality=getattr(pythonfmu.Fmi2Causality, spec.causality),
            variability=getattr(pythonfmu.Fmi2Variability, spec.variability),
            description=spec.description,
        )
        if spec.initial is not None:
            options["initial"] = getattr(pythonfmu.Fmi2Initial, spec.initial)
        if spec.name in buffer.slot:  # a frame sample: a slot of the slave's buffer, not an attribute
            options.update(getter=buffer.getter(spec.name), setter=buffer.setter(spec.name))
        else:
            setattr(slave, spec.name, spec.start)
        slave.register_variable(kinds[spec.type](spec.name, **options))


def parameter_values(slave, specs: list[VariableSpec]) -> dict[str, Any]:
    """Current values of the parameters of ``specs`` on ``slave``."""
    return {spec.name: getattr(slave, spec.name) for spec in specs if spec.causality == "parameter"}
