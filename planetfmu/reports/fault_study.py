"""The fault study (``planetfmu faults``, ``make faults``): healthy against a cracked sun, planet and ring tooth.

Four runs of the paper's gear set at its operating point, the same in all
but the fault: healthy, a crack on sun tooth 1, on tooth 1 of planet 1 and on
ring tooth 1, each of :data:`SEVERITY` (docs/faults.md).  For each faulty case:

* the **impact instants**: when the faulty tooth enters a mesh, from the
  kinematics alone (docs/faults.md, 'When a tooth is in contact'; the run
  starts at mesh phase 0, so the time is the mesh phase over f_mesh), and a
  check of them against the library (:func:`check_impacts`: at constant
  mesh stiffness the mesh forces jump exactly at the predicted entries and
  exits, and nowhere else);
* the **envelope spectra** (band-pass :data:`BAND`, Hilbert envelope;
  :func:`planetfmu.signals.envelope.envelope_spectrum`) of the ring's
  acceleration ``ring_acc_y`` and of the transducer ``signal``, faulty and
  healthy, over whole periods of the faulty member's tooth pattern (Zs, Zp
  or Zr mesh cycles), so every harmonic of the fault frequency falls on a
  bin;
* the **line levels** at harmonics :data:`HARMONICS` of the fault frequency,
  healthy against faulty, in dB re 1 m/s^2 (:class:`LineLevel`).

:func:`run_fault_study` runs the cases (through the FMUs with
:func:`fmu_runner`, as the CLI does, or through the library), draws the
figures (:mod:`.fault_study_figures`) and writes ``report.md``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..config import GearSet, ToothFault
from ..dynamics.kinematics import kinematics
from ..errors import InputError
from ..runs.batch import simulate
from ..runs.record import Record
from ..signals.envelope import check_band, envelope_spectrum
from .report import markdown_table

__all__ = [
    "SEVERITY", "BAND", "HARMONICS", "REVOLUTIONS", "COLUMNS", "CASE_NAMES", "FRAME_SIZE", "DEFAULT_FMU_ROOT",
    "FaultCase", "Impact", "ImpactCheck", "LineLevel", "FaultStudy",
    "study_cases", "fault_frequency", "member_teeth", "impacts", "check_impacts", "fmu_runner",
    "run_study", "markdown_report", "run_fault_study",
]

SEVERITY = 0.3  # relative stiffness loss of each crack: mid-range of the 10-40 % the literature uses (docs/faults.md)
BAND = (2000.0, 8000.0)  # envelope band (Hz): above the 1st mesh harmonic, holding the 2nd to 7th and the modes there
HARMONICS = (1, 2, 3)  # harmonics of each fault frequency in the table
REVOLUTIONS = 16.0  # carrier revolutions per run: 1.488 s, 4.2 sun-planet hunting periods at the paper's speed
SAMPLE_RATE = 50e3  # Hz, the paper's
FRAME_SIZE = 50  # samples per communication step of the FMU runs (1 ms steps at 50 kHz; docs/fmu.md, 'Frames')
COLUMNS = ("ring_acc_y", "signal")  # the record columns analysed
CASE_NAMES = ("healthy", "sun", "planet", "ring")
DEFAULT_FMU_ROOT = Path("build") / "faults"  # one FMU folder per case below it


@dataclass(frozen=True)
class FaultCase:
    """One run of the study.

    Attributes
    ----------
    name : str
        ``healthy``, ``sun``, ``planet`` or ``ring`` (the faulty member).
    fault : ToothFault or None
        The crack (None for the healthy run).
    """

    name: str
    fault: ToothFault | None

    @property
    def title(self) -> str:
        f = self.fault
        if f is None:
            return "healthy"
        where = f"tooth {f.tooth} of planet {f.planet}" if f.member == "planet" else f"{f.member} tooth {f.tooth}"
        return f"{f.kind} on {where}, severity {f.loss:g}"


def study_cases(severity: float = SEVERITY, names=CASE_NAMES) -> tuple[FaultCase, ...]:
    """The cases ``names`` (of :data:`CASE_NAMES`) with cracks of ``severity``; the healthy run always first.

    Raises
    ------
    InputError
        For an unknown case name or a severity outside 0 < severity < 1.
    """
    if isinstance(severity, bool) or not isinstance(severity, (int, float)) or not 0 < severity < 1:
        raise InputError(f"severity must be a number with 0 < severity < 1, got {severity!r}")
    unknown = [name for name in names if name not in CASE_NAMES]
    if unknown:
        raise InputError(f"unknown fault study case {unknown[0]!r}: choose from {', '.join(CASE_NAMES)}")
    faults = {
        "sun": ToothFault("sun", 1, "crack", float(severity)),
        "planet": ToothFault("planet", 1, "crack", float(severity), planet=1),
        "ring": ToothFault("ring", 1, "crack", float(severity)),
    }
    chosen = ["healthy"] + [name for name in CASE_NAMES[1:] if name in names]
    return tuple(FaultCase(name, faults.get(name)) for name in chosen)


def fault_frequency(gearset: GearSet, member: str) -> float:
    """The fault frequency (Hz) of ``member`` at the operating point (planet: one flank, f_mesh/Zp)."""
    kin = kinematics(gearset)
    return {"sun": kin.sun_fault_frequency_hz, "planet": kin.planet_fault_frequency_hz,
            "ring": kin.ring_fault_frequency_hz}[member]


def member_teeth(gearset: GearSet, member: str) -> int:
    """Tooth count of ``member``: the mesh cycles after which its faulty tooth's pattern repeats."""
    g = gearset.geometry
    return {"sun": g.sun_teeth, "planet": g.planet_teeth, "ring": g.ring_teeth}[member]


