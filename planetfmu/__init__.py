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
    reports   -> the paper's figures and Table 3, the fault study, diagnostics
    sweep     -> labelled datasets of many runs, on Dask, into one Zarr store
    cli       -> the ``planetfmu`` command

Importing the library needs neither pythonfmu nor fmpy; FMUs bundle the
layers up to ``fmi``.  docs/ explains the model, its time conventions and the
FMU interface.
"""

from ._lazy import lazy_exports
from .config import Body, Damping, GearSet, Geometry, Mesh, Operation, Sensor, gearset_from_dict, load_config
from .errors import ConfigError, FmuError, InputError

# The layers below config load numpy and scipy: import them on first use.
_LAZY = {
    **dict.fromkeys(["Engine", "Samples"], ".dynamics.engine"),
    **dict.fromkeys(["Kinematics", "kinematics"], ".dynamics.kinematics"),
    **dict.fromkeys(["Mode", "natural_modes"], ".dynamics.modes"),
    **dict.fromkeys(["iter_simulation", "simulate"], ".runs.batch"),
    "InputSchedule": ".runs.inputs",
    "Record": ".runs.record",
    "GearboxStream": ".runs.stream",
    **dict.fromkeys(
        ["attenuation", "coupled_vibrations", "modulation_functions", "projections", "sensor_signal"], ".signals.sensor"
    ),
    **dict.fromkeys(["Line", "Spectrum", "amplitude_spectrum", "sideband_lines"], ".signals.spectrum"),
    "AntiAliasFilter": ".signals.acquisition",
}
__getattr__, __dir__ = lazy_exports(__name__, _LAZY)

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
    "projections",
    "sensor_signal",
    "sideband_lines",
    "simulate",
]
