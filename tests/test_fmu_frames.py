"""FMUs built with a frame size K > 1: K samples per communication step.

The truth is the batch record of :func:`planetfmu.simulate` at the sample rate
K/H (docs/time.md, "Frames"; docs/fmu.md, "Frames"): concatenated frames,
aligned by the gearbox's ``acquisition_delay_samples``, are that record.
"""

from __future__ import annotations

import shutil
import tempfile
import numpy as np
import pytest

pytest.importorskip("pythonfmu")
pytest.importorskip("fmpy")

import planetfmu as pf  # noqa: E402
from planetfmu.dynamics.channels import ChannelLayout  # noqa: E402
from planetfmu.dynamics.kinematics import carrier_speed  # noqa: E402
from planetfmu.errors import ConfigError, FmuError, InputError  # noqa: E402
from planetfmu.fmi.build import build_fmus  # noqa: E402
from planetfmu.fmi.variables import declarations, gearbox_variables, sensor_variables  # noqa: E402
from planetfmu.fmi.system_files import SSD_NAMESPACES  # noqa: E402
from planetfmu.masters import cosimulate  # noqa: E402
from planetfmu.masters.fmu_instance import FmuInstance  # noqa: E402

from fmu_cases import DURATION, GEARSET, N, SCHEDULE, SPEED  # noqa: E402
from fmu_cases import relative_rms as _relative_rms  # noqa: E402

STEP = 1e-3  # s, the communication step H
D = 17  # acquisition delay (samples)


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("frame_fmus")
    for K in (5, 50):
        build_fmus(GEARSET, out, frame_size=K)
    return out


def _names(path) -> dict:
    from fmpy import read_model_description

    return {v.name: v for v in read_model_description(str(path)).modelVariables}


def test_frame_fmus_validate_clean_with_structured_names(fmu_dir):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    for name in ("PlanetaryGearbox_K5.fmu", "RingSensor_K5.fmu"):
        path = fmu_dir / name
        assert validate_fmu(str(path)) == []
        description = read_model_description(str(path))
        assert description.variableNamingConvention == "structured"
        reals = [v for v in description.modelVariables if v.type == "Real"]
        assert reals and all(v.unit for v in reals), [v.name for v in reals if not v.unit]
        assert float(description.defaultExperiment.stepSize) == pytest.approx(5 * 2e-5)
        frame_size = next(v for v in description.modelVariables if v.name == "frame_size")
        assert (frame_size.type, frame_size.causality, frame_size.variability, int(frame_size.start)) == (
            "Integer", "local", "constant", 5
        )


def test_gearbox_frame_variables_names_and_units(fmu_dir):
    variables = _names(fmu_dir / "PlanetaryGearbox_K5.fmu")
    expected_units = {"ring_acc_x": "m/s2", "ring_acc_y": "m/s2", "carrier_angle_frame": "rad"}
    for i in range(1, N + 1):
        expected_units.update({f"v_{i}": "m/s2", f"sun_mesh_force_{i}": "N", f"ring_mesh_force_{i}": "N"})
    for base, unit in expected_units.items():
        assert base not in variables
        for k in range(1, 6):
            v = variables[f"{base}[{k}]"]
            assert (v.causality, v.type, v.unit, v.initial) == ("output", "Real", unit, "calculated")
        assert f"{base}[6]" not in variables and f"{base}[0]" not in variables
    for name, unit in (("carrier_angle", "rad"), ("carrier_speed", "rad/s"), ("mesh_frequency", "Hz")):
        assert (variables[name].causality, variables[name].unit) == ("output", unit)
    delay = variables["acquisition_delay_samples"]
    assert (delay.type, delay.causality) == ("Integer", "output")
    assert "acquisition_delay_steps" not in variables
    assert [v for v in variables if v.startswith("input_")] == ["input_speed", "input_torque"]