@dataclass(frozen=True)
class Impact:
    """The faulty tooth entering a mesh.

    Attributes
    ----------
    mesh : int
        The mesh: 0..N-1 the sun-planet meshes, N..2N-1 the ring-planet meshes.
    phase : float
        Mesh phase phi (cycles) of the entry.
    time : float
        phi / f_mesh (s): the instant in a run that starts at phi = 0.
    label : str
        ``sun-planet p`` or ``ring-planet p``.
    """

    mesh: int
    phase: float
    time: float
    label: str


def _mesh_lags(gearset: GearSet) -> tuple[list[float], list[float]]:
    """(Zs*psi_p/(2*pi), Zr*psi_p/(2*pi)) of each planet p (mesh cycles): its sun mesh's lag and ring mesh's lead.

    Exact rationals Z*(p - 1)/N for equally spaced planets; with planet
    position errors, from the planets' angles (docs/model.md, 'Mesh phasing').
    """
    g = gearset.geometry
    n = g.planets
    if gearset.errors.symmetric:
        return [g.sun_teeth * p / n for p in range(n)], [g.ring_teeth * p / n for p in range(n)]
    turns = [psi / (2 * math.pi) for psi in gearset.planet_angles()]
    return [g.sun_teeth * t for t in turns], [g.ring_teeth * t for t in turns]


