"""Signal: from carrier-frame vibration to what an instrument records, and its spectrum.

* :mod:`.sensor`: the paper's modulation function and eq. (3), the couplings;
* :mod:`.acquisition`: anti-aliased acquisition (interval means and a decimating FIR);
* :mod:`.spectrum`: the amplitude spectrum and the sideband lines k*f_mesh + m*f_c.
"""

from .acquisition import AntiAliasFilter
from .sensor import COUPLINGS, attenuation, coupled_vibrations, modulation_functions, sensor_signal
from .spectrum import Line, Spectrum, amplitude_spectrum, sideband_lines

__all__ = [
    "COUPLINGS",
    "AntiAliasFilter",
    "Line",
    "Spectrum",
    "amplitude_spectrum",
    "attenuation",
    "coupled_vibrations",
    "modulation_functions",
    "sensor_signal",
    "sideband_lines",
]