def test_sensor_frame_variables_names_and_units(fmu_dir):
    variables = _names(fmu_dir / "RingSensor_K5.fmu")
    for base, causality, unit in [("carrier_angle", "input", "rad"), ("signal", "output", "m/s2")] + [
        (f"v_{i}", "input", "m/s2") for i in range(1, N + 1)
    ] + [(f"mf_{i}", "output", "1/m") for i in range(1, N + 1)]:
        assert base not in variables
        for k in range(1, 6):
            v = variables[f"{base}[{k}]"]
            assert (v.causality, v.unit) == (causality, unit)


@pytest.mark.parametrize("coupling", ["paper", "per-planet"])
@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
@pytest.mark.parametrize("K", [5, 50])
def test_fmpy_master_frames_are_simulate_at_k_over_h(fmu_dir, K, antialias, coupling):
    record = cosimulate(
        GEARSET, master="fmpy", duration=DURATION, frame_size=K, step=STEP, antialias=antialias,
        coupling=coupling, inputs=SCHEDULE, fmu_dir=fmu_dir, chunk_samples=333,
    )
    batch = pf.simulate(GEARSET, duration=DURATION, sample_rate=K / STEP, antialias=antialias, coupling=coupling,
                        inputs=SCHEDULE)
    assert record.time.size == batch.time.size == round(DURATION * K / STEP)
    np.testing.assert_array_equal(record.time, batch.time)
    np.testing.assert_array_equal(record.input_speed, batch.input_speed)
    for column in ("signal", "ring_acc_x", "ring_acc_y", "v", "sun_mesh_force", "ring_mesh_force", "mf"):
        assert _relative_rms(getattr(record, column), getattr(batch, column)) < 1e-9, column
    assert np.max(np.abs(record.carrier_angle - batch.carrier_angle)) < 1e-12
    # The schedule did change inside the compared record.
    assert record.input_speed[0] == SPEED and record.input_speed[-1] == 0.9 * SPEED


@pytest.mark.parametrize("coupling", ["paper", "per-planet"])
@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
@pytest.mark.parametrize("K", [5, 50])
def test_libcosim_frames_are_simulate_at_k_over_h(fmu_dir, K, antialias, coupling):
    pytest.importorskip("libcosimpy")
    record = cosimulate(
        GEARSET, master="libcosim", duration=DURATION, frame_size=K, step=STEP, antialias=antialias,
        coupling=coupling, inputs=SCHEDULE, fmu_dir=fmu_dir, chunk_samples=77,
    )
    batch = pf.simulate(GEARSET, duration=DURATION, sample_rate=K / STEP, antialias=antialias, coupling=coupling,
                        inputs=SCHEDULE)
    np.testing.assert_array_equal(record.time, batch.time)
    for column in ("signal", "ring_acc_y", "v", "ring_mesh_force", "mf"):
        assert _relative_rms(getattr(record, column), getattr(batch, column)) < 1e-9, column
    assert np.max(np.abs(record.carrier_angle - batch.carrier_angle)) < 1e-12


@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
@pytest.mark.parametrize("K", [5, 50])
def test_ssp_runner_frames_are_simulate_at_k_over_h(fmu_dir, K, antialias):
    record = cosimulate(GEARSET, master="ssp", duration=DURATION, frame_size=K, step=STEP, antialias=antialias,
                        coupling="per-planet", fmu_dir=fmu_dir, chunk_samples=77)
    batch = pf.simulate(GEARSET, duration=DURATION, sample_rate=K / STEP, antialias=antialias, coupling="per-planet")
    first = 0 if antialias else 1  # fmpy's runner never shows the initialised state, as for K = 1
    np.testing.assert_array_equal(record.time, batch.time[first:])
    for column in ("signal", "ring_acc_y", "v", "mf"):
        assert _relative_rms(getattr(record, column), getattr(batch, column)[first:]) < 1e-9, column
    assert np.max(np.abs(record.carrier_angle - batch.carrier_angle[first:])) < 1e-12


