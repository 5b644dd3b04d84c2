"""The analysis behind the paper reproduction: one run, both couplings, spectra, lines and Table 3.

Nothing here draws or writes a file.  :func:`analyse` runs the engine (or an
FMU master) once and derives both transducer couplings
(:mod:`planetfmu.signals.sensor`) from the same record; the other functions
turn the result into plain data objects that :mod:`.figures` plots and
:mod:`.report` writes.

Levels in dB are 20*log10 of a line's amplitude over the strongest line of
the same coupling at mesh harmonics 1-3, so that a missing harmonic shows as
far below 0 dB instead of being normalised to itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..config import GearSet
from ..dynamics.kinematics import Kinematics, kinematics
from ..signals.sensor import COUPLINGS, attenuation, coupled_vibrations, projections, sensor_signal
from ..signals.spectrum import Spectrum, amplitude_spectrum, sideband_lines

__all__ = [
    "PAPER_TABLE3",
    "TABLE_HARMONICS",
    "ORDERS",
    "RC_FACTORS",
    "RC_COLOURS",
    "PaperAnalysis",
    "FrameComparison",
    "FRAME_HARMONICS",
    "frame_comparison",
    "whirl_sign",
    "Table3Row",
    "Attenuation",
    "HarmonicRow",
    "analyse",
    "level_db",
    "table3_rows",
    "attenuations",
    "radius_factor",
    "contributions",
    "mode_family",
    "strong_orders",
    "harmonic_rows",
]

# Graja et al., Table 3 (Hz), keyed by (mesh harmonic k, carrier order m).
PAPER_TABLE3 = {
    (k, sign * m): base + sign * shift
    for k, base in ((2, 2000), (3, 3000))
    for m, shift in ((0, 0), (4, 43), (8, 86), (12, 129))
    for sign in (1, -1)
}
TABLE_HARMONICS = (2, 3)  # the harmonics of Graja et al., Table 3
ORDERS = 12  # largest |m| analysed (Table 3 goes to +/-12 f_c)
RC_FACTORS = (1.0, 1.1, 1.2, 1.3)  # Graja et al., Table 2: R_c, 1.1 R_c, 1.2 R_c, 1.3 R_c ...
RC_COLOURS = ("red", "blue", "magenta", "black")  # ... drawn in these colours (Table 2, Fig. 7)
FRAME_HARMONICS = (1, 3)  # mesh harmonics of the frame comparison: one backward, one forward whirl for Table 1


@dataclass(frozen=True, eq=False)
class PaperAnalysis:
    """One run of the paper's scenario and everything derived from it.

    Attributes
    ----------
    gearset : GearSet
    kin : Kinematics
    sample_rate : float
        Output sample rate (Hz).
    revolutions : float
        Record length in carrier revolutions (-).
    records : dict
        Coupling -> :class:`~planetfmu.runs.record.Record` (same run, the
        signal recomputed per coupling).
    spectra : dict
        Coupling -> :class:`~planetfmu.signals.spectrum.Spectrum` of the signal.
    lines : dict
        Coupling -> {(k, m): :class:`~planetfmu.signals.spectrum.Line`} for
        k = 1..3, |m| <= :data:`ORDERS`.
    reference : dict
        Coupling -> amplitude of its strongest line (m/s^2), the 0 dB of the levels.
    source : str
        What produced the record, for the report.
    frames : FrameComparison or None
        The same run seen in the carrier and in the fixed frame (:func:`frame_comparison`).
    """

    gearset: GearSet
    kin: Kinematics
    sample_rate: float
    revolutions: float
    records: dict
    spectra: dict
    lines: dict
    reference: dict
    source: str
    frames: "FrameComparison | None" = None

    @property
    def one_revolution(self) -> np.ndarray:
        """Mask of the samples of the first carrier revolution."""
        return self.records["paper"].carrier_angle < 2 * math.pi


def analyse(gearset: GearSet, *, sample_rate: float, revolutions: float, progress: bool, runner, source: str) -> PaperAnalysis:
    """One run; both couplings' records, spectra and lines k*f_mesh + m*f_c.

    Parameters
    ----------
    gearset : GearSet
    sample_rate : float
        Output sample rate (Hz).
    revolutions : float
        Record length in carrier revolutions (-).
    progress : bool
        Passed to ``runner``.
    runner : callable
        ``runner(gearset, revolutions=, sample_rate=, coupling=, progress=)``
        returning a :class:`~planetfmu.runs.record.Record`.
    source : str
        What ``runner`` is.
    """
    kin = kinematics(gearset)
    base = runner(gearset, revolutions=revolutions, sample_rate=sample_rate, coupling="paper", progress=progress)
    records, spectra, lines, reference = {}, {}, {}, {}
    p = _projections(gearset, base.carrier_angle)
    for coupling in COUPLINGS:
        vibrations = coupled_vibrations(coupling, base.ring_acc_y, base.v)
        records[coupling] = replace(base, signal=sensor_signal(base.mf, vibrations, gearset.sensor, p))
        spectra[coupling] = amplitude_spectrum(records[coupling].signal, sample_rate, kin.carrier_frequency_hz)
        found = sideband_lines(
            spectra[coupling],
            mesh_frequency=kin.mesh_frequency_hz,
            carrier_frequency=kin.carrier_frequency_hz,
            ring_teeth=gearset.geometry.ring_teeth,
            planets=gearset.geometry.planets,
            harmonics=(1, 2, 3),
            orders=ORDERS,
        )
        lines[coupling] = {(line.harmonic, line.order): line for line in found}
        reference[coupling] = max(line.amplitude for line in found)
    analysis = PaperAnalysis(gearset, kin, float(sample_rate), float(revolutions), records, spectra, lines, reference,
                             source)
    return replace(analysis, frames=frame_comparison(analysis))


@dataclass(frozen=True, eq=False)
class FrameComparison:
    """One run in the carrier frame and in the fixed frame (docs/model.md, 'Fixed-frame acceleration', 'Sensor').

    Attributes
    ----------
    ring : dict
        ``"carrier"`` -> Spectrum of ``ring_acc_y``, ``"fixed"`` -> Spectrum of ``ring_acc_fixed_x`` (m/s^2).
    signal : dict
        (frame, coupling) -> Spectrum of the transducer signal with ``Sensor.frame`` = frame (m/s^2).
    whirl : dict
        Mesh harmonic l of :data:`FRAME_HARMONICS` -> +1 (forward whirl) or -1 (backward), :func:`whirl_sign`.
    """

    ring: dict
    signal: dict
    whirl: dict


def whirl_sign(harmonic: int, sun_teeth: int, planets: int) -> int:
    """+1 if mesh harmonic l whirls the ring forward ((l Zs - 1)/N an integer), -1 if backward, 0 otherwise (Parker 2000)."""
    if (harmonic * sun_teeth - 1) % planets == 0:
        return 1
    if (harmonic * sun_teeth + 1) % planets == 0:
        return -1
    return 0


def frame_comparison(analysis: PaperAnalysis) -> FrameComparison:
    """The spectra of the ring's acceleration and of the signal of both couplings in both frames, from one record.

    The sensor has no dynamics, so the fixed-frame signal is eq. (3) with the
    projection p_n recomputed from the same record.
    """
    gearset, base = analysis.gearset, analysis.records["paper"]
    fs, fc = analysis.sample_rate, analysis.kin.carrier_frequency_hz
    ring = {"carrier": amplitude_spectrum(base.ring_acc_y, fs, fc), "fixed": amplitude_spectrum(base.ring_acc_fixed_x, fs, fc)}
    signal = {}
    for frame in ("carrier", "fixed"):
        frame_set = replace(gearset, sensor=replace(gearset.sensor, frame=frame))
        p = _projections(frame_set, base.carrier_angle)
        for coupling in COUPLINGS:
            vibrations = coupled_vibrations(coupling, base.ring_acc_y, base.v)
            signal[frame, coupling] = amplitude_spectrum(sensor_signal(base.mf, vibrations, frame_set.sensor, p), fs, fc)
    g = gearset.geometry
    return FrameComparison(ring, signal, {l: whirl_sign(l, g.sun_teeth, g.planets) for l in FRAME_HARMONICS})


def _projections(gearset: GearSet, carrier_angle):
    """p_n of ``gearset``'s transducer at ``carrier_angle`` (rad), None in the carrier frame."""
    return projections(carrier_angle, gearset.planet_angles(), gearset.sensor, gearset.geometry.pressure_angle)


