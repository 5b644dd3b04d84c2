"""Configuration: the gear set, its operating point and transducer, validated, in SI units.

* :mod:`.gearset`: the frozen dataclasses and their rules;
* :mod:`.schema`: the TOML file format (sections, keys, units);
* :mod:`.faults`: local tooth faults and their rules;
* :mod:`.checks`: single-value checks every layer shares.
"""

from .checks import DEG, RPM, Problem
from .faults import FAULT_KINDS, FAULT_MEMBERS, ToothFault
from .gearset import FRAMES, WINDOWS, Body, Damping, Errors, GearSet, Geometry, Mesh, Operation, Sensor, standard_contact_ratio
from .schema import SCHEMA, gearset_from_dict, gearset_to_dict, load_config

__all__ = [
    "Body",
    "DEG",
    "Damping",
    "Errors",
    "FAULT_KINDS",
    "FAULT_MEMBERS",
    "GearSet",
    "Geometry",
    "Mesh",
    "Operation",
    "Problem",
    "RPM",
    "SCHEMA",
    "Sensor",
    "ToothFault",
    "WINDOWS",
    "FRAMES",
    "gearset_from_dict",
    "gearset_to_dict",
    "load_config",
    "standard_contact_ratio",
]
