"""planetfmu: planetary gearbox vibration for system-level co-simulation.

The library is the physics and signal processing; it never imports pythonfmu
or fmpy.  Typical use::

    import planetfmu as pf
    gearset = pf.load_config()                 # the paper's Table 1
    print(pf.kinematics(gearset).mesh_frequency_hz)
    modes = pf.natural_modes(gearset)
    record = pf.simulate(gearset, revolutions=16, coupling="paper")
    spectrum = pf.amplitude_spectrum(record.signal, 50e3, pf.kinematics(gearset).carrier_frequency_hz)

The FMU tools live in their own modules so that importing the library needs
neither pythonfmu nor fmpy: ``planetfmu.fmu_build`` (build the FMUs),
``planetfmu.cosim`` (fmpy master), ``planetfmu.cosim_libcosim`` (libcosim),
``planetfmu.cosim_ssp`` (fmpy's SSP runner), ``planetfmu.system_structure``
(OSP and SSP descriptions).
"""

from .acquisition import AntiAliasFilter
from .config import Body, Damping, GearSet, Geometry, Mesh, Operation, Sensor, gearset_from_dict, load_config
from .engine import Engine, Samples
from .errors import ConfigError, InputError
from .inputs import InputSchedule
from .kinematics import Kinematics, kinematics
from .modes import Mode, natural_modes
from .sensor import attenuation, coupled_vibrations, modulation_functions, sensor_signal
from .simulation import Record, iter_simulation, simulate
from .spectrum import Line, Spectrum, amplitude_spectrum, sideband_lines
from .streaming import GearboxStream

__version__ = "0.1.0"

__all__ = [
    "AntiAliasFilter",
    "Body",
    "ConfigError",
    "Damping",
    "Engine",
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