def level_db(amplitude: float, reference: float) -> float:
    """20*log10(amplitude/reference) (dB); -inf for a zero amplitude."""
    return 20 * math.log10(amplitude / reference) if amplitude > 0 else float("-inf")


@dataclass(frozen=True)
class Table3Row:
    """One line k*f_mesh + m*f_c beside Graja et al., Table 3 (the columns of ``table3.csv``).

    Attributes
    ----------
    paper_frequency_hz : int or None
        The paper's value (Hz), None for a line the paper does not list.
    simulated_frequency_hz : float
        k*f_mesh + m*f_c (Hz), rounded to 1 mHz.
    label : str
        E.g. ``3*GMF + 4*fc``.
    paper_coupling_amplitude, per_planet_amplitude : float
        Spectrum amplitude of each coupling's signal at the line (m/s^2).
    paper_coupling_level_db, per_planet_level_db : float
        The same relative to the coupling's strongest line (dB).
    paper_rule, per_planet_rule : bool
        Whether each coupling's selection rule allows the line.
    """

    paper_frequency_hz: int | None
    simulated_frequency_hz: float
    label: str
    paper_coupling_amplitude: float
    paper_coupling_level_db: float
    per_planet_amplitude: float
    per_planet_level_db: float
    paper_rule: bool
    per_planet_rule: bool


