"""The TOML schema of a gear set file: sections, keys, units, loading and writing.

The file uses the units named in its schema (pressure angle and sensor angle
in degrees, input speed in rpm); everything else, and every value once
loaded, is SI.  Unknown sections or keys are errors, never ignored.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .checks import DEG, RPM, Problem
from .faults import ToothFault
from .gearset import Errors, GearSet

__all__ = ["SCHEMA", "FAULT_KEYS", "ERROR_KEYS", "gearset_from_dict", "gearset_to_dict", "load_config"]


# section -> {toml key: (dataclass field, factor from TOML unit to SI)}
_BODY_KEYS = {
    "mass": ("mass", 1.0),
    "equivalent_mass": ("equivalent_mass", 1.0),
    "bearing_stiffness": ("bearing_stiffness", 1.0),
    "torsional_stiffness": ("torsional_stiffness", 1.0),
}
_MESH_KEYS = {
    "stiffness_max": ("stiffness_max", 1.0),
    "stiffness_min": ("stiffness_min", 1.0),
    "contact_ratio": ("contact_ratio", 1.0),
}
SCHEMA: dict[str, tuple[str, dict[str, tuple[str, float]]]] = {
    "gearset": (
        "geometry",
        {
            "planets": ("planets", 1),
            "sun_teeth": ("sun_teeth", 1),
            "planet_teeth": ("planet_teeth", 1),
            "ring_teeth": ("ring_teeth", 1),
            "module": ("module", 1.0),
            "pressure_angle": ("pressure_angle", DEG),
        },
    ),
    "sun": ("sun", _BODY_KEYS),
    "planet": ("planet", _BODY_KEYS),
    "ring": ("ring", _BODY_KEYS),
    "carrier": ("carrier", _BODY_KEYS),
    "mesh.sun_planet": ("sun_planet", _MESH_KEYS),
    "mesh.ring_planet": ("ring_planet", _MESH_KEYS),
    "damping": (
        "damping",
        {
            "mass_coefficient": ("mass_coefficient", 1.0),
            "stiffness_coefficient": ("stiffness_coefficient", 1.0),
        },
    ),
    "operation": (
        "operation",
        {"input_speed_rpm": ("input_speed", RPM), "input_torque": ("input_torque", 1.0)},
    ),
    "sensor": (
        "sensor",
        {
            "ring_radius": ("ring_radius", 1.0),
            "carrier_radius": ("carrier_radius", 1.0),
            "angle": ("angle", DEG),
            "window": ("window", 1),
            "hann_alpha": ("hann_alpha", 1.0),
            "hann_beta": ("hann_beta", 1.0),
            "frame": ("frame", 1),
        },
    ),
}
_INTEGER_KEYS = {"planets", "sun_teeth", "planet_teeth", "ring_teeth"}
_NAME_KEYS = {"window", "frame"}  # [sensor] keys whose value is a name, checked by the Sensor's rules


def _flatten_sections(data: dict[str, Any], problems: list[str]) -> dict[str, dict[str, Any]]:
    sections: dict[str, dict[str, Any]] = {}
    for key, value in data.items():
        if key == "mesh" and isinstance(value, dict):
            for sub, subvalue in value.items():
                name = f"mesh.{sub}"
                if name not in SCHEMA:
                    problems.append(f"unknown section [{name}] (known: mesh.sun_planet, mesh.ring_planet)")
                elif not isinstance(subvalue, dict):
                    problems.append(f"[{name}] must be a table")
                else:
                    sections[name] = subvalue
        elif key not in SCHEMA:
            problems.append(f"unknown section [{key}] (known: {', '.join(SCHEMA)})")
        elif not isinstance(value, dict):
            problems.append(f"[{key}] must be a table")
        else:
            sections[key] = value
    return sections


# [[fault]] keys -> type: what a value must be (the rules are ToothFault's, checked by GearSet).
FAULT_KEYS = {"member": str, "tooth": int, "kind": str, "severity": float, "planet": int, "extent": float,
              "flank": str}


def _faults_from_list(tables: Any, problems: list) -> tuple[ToothFault, ...]:
    """The ``[[fault]]`` array of tables as ToothFaults; wrong keys and types go to ``problems``."""
    if not isinstance(tables, list) or not all(isinstance(table, dict) for table in tables):
        problems.append("[[fault]] must be an array of tables (one [[fault]] per damaged tooth)")
        return ()
    faults = []
    for index, table in enumerate(tables, start=1):
        values: dict[str, Any] = {}
        for key, value in table.items():
            kind = FAULT_KEYS.get(key)
            if kind is None:
                problems.append(f"unknown key {key!r} in [[fault]] {index} (known: {', '.join(FAULT_KEYS)})")
            elif kind is int and not (isinstance(value, int) and not isinstance(value, bool)):
                problems.append(Problem(f"fault[{index}].{key}", f"must be an integer, got {value!r}"))
            elif kind is float and not (isinstance(value, (int, float)) and not isinstance(value, bool)):
                problems.append(Problem(f"fault[{index}].{key}", f"must be a number, got {value!r}"))
            elif kind is str and not isinstance(value, str):
                problems.append(Problem(f"fault[{index}].{key}", f"must be a string, got {value!r}"))
            else:
                values[key] = float(value) if kind is float else value
        for required in ("member", "tooth"):
            if required not in table:
                problems.append(Problem(f"fault[{index}].{required}", "is required"))
        faults.append(ToothFault(**{"member": "", "tooth": 0, **values}))
    return tuple(faults)


ERROR_KEYS = (
    "planet_position_deg",
    "sun_eccentricity",
    "sun_eccentricity_angle_deg",
    "carrier_eccentricity",
    "carrier_eccentricity_angle_deg",
    "sun_planet_transmission_error",
    "ring_planet_transmission_error",
)
_AMPLITUDE_KEYS = ("sun_planet_transmission_error", "ring_planet_transmission_error")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _errors_from_table(table: Any, problems: list) -> dict[str, Any]:
    """The ``[errors]`` table as Errors fields (SI; angles from degrees); wrong keys and types go to ``problems``.

    Lengths are in metres; a transmission error amplitude is one number (every
    planet) or a list of N.
    """
    if not isinstance(table, dict):
        problems.append("[errors] must be a table")
        return {}
    for key in table:
        if key not in ERROR_KEYS:
            problems.append(f"unknown key {key!r} in [errors] (known: {', '.join(ERROR_KEYS)})")
    values: dict[str, Any] = {}
    angles = table.get("planet_position_deg", [])
    if not isinstance(angles, list) or not all(_is_number(a) for a in angles):
        problems.append(Problem("errors.planet_position_deg", f"must be a list of numbers (deg), got {angles!r}"))
    else:
        values["planet_position"] = tuple(float(a) * DEG for a in angles)
    for name in ("sun_eccentricity", "carrier_eccentricity"):
        for key, field_name, factor, unit in ((name, name, 1.0, "m"), (f"{name}_angle_deg", f"{name}_angle", DEG, "deg")):
            if key not in table:
                continue
            if _is_number(table[key]):
                values[field_name] = float(table[key]) * factor
            else:
                problems.append(Problem(f"errors.{key}", f"must be a number ({unit}), got {table[key]!r}"))
    for key in _AMPLITUDE_KEYS:
        if key not in table:
            continue
        given = table[key]
        if _is_number(given):
            values[key] = float(given)  # one amplitude for every planet: expanded below
        elif isinstance(given, list) and all(_is_number(a) for a in given):
            values[key] = tuple(float(a) for a in given)
        else:
            problems.append(Problem(f"errors.{key}", f"must be a number or a list of numbers (m), got {given!r}"))
    return values


def _expand_amplitudes(values: dict[str, Any], planets: Any) -> Errors:
    """Errors from the parsed ``[errors]`` values, one transmission error amplitude expanded to each of N planets."""
    for key in _AMPLITUDE_KEYS:
        if isinstance(values.get(key), float):
            values[key] = (values[key],) * (planets if isinstance(planets, int) and planets > 0 else 1)
    return Errors(**values)


def _fault_to_dict(fault: ToothFault) -> dict[str, Any]:
    values = dataclasses.asdict(fault)
    return {key: values[key] for key in FAULT_KEYS if values[key] is not None}


def gearset_from_dict(data: dict[str, Any]) -> GearSet:
    """Build a :class:`GearSet` from a dict shaped like the TOML schema.

    Every key is optional; unknown sections or keys, wrong types and rule
    violations are all reported in one :class:`ConfigError`.  Local tooth
    faults are an array of tables, ``[[fault]]`` (keys :data:`FAULT_KEYS`).
    """
    problems: list[str] = []
    data = dict(data)
    faults = _faults_from_list(data.pop("fault"), problems) if "fault" in data else ()
    error_values = _errors_from_table(data.pop("errors"), problems) if "errors" in data else {}
    sections = _flatten_sections(data, problems)
    load_torque = _pop_load_torque(sections, problems)
    defaults = GearSet()
    parts: dict[str, Any] = {}
    for section, (attr, keys) in SCHEMA.items():
        given = sections.get(section, {})
        changes: dict[str, Any] = {}
        for key, value in given.items():
            if key not in keys:
                known = [*keys, "load_torque"] if section == "operation" else keys
                problems.append(f"unknown key {key!r} in [{section}] (known: {', '.join(known)})")
                continue
            field_name, factor = keys[key]
            if key in _INTEGER_KEYS:
                if not isinstance(value, int) or isinstance(value, bool):
                    problems.append(Problem(f"{section}.{key}", f"must be an integer, got {value!r}"))
                    continue
                changes[field_name] = value
            elif key in _NAME_KEYS:
                changes[field_name] = value
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                changes[field_name] = float(value) * factor
            else:
                problems.append(Problem(f"{section}.{key}", f"must be a number, got {value!r}"))
        parts[attr] = dataclasses.replace(getattr(defaults, attr), **changes)
    errors = _expand_amplitudes(error_values, parts["geometry"].planets)
    geometry = parts["geometry"]
    if load_torque is not None and all(isinstance(z, int) and z > 0 for z in (geometry.sun_teeth, geometry.ring_teeth)):
        # The carrier's load states the same operating point: its sun-side torque is the one truth.
        parts["operation"] = dataclasses.replace(parts["operation"], input_torque=geometry.sun_torque_of_load(load_torque))
    try:
        gearset = GearSet(**parts, faults=faults, errors=errors)
    except ConfigError as error:
        problems.extend(error.problems)
    if problems:
        raise ConfigError(problems)
    return gearset


def _pop_load_torque(sections: dict[str, dict[str, Any]], problems: list) -> float | None:
    """``[operation] load_torque`` (N*m on the carrier), taken out of ``sections``; None if not given or wrong.

    The operating point's torque is given on one flange only: ``input_torque``
    on the sun or ``load_torque`` on the carrier (docs/drivetrain.md).
    """
    operation = sections.get("operation")
    if operation is None or "load_torque" not in operation:
        return None
    operation = dict(operation)
    value = operation.pop("load_torque")
    sections["operation"] = operation
    if "input_torque" in operation:
        problems.append(Problem(
            "operation.load_torque",
            "must not be given with input_torque: give the torque on one flange only "
            "(input_torque on the sun or load_torque on the carrier)",
        ))
        return None
    if not _is_number(value):
        problems.append(Problem("operation.load_torque", f"must be a number (N*m), got {value!r}"))
        return None
    return float(value)


def load_config(path: str | Path | None = None) -> GearSet:
    """Load a gear set from a TOML file; None gives the paper's Table 1.

    Raises
    ------
    ConfigError
        If the file cannot be read or parsed, or breaks any rule (all
        problems are listed in one error).
    """
    if path is None:
        return GearSet()
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigError([f"cannot read config file {str(path)!r}: {error.strerror or error}"]) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError([f"config file {str(path)!r} is not valid TOML: {error}"]) from None
    return gearset_from_dict(data)


def gearset_to_dict(gs: GearSet) -> dict[str, Any]:
    """The TOML-schema dict of ``gs`` (inverse of :func:`gearset_from_dict`).

    Derived defaults (equivalent masses, contact ratios) are written out as
    the values actually used.
    """
    out: dict[str, dict[str, Any]] = {}
    for section, (attr, keys) in SCHEMA.items():
        part = getattr(gs, attr)
        values: dict[str, Any] = {}
        for key, (field_name, factor) in keys.items():
            value = getattr(part, field_name)
            if field_name == "equivalent_mass":
                value = gs.equivalent_mass(attr)
            elif field_name == "contact_ratio":
                value = gs.contact_ratio(attr)
            if key in _INTEGER_KEYS or key in _NAME_KEYS:
                values[key] = value
            else:
                values[key] = float(value) / factor
        out[section] = values
    if gs.faults:
        out["fault"] = [_fault_to_dict(fault) for fault in gs.faults]
    errors = _errors_to_dict(gs.errors)
    if errors:
        out["errors"] = errors
    return out


def _errors_to_dict(errors: Errors) -> dict[str, Any]:
    """The non-default manufacturing errors in the TOML schema's units."""
    out: dict[str, Any] = {}
    if errors.planet_position:
        out["planet_position_deg"] = [float(a) / DEG for a in errors.planet_position]
    for name in ("sun_eccentricity", "carrier_eccentricity"):
        if getattr(errors, name) or getattr(errors, f"{name}_angle"):
            out[name] = float(getattr(errors, name))
            out[f"{name}_angle_deg"] = float(getattr(errors, f"{name}_angle")) / DEG
    for name in _AMPLITUDE_KEYS:
        if getattr(errors, name):
            out[name] = [float(a) for a in getattr(errors, name)]
    return out