def test_system_files_connect_every_sample(fmu_dir, tmp_path):
    import xml.etree.ElementTree as ET
    import zipfile

    from planetfmu.cli import main

    out = tmp_path / "fmus"
    assert main(["build-fmus", "--frame-size", "5", "--system", "--step", "1e-3", "--out", str(out)]) == 0
    gearbox, sensor = _names(out / "PlanetaryGearbox_K5.fmu"), _names(out / "RingSensor_K5.fmu")
    osp_ns = {"o": "http://opensimulationplatform.com/MSMI/OSPSystemStructure"}
    for coupling, source in (("paper", "ring_acc_y"), ("per-planet", "v_2")):
        root = ET.parse(out / f"OspSystemStructure_{coupling}_K5.xml").getroot()
        assert root.find("o:BaseStepSize", osp_ns).text == "0.001"
        assert [s.get("source") for s in root.iter(f"{{{osp_ns['o']}}}Simulator")] == [
            "PlanetaryGearbox_K5.fmu", "RingSensor_K5.fmu"]
        links = [[v.get("name") for v in link] for link in root.iter(f"{{{osp_ns['o']}}}VariableConnection")]
        assert len(links) == (N + 1) * 5
        assert all(a in gearbox and b in sensor for a, b in links)
        assert ["carrier_angle_frame[3]", "carrier_angle[3]"] in links and [f"{source}[5]", "v_2[5]"] in links
        with zipfile.ZipFile(out / f"PlanetaryChain_{coupling}_K5.ssp") as archive:
            ssd = ET.fromstring(archive.read("SystemStructure.ssd"))
            assert "resources/PlanetaryGearbox_K5.fmu" in archive.namelist()
        d = f"{{{SSD_NAMESPACES['ssd']}}}"
        pairs = [(c.get("startConnector"), c.get("endConnector")) for c in ssd.iter(f"{d}Connection")]
        assert sorted(map(list, pairs)) == sorted(links)


class _PlainFmu:
    """One FMU under fmpy's FMU2Slave, nothing of the project's masters."""

    def __init__(self, path, name):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        description = read_model_description(str(path))
        self.refs = {v.name: v.valueReference for v in description.modelVariables}
        self.folder = tempfile.mkdtemp(prefix="plain_fmu_")
        extract(str(path), self.folder)
        self.fmu = FMU2Slave(guid=description.guid, unzipDirectory=self.folder,
                             modelIdentifier=description.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()

    def get(self, names):
        return np.array(self.fmu.getReal([self.refs[name] for name in names]))

    def set(self, names, values):
        self.fmu.setReal([self.refs[name] for name in names], [float(v) for v in values])

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.folder, ignore_errors=True)


@pytest.mark.parametrize("antialias", [False, True], ids=["point", "antialias"])
def test_a_plain_fmpy_loop_records_simulates_50_khz_signal(fmu_dir, antialias):
    K, steps = 50, 20  # 1 ms steps of 50 samples: 50 kHz, 20 ms
    gearbox = _PlainFmu(fmu_dir / "PlanetaryGearbox_K50.fmu", "plain_gearbox")
    sensor = _PlainFmu(fmu_dir / "RingSensor_K50.fmu", "plain_sensor")
    try:
        for fmu in (gearbox, sensor):
            fmu.fmu.setupExperiment(startTime=0.0)
            fmu.fmu.enterInitializationMode()
        gearbox.fmu.setBoolean([gearbox.refs["antialias"]], [antialias])
        gearbox.fmu.exitInitializationMode()
        delay = gearbox.fmu.getInteger([gearbox.refs["acquisition_delay_samples"]])[0]
        assert delay == (D if antialias else 0)
        angle_names = [f"carrier_angle_frame[{k}]" for k in range(1, K + 1)]
        acc_names = [f"ring_acc_y[{k}]" for k in range(1, K + 1)]
        sensor_angles = [f"carrier_angle[{k}]" for k in range(1, K + 1)]
        sensor_v = [[f"v_{i}[{k}]" for k in range(1, K + 1)] for i in range(1, N + 1)]
        signal_names = [f"signal[{k}]" for k in range(1, K + 1)]

        def wire():
            angles, acc = gearbox.get(angle_names), gearbox.get(acc_names)
            sensor.set(sensor_angles, angles)
            for names in sensor_v:  # the paper's coupling: ring_acc_y to every v_i
                sensor.set(names, acc)
            return acc

        wire()
        sensor.fmu.exitInitializationMode()
        signal, acc_y = [], []
        for m in range(steps):
            gearbox.fmu.doStep(currentCommunicationPoint=m * STEP, communicationStepSize=STEP)
            acc_y.append(wire())
            sensor.fmu.doStep(currentCommunicationPoint=m * STEP, communicationStepSize=STEP)
            signal.append(sensor.get(signal_names))
            speed = gearbox.get(["carrier_speed"])[0]
            assert speed == pytest.approx(carrier_speed(GEARSET, SPEED), rel=1e-12)  # undelayed, constant input
    finally:
        gearbox.close()
        sensor.close()
    signal, acc_y = np.concatenate(signal), np.concatenate(acc_y)
    batch = pf.simulate(GEARSET, duration=(steps * K + 1) / 50e3, sample_rate=50e3, antialias=antialias)
    m = np.arange(signal.size) + 1 - delay  # frame sample j is the record's sample j + 1 - D
    valid = m >= 0
    assert valid.sum() >= signal.size - D
    assert _relative_rms(signal[valid], batch.signal[m[valid]]) < 1e-9
    assert _relative_rms(acc_y[valid], batch.ring_acc_y[m[valid]]) < 1e-9


