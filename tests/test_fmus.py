"""Integration: the FMUs under fmpy (validation, CLI, simulate_fmu) and the co-simulation master."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import read_model_description, simulate_fmu  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from planetfmu.config import GearSet, Geometry, Operation  # noqa: E402
from planetfmu.masters import cosimulate  # noqa: E402
from planetfmu.fmi.variables import gearbox_variables, sensor_variables  # noqa: E402
from planetfmu.fmi.build import build_fmus  # noqa: E402
from planetfmu.runs.inputs import InputSchedule  # noqa: E402
from planetfmu.dynamics.kinematics import kinematics  # noqa: E402
from planetfmu.runs.batch import simulate  # noqa: E402
from planetfmu.signals.spectrum import amplitude_spectrum, sideband_lines  # noqa: E402


def rel_rms(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b**2)))


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmus")
    build_fmus(GearSet(), out)
    return out


def test_fmpy_validation_finds_nothing(fmu_dir):
    for name in ("PlanetaryGearbox.fmu", "RingSensor.fmu"):
        assert validate_fmu(str(fmu_dir / name)) == [], name


def test_variable_names_units_and_bounds(fmu_dir):
    gearbox = {v.name: v for v in read_model_description(str(fmu_dir / "PlanetaryGearbox.fmu")).modelVariables}
    assert {n for n, v in gearbox.items() if v.causality == "input"} == {"input_speed", "input_torque", "load_torque"}
    outputs = {n for n, v in gearbox.items() if v.causality == "output"}
    expected = {"carrier_angle", "carrier_speed", "ring_acc_x", "ring_acc_y", "mesh_frequency", "acquisition_delay_steps",
                "sun_torque", "ring_torque"}
    expected |= {f"{p}_{i}" for p in ("v", "sun_mesh_force", "ring_mesh_force") for i in range(1, 5)}
    expected |= {"ring_acc_fixed_x", "ring_acc_fixed_y"}
    assert outputs == expected
    for name in ("sun_teeth", "ring_teeth", "module", "pressure_angle", "sun_mass", "planet_bearing_stiffness",
                 "mesh_sun_planet_stiffness_max", "damping_stiffness_coefficient", "ring_torsional_stiffness"):
        assert gearbox[name].causality == "parameter", name
    assert gearbox["sun_teeth"].type == "Integer" and gearbox["planets"].variability == "constant"
    # Units and bounds as a reader of modelDescription.xml sees them (the full
    # table is tests/test_fmi_declarations.py).
    units = {name: v.unit for name, v in gearbox.items() if v.type == "Real"}
    assert None not in units.values()
    assert units["input_speed"] == "rad/s" and units["input_torque"] == "N.m" and units["sun_mass"] == "kg"
    assert units["mesh_ring_planet_stiffness_min"] == "N/m" and units["mesh_frequency"] == "Hz"
    assert units["ring_acc_y"] == "m/s2" and units["sun_mesh_force_2"] == "N" and units["carrier_angle"] == "rad"
    assert units["damping_mass_coefficient"] == "1/s" and units["damping_stiffness_coefficient"] == "s"
    assert units["mesh_sun_planet_contact_ratio"] == "1"
    bounds = {name: (v.min, v.max) for name, v in gearbox.items()}
    assert bounds["input_speed"] == ("0.0", None) and bounds["input_torque"] == (None, None)
    assert bounds["mesh_sun_planet_contact_ratio"] == ("1.0", "2.0")
    assert bounds["pressure_angle"] == ("0.0", repr(math.pi / 2))
    assert bounds["sun_teeth"] == ("1", None) and bounds["carrier_mass"] == ("0.0", None)
    sensor = {v.name: v for v in read_model_description(str(fmu_dir / "RingSensor.fmu")).modelVariables}
    assert {n for n, v in sensor.items() if v.causality == "input"} == {"carrier_angle", "v_1", "v_2", "v_3", "v_4"}
    assert {n for n, v in sensor.items() if v.causality == "output"} == {"signal", "mf_1", "mf_2", "mf_3", "mf_4"}
    for name in ("ring_radius", "carrier_radius", "sensor_angle", "window", "hann_alpha", "hann_beta"):
        assert sensor[name].causality == "parameter", name
    assert (sensor["window"].min, sensor["window"].max) == ("0", "1")
    assert (sensor["hann_beta"].min, sensor["hann_beta"].max, sensor["hann_beta"].unit) == ("0.0", "1.0", "1")
    assert sensor["signal"].unit == "m/s2" and sensor["mf_3"].unit == "1/m" and sensor["ring_radius"].unit == "m"


def test_start_values_come_from_the_config(tmp_path):
    gs = dataclasses.replace(GearSet(), operation=Operation(input_speed=100.0, input_torque=80.0))
    build_fmus(gs, tmp_path)
    variables = {v.name: v for v in read_model_description(str(tmp_path / "PlanetaryGearbox.fmu")).modelVariables}
    assert float(variables["input_speed"].start) == 100.0 and float(variables["input_torque"].start) == 80.0
    expected = {s.name: s.start for s in gearbox_variables(gs) if s.causality == "parameter"}
    assert float(variables["sun_equivalent_mass"].start) == pytest.approx(expected["sun_equivalent_mass"])


def test_rebuild_only_when_something_changed(tmp_path):
    first = build_fmus(GearSet(), tmp_path)
    assert set(first.rebuilt) == {"PlanetaryGearbox", "RingSensor"}
    stamp = first.gearbox.stat().st_mtime_ns
    again = build_fmus(GearSet(), tmp_path)
    assert again.rebuilt == () and first.gearbox.stat().st_mtime_ns == stamp
    changed = build_fmus(dataclasses.replace(GearSet(), operation=Operation(input_torque=100.0)), tmp_path)
    assert set(changed.rebuilt) == {"PlanetaryGearbox", "RingSensor"}


def test_fmpy_simulate_fmu_matches_the_library(fmu_dir):
    # fmpy's own master, point values: the gearbox alone against the library.
    gs = GearSet()
    result = simulate_fmu(
        str(fmu_dir / "PlanetaryGearbox.fmu"),
        stop_time=0.01,
        output_interval=2e-5,
        start_values={"input_torque": 150.0},
    )
    library = simulate(gs, duration=0.01 + 2e-5, antialias=False)
    assert result.size == library.time.size
    n = result.size
    assert result["time"] == pytest.approx(library.time, abs=1e-12)
    assert rel_rms(result["ring_acc_y"][:n], library.ring_acc_y[:n]) < 1e-9
    assert rel_rms(result["v_3"][:n], library.v[:n, 2]) < 1e-9
    assert result["mesh_frequency"][-1] == pytest.approx(kinematics(gs).mesh_frequency_hz, rel=1e-12)


@pytest.mark.parametrize("antialias", [False, True])
@pytest.mark.parametrize("coupling", ["paper", "per-planet"])
def test_cosim_matches_simulate(fmu_dir, antialias, coupling):
    # The FMU chain reproduces the library to 1e-9 relative RMS.
    gs = GearSet()
    inputs = InputSchedule(np.array([0.0, 0.004, 0.007]), np.array([228.7, 228.7, 200.0]), np.array([150.0, 220.0, 220.0]))
    options = dict(duration=0.012, antialias=antialias, coupling=coupling, inputs=inputs)
    fmi = cosimulate(gs, fmu_dir=fmu_dir, **options)
    library = simulate(gs, **options)
    for name, column in library.columns().items():
        if name == "time":
            assert np.array_equal(fmi.time, column)
        else:
            assert rel_rms(fmi.columns()[name], column) < 1e-9, name


def test_cosim_sidebands_against_table_3(fmu_dir):
    gs = GearSet()
    kin = kinematics(gs)
    record = cosimulate(gs, fmu_dir=fmu_dir, revolutions=4)  # resolves f_c; 4 s instead of 9
    spectrum = amplitude_spectrum(record.signal, 50e3, kin.carrier_frequency_hz)
    lines = sideband_lines(
        spectrum, mesh_frequency=kin.mesh_frequency_hz, carrier_frequency=kin.carrier_frequency_hz,
        ring_teeth=93, planets=4, harmonics=(3,), orders=12,
    )
    # Paper, Table 3: 3000 Hz with +/-4, 8, 12 f_c (2871 ... 3129 Hz).
    family = [l for l in lines if l.order % 4 == 0]
    assert [round(l.frequency_hz) for l in family] == [2871, 2914, 2957, 3000, 3043, 3086, 3129]
    assert all(l.level_db > -60 for l in family)
    strongest = max(l.amplitude for l in family)
    assert max(l.amplitude for l in lines if l.order % 4) < strongest * 10 ** (-50 / 20)


def test_fmpy_command_line(fmu_dir, tmp_path):
    out = tmp_path / "gearbox.csv"
    fmpy_cli = [sys.executable, "-m", "fmpy.cli"]
    run = subprocess.run(
        fmpy_cli + ["simulate", str(fmu_dir / "PlanetaryGearbox.fmu"), "--stop-time", "0.01",
                    "--output-interval", "2e-5", "--start-values", "input_torque", "150", "--output-file", str(out)],
        capture_output=True, text=True, check=False,
    )
    assert run.returncode == 0, run.stderr
    header = out.read_text().splitlines()[0]
    assert "ring_acc_y" in header and len(out.read_text().splitlines()) >= 501
    sensor_in = tmp_path / "sensor_in.csv"
    angles = np.linspace(0, 2 * math.pi, 50)
    rows = "\n".join(f"{t},{a},1,1,1,1" for t, a in zip(np.linspace(0, 0.098, 50), angles))
    sensor_in.write_text("time,carrier_angle,v_1,v_2,v_3,v_4\n" + rows + "\n")
    sensor_out = tmp_path / "sensor.csv"
    run = subprocess.run(
        fmpy_cli + ["simulate", str(fmu_dir / "RingSensor.fmu"), "--stop-time", "0.09", "--output-interval", "0.002",
                    "--input-file", str(sensor_in), "--output-file", str(sensor_out)],
        capture_output=True, text=True, check=False,
    )
    # Known upstream defect: fmpy's CLI with --input-file on any pythonfmu FMU
    # sometimes aborts at exit, after writing its results (7 of 150 runs here
    # with a pass-through FMU; PythonFMU issue #228).  Accept only that abort.
    aborted_at_exit = run.returncode == -6 and len(sensor_out.read_text().splitlines()) == 47
    assert run.returncode == 0 or aborted_at_exit, run.stderr
    data = np.genfromtxt(sensor_out, delimiter=",", names=True)
    # With every V_i = 1 the signal is (Rr - Rc)*sum(MF_i): between N*(Rr-Rc)/(Rr+Rc) and N.
    assert np.all(data["signal"] > 4 * 0.054 / 0.318) and np.all(data["signal"] < 4)


def test_two_builds_share_one_process(tmp_path):
    # Different planet counts: different variable lists and bundled packages, one process.
    three = GearSet(geometry=Geometry(planets=3, sun_teeth=30, planet_teeth=30, ring_teeth=90))
    build_fmus(three, tmp_path / "n3")
    build_fmus(GearSet(), tmp_path / "n4")
    r3 = simulate_fmu(str(tmp_path / "n3" / "PlanetaryGearbox.fmu"), stop_time=0.002, output_interval=2e-5)
    r4 = simulate_fmu(str(tmp_path / "n4" / "PlanetaryGearbox.fmu"), stop_time=0.002, output_interval=2e-5)
    assert "v_3" in r3.dtype.names and "v_4" not in r3.dtype.names and "v_4" in r4.dtype.names
    lib3 = simulate(three, duration=0.002 + 2e-5, antialias=False)
    assert rel_rms(r3["ring_mesh_force_2"][: lib3.time.size], lib3.ring_mesh_force[: r3.size, 1]) < 1e-9


def test_sensor_variables_follow_the_config():
    names = [s.name for s in sensor_variables(GearSet(geometry=Geometry(planets=3, sun_teeth=30, planet_teeth=30, ring_teeth=90)))]
    assert "v_3" in names and "v_4" not in names and "mf_3" in names


def test_cli_build_fmus_and_cosim(tmp_path, capsys):
    from planetfmu.cli import main

    fmus = tmp_path / "fmus"
    assert main(["build-fmus", "--out", str(fmus)]) == 0
    assert capsys.readouterr().out.count("(built)") == 2
    assert main(["build-fmus", "--out", str(fmus)]) == 0
    assert capsys.readouterr().out.count("(up to date)") == 2
    fmi_csv, lib_csv = tmp_path / "fmi.csv", tmp_path / "lib.csv"
    assert main(["cosim", "--duration", "0.004", "--coupling", "per-planet", "--fmu-dir", str(fmus), "--out", str(fmi_csv)]) == 0
    assert main(["simulate", "--duration", "0.004", "--coupling", "per-planet", "--out", str(lib_csv)]) == 0
    fmi_rows, lib_rows = fmi_csv.read_text().splitlines(), lib_csv.read_text().splitlines()
    assert fmi_rows[0] == lib_rows[0] and len(fmi_rows) == len(lib_rows) == 201
    a = np.loadtxt(fmi_csv, delimiter=",", skiprows=1)
    b = np.loadtxt(lib_csv, delimiter=",", skiprows=1)
    assert rel_rms(a[:, 1], b[:, 1]) < 1e-9


@pytest.mark.parametrize("antialias", [False, True])
def test_fmu_state_restores_bit_identically(fmu_dir, antialias):
    # Save at t1, run to t2, restore, run again: identical; the same through
    # serialize/deserialize into a fresh instance.
    from planetfmu.masters.fmu_instance import FmuInstance

    def start(name):
        instance = FmuInstance(fmu_dir / "PlanetaryGearbox.fmu", name)
        instance.fmu.setupExperiment(startTime=0.0)
        instance.fmu.enterInitializationMode()
        instance.set({"antialias": antialias, "input_torque": 180.0})
        instance.fmu.exitInitializationMode()
        return instance

    h = 2e-5
    first, fresh = start("first"), start("fresh")
    try:
        outputs = first.refs(["ring_acc_y", "carrier_angle", "v_2", "ring_mesh_force_4"])
        for k in range(60):
            first.fmu.doStep(k * h, h)
        saved = first.fmu.getFMUstate()
        blob = first.fmu.serializeFMUstate(saved)

        def run(instance):
            rows = []
            for k in range(60, 130):
                instance.fmu.setReal(instance.refs(["input_speed"]), [228.0 if k < 100 else 200.0])
                instance.fmu.doStep(k * h, h)
                rows.append(instance.fmu.getReal(outputs))
            return rows

        reference = run(first)
        first.fmu.setFMUstate(saved)
        assert run(first) == reference
        fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(blob))
        assert run(fresh) == reference
        first.fmu.freeFMUState(saved)
    finally:
        first.close()
        fresh.close()


def test_fmus_declare_state_capabilities(fmu_dir):
    for name in ("PlanetaryGearbox.fmu", "RingSensor.fmu"):
        cs = read_model_description(str(fmu_dir / name)).coSimulation
        assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate, name


def test_state_saved_after_a_refused_step_restores(fmu_dir):
    # A state saved after a refused step (its input variable still holds the
    # refused speed) restores, and the run from it equals an undisturbed one.
    from planetfmu.errors import FmuError
    from planetfmu.masters.fmu_instance import FmuInstance

    h = 2e-5
    instance = FmuInstance(fmu_dir / "PlanetaryGearbox.fmu", "refused")
    reference = FmuInstance(fmu_dir / "PlanetaryGearbox.fmu", "reference")
    try:
        for fmu in (instance, reference):
            fmu.call(fmu.fmu.setupExperiment, None, 0.0)
            fmu.call(fmu.fmu.enterInitializationMode)
            fmu.call(fmu.fmu.exitInitializationMode)
            fmu.call(fmu.fmu.doStep, 0.0, h)
        outputs = instance.refs(["ring_acc_y", "carrier_angle", "v_2", "ring_mesh_force_4", "mesh_frequency"])
        instance.set({"input_speed": 20000.0})  # past the stability limit
        with pytest.raises(FmuError, match="status 2"):
            instance.call(instance.fmu.doStep, h, h)
        saved = instance.fmu.getFMUstate()
        instance.call(instance.fmu.setFMUstate, saved)  # the engine's own inputs rebuild it
        with pytest.raises(FmuError, match="status 2.*input_speed 20000"):
            instance.call(instance.fmu.doStep, h, h)  # the restored input variable still holds 20000
        instance.set({"input_speed": 228.7})
        reference.set({"input_speed": 228.7})
        rows, expected = [], []
        for k in range(1, 41):
            instance.call(instance.fmu.doStep, k * h, h)
            reference.call(reference.fmu.doStep, k * h, h)
            rows.append(instance.fmu.getReal(outputs))
            expected.append(reference.fmu.getReal(outputs))
        assert rows == expected  # bit for bit
    finally:
        instance.close()
        reference.close()


def test_an_instance_loads_every_physics_module_while_its_folder_exists(fmu_dir):
    # fmpy deletes an FMU's unzipped folder when the instance is freed, but the
    # bundled package stays loaded: nothing may be imported from it later.
    import sys
    from pathlib import Path

    from planetfmu.fmi.build import _bundled_module
    from planetfmu.fmi.slaves import PHYSICS_PACKAGES
    from planetfmu.masters.fmu_instance import FmuInstance

    import re
    import zipfile

    path = fmu_dir / "PlanetaryGearbox.fmu"
    with zipfile.ZipFile(path) as archive:
        script = archive.read(f"resources/{_bundled_module(path)}.py").decode()
    bundle = re.search(r'^LIBRARY = "([^"]+)"', script, re.MULTILINE).group(1)  # the bundled copy's name
    instance = FmuInstance(path, "loads")
    instance.close()
    library = Path(__file__).resolve().parent.parent / "planetfmu"
    expected = {
        f"{bundle}." + ".".join(p.relative_to(library).with_suffix("").parts).removesuffix(".__init__")
        for package in PHYSICS_PACKAGES
        for p in (library / package).rglob("*.py")
    }
    assert expected and expected <= set(sys.modules), sorted(expected - set(sys.modules))