def table3_rows(analysis: PaperAnalysis, harmonics=TABLE_HARMONICS) -> list[Table3Row]:
    """Every line k*f_mesh + m*f_c, k in ``harmonics``, |m| <= :data:`ORDERS`, both couplings."""
    rows = []
    for k in harmonics:
        for m in range(-ORDERS, ORDERS + 1):
            paper, planet = analysis.lines["paper"][k, m], analysis.lines["per-planet"][k, m]
            rows.append(Table3Row(
                paper_frequency_hz=PAPER_TABLE3.get((k, m)),
                simulated_frequency_hz=round(paper.frequency_hz, 3),
                label=paper.label,
                paper_coupling_amplitude=paper.amplitude,
                paper_coupling_level_db=level_db(paper.amplitude, analysis.reference["paper"]),
                per_planet_amplitude=planet.amplitude,
                per_planet_level_db=level_db(planet.amplitude, analysis.reference["per-planet"]),
                paper_rule=paper.paper_rule,
                per_planet_rule=paper.per_planet_rule,
            ))
    return rows


@dataclass(frozen=True)
class Attenuation:
    """Farthest over closest MF for one carrier radius of Graja et al., Table 2.

    Attributes
    ----------
    factor : float
        Multiple of the Table 1 carrier radius (-).
    carrier_radius : float
        R_c (m).
    share : float
        Attenuation (R_r - R_c)/(R_r + R_c) of eq. (2) (-).
    """

    factor: float
    carrier_radius: float
    share: float


def attenuations(gearset: GearSet) -> list[Attenuation]:
    """The attenuation for each carrier radius of Graja et al., Table 2 (R_r fixed)."""
    rc = gearset.sensor.carrier_radius
    return [
        Attenuation(f, f * rc, attenuation(replace(gearset.sensor, carrier_radius=f * rc)))
        for f in RC_FACTORS
    ]


def radius_factor(gearset: GearSet, share: float) -> float:
    """Factor on R_c (-) at which eq. (2) gives the attenuation ``share`` (-)."""
    sensor = gearset.sensor
    return sensor.ring_radius * (1 - share) / ((1 + share) * sensor.carrier_radius)


def contributions(analysis: PaperAnalysis, coupling: str = "paper") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """V_i, MF_i and (R_r - R_c)*MF_i*V_i (times p_i for a fixed-frame transducer) over the first revolution (m/s^2, 1/m, m/s^2), each (K, N)."""
    rec, rev, sensor = analysis.records[coupling], analysis.one_revolution, analysis.gearset.sensor
    v = coupled_vibrations(coupling, rec.ring_acc_y, rec.v)[rev]
    mf = rec.mf[rev]
    p = _projections(analysis.gearset, rec.carrier_angle[rev])
    return v, mf, (sensor.ring_radius - sensor.carrier_radius) * mf * v * (1.0 if p is None else p)


def mode_family(harmonic: int, sun_teeth: int, planets: int) -> str:
    """Modes mesh harmonic l excites (Parker 2000; docs/model.md, 'Mesh phasing').

    ``"rotational"`` when l*Zs/N is an integer, ``"translational"`` when
    (l*Zs +/- 1)/N is, ``"planet"`` otherwise.
    """
    if (harmonic * sun_teeth) % planets == 0:
        return "rotational"
    if (harmonic * sun_teeth + 1) % planets == 0 or (harmonic * sun_teeth - 1) % planets == 0:
        return "translational"
    return "planet"


def strong_orders(analysis: PaperAnalysis, coupling: str, k: int, floor_db: float = -80.0) -> list[int]:
    """Orders m whose line k*f_mesh + m*f_c is above ``floor_db`` (dB) in ``coupling``."""
    return [m for m in range(-ORDERS, ORDERS + 1)
            if level_db(analysis.lines[coupling][k, m].amplitude, analysis.reference[coupling]) > floor_db]


@dataclass(frozen=True)
class HarmonicRow:
    """Mesh harmonic l: the mode family it excites and its amplitude in three channels.

    Attributes
    ----------
    harmonic : int
        l (-).
    sun_teeth : int
        Zs, for the rule (l*Zs - 1, l*Zs, l*Zs + 1 modulo N).
    family : str
        ``rotational``, ``translational`` or ``planet`` (:func:`mode_family`).
    ring, planet1, signal : float
        Amplitude at l*f_mesh of the ring's y acceleration, of v_1 and of the
        paper-coupling signal (m/s^2).
    """

    harmonic: int
    sun_teeth: int
    family: str
    ring: float
    planet1: float
    signal: float


def harmonic_rows(analysis: PaperAnalysis, harmonics=range(1, 7)) -> list[HarmonicRow]:
    """Amplitudes at l*f_mesh beside Parker's (2000) mode family, for ``harmonics``."""
    g, kin, rec = analysis.gearset.geometry, analysis.kin, analysis.records["paper"]
    ring = amplitude_spectrum(rec.ring_acc_y, analysis.sample_rate, kin.carrier_frequency_hz)
    planet1 = amplitude_spectrum(rec.v[:, 0], analysis.sample_rate, kin.carrier_frequency_hz)
    spectra: tuple[Spectrum, ...] = (ring, planet1, analysis.spectra["paper"])
    return [
        HarmonicRow(l, g.sun_teeth, mode_family(l, g.sun_teeth, g.planets),
                    *(s.amplitude_at(l * kin.mesh_frequency_hz) for s in spectra))
        for l in harmonics
    ]
