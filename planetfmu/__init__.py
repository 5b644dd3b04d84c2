"""planetfmu: planetary gearbox vibration for system-level co-simulation.

The library is the physics and signal processing; it never imports pythonfmu
or fmpy.  Typical use::

    import planetfmu as pf
    gearset = pf.load_config()                 # the paper's Table 1
    print(pf.kinematics(gearset).mesh_frequency_hz)
    modes = pf.natural_modes(gearset)
    record = pf.simulate(gearset, revolutions=16, coupling="paper")
    spectrum = pf.amplitude_spectrum(record.signal, 50e3, pf.kinematics(gearset).carrier_frequency_hz)

The package is layered along the data flow, each layer using only those
before it:

    config    -> the gear set, operating point and transducer, validated (SI)
    dynamics  -> model matrices, mesh schedule, modes, modal data, exact engine
    signals   -> sensor (eq. 2-3), anti-aliased acquisition, spectrum
    runs      -> inputs, batch runs, the streaming gearbox, records and CSV
    fmi       -> FMU variable lists, the FMU build, OSP/SSP system files
    masters   -> the FMU chain under fmpy, libcosim and fmpy's SSP runner
    reports   -> the paper's figures and Table 3
    cli       -> the ``planetfmu`` command

Importing the library needs neither pythonfmu nor fmpy; FMUs bundle the
layers up to ``fmi``.  docs/ explains the model, its time conventions and the
FMU interface.
"""

from .config import Body, Damping, GearSet, Geometry, Mesh, Operation, Sensor, gearset_from_dict, load_config
from .dynamics import Engine, Kinematics, Mode, Samples, kinematics, natural_modes
from .errors import ConfigError, FmuError, InputError
from .runs import GearboxStream, InputSchedule, Record, iter_simulation, simulate
from .signals import (
    AntiAliasFilter,
    Line,
    Spectrum,
    amplitude_spectrum,
    attenuation,
    coupled_vibrations,
    modulation_functions,
    sensor_signal,
    sideband_lines,
)

__version__ = "0.1.0"

__all__ = [
    "AntiAliasFilter",
    "Body",
    "ConfigError",
    "Damping",
    "Engine",
    "FmuError",
    "GearboxStream",
    "GearSet",
    "Geometry",
    "InputError",
    "InputSchedule",
    "Kinematics",
    "Line",
    "Mesh",
    "Mode",
    "Operation",
    "Record",
    "Samples",
    "Sensor",
    "Spectrum",
    "amplitude_spectrum",
    "attenuation",
    "coupled_vibrations",
    "gearset_from_dict",
    "iter_simulation",
    "kinematics",
    "load_config",
    "modulation_functions",
    "natural_modes",
    "sensor_signal",
    "sideband_lines",
    "simulate",
]