def test_scalars_are_undelayed_and_the_delay_is_in_samples(fmu_dir):
    gearbox = FmuInstance(fmu_dir / "PlanetaryGearbox_K5.fmu", "gearbox")
    try:
        gearbox.initialise({"antialias": True})
        assert gearbox.integer("acquisition_delay_samples") == D
        refs = gearbox.refs(["carrier_speed", "mesh_frequency", "carrier_angle", "carrier_angle_frame[5]"])
        gearbox.set({"input_speed": 0.9 * SPEED})
        gearbox.call(gearbox.fmu.doStep, 0.0, STEP)
        speed, mesh, angle, delayed = gearbox.fmu.getReal(refs)
    finally:
        gearbox.close()
    new_speed = carrier_speed(GEARSET, 0.9 * SPEED)
    assert speed == pytest.approx(new_speed, rel=1e-12)  # the new input's speed at once, not D samples later
    assert mesh == pytest.approx(GEARSET.geometry.ring_teeth * new_speed / (2 * np.pi), rel=1e-12)
    assert angle == pytest.approx(new_speed * STEP, rel=1e-9)
    assert delayed == pytest.approx(new_speed * (STEP - D * STEP / 5), rel=1e-9)  # D samples of H/K back


def test_frame_state_round_trips(fmu_dir):
    gearbox = FmuInstance(fmu_dir / "PlanetaryGearbox_K5.fmu", "gearbox")
    try:
        gearbox.initialise({"antialias": True})
        refs = gearbox.refs([f"ring_acc_y[{k}]" for k in range(1, 6)])
        gearbox.call(gearbox.fmu.doStep, 0.0, STEP)
        state = gearbox.fmu.serializeFMUstate(gearbox.fmu.getFMUstate())
        gearbox.call(gearbox.fmu.doStep, STEP, STEP)
        first = gearbox.fmu.getReal(refs)
        gearbox.fmu.setFMUstate(gearbox.fmu.deSerializeFMUstate(state))
        gearbox.call(gearbox.fmu.doStep, STEP, STEP)
        again = gearbox.fmu.getReal(refs)
    finally:
        gearbox.close()
    assert again == first and len(set(first)) == 5


def test_a_bad_sensor_frame_input_is_refused_by_its_name(fmu_dir):
    sensor = FmuInstance(fmu_dir / "RingSensor_K5.fmu", "sensor")
    try:
        sensor.initialise({})
        sensor.set({"v_2[3]": float("nan")})
        with pytest.raises(FmuError, match=r"v_2\[3\] must be a finite number"):
            sensor.call(sensor.fmu.doStep, 0.0, STEP)
    finally:
        sensor.close()