def _entry_phases(gearset: GearSet, fault: ToothFault, cycles: float) -> list[tuple[int, float]]:
    """(mesh, phi) of every entry of the faulty tooth into a mesh with 0 <= phi < ``cycles``.

    docs/faults.md, 'When a tooth is in contact': a sun tooth j meets planet
    p at phi = j - 1 + l_p (mod Zs), l_p = Zs*psi_p/(2*pi) (Zs*(p - 1)/N for
    equally spaced planets), a ring tooth j at j - 1 - r_p (mod Zr), r_p =
    Zr*psi_p/(2*pi); tooth j of planet p enters the sun mesh at the start of
    that mesh's local cycle j - 1 (mod Zp), phi = j - 1 - o_s, and the ring
    mesh floor(Zp/2) local cycles later, phi = j - 1 + floor(Zp/2) - o_r,
    o_s = (-l_p mod 1) and o_r = (r_p mod 1) being the meshes' phase offsets
    (docs/model.md, 'Mesh phasing').
    """
    g = gearset.geometry
    n, zs, zp, zr = g.planets, g.sun_teeth, g.planet_teeth, g.ring_teeth
    lags, leads = _mesh_lags(gearset)
    j = fault.tooth - 1
    firsts = []  # (mesh, first phase, teeth)
    if fault.member == "sun":
        firsts = [(p, (j + lags[p]) % zs, zs) for p in range(n)]
    elif fault.member == "ring":
        firsts = [(n + p, (j - leads[p]) % zr, zr) for p in range(n)]
    else:
        p = fault.planet - 1
        if fault.kind != "spall" or fault.flank == "sun":
            firsts.append((p, (j - (-lags[p]) % 1.0) % zp, zp))
        if fault.kind != "spall" or fault.flank == "ring":
            firsts.append((n + p, (j + zp // 2 - leads[p] % 1.0) % zp, zp))
    entries = [(mesh, first + k * teeth) for mesh, first, teeth in firsts for k in range(int(cycles // teeth) + 1)]
    return sorted(((mesh, phase) for mesh, phase in entries if phase < cycles), key=lambda e: (e[1], e[0]))


def _mesh_label(mesh: int, planets: int) -> str:
    return f"sun-planet {mesh + 1}" if mesh < planets else f"ring-planet {mesh - planets + 1}"


def impacts(gearset: GearSet, fault: ToothFault, duration: float) -> list[Impact]:
    """Every entry of the faulty tooth into a mesh within [0, ``duration``) s of a run from phi = 0, in time order."""
    f_mesh = kinematics(gearset).mesh_frequency_hz
    n = gearset.geometry.planets
    return [Impact(mesh, phase, phase / f_mesh, _mesh_label(mesh, n))
            for mesh, phase in _entry_phases(gearset, fault, duration * f_mesh)]


@dataclass(frozen=True)
class ImpactCheck:
    """The predicted instants against a library run at constant mesh stiffness.

    At constant stiffness (``stiffness_max`` = ``stiffness_min``) the healthy
    gear set does not vibrate and a faulty mesh force jumps only where the
    crack changes its stiffness: as the tooth enters a mesh and leaves it a
    contact ratio later.

    Attributes
    ----------
    predicted : int
        Entries and exits predicted within the check's record (away from its ends).
    matched : int
        Of those, how many show a jump of the mesh force in the sample step
        that holds them (or the step next to it).
    unexplained : int
        Jumps found at no predicted entry or exit.
    cycles : float
        Length of the check's record (mesh cycles).
    """

    predicted: int
    matched: int
    unexplained: int
    cycles: float

    @property
    def ok(self) -> bool:
        return self.predicted > 0 and self.matched == self.predicted and self.unexplained == 0


def _constant_stiffness(gearset: GearSet) -> GearSet:
    sun, ring = gearset.sun_planet, gearset.ring_planet
    return dataclasses.replace(gearset, sun_planet=dataclasses.replace(sun, stiffness_min=sun.stiffness_max),
                               ring_planet=dataclasses.replace(ring, stiffness_min=ring.stiffness_max))


CHECK_SAMPLES_PER_CYCLE = 200  # point samples per mesh cycle in the check: the fastest ringing moves little per step


def check_impacts(gearset: GearSet, fault: ToothFault, *, samples_per_cycle: int = CHECK_SAMPLES_PER_CYCLE) -> ImpactCheck:
    """Check :func:`impacts` (and the exits a contact ratio later) against the library's mesh forces.

    Runs the library (:func:`planetfmu.runs.batch.simulate`, point samples
    at ``samples_per_cycle`` per mesh cycle, so a jump is located to that
    fraction of a cycle) for twice the faulty member's tooth count plus three mesh cycles, healthy
    and faulty, at constant mesh stiffness, and finds the sample steps where
    a faulty-minus-healthy mesh force jumps: a step larger than 1 % of the
    mesh's mean force and three times larger than both neighbouring steps.
    """
    steady = _constant_stiffness(dataclasses.replace(gearset, faults=()))
    f_mesh = kinematics(steady).mesh_frequency_hz
    cycles = 2 * member_teeth(gearset, fault.member) + 3
    options = dict(duration=cycles / f_mesh, sample_rate=samples_per_cycle * f_mesh, antialias=False)
    healthy = simulate(steady, **options)
    faulty = simulate(dataclasses.replace(steady, faults=(fault,)), **options)
    n = gearset.geometry.planets
    forces = np.hstack([faulty.sun_mesh_force - healthy.sun_mesh_force, faulty.ring_mesh_force - healthy.ring_mesh_force])
    scale = np.abs(np.hstack([faulty.sun_mesh_force, faulty.ring_mesh_force])).mean(axis=0)
    steps = np.abs(np.diff(forces, axis=0))
    larger = np.maximum(np.pad(steps, ((1, 0), (0, 0)))[:-1], np.pad(steps, ((0, 1), (0, 0)))[1:])
    found = (steps > 0.01 * scale) & (steps > 3 * larger)
    found[[0, -1]] = False
    expected = np.zeros_like(found)
    predicted = matched = 0
    last = steps.shape[0] - 1
    for mesh, phase in _entry_phases(gearset, fault, cycles):
        contact = gearset.contact_ratio("sun_planet" if mesh < n else "ring_planet")
        for edge in (phase, phase + contact):
            # Sample i is at phase i/R; a sample on the edge already has the new stiffness.
            step = math.ceil(edge * samples_per_cycle - 1e-9) - 1
            if not 0 < step < last:
                continue
            window = slice(max(step - 1, 0), step + 2)
            predicted += 1
            matched += bool(found[window, mesh].any())
            expected[window, mesh] = True
    unexplained = int(np.sum(found & ~expected))
    return ImpactCheck(predicted, matched, unexplained, float(cycles))


@dataclass(frozen=True)
class LineLevel:
    """A harmonic of a fault frequency in the envelope spectra of the faulty and the healthy run.

    Attributes
    ----------
    case : str
        The faulty case (``sun``, ``planet``, ``ring``).
    column : str
        The analysed column (``ring_acc_y`` or ``signal``).
    harmonic : int
        k of k*f_fault.
    frequency_hz : float
        k*f_fault (Hz).
    healthy, faulty : float
        Envelope spectrum amplitude at that bin (m/s^2), healthy and faulty.
    """

    case: str
    column: str
    harmonic: int
    frequency_hz: float
    healthy: float
    faulty: float

    @property
    def healthy_db(self) -> float:
        """20*log10(healthy / 1 m/s^2) (dB); -inf for 0."""
        return _db(self.healthy)

    @property
    def faulty_db(self) -> float:
        return _db(self.faulty)

    @property
    def difference_db(self) -> float:
        """Faulty minus healthy level (dB)."""
        return self.faulty_db - self.healthy_db


def _db(amplitude: float) -> float:
    return 20 * math.log10(amplitude) if amplitude > 0 else float("-inf")


@dataclass(frozen=True, eq=False)
class FaultStudy:
    """Everything the study computed, for the figures, the report and the tests.

    Attributes
    ----------
    gearset : GearSet
        The healthy gear set; each case adds its fault.
    cases : tuple of FaultCase
        Healthy first.
    records : dict
        Case name -> :class:`~planetfmu.runs.record.Record`.
    seconds : dict
        Case name -> wall time of its run (s), FMU build included.
    impacts : dict
        Faulty case name -> list of :class:`Impact` within the record.
    checks : dict
        Faulty case name -> :class:`ImpactCheck`.
    spectra : dict
        (case name, column, ``"faulty"`` or ``"healthy"``) -> :class:`EnvelopeSpectrum`,
        both over whole periods of the faulty member's teeth.
    lines : list of LineLevel
    band : tuple of float
    severity, revolutions, sample_rate : float
    source : str
        What ran the cases.
    """

    gearset: GearSet
    cases: tuple[FaultCase, ...]
    records: dict
    seconds: dict
    impacts: dict
    checks: dict
    spectra: dict
    lines: list
    band: tuple
    severity: float
    revolutions: float
    sample_rate: float
    source: str

    @property
    def faulty(self) -> tuple[FaultCase, ...]:
        return tuple(case for case in self.cases if case.fault is not None)

    def case_gearset(self, case: FaultCase) -> GearSet:
        return dataclasses.replace(self.gearset, faults=() if case.fault is None else (case.fault,))

    def levels(self, case: str, column: str) -> list[LineLevel]:
        return [line for line in self.lines if line.case == case and line.column == column]


Runner = Callable[..., Record]


def _library_runner(gearset: GearSet, case: str, **options) -> Record:  # noqa: ARG001 - the case names an FMU folder
    return simulate(gearset, **options)


def fmu_runner(fmu_root=DEFAULT_FMU_ROOT, frame_size: int = FRAME_SIZE) -> Runner:
    """A runner through the FMUs under the fmpy master: each case's FMUs built into ``fmu_root``/case.

    The FMUs carry the case's fault (a gear set's faults are built in) and
    are rebuilt only if their sources or the gear set changed.  With
    ``frame_size`` K they step 1 ms (K/fs) and return K samples a step
    (docs/fmu.md, 'Frames'), equal to the K = 1 run to 1e-14.
    """
    from ..masters import cosimulate

    def run(gearset: GearSet, case: str, *, sample_rate: float, **options) -> Record:
        return cosimulate(gearset, fmu_dir=Path(fmu_root) / case, sample_rate=sample_rate, frame_size=frame_size,
                          step=frame_size / sample_rate, **options)

    return run


def run_study(
    gearset: GearSet | None = None,
    *,
    cases=CASE_NAMES,
    severity: float = SEVERITY,
    revolutions: float = REVOLUTIONS,
    sample_rate: float = SAMPLE_RATE,
    band=BAND,
    runner: Runner | None = None,
    source: str = "the planetfmu library (planetfmu.simulate)",
    progress: bool = False,
) -> FaultStudy:
    """Run the cases and compute the impact instants, their check, the envelope spectra and the line levels.

    Parameters
    ----------
    gearset : GearSet, optional
        The healthy gear set (default the paper's Table 1); it must hold no faults.
    cases : iterable of str
        Of :data:`CASE_NAMES`; the healthy run is always made (the reference).
    severity : float
        Each crack's stiffness loss, 0 < severity < 1.
    revolutions : float
        Carrier revolutions per run (the paper's 2183.6 rpm: 0.093 s each).
    sample_rate : float
        Hz.
    band : (float, float)
        Envelope band (Hz), 0 < low < high < fs/2.
    runner : callable, optional
        ``runner(gearset, case_name, revolutions=, sample_rate=, coupling=)`` returning a
        Record; default the library, :func:`fmu_runner` the FMUs.
    source : str
        What ``runner`` is, for the report.
    progress : bool
        A tqdm bar over the cases on stderr.

    Raises
    ------
    InputError
        For a gear set with faults, a bad case, severity or band, or a record
        shorter than one period of a faulty member's teeth.
    """
    gearset = GearSet() if gearset is None else gearset
    if gearset.faults:
        raise InputError("the fault study adds its own faults: give a gear set without [[fault]] tables")
    chosen = study_cases(severity, tuple(cases))
    band = check_band(*band, sample_rate)
    runner = runner or _library_runner
    kin = kinematics(gearset)
    records, seconds = {}, {}
    with tqdm(total=len(chosen), desc="faults", unit="case", file=sys.stderr, disable=not progress) as bar:
        for case in chosen:
            bar.set_postfix_str(case.name)
            start = time.perf_counter()
            case_set = dataclasses.replace(gearset, faults=() if case.fault is None else (case.fault,))
            records[case.name] = runner(case_set, case.name, revolutions=revolutions, sample_rate=sample_rate,
                                        coupling="paper")
            seconds[case.name] = time.perf_counter() - start
            bar.update()
    healthy = records["healthy"]
    duration = healthy.time.size / sample_rate
    found_impacts, checks, spectra, lines = {}, {}, {}, []
    for case in chosen:
        if case.fault is None:
            continue
        member = case.fault.member
        found_impacts[case.name] = impacts(gearset, case.fault, duration)
        checks[case.name] = check_impacts(gearset, case.fault)
        # Whole periods of the member's teeth: every harmonic of its fault frequency falls on a bin.
        period = kin.mesh_frequency_hz / member_teeth(gearset, member)
        if duration * period < 1:
            raise InputError(f"the record ({duration:.4g} s) is shorter than one period of the {member}'s teeth "
                             f"({1 / period:.4g} s): give more revolutions")
        base = fault_frequency(gearset, member)
        for column in COLUMNS:
            for state, record in (("healthy", healthy), ("faulty", records[case.name])):
                spectra[case.name, column, state] = envelope_spectrum(
                    getattr(record, column), sample_rate, band, carrier_frequency=period)
            for k in HARMONICS:
                lines.append(LineLevel(case.name, column, k, k * base,
                                       spectra[case.name, column, "healthy"].amplitude_at(k * base),
                                       spectra[case.name, column, "faulty"].amplitude_at(k * base)))
    return FaultStudy(gearset, chosen, records, seconds, found_impacts, checks, spectra, lines, band,
                      float(severity), float(revolutions), float(sample_rate), source)


def _level(value: float) -> str:
    return f"{value:.1f}" if math.isfinite(value) else "-inf"


def _level_table(study: FaultStudy) -> str:
    rows = []
    for case in study.faulty:
        for k in HARMONICS:
            row = [case.name, k]
            for column in COLUMNS:
                line = next(l for l in study.levels(case.name, column) if l.harmonic == k)
                if column == COLUMNS[0]:
                    row.append(f"{line.frequency_hz:.2f}")
                row += [_level(line.healthy_db), _level(line.faulty_db), _level(line.difference_db)]
            rows.append(row)
    header = ["case", "k", "k*f_fault (Hz)"] + [f"{c} {what}" for c in COLUMNS
                                               for what in ("healthy (dB)", "faulty (dB)", "difference (dB)")]
    return markdown_table(header, rows)


def _impact_table(study: FaultStudy, shown: int = 8) -> str:
    rows = []
    for case in study.faulty:
        first = study.impacts[case.name][:shown]
        listed = ", ".join(f"{1e3 * i.time:.3f} ({i.label})" for i in first)
        check = study.checks[case.name]
        verdict = (f"{check.matched} of {check.predicted} entries and exits found, {check.unexplained} other jumps"
                   f" ({check.cycles:g} mesh cycles)")
        rows.append([case.name, len(study.impacts[case.name]), listed + ", ...", verdict])
    return markdown_table(["case", "entries in the record", f"first {shown} (ms, mesh)",
                           "library check at constant stiffness"], rows)


def _reading(study: FaultStudy) -> str:
    kin = kinematics(study.gearset)
    parts = []
    for case in study.faulty:
        ring = study.levels(case.name, "ring_acc_y")
        sensor = study.levels(case.name, "signal")
        low = min(line.difference_db for line in ring)
        strongest = max(ring, key=lambda line: line.faulty)
        parts.append(
            f"- **{case.name}**: in `ring_acc_y` every harmonic 1-3 of {ring[0].frequency_hz:.2f} Hz rises by at least "
            f"{low:.0f} dB over the healthy run; the strongest is k = {strongest.harmonic} "
            f"({strongest.frequency_hz:.2f} Hz, {strongest.faulty_db:.1f} dB re 1 m/s^2). In the sensor `signal` the "
            f"differences are {', '.join(_level(line.difference_db) for line in sensor)} dB (k = 1, 2, 3).")
    text = "\n".join(parts)
    ring_lines = [line for line in study.lines if line.column == "ring_acc_y"]
    notes = [
        f"- The healthy `ring_acc_y` levels are numerical noise: the model has no noise and the healthy ring "
        f"acceleration in the carrier frame repeats every mesh cycle, so its envelope holds only mesh harmonics, "
        f"and at the fault frequencies it lies {min(l.difference_db for l in ring_lines):.0f} dB or more below the "
        f"faulty run. A measured record would have a noise floor; the faulty levels (dB re 1 m/s^2) are the ones "
        f"to compare with it.",
        _sensor_note(study, kin.planet_pass_frequency_hz),
    ]
    halves = {case.name: (fault_frequency(study.gearset, case.fault.member) / 2,
                          study.spectra[case.name, "ring_acc_y", "faulty"]) for case in study.faulty
              if case.fault.member in ("sun", "ring")}
    if halves:
        listed = "; ".join(f"{name} {f:.2f} Hz: {_level(_db(s.amplitude_at(f)))} dB" for name, (f, s) in halves.items())
        places = ", ".join(f"{math.degrees(psi):.4g}" for psi in study.gearset.planet_angles())
        notes.append(
            "- A faulty sun or ring tooth meets the planets in turn, at their places on the carrier "
            f"({places} degrees), so its impacts reach the ring's y axis in the carrier "
            "frame along alternating directions and alternate in size (the residual's bursts in the time "
            "figures). The envelope of `ring_acc_y` therefore also has lines at odd multiples of f_fault/2, "
            f"between the markers ({listed}).")
    if any(case.name == "planet" for case in study.faulty):
        lines = {line.harmonic: line for line in study.levels("planet", "ring_acc_y")}
        zp = study.gearset.geometry.planet_teeth
        notes.append(
            f"- The planet crack loads both flanks: the tooth meets the sun and, {zp // 2} mesh cycles later, the "
            f"ring, so its impacts come twice per planet period, near 2*f_mesh/Zp = {lines[2].frequency_hz:.2f} Hz "
            f"(k = 2: {lines[2].faulty_db:.1f} dB), and the unequal spacing ({zp // 2} and {zp - zp // 2} cycles) "
            f"leaves the one-flank line f_mesh/Zp (k = 1: {lines[1].faulty_db:.1f} dB).")
    return text + "\n\n" + "\n".join(notes)


def _sensor_note(study: FaultStudy, planet_pass: float) -> str:
    """Why ``ring_acc_y`` shows the faults more clearly than the sensor ``signal``, with this run's numbers."""
    text = (f"- The sensor `signal` (`paper` coupling, eq. (3)) is the ring acceleration times the sum of the planets' "
            f"modulation functions, so its envelope is dominated by the planet-pass modulation N*f_c = {planet_pass:.2f} Hz "
            f"and its harmonics, in the healthy run as well.")
    by_case = {case.name: case for case in study.faulty}
    if "ring" in by_case:
        first = next(l for l in study.levels("ring", "signal") if l.harmonic == 1)
        text += (f" That hides the ring crack, whose lines are the same frequencies: the healthy signal already has "
                 f"{first.healthy_db:.1f} dB at N*f_c and the crack adds {first.difference_db:.1f} dB.")
    raised = {name: next(s.healthy_db - r.healthy_db for s, r in zip(study.levels(name, "signal"), study.levels(name, "ring_acc_y")))
              for name in ("sun", "planet") if name in by_case}
    if raised:
        listed = " and ".join(f"{value:.0f} dB ({name})" for name, value in raised.items())
        text += (f" Their skirts also raise the healthy level at the sun and planet fundamentals (k = 1), by {listed} "
                 f"against `ring_acc_y`.")
    return text + " `ring_acc_y` shows every fault more clearly; the table gives both."


def markdown_report(study: FaultStudy, figures: list[Path], total_seconds: float | None = None) -> str:
    """The text of ``report.md``: run parameters, impact instants and their check, the figures, the table, a reading."""
    g, kin = study.gearset.geometry, kinematics(study.gearset)
    healthy = study.records["healthy"]
    duration = healthy.time.size / study.sample_rate
    periods = "; ".join(
        f"{case.name}: {member_teeth(study.gearset, case.fault.member)} mesh cycles "
        f"({study.spectra[case.name, COLUMNS[0], 'faulty'].revolutions} of them)" for case in study.faulty)
    runs = ", ".join(f"{name} {seconds:.1f} s" for name, seconds in study.seconds.items())
    total = f"; the whole study {total_seconds:.0f} s" if total_seconds is not None else ""
    images = "\n\n".join(f"![{p.stem}]({p.name})" for p in figures)
    cases = "\n".join(f"- `{case.name}`: {case.title}" for case in study.cases)
    contact = study.gearset.contact_ratio("sun_planet"), study.gearset.contact_ratio("ring_planet")
    return f"""# Fault study: healthy against a cracked sun, planet and ring tooth

## Run parameters

- Gear set: Zs = {g.sun_teeth}, Zp = {g.planet_teeth}, Zr = {g.ring_teeth}, N = {g.planets}; the paper's Table 1
  and operating point ({study.gearset.operation.input_speed * 60 / (2 * math.pi):.1f} rpm at the sun)
- Kinematics: f_mesh = {kin.mesh_frequency_hz:.3f} Hz, f_c = {kin.carrier_frequency_hz:.4f} Hz; fault frequencies
  sun N*(f_sun - f_c) = {kin.sun_fault_frequency_hz:.2f} Hz, planet f_mesh/Zp = {kin.planet_fault_frequency_hz:.2f} Hz
  (one flank; both flanks 2*f_mesh/Zp = {2 * kin.planet_fault_frequency_hz:.2f} Hz), ring N*f_c =
  {kin.ring_fault_frequency_hz:.2f} Hz; sun-planet hunting period {kin.hunting_period_s:.4f} s
- Cases (docs/faults.md; severity {study.severity:g}: the crack lowers the stiffness of every mesh the tooth is
  in by {100 * study.severity:g} % while it is in contact, contact ratios {contact[0]:.3f} sun-planet and
  {contact[1]:.3f} ring-planet):
{cases}
- Each run: {study.revolutions:g} carrier revolutions ({duration:.4f} s, {healthy.time.size} samples, about
  {duration / kin.hunting_period_s:.1f} hunting periods) at {study.sample_rate:g} Hz, `paper` coupling,
  anti-aliased acquisition, periodic start at mesh phase 0
- Produced by: {study.source}
- Wall time per case: {runs}{total}
- Envelope: band-pass {study.band[0]:g}-{study.band[1]:g} Hz (Butterworth, order 4, forwards and backwards),
  Hilbert envelope, Hann-windowed amplitude spectrum of the envelope minus its mean, over whole periods of the
  faulty member's teeth ({periods}), so every harmonic of its fault frequency falls on a bin; the healthy
  spectrum of each comparison over the same samples
- Levels: the envelope spectrum at the bin of k*f_fault, dB re 1 m/s^2

## Impact instants

The faulty tooth enters a mesh (docs/faults.md, 'When a tooth is in contact'; sun mesh p of the N meshes
is mesh p, ring mesh p is mesh N + p): sun tooth j meets planet p at mesh phase phi = j - 1 + Zs*(p - 1)/N
(mod Zs); ring tooth j meets planet p at phi = j - 1 - Zr*(p - 1)/N (mod Zr); tooth j of planet p enters the
sun mesh at phi = j - 1 - o_s (mod Zp) and the ring mesh at phi = j - 1 + floor(Zp/2) - o_r (mod Zp), o_s and
o_r the fractional phase offsets of the planet's meshes. The run starts at phi = 0, so the instant is
phi/f_mesh. The figures mark these instants. Check: the library run at constant mesh stiffness
(stiffness_max = stiffness_min; the healthy gear set then does not vibrate) puts a jump of the faulty mesh
force at every predicted entry and at every exit a contact ratio later, and nowhere else.

{_impact_table(study)}

## Figures

{images}

## Fault lines in the envelope spectra, healthy against faulty

{_level_table(study)}

## Reading

{_reading(study)}
"""


def run_fault_study(out_dir, gearset: GearSet | None = None, *, progress: bool = True, **options) -> dict:
    """Run :func:`run_study`, draw the figures and write ``report.md`` into ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created if missing; InputError if it is a file).
    gearset : GearSet, optional
    progress : bool
    **options
        Of :func:`run_study` (``cases``, ``severity``, ``revolutions``, ``runner``, ``source``, ...).

    Returns
    -------
    dict
        ``report`` (Path), ``figures`` (list of Path), ``plots`` (file name ->
        :class:`~.figures.PaperFigure`) and ``study`` (:class:`FaultStudy`).
    """
    from .fault_study_figures import draw_study

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"the output folder {str(out)!r} is a file")
    try:  # before the runs: an unusable folder is found in a second, not after them
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(f"cannot use the output folder {str(out)!r}: {error.strerror or error}") from None
    start = time.perf_counter()
    study = run_study(gearset, progress=progress, **options)
    plots = {}
    figures = []
    for plot in draw_study(study):
        plot.save(out / plot.name)
        plots[plot.name] = plot
        figures.append(out / plot.name)
    report = out / "report.md"
    report.write_text(markdown_report(study, figures, time.perf_counter() - start))
    return {"report": report, "figures": figures, "plots": plots, "study": study}
