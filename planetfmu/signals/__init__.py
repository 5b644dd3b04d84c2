"""Signal: from carrier-frame vibration to what an instrument records, and its spectrum.

* :mod:`.sensor`: the paper's modulation function and eq. (3), the couplings;
* :mod:`.acquisition`: anti-aliased acquisition (interval means and a decimating FIR);
* :mod:`.spectrum`: the amplitude spectrum and the sideband lines k*f_mesh + m*f_c;
* :mod:`.orders`: order tracking (resampling to shaft angle, order spectra and
  maps, order tracks) and short-time spectra, for runs at changing speed;
* :mod:`.envelope`: envelope analysis (band-pass, Hilbert envelope, its spectrum);
* :mod:`.synchronous`: the time-synchronous average by angle resampling, and residuals;
* :mod:`.tooth_periods`: kinematic fault frequencies, the hunting period, the members' periods.
"""

from .._lazy import lazy_exports

_LAZY = {
    "AntiAliasFilter": ".acquisition",
    "COUPLINGS": ".sensor",
    "attenuation": ".sensor",
    "coupled_vibrations": ".sensor",
    "modulation_functions": ".sensor",
    "projections": ".sensor",
    "sensor_signal": ".sensor",
    "Line": ".spectrum",
    "Spectrum": ".spectrum",
    "amplitude_spectrum": ".spectrum",
    "sideband_lines": ".spectrum",
    **dict.fromkeys(
        ["AngleSignal", "OrderSpectrum", "OrderMap", "OrderTrack", "Spectrogram", "Ridge", "resample_to_angle",
         "order_spectrum", "order_map", "order_track", "spectrogram", "ridge"],
        ".orders",
    ),
    **dict.fromkeys(["EnvelopeSpectrum", "band_envelope", "envelope_spectrum"], ".envelope"),
    **dict.fromkeys(["SynchronousAverage", "synchronous_average", "residual"], ".synchronous"),
    **dict.fromkeys(["FaultFrequencies", "fault_frequencies", "hunting_cycles", "member_period"], ".tooth_periods"),
}
__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
__all__ = sorted(_LAZY)
