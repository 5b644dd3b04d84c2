"""FMI 3.0 FMUs (pythonfmu3): same interface and physics as the FMI 2 builds, frames as Float64 arrays.

The FMI 2 build is the reference: the same inputs and steps give the same
outputs, bit for bit (tested equal).  One test per
workaround of pythonfmu3 0.3.4 (docs/fmu.md, 'FMI 3.0'), each failing without it.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import tempfile
import textwrap
import zipfile
from dataclasses import replace
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("pythonfmu3")
pytest.importorskip("pythonfmu")
pytest.importorskip("fmpy")

import planetfmu as pf  # noqa: E402
from planetfmu.errors import FmuError  # noqa: E402
from planetfmu.fmi.build import build_fmus  # noqa: E402
from planetfmu.fmi.build_fmi3 import build_fmus_fmi3, complete_description, start_text  # noqa: E402
from planetfmu.fmi.fmi3 import Fmi3Variable, fmi3_declarations, fmi3_variables  # noqa: E402
from planetfmu.fmi.variables import FmuDeclarations, sensor_variables  # noqa: E402
from planetfmu.masters import cosimulate  # noqa: E402
from planetfmu.masters.fmi3_master import Fmu3Instance, iter_run  # noqa: E402
from planetfmu.runs.record import Record  # noqa: E402

from fmu_cases import DURATION, GEARSET, N, SCHEDULE, SPEED, TORQUE  # noqa: E402
from fmu_cases import relative_rms as _relative_rms  # noqa: E402

COLUMNS = ("signal", "ring_acc_x", "ring_acc_y", "v", "sun_mesh_force", "ring_mesh_force", "mf", "carrier_angle")
NAMES = {
    1: ("PlanetaryGearbox_fmi3.fmu", "RingSensor_fmi3.fmu"),
    50: ("PlanetaryGearbox_K50_fmi3.fmu", "RingSensor_K50_fmi3.fmu"),
}


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    """FMI 2 and FMI 3 builds, K = 1 and 50, side by side in one folder (built once)."""
    out = tmp_path_factory.mktemp("fmi3_fmus")
    for K in (1, 50):
        build_fmus(GEARSET, out, frame_size=K)
        build_fmus_fmi3(GEARSET, out, frame_size=K)
    return out


def _variables(path) -> dict:
    from fmpy import read_model_description

    return {v.name: v for v in read_model_description(str(path)).modelVariables}


def test_file_names_do_not_collide_with_fmi2(fmu_dir):
    names = sorted(p.name for p in fmu_dir.glob("*.fmu"))
    assert names == sorted([
        "PlanetaryGearbox.fmu", "RingSensor.fmu", "PlanetaryGearbox_K50.fmu", "RingSensor_K50.fmu",
        *NAMES[1], *NAMES[50],
    ])
    # Unchanged sources: nothing is rebuilt, and the FMI 2 build is untouched by the FMI 3 one.
    assert build_fmus_fmi3(GEARSET, fmu_dir, frame_size=50).rebuilt == ()
    assert build_fmus(GEARSET, fmu_dir, frame_size=50).rebuilt == ()


@pytest.mark.parametrize("K", [1, 50])
def test_fmpy_validate_is_clean(fmu_dir, K):
    from fmpy.validation import validate_fmu

    for name in NAMES[K]:
        assert validate_fmu(str(fmu_dir / name)) == [], name
    result = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(fmu_dir / NAMES[K][0])],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and "No problems found" in result.stdout, result.stdout + result.stderr


@pytest.mark.parametrize("K", [1, 50])
def test_variables_are_the_fmi2_ones_with_frames_as_arrays(fmu_dir, K):
    from fmpy import read_model_description

    for fmi3_name, fmi2_name in zip(NAMES[K], ("PlanetaryGearbox", "RingSensor")):
        description = read_model_description(str(fmu_dir / fmi3_name))
        assert description.fmiVersion == "3.0"
        fmi2 = _variables(fmu_dir / (f"{fmi2_name}.fmu" if K == 1 else f"{fmi2_name}_K{K}.fmu"))
        fmi3 = {v.name: v for v in description.modelVariables}
        assert list(fmi3)[0] == "time"
        types = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}
        arrays = 0
        for name, v in list(fmi3.items())[1:]:
            reference = fmi2.get(name) or fmi2[f"{name}[1]"]
            assert types[v.type] == reference.type, name
            for key in ("causality", "variability", "initial", "unit", "min", "max", "displayUnit"):
                assert getattr(v, key) == getattr(reference, key), (name, key)
            if name not in fmi2:  # a frame: one array of K samples for K structured scalars
                arrays += 1
                assert [int(d.start) for d in v.dimensions] == [K], name
                assert f"{name}[{K}]" in fmi2 and f"{name}[{K + 1}]" not in fmi2
            else:
                assert not v.dimensions
        assert arrays == (0 if K == 1 else {"PlanetaryGearbox": 3 * N + 5, "RingSensor": 2 * N + 2}[fmi2_name])
        covered = {name.partition("[")[0] for name in fmi2}
        assert covered == set(fmi3) - {"time"}
        # Same default experiment and flags (under FMI 3 names).
        assert float(description.defaultExperiment.stepSize) == pytest.approx(K * 2e-5)
        with zipfile.ZipFile(fmu_dir / fmi3_name) as archive:
            cosimulation = ET.fromstring(archive.read("modelDescription.xml")).find("CoSimulation")
        flags = fmi3_declarations(fmi2_name, GEARSET, K).capabilities
        assert set(flags) == {"canGetAndSetFMUState", "canSerializeFMUState", "canHandleVariableCommunicationStepSize"}
        for flag, value in flags.items():
            assert cosimulation.get(flag) == str(value).lower(), flag


def test_time_is_declared_independent(fmu_dir):
    """Workaround: pythonfmu3 registers no independent variable; the slaves register `time` (fmpy requires one)."""
    for K in (1, 50):
        for name in NAMES[K]:
            with zipfile.ZipFile(fmu_dir / name) as archive:
                root = ET.fromstring(archive.read("modelDescription.xml"))
            independent = [e for e in root.find("ModelVariables") if e.get("causality") == "independent"]
            assert [(e.tag, e.get("name"), e.get("variability"), e.get("unit"), e.get("start")) for e in independent] == [
                ("Float64", "time", "continuous", "s", None)], name
    assert fmi3_variables(sensor_variables(GEARSET, 5), 5)[0].name == "time"
    # Without it, fmpy's validation fails.
    from fmpy.validation import validate_fmu

    with zipfile.ZipFile(fmu_dir / NAMES[1][1]) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    variables = root.find("ModelVariables")
    variables.remove(next(e for e in variables if e.get("name") == "time"))
    structure = root.find("ModelStructure")  # value references stay valid: time (0) is not referenced there
    assert all(e.get("valueReference") != "0" for e in structure)
    folder = Path(tempfile.mkdtemp(prefix="no_time_"))
    try:
        with zipfile.ZipFile(fmu_dir / NAMES[1][1]) as archive:
            archive.extractall(folder)
        (folder / "modelDescription.xml").write_bytes(ET.tostring(root, encoding="UTF-8", xml_declaration=True))
        assert "Exactly one independent variable must be defined." in validate_fmu(str(folder))
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _plain(path, name="plain"):
    """One FMU under fmpy's FMU3Slave only (no project master), and its variables."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    description = read_model_description(str(path))
    folder = tempfile.mkdtemp(prefix="plain_fmu3_")
    extract(str(path), folder)
    fmu = FMU3Slave(guid=description.guid, unzipDirectory=folder,
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    return fmu, {v.name: v.valueReference for v in description.modelVariables}, folder


def test_set_float64_of_an_array_input(fmu_dir):
    """Workaround: pythonfmu3 0.3.4's array setter calls np.reshape(newshape=...), fatal on numpy 2.4."""
    from planetfmu.signals.sensor import modulation_functions, sensor_signal

    K = 50
    fmu, refs, folder = _plain(fmu_dir / NAMES[K][1])
    try:
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        rng = np.random.default_rng(3)
        angles, vibrations = np.linspace(0.0, 2.0, K), rng.normal(size=(K, N))
        fmu.setFloat64([refs["carrier_angle"]] + [refs[f"v_{i}"] for i in range(1, N + 1)],
                       angles.tolist() + vibrations.T.ravel().tolist())
        fmu.doStep(0.0, 1e-3)
        values = np.array(fmu.getFloat64([refs["signal"]] + [refs[f"mf_{i}"] for i in range(1, N + 1)], (N + 1) * K))
        mf = modulation_functions(angles, N, GEARSET.sensor)
        np.testing.assert_array_equal(values[:K], sensor_signal(mf, vibrations, GEARSET.sensor))
        np.testing.assert_array_equal(values[K:].reshape(N, K).T, mf)
        # The input holds what was set, element by element.
        np.testing.assert_array_equal(fmu.getFloat64([refs["v_2"]], K), vibrations[:, 1])
        fmu.terminate()
    finally:
        fmu.freeInstance()
        shutil.rmtree(folder, ignore_errors=True)


@pytest.mark.parametrize("K", [1, 50])
def test_fmu_state_save_restore_and_serialise(fmu_dir, K):
    """fmi3GetFMUState/SetFMUState and (de)serialisation reproduce the following steps bit for bit.

    Restoring also goes through the array setters (the pythonfmu3 workaround).
    """
    H = 2e-5 * K
    fmu, refs, folder = _plain(fmu_dir / NAMES[K][0], "state")
    outputs = [refs[name] for name in ("ring_acc_y", "v_2", "carrier_angle", "carrier_speed")]
    count = 2 * K + 2
    try:
        fmu.enterInitializationMode()
        fmu.setBoolean([refs["antialias"]], [True])
        fmu.exitInitializationMode()
        for m in range(5):
            fmu.doStep(m * H, H)
        state = fmu.getFMUState()
        blob = fmu.serializeFMUState(state)
        reference = []
        for m in range(5, 9):
            fmu.setFloat64([refs["input_speed"]], [SPEED * (1 + 0.01 * m)])
            fmu.doStep(m * H, H)
            reference.append(fmu.getFloat64(outputs, count))
        fmu.setFMUState(state)
        again = []
        for m in range(5, 9):
            fmu.setFloat64([refs["input_speed"]], [SPEED * (1 + 0.01 * m)])
            fmu.doStep(m * H, H)
            again.append(fmu.getFloat64(outputs, count))
        assert again == reference
        fmu.freeFMUState(state)
    finally:
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(folder, ignore_errors=True)
    fresh, refs, folder = _plain(fmu_dir / NAMES[K][0], "fresh")
    try:
        fresh.enterInitializationMode()
        fresh.exitInitializationMode()
        restored = fresh.deserializeFMUState(blob)
        fresh.setFMUState(restored)
        assert fresh.getBoolean([refs["antialias"]]) == [True]
        replay = []
        for m in range(5, 9):
            fresh.setFloat64([refs["input_speed"]], [SPEED * (1 + 0.01 * m)])
            fresh.doStep(m * H, H)
            replay.append(fresh.getFloat64(outputs, count))
        assert replay == reference
        fresh.freeFMUState(restored)
    finally:
        fresh.terminate()
        fresh.freeInstance()
        shutil.rmtree(folder, ignore_errors=True)


def test_long_array_start_values_survive(fmu_dir, tmp_path):
    """Workaround: pythonfmu3 0.3.4 cuts an array start longer than 1000 characters to one character.

    The project's frame inputs start at 0 today (a short text); the build
    writes every start from the declarations in full, so a long one survives.
    """
    from fmpy import read_model_description
    from pythonfmu3 import Dimension, Float64

    K = 50
    long_start = 1e-5 * math.pi  # 21 characters: 50 of them are over 1000
    # The defect itself, in pythonfmu3's own writer:
    element = Float64("v_1", start=[long_start] * K, dimensions=[Dimension(start=str(K))]).to_xml()
    assert len(element.get("start")) == 1
    # The build's completion writes it in full, 17 significant digits each.
    sensor = fmu_dir / NAMES[K][1]
    copy = tmp_path / sensor.name
    shutil.copy(sensor, copy)
    declared = fmi3_declarations("RingSensor", GEARSET, K)
    changed = [
        replace(v, spec=replace(v.spec, start=long_start)) if v.name == "v_1" else v for v in declared.variables
    ]
    complete_description(copy, FmuDeclarations(changed, declared.capabilities, declared.default_experiment))
    v_1 = _variables(copy)["v_1"]
    assert len(v_1.start) > 1000
    assert [float(x) for x in v_1.start.split()] == [long_start] * K
    assert start_text(Fmi3Variable(replace(declared.variables[1].spec, start=long_start), K)).count(" ") == K - 1
    # And the real FMUs declare every element of every array input.
    for name, v in _variables(sensor).items():
        if v.causality == "input":
            assert len(v.start.split()) == K, name
    read_model_description(str(copy), validate=True)


def test_start_time_comes_from_the_first_step(fmu_dir):
    """Workaround: pythonfmu3 0.3.4 never passes fmi3EnterInitializationMode's startTime to the slave."""
    from fmpy.fmi1 import FMICallException

    H = 2e-5
    runs = {}
    for start in (0.0, 0.5):
        fmu, refs, folder = _plain(fmu_dir / NAMES[1][0], f"start{start}")
        try:
            fmu.enterInitializationMode(startTime=start)
            fmu.exitInitializationMode()
            values = []
            for m in range(20):
                fmu.doStep(start + m * H, H)
                values.append(fmu.getFloat64([refs["ring_acc_y"], refs["time"]]))
            if start:
                with pytest.raises(FMICallException, match="status 2"):  # another instant is refused
                    fmu.doStep(start, H)
                fmu.doStep(start + 20 * H, H)  # and the instance is as before
            runs[start] = np.array(values)
        finally:
            fmu.terminate()
            fmu.freeInstance()
            shutil.rmtree(folder, ignore_errors=True)
    np.testing.assert_allclose(runs[0.5][:, 0], runs[0.0][:, 0], rtol=1e-9)
    np.testing.assert_allclose(runs[0.5][:, 1], 0.5 + H * np.arange(1, 21), rtol=1e-15)


@pytest.mark.parametrize("coupling", ["paper", "per-planet"])
@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
@pytest.mark.parametrize("K", [1, 50])
def test_chain_matches_the_fmi2_build(fmu_dir, K, antialias, coupling):
    options = dict(duration=DURATION, coupling=coupling, antialias=antialias, inputs=SCHEDULE, chunk_samples=333)
    if K > 1:
        options.update(frame_size=K, step=1e-3)
    fmi2 = cosimulate(GEARSET, master="fmpy", fmus=tuple(fmu_dir / n for n in (
        ("PlanetaryGearbox.fmu", "RingSensor.fmu") if K == 1 else ("PlanetaryGearbox_K50.fmu", "RingSensor_K50.fmu"))),
        **options)
    fmi3 = Record.concatenate(list(iter_run(GEARSET, fmus=tuple(fmu_dir / n for n in NAMES[K]), **options)))
    np.testing.assert_array_equal(fmi3.time, fmi2.time)
    assert fmi3.time.size == round(DURATION * 5e4)
    for column in COLUMNS:
        np.testing.assert_array_equal(getattr(fmi3, column), getattr(fmi2, column), err_msg=column)
    assert fmi3.input_speed[-1] == 0.9 * SPEED  # the schedule changed inside the record


@pytest.mark.parametrize("K", [1, 50])
def test_simulate_fmu_matches_the_fmi2_build(fmu_dir, K):
    import fmpy

    H = 2e-5 * K
    fmi2_name = "PlanetaryGearbox.fmu" if K == 1 else "PlanetaryGearbox_K50.fmu"
    names = ["ring_acc_y", "v_3", "carrier_angle"]
    fmi3 = fmpy.simulate_fmu(str(fmu_dir / NAMES[K][0]), stop_time=40 * H, output_interval=H,
                             start_values={"input_torque": 1.5 * TORQUE, "antialias": True}, output=names)
    structured = names if K == 1 else [f"{n}[{k}]" for n in names[:2] for k in range(1, K + 1)] + names[2:]
    fmi2 = fmpy.simulate_fmu(str(fmu_dir / fmi2_name), stop_time=40 * H, output_interval=H,
                             start_values={"input_torque": 1.5 * TORQUE, "antialias": True}, output=structured)
    np.testing.assert_array_equal(fmi3["time"], fmi2["time"])
    for name in names[:2]:
        reference = fmi2[name] if K == 1 else np.column_stack([fmi2[f"{name}[{k}]"] for k in range(1, K + 1)])
        np.testing.assert_array_equal(np.asarray(fmi3[name]), reference, err_msg=name)  # shape and values
    np.testing.assert_array_equal(fmi3["carrier_angle"], fmi2["carrier_angle"])


def test_refused_step_and_bad_parameter_are_reported(fmu_dir):
    from fmpy.fmi1 import FMICallException

    fmu, refs, folder = _plain(fmu_dir / NAMES[50][0], "refusals")
    try:
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(0.0, 1e-3)
        before = fmu.getFloat64([refs["ring_acc_y"]], 50)
        fmu.setFloat64([refs["input_speed"]], [-1.0])
        with pytest.raises(FMICallException, match="status 2"):
            fmu.doStep(1e-3, 1e-3)
        assert fmu.getFloat64([refs["ring_acc_y"]], 50) == before
        fmu.setFloat64([refs["input_speed"]], [SPEED])
        fmu.doStep(1e-3, 1e-3)
    finally:
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(folder, ignore_errors=True)
    gearbox = Fmu3Instance(fmu_dir / NAMES[1][0], "bad")
    try:
        with pytest.raises(FmuError, match="sun_mass must be > 0, got -1.0"):
            gearbox.initialise({"sun_mass": -1.0})
    finally:
        gearbox.close()


def test_failed_initialisations_do_not_crash_the_host(fmu_dir, tmp_path):
    """Workaround: pythonfmu3 0.3.4, like pythonfmu 0.7, releases a slave whose hook raised twice.

    Unguarded, 150 failed initialisations in one process crashed it
    (segmentation fault); the slaves carry the guard of planetfmu.fmi.fmi3.
    """
    from fmpy import extract

    folder = tmp_path / "unzipped"
    extract(str(fmu_dir / NAMES[1][0]), str(folder))
    guid = _description_guid(fmu_dir / NAMES[1][0])
    script = textwrap.dedent(f"""
        import gc
        from fmpy.fmi3 import FMU3Slave
        from fmpy.fmi1 import FMICallException
        failed = 0
        for i in range(150):
            fmu = FMU3Slave(guid={guid!r}, unzipDirectory={str(folder)!r}, modelIdentifier="PlanetaryGearbox",
                            instanceName=f"bad{{i}}")
            fmu.instantiate(logMessage=lambda *args: None)
            fmu.enterInitializationMode()
            fmu.setFloat64([{_variables(fmu_dir / NAMES[1][0])["sun_mass"].valueReference}], [-1.0])
            try:
                fmu.exitInitializationMode()
            except FMICallException:
                failed += 1
            fmu.freeInstance()
            gc.collect()
        print(failed)
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert (result.returncode, result.stdout.strip()) == (0, "150"), result.stderr[-2000:]


def _description_guid(path) -> str:
    from fmpy import read_model_description

    return read_model_description(str(path)).guid


def test_cli_builds_and_runs_fmi3(fmu_dir, tmp_path, capsys):
    from planetfmu.cli import main

    out = tmp_path / "fmus"
    assert main(["build-fmus", "--fmi-version", "3", "--frame-size", "50", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(NAMES[50])
    record_file = tmp_path / "record.npz"
    assert main(["cosim", "--fmi-version", "3", "--frame-size", "50", "--step", "1e-3", "--duration", "0.01",
                 "--coupling", "per-planet", "--fmu-dir", str(out), "--out", str(record_file)]) == 0
    from planetfmu.runs.record_io import read_record

    record = read_record(record_file)
    assert record.metadata["runner"] == "fmpy-fmi3" and record.metadata["frame_size"] == 50
    batch = pf.simulate(GEARSET, duration=0.01, coupling="per-planet")
    np.testing.assert_array_equal(record.columns["time"], batch.time)
    assert _relative_rms(record.columns["signal"], batch.signal) < 1e-9


@pytest.mark.parametrize("argv, words", [
    (["build-fmus", "--fmi-version", "4"], ["--fmi-version", "'2'", "'3'"]),
    (["cosim", "--fmi-version", "4", "--out", "x.csv"], ["--fmi-version", "'2'", "'3'"]),
    (["cosim", "--fmi-version", "3", "--master", "libcosim", "--duration", "0.01", "--out", "x.csv"],
     ["--master libcosim", "FMI 3.0", "--master fmpy"]),
    (["cosim", "--fmi-version", "3", "--master", "ssp", "--duration", "0.01", "--out", "x.csv"],
     ["--master ssp", "FMI 3.0"]),
    (["build-fmus", "--fmi-version", "3", "--system"], ["--system", "FMI 3.0"]),
])
def test_cli_refuses_bad_fmi_version_options_in_one_line(argv, words, tmp_path, monkeypatch, capsys):
    from planetfmu.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("planetfmu: error: "), captured.err
    assert all(word in lines[0] for word in words), lines[0]
    assert not list(tmp_path.iterdir())  # nothing built or written


def test_serialised_state_is_plain_json(fmu_dir):
    """The FMU state is JSON (pythonfmu3 serialises it so): arrays as lists, no numpy objects."""
    fmu, refs, folder = _plain(fmu_dir / NAMES[50][0], "json")
    try:
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(0.0, 1e-3)
        state = fmu.getFMUState()
        blob = bytes(fmu.serializeFMUState(state))
        decoded = json.loads(blob.decode("utf-8"))
        assert len(decoded["ring_acc_y"]) == 50 and decoded["time"] == 1e-3
        fmu.freeFMUState(state)
    finally:
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(folder, ignore_errors=True)


def test_unreadable_state_is_refused_with_its_reason(fmu_dir):
    """A blob that is no serialised state is refused when applied (fatal, logged), not when deserialised."""
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Slave

    path = fmu_dir / NAMES[50][0]
    description = read_model_description(str(path))
    folder = tempfile.mkdtemp(prefix="bad_state_")
    extract(str(path), folder)
    log = []
    fmu = FMU3Slave(guid=description.guid, unzipDirectory=folder,
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName="bad_state")
    fmu.instantiate(loggingOn=True, logMessage=lambda env, status, category, message: log.append(message.decode()))
    try:
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        state = fmu.deserializeFMUState(b"not a state")
        with pytest.raises(FMICallException, match="status 4"):
            fmu.setFMUState(state)
        assert any("cannot restore the FMU state: not a serialised state" in line for line in log), log
    finally:
        fmu.freeInstance()
        shutil.rmtree(folder, ignore_errors=True)


@pytest.mark.parametrize("tool", ["pythonfmu", "pythonfmu3"])
def test_both_guards_refuse_an_unreadable_state_with_their_own_status(tool):
    """One guard (pythonfmu_guard.guard_hooks) serves both tools; each logs with its own error status."""
    from planetfmu.fmi import fmi3, pythonfmu_guard

    if tool == "pythonfmu":
        from pythonfmu import Fmi2Slave as Base
        from pythonfmu.enums import Fmi2Status as Status
        decorate = pythonfmu_guard.survive_hook_errors
    else:
        from pythonfmu3 import Fmi3Slave as Base
        from pythonfmu3.enums import Fmi3Status as Status
        decorate = fmi3.survive_hook_errors
    restored = []
    slave_class = decorate(type("Probe", (Base,), {"_set_fmu_state": lambda self, state: restored.append(state)}))
    logged = []
    # Stands in for an instance: the guard logs through it (and, as the hook raises, balances its references).
    probe = type("Probe", (), {"log": lambda self, message, status: logged.append((message, status)),
                               "log_queue": []})()
    state = slave_class._fmu_state_from_bytes(b"not a state")  # the wrapper calls it on the class: never raises
    assert pythonfmu_guard.UNREADABLE_STATE in state
    with pytest.raises(ValueError, match="not a serialised state"):
        slave_class._set_fmu_state(probe, state)
    assert restored == [] and len(logged) == 1
    assert logged[0][1] is Status.error and "Probe: cannot restore the FMU state" in logged[0][0]
    slave_class._set_fmu_state(probe, {"x": 1.0})  # a readable state goes through
    assert restored == [{"x": 1.0}]


def test_the_fmi3_plumbing_imports_pythonfmu3_only_when_a_slave_calls_it():
    code = (
        "import sys, planetfmu.fmi.fmi3, planetfmu.fmi.pythonfmu_guard, planetfmu.runs.stream\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('pythonfmu', 'pythonfmu3', 'fmpy')))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"


@pytest.mark.parametrize("exact_speed", [False, True])
def test_state_saved_after_a_refused_step_restores(fmu_dir, exact_speed):
    """As the FMI 2 gearbox: the stream is rebuilt from the inputs its own state holds (GearboxStream.saved_inputs).

    The input variable still holds the refused speed, the engine the last
    one it took; the state carries nothing else for them.  exact_speed (a
    parameter of the FMI 2 list) reaches the rebuilt stream.
    """
    from fmpy.fmi1 import FMICallException

    K, H = 50, 1e-3
    fmu, refs, folder = _plain(fmu_dir / NAMES[K][0], f"refused{exact_speed}")
    reference, _, reference_folder = _plain(fmu_dir / NAMES[K][0], f"reference{exact_speed}")
    outputs = [refs[name] for name in ("ring_acc_y", "v_2", "carrier_angle", "mesh_frequency")]
    count = 2 * K + 2
    try:
        for instance in (fmu, reference):
            instance.enterInitializationMode()
            instance.setBoolean([refs["exact_speed"]], [exact_speed])
            instance.exitInitializationMode()
            instance.doStep(0.0, H)
        fmu.setFloat64([refs["input_speed"]], [20000.0])  # past the stability limit
        with pytest.raises(FMICallException, match="status 2"):
            fmu.doStep(H, H)
        state = fmu.getFMUState()
        decoded = json.loads(bytes(fmu.serializeFMUState(state)).decode("utf-8"))
        assert "_stream_inputs" not in decoded and decoded["input_speed"] == 20000.0
        assert decoded["exact_speed"] is exact_speed
        fmu.setFMUState(state)  # the engine's own inputs rebuild it
        with pytest.raises(FMICallException, match="status 2"):
            fmu.doStep(H, H)  # the restored input variable still holds 20000
        rows, expected = [], []
        for m in range(1, 6):
            for instance in (fmu, reference):
                instance.setFloat64([refs["input_speed"]], [SPEED * (1 + 0.01 * m)])
                instance.doStep(m * H, H)
            rows.append(fmu.getFloat64(outputs, count))
            expected.append(reference.getFloat64(outputs, count))
        assert rows == expected  # bit for bit
        fmu.freeFMUState(state)
    finally:
        for instance, path in ((fmu, folder), (reference, reference_folder)):
            instance.terminate()
            instance.freeInstance()
            shutil.rmtree(path, ignore_errors=True)