def test_frame_size_is_checked_by_name(fmu_dir, tmp_path):
    with pytest.raises(ConfigError, match="frame_size must be an integer >= 1"):
        build_fmus(GEARSET, tmp_path, frame_size=0)
    with pytest.raises(InputError, match="frame_size 5, the run's frame_size is 50"):
        cosimulate(GEARSET, duration=0.002, frame_size=50, step=STEP,
                   fmus=(fmu_dir / "PlanetaryGearbox_K5.fmu", fmu_dir / "RingSensor_K5.fmu"))
    with pytest.raises(InputError, match="step must be a finite number > 0 s"):
        cosimulate(GEARSET, duration=0.002, frame_size=5, step=-1.0, fmu_dir=fmu_dir)
    with pytest.raises(InputError, match="sample_rate must be frame_size/step"):
        cosimulate(GEARSET, duration=0.002, frame_size=5, step=STEP, sample_rate=1234.0, fmu_dir=fmu_dir)


def test_k1_is_todays_interface_and_kept_apart_from_frames(fmu_dir):
    for name, variables in (("PlanetaryGearbox", gearbox_variables), ("RingSensor", sensor_variables)):
        assert declarations(name, GEARSET) == declarations(name, GEARSET, 1)
        names = [spec.name for spec in variables(GEARSET)]
        assert not any("[" in n for n in names) and "frame_size" not in names
    names = [spec.name for spec in gearbox_variables(GEARSET)]
    assert "acquisition_delay_steps" in names and "acquisition_delay_samples" not in names
    assert names[-len(ChannelLayout(N).names) - 2:] == ChannelLayout(N).names + ["ring_acc_fixed_x", "ring_acc_fixed_y"]
    built = build_fmus(GEARSET, fmu_dir)  # K = 1 next to the frame FMUs, which stay
    assert (built.gearbox.name, built.sensor.name) == ("PlanetaryGearbox.fmu", "RingSensor.fmu")
    assert list(_names(built.gearbox)) == names
    again = build_fmus(GEARSET, fmu_dir, frame_size=5)
    assert again.rebuilt == ()


def test_cli_cosim_frames_equal_simulate_at_k_over_h(fmu_dir, tmp_path):
    from planetfmu.cli import main
    from planetfmu.runs.record_io import read_record

    cosim, batch = tmp_path / "cosim.npz", tmp_path / "simulate.npz"
    assert main(["cosim", "--frame-size", "5", "--step", "1e-3", "--duration", "0.01", "--fmu-dir", str(fmu_dir),
                 "--out", str(cosim)]) == 0
    assert main(["simulate", "--sample-rate", "5000", "--duration", "0.01", "--out", str(batch)]) == 0
    record, expected = read_record(cosim), read_record(batch)
    assert record.sample_rate == expected.sample_rate == 5000.0
    assert record.columns["time"].size == expected.columns["time"].size == 50
    assert _relative_rms(record.columns["signal"], expected.columns["signal"]) < 1e-9
    # The file says how it was made: 5 samples per 1 ms step, not a 5 kHz step.
    assert record.metadata["frame_size"] == 5 and record.metadata["communication_step_s"] == 1e-3
    assert expected.metadata["frame_size"] == 1 and expected.metadata["communication_step_s"] is None


@pytest.mark.parametrize(
    "argv, message",
    [
        (["cosim", "--frame-size", "0"], "--frame-size must be an integer >= 1"),
        (["cosim", "--frame-size", "5", "--step", "0"], "--step must be a finite number > 0 s"),
        (["cosim", "--frame-size", "5", "--step", "1e-3", "--sample-rate", "1000"], "--sample-rate must be --frame-size/--step"),
        (["build-fmus", "--frame-size", "0"], "frame_size must be an integer >= 1"),
    ],
)
def test_cli_frame_options_are_checked_by_name(tmp_path, capsys, argv, message):
    from planetfmu.cli import main

    extra = ["--out", str(tmp_path / "fmus")] if argv[0] == "build-fmus" else [
        "--duration", "0.002", "--fmu-dir", str(tmp_path), "--out", str(tmp_path / "r.csv")]
    assert main(argv + extra) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in lines[0]
