"""The transducer's frame: ``[sensor] frame = "carrier" | "fixed"`` (docs/model.md, 'Sensor').

References:

* the projection: planet n's ring-mesh deflection gradient on the ring's
  translation, (-sin psi_r, cos psi_r) with psi_r = psi_n + alpha (Lin &
  Parker 1999, J. Vib. Acoust. 121:316-321, their eq. for delta_rn, as in
  planetfmu.dynamics.model), turned onto the housing by the carrier angle
  (p = R(theta_c) q, any dynamics text, e.g. Goldstein, ch. 4.10), and the
  cosine with the transducer's radial axis, computed here from those vectors;
* the spectra: the convolution theorem for a product of Fourier series (a
  line of the vibration at f times the modulating function's coefficient c_m
  is a line at f + m f_c of amplitude A |c_m|), the paper's eq. (2)
  (Graja et al.) for MF, and the planets' sum that keeps only orders allowed
  by McFadden & Smith (1985) / Inalpolat & Kahraman (2009);
* the FMUs: the library is the reference (docs/fmu.md, 'RingSensor').
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import planetfmu as pf
from planetfmu.config import GearSet, gearset_from_dict, gearset_to_dict, load_config
from planetfmu.dynamics.kinematics import kinematics
from planetfmu.errors import ConfigError
from planetfmu.dynamics.model import StructuralModel
from planetfmu.signals.sensor import modulation_functions, projections, sensor_signal, transducer_sample
from planetfmu.signals.spectrum import amplitude_spectrum

GEARSET = GearSet()
KIN = kinematics(GEARSET)
N = GEARSET.geometry.planets
RR, RC = GEARSET.sensor.ring_radius, GEARSET.sensor.carrier_radius
ALPHA = GEARSET.geometry.pressure_angle


def fixed(gearset: GearSet, **sensor) -> GearSet:
    """``gearset`` with a fixed-frame transducer (and other sensor fields changed)."""
    return dataclasses.replace(gearset, sensor=dataclasses.replace(gearset.sensor, frame="fixed", **sensor))


# --- configuration --------------------------------------------------------------------------------------------


def test_default_is_the_carrier_frame_bit_for_bit():
    # The record's signal is eq. (3) as before: (R_r - R_c) * sum(MF * V), no projection.
    assert GEARSET.sensor.frame == "carrier"
    record = pf.simulate(GEARSET, duration=2e-3)
    before = (RR - RC) * np.sum(record.mf * record.ring_acc_y[:, None], axis=-1)
    assert np.array_equal(record.signal, before)
    assert projections(record.carrier_angle, N, GEARSET.sensor, ALPHA) is None
    angle, v = 0.3, [1.0, -2.0, 0.5, 3.0]
    assert transducer_sample(angle, v, GEARSET.sensor) == transducer_sample(angle, v, GEARSET.sensor, None, ALPHA)


def test_frame_is_validated_with_every_other_problem():
    with pytest.raises(ConfigError) as error:
        gearset_from_dict({"sensor": {"frame": "housing", "hann_beta": 2.0}})
    problems = error.value.problems
    assert len(problems) == 2
    assert "sensor.frame must be one of carrier, fixed, got 'housing'" in str(error.value)
    assert "sensor.hann_beta" in str(error.value)
    with pytest.raises(ConfigError, match="sensor.frame must be one of carrier, fixed, got 1"):
        GearSet(sensor=pf.Sensor(frame=1))


def test_toml_key_and_round_trip(tmp_path):
    path = tmp_path / "gear.toml"
    path.write_text('[sensor]\nframe = "fixed"\nangle = 45.0\n')
    gearset = load_config(path)
    assert gearset.sensor.frame == "fixed" and gearset.sensor.angle == pytest.approx(math.pi / 4)
    data = gearset_to_dict(gearset)
    assert data["sensor"]["frame"] == "fixed"
    assert gearset_from_dict(data).sensor == gearset.sensor  # derived defaults are written out, so compare the sensor
    assert gearset_to_dict(GEARSET)["sensor"]["frame"] == "carrier"


def test_library_functions_refuse_a_fixed_frame_without_its_geometry():
    sensor = fixed(GEARSET).sensor
    with pytest.raises(ValueError, match="projection"):
        sensor_signal(np.ones((2, N)), np.ones((2, N)), sensor)
    with pytest.raises(ValueError, match="pressure angle"):
        transducer_sample(0.1, [1.0] * N, sensor)


# --- the projection, by hand ----------------------------------------------------------------------------------


def test_projection_from_the_model_s_mesh_vectors_by_hand():
    # Independent: the force a compressive ring mesh (F > 0) puts on the ring's translation is -F * d_ring
    # (generalised force -dV/dq of V = k delta^2 / 2, delta = d . q), d_ring the model's own gradient in the
    # carrier frame; turn it by theta_c onto the housing and take its cosine with the transducer's radial axis.
    gearset = fixed(GEARSET, angle=1.1)
    model = StructuralModel.from_gearset(gearset)
    xr, yr = StructuralModel.index("ring", 0), StructuralModel.index("ring", 1)
    d_ring = model.ring_mesh_vectors[:, [xr, yr]]  # (N, 2), carrier frame
    psi = 2 * math.pi * np.arange(N) / N
    # Compression pushes the ring outward: the force's component along planet n's radial direction is sin(alpha).
    outward = np.sum(-d_ring * np.column_stack([np.cos(psi), np.sin(psi)]), axis=1)
    assert outward == pytest.approx(np.full(N, math.sin(ALPHA)), abs=1e-15)
    theta_s = gearset.sensor.angle
    axis = np.array([math.cos(theta_s), math.sin(theta_s)])
    angles = np.array([0.0, 0.37, 2.0, 4.5, 100.25])
    by_hand = np.empty((angles.size, N))
    for j, theta in enumerate(angles):
        turn = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
        for n in range(N):
            force = turn @ -d_ring[n]
            by_hand[j, n] = force @ axis / np.linalg.norm(force)
    p = projections(angles, N, gearset.sensor, ALPHA)
    np.testing.assert_allclose(p, by_hand, rtol=0, atol=1e-14)
    # A planet at the transducer (theta_c + psi_n = theta_s) is read with sin(alpha); the one a quarter turn
    # ahead of it with cos(alpha) (its mesh force points along the housing's radial axis there, backwards).
    here = projections(np.array([theta_s, theta_s - math.pi / 2]), 1, gearset.sensor, ALPHA)[:, 0]
    assert here == pytest.approx([math.sin(ALPHA), -math.cos(ALPHA)], abs=1e-15)
    # The signal at a few instants: eq. (3) with each planet's vibration projected.
    rng = np.random.default_rng(3)
    v = rng.normal(size=(angles.size, N))
    mf = 1 / np.sqrt(RR**2 + RC**2 - 2 * RR * RC * np.cos(angles[:, None] + psi - theta_s))  # eq. (2), by hand
    expected = (RR - RC) * np.sum(mf * by_hand * v, axis=1)
    signal = sensor_signal(modulation_functions(angles, N, gearset.sensor), v, gearset.sensor, p)
    np.testing.assert_allclose(signal, expected, rtol=1e-12)
    for j, theta in enumerate(angles):  # the co-simulation's scalar path
        assert transducer_sample(theta, v[j], gearset.sensor, None, ALPHA)[0] == pytest.approx(expected[j], rel=1e-12)


def test_record_signal_is_the_projected_eq_3():
    gearset = fixed(GEARSET, angle=0.4)
    record = pf.simulate(gearset, duration=2e-3, coupling="per-planet")
    psi = 2 * math.pi * np.arange(N) / N
    direction = record.carrier_angle[:, None] + psi + ALPHA - math.pi / 2  # of the force on the ring
    p = np.cos(direction - 0.4)
    expected = (RR - RC) * np.sum(record.mf * p * record.v, axis=1)
    np.testing.assert_allclose(record.signal, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


# --- spectra --------------------------------------------------------------------------------------------------


def coefficients(function, samples: int = 4096) -> np.ndarray:
    """Complex Fourier coefficients c_m of ``function(theta)`` over one revolution, indexed c[m] (m may be < 0)."""
    theta = 2 * math.pi * np.arange(samples) / samples
    return np.fft.fft(function(theta)) / samples


def mf_eq2(delta):
    """Graja et al., eq. (2) at the relative angle delta = theta_c + psi - theta_s (1/m)."""
    return 1.0 / np.sqrt(RR**2 + RC**2 - 2 * RR * RC * np.cos(delta))


def p_by_geometry(delta):
    """The cosine between a compressive ring-mesh force (angle theta_c + psi + alpha - 90 deg) and the axis (-)."""
    return np.cos(delta + ALPHA - math.pi / 2)


SINGLE_CARRIER = coefficients(mf_eq2)  # one planet, theta_s = 0 (only |c_m| is used)
SINGLE_FIXED = coefficients(lambda d: mf_eq2(d) * p_by_geometry(d))
SUM_CARRIER = coefficients(lambda t: sum(mf_eq2(t + 2 * math.pi * n / N) for n in range(N)))
SUM_FIXED = coefficients(lambda t: sum(mf_eq2(t + 2 * math.pi * n / N) * p_by_geometry(t + 2 * math.pi * n / N)
                                       for n in range(N)))


def test_each_planet_s_line_goes_to_both_sides():
    # p = sin(delta + alpha) = (e^{i(delta+alpha)} - e^{-i(delta+alpha)}) / 2i: the product's coefficient m is
    # made of MF's m - 1 and m + 1, i.e. a line at f of one planet's term appears at f + f_c and f - f_c.
    b = SINGLE_CARRIER
    for m in range(-10, 11):
        both = (b[m - 1] * np.exp(1j * ALPHA) - b[m + 1] * np.exp(-1j * ALPHA)) / 2j
        assert SINGLE_FIXED[m] == pytest.approx(both, abs=1e-14)
    # The planets' sum keeps orders that are multiples of N only, in either frame (p_n is a function of the
    # planet's angle to the transducer, like MF_n): the sides at +/- f_c cancel.
    for m in range(-9, 10):
        if m % N:
            assert abs(SUM_FIXED[m]) < 1e-14 and abs(SUM_CARRIER[m]) < 1e-14


@pytest.fixture(scope="module")
def spectra():
    """Signal spectra of both frames and couplings and the spectra of the channels eq. (3) modulates (8 revolutions)."""
    out = {}
    for frame, gearset in (("carrier", GEARSET), ("fixed", fixed(GEARSET))):
        for coupling in ("paper", "per-planet"):
            record = pf.simulate(gearset, revolutions=8, coupling=coupling)
            out[frame, coupling] = amplitude_spectrum(record.signal, record.sample_rate, KIN.carrier_frequency_hz)
    out["ring_acc_y"] = amplitude_spectrum(record.ring_acc_y, record.sample_rate, KIN.carrier_frequency_hz)
    return out


def _line(spectrum, k: int, m: int) -> float:
    frequency = k * KIN.mesh_frequency_hz + m * KIN.carrier_frequency_hz
    return float(spectrum.amplitude[int(round(frequency / spectrum.resolution))])


@pytest.mark.parametrize("k", [1, 3])
def test_paper_coupling_lines_are_the_ring_line_times_the_summed_coefficients(spectra, k):
    # V_n = ring_acc_y = sum_k A_k cos(...) for every planet: the line at k f_mesh + m f_c is (R_r - R_c) A_k |c_m|
    # with c_m of sum_n MF_n (carrier) or sum_n MF_n p_n (fixed).
    ring = _line(spectra["ring_acc_y"], k, 0)
    strongest = _line(spectra["carrier", "paper"], 3, 0)
    for m in (0, 4, -4, 8, -8):
        for frame, c in (("carrier", SUM_CARRIER), ("fixed", SUM_FIXED)):
            predicted = (RR - RC) * ring * abs(c[m])
            assert _line(spectra[frame, "paper"], k, m) == pytest.approx(predicted, rel=2e-3), (frame, m)
    # The mesh line itself drops to c_0 = b_1 sin(alpha) of b_0 (measured 14.4 -> 1.90 m/s^2 at 1 kHz, -17.6 dB);
    # nothing appears at +/- f_c (more than 80 dB below the 3 kHz line).
    assert abs(SUM_FIXED[0]) / abs(SUM_CARRIER[0]) == pytest.approx(
        abs(SINGLE_CARRIER[1]) * math.sin(ALPHA) / abs(SINGLE_CARRIER[0]), rel=1e-12)
    for m in (-1, 1):
        assert _line(spectra["fixed", "paper"], k, m) < 1e-4 * strongest


@pytest.mark.parametrize("k, orders", [(1, (-1, 3, -5)), (3, (1, -3, 5))])
def test_per_planet_lines_change_by_the_single_planet_coefficients(spectra, k, orders):
    # The planets' phases select the same orders (k Zr + m a multiple of N) in both frames; each allowed line
    # scales by |c_m| of MF p over |c_m| of MF for one planet.  For k = 1 the backward whirl's f - f_c grows
    # (x 1.10), for k = 3 the forward whirl's f + f_c (x 1.10): the orders the ring's own whirl takes.
    for m in orders:
        assert (k * GEARSET.geometry.ring_teeth + m) % N == 0
        ratio = _line(spectra["fixed", "per-planet"], k, m) / _line(spectra["carrier", "per-planet"], k, m)
        assert ratio == pytest.approx(abs(SINGLE_FIXED[m]) / abs(SINGLE_CARRIER[m]), rel=2e-3), m
    assert _line(spectra["fixed", "per-planet"], k, orders[0]) > 1.05 * _line(spectra["carrier", "per-planet"], k, orders[0])


# --- the RingSensor FMUs --------------------------------------------------------------------------------------

# A transducer off the paper's position, a pressure angle off Table 1 (the FMU takes it from its build) and
# planet position errors (the FMU's planet angles come from its build too).
BUILD = dataclasses.replace(
    fixed(GEARSET, angle=1.1),
    geometry=dataclasses.replace(GEARSET.geometry, pressure_angle=math.radians(22.5)),
    errors=dataclasses.replace(GEARSET.errors, planet_position=(0.0, math.radians(0.3), 0.0, math.radians(-0.2))),
)
FRAME_K = 5


@pytest.fixture(scope="module")
def sensor_fmus(tmp_path_factory):
    pytest.importorskip("fmpy")
    pytest.importorskip("pythonfmu3")
    from planetfmu.fmi.build import build_fmus
    from planetfmu.fmi.build_fmi3 import build_fmus_fmi3

    out = tmp_path_factory.mktemp("sensor_frame_fmus")
    for K in (1, FRAME_K):
        build_fmus(BUILD, out, frame_size=K)
        build_fmus_fmi3(BUILD, out, frame_size=K)
    return out


@pytest.fixture(scope="module")
def build_record():
    return pf.simulate(BUILD, duration=4e-3, coupling="per-planet")


def _run_sensor(path, fmi: int, K: int, record, parameters=None) -> np.ndarray:
    """The sensor FMU's signal for the record's carrier angle and v_n, K samples per step (m/s^2)."""
    from planetfmu.masters.fmi3_master import Fmu3Instance
    from planetfmu.masters.fmu_instance import FmuInstance

    instance = (FmuInstance if fmi == 2 else Fmu3Instance)(path, "sensor")
    steps = record.time.size // K
    out = []
    try:
        instance.initialise(parameters or {})
        for j in range(steps):
            rows = slice(j * K, (j + 1) * K)
            values = {"carrier_angle": record.carrier_angle[rows], **{f"v_{n + 1}": record.v[rows, n] for n in range(N)}}
            if fmi == 2:
                values = ({name: float(v[0]) for name, v in values.items()} if K == 1 else
                          {f"{name}[{k + 1}]": float(v[k]) for name, v in values.items() for k in range(K)})
                instance.set(values)
                instance.call(instance.fmu.doStep, j * 2e-5 * K, 2e-5 * K)
                names = ["signal"] if K == 1 else [f"signal[{k}]" for k in range(1, K + 1)]
                out += instance.fmu.getReal(instance.refs(names))
            else:
                instance.set(values if K > 1 else {name: float(v[0]) for name, v in values.items()})
                instance.call(instance.fmu.doStep, j * 2e-5 * K, 2e-5 * K)
                out += instance.get_float64(["signal"]).tolist()
    finally:
        instance.close()
    return np.array(out)


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("K", [1, FRAME_K])
def test_sensor_fmu_equals_the_library(sensor_fmus, build_record, fmi, K):
    from planetfmu.fmi.variables import fmu_file_name

    signal = _run_sensor(sensor_fmus / fmu_file_name("RingSensor", K, fmi_version=fmi), fmi, K, build_record)
    expected = build_record.signal[: signal.size]
    assert signal.size == expected.size > 100
    error = np.max(np.abs(signal - expected)) / np.sqrt(np.mean(expected**2))
    assert error < 1e-12
    # The build's geometry matters: the default pressure angle would give another signal.
    other = fixed(GEARSET, angle=1.1)
    p = projections(build_record.carrier_angle, BUILD.planet_angles(), other.sensor, ALPHA)
    wrong = sensor_signal(build_record.mf, build_record.v, other.sensor, p)[: signal.size]
    assert np.max(np.abs(signal - wrong)) > 1e-3 * np.sqrt(np.mean(expected**2))


def test_frame_parameter_is_declared_and_validated_by_fmpy(sensor_fmus):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    for name in ("RingSensor.fmu", f"RingSensor_K{FRAME_K}.fmu"):
        assert validate_fmu(str(sensor_fmus / name)) == [], name
        frame = {v.name: v for v in read_model_description(str(sensor_fmus / name)).modelVariables}["frame"]
        assert (frame.type, frame.causality, frame.variability) == ("Integer", "parameter", "fixed")
        assert (frame.min, frame.max, frame.start) == ("0", "1", "1")
    frame = {v.name: v for v in read_model_description(str(sensor_fmus / "RingSensor_fmi3.fmu")).modelVariables}["frame"]
    assert (frame.causality, frame.min, frame.max, frame.start) == ("parameter", "0", "1", "1")


@pytest.mark.parametrize("fmi", [2, 3])
def test_bad_frame_code_fails_initialisation_with_its_message(sensor_fmus, fmi):
    from planetfmu.errors import FmuError
    from planetfmu.fmi.variables import fmu_file_name
    from planetfmu.masters.fmi3_master import Fmu3Instance
    from planetfmu.masters.fmu_instance import FmuInstance

    instance = (FmuInstance if fmi == 2 else Fmu3Instance)(sensor_fmus / fmu_file_name("RingSensor", 1, fmi_version=fmi), "bad")
    try:
        with pytest.raises(FmuError, match="frame must be one of carrier, fixed, got 'code 2'"):
            instance.initialise({"frame": 2})
    finally:
        instance.close()
    # The process and the FMU go on: a new instance of the same build runs.
    record = pf.simulate(BUILD, duration=2e-4, coupling="per-planet")
    signal = _run_sensor(sensor_fmus / fmu_file_name("RingSensor", 1, fmi_version=fmi), fmi, 1, record)
    np.testing.assert_allclose(signal, record.signal, rtol=1e-12, atol=1e-12 * np.abs(record.signal).max())


def test_masters_pass_the_frame_code(sensor_fmus):
    from planetfmu.masters import cosimulate
    from planetfmu.masters.chain import prepare_chain

    assert prepare_chain(BUILD, duration=1e-3).sensor_parameters["frame"] == 1
    assert prepare_chain(GEARSET, duration=1e-3).sensor_parameters["frame"] == 0
    options = dict(duration=4e-3, coupling="per-planet", antialias=False)
    chain = cosimulate(BUILD, fmu_dir=sensor_fmus, **options)
    library = pf.simulate(BUILD, **options)
    rms = np.sqrt(np.mean(library.signal**2))
    assert np.sqrt(np.mean((chain.signal - library.signal) ** 2)) < 1e-9 * rms  # the chain's usual agreement
    frames = cosimulate(BUILD, fmu_dir=sensor_fmus, frame_size=FRAME_K, step=FRAME_K * 2e-5, **options)
    assert np.sqrt(np.mean((frames.signal - library.signal) ** 2)) < 1e-9 * rms
